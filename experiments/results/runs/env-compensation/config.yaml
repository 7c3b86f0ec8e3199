name: env-compensation
description: 'The hilly-terrain HDR map over a diffuse floor, a rough gold sphere
  and a white cube.  Environment importance sampling as Mitsuba does it (density following
  luminance x sin(theta)) against its MIS-compensated version (the map''s mean luminance
  subtracted first, so that NEE leaves to BSDF sampling what BSDF sampling covers),
  each under the power and the balance heuristic; and the compensation constant swept.  Every
  strategy runs one compiled program.  The same comparison on Mitsuba''s envmap-sun
  scene: jaxrt experiment configs/env-compensation.yaml scene=../scenes/mitsuba/envmap-sun.xml

  '
scene: /work/main/scenes/sun-envmap.yaml
film:
  width: 128
  height: 96
spp:
- 16
- 64
repetitions: 6
seed: 0
reference:
  spp: 4096
  seed: 1000
  strategy: importance
eps: 0.01
strategies:
- name: importance
  mis: power
  env_sampling: importance
- name: compensated
  mis: power
  env_sampling: compensated
- name: importance-balance
  mis: balance
  env_sampling: importance
- name: compensated-balance
  mis: balance
  env_sampling: compensated
- name: compensated-0.5
  mis: power
  env_sampling: compensated
  env_compensation: 0.5
- name: compensated-2
  mis: power
  env_sampling: compensated
  env_compensation: 2
baseline: importance
