name: convergence
description: 'The Cornell box at 32x32 from 1 to 64 spp with four strategies; the
  summary fits the slope of log relMSE against log spp, which must be -1 +- 0.1 (the
  reference, at 8192 spp, keeps its own error two orders below the 64-spp relMSE).

  '
scene: /work/main/scenes/cornell-box.yaml
film:
  width: 32
  height: 32
spp:
- 1
- 2
- 4
- 8
- 16
- 32
- 64
repetitions: 4
seed: 0
reference:
  spp: 8192
  seed: 1000
  strategy: power
eps: 0.01
strategies:
- name: bsdf
  mis: bsdf
  rr: 'off'
- name: nee
  mis: nee
  rr: 'off'
- name: power
  mis: power
  rr: 'off'
- name: power-mitsuba-rr
  mis: power
  rr: mitsuba
target_relmse: 0.01
baseline: power
