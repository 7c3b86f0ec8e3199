name: rr-survival
description: 'The Cornell box with paths up to 32 segments: roulette off, a fixed
  survival probability p swept from 0.1 to 0.9, the lecture''s albedo rule and its
  "better" rule both on the path''s throughput and, as the slide writes it, on the
  last vertex''s max albedo, pbrt-v4''s and Mitsuba 3''s rules, all from depth 3.  Every
  policy must stay unbiased (bias intervals cover 0); efficiency = 1 / (relMSE x time)
  says which pays (efficiency_vs_p.png for the sweep).

  '
scene: /work/main/scenes/cornell-box.yaml
film:
  width: 48
  height: 48
spp:
- 4
- 16
- 64
repetitions: 3
seed: 0
reference:
  spp: 2048
  seed: 1000
  strategy: 'off'
eps: 0.01
strategies:
- name: 'off'
  rr: 'off'
  max_depth: 32
- name: fixed
  rr: fixed
  rr_p: 0.5
  rr_depth: 3
  max_depth: 32
- name: albedo
  rr: albedo
  rr_depth: 3
  max_depth: 32
- name: throughput
  rr: throughput
  rr_depth: 3
  max_depth: 32
- name: max_albedo
  rr: max_albedo
  rr_depth: 3
  max_depth: 32
- name: pbrt
  rr: pbrt
  rr_depth: 3
  max_depth: 32
- name: mitsuba
  rr: mitsuba
  rr_depth: 3
  max_depth: 32
target_relmse: 0.05
baseline: mitsuba
