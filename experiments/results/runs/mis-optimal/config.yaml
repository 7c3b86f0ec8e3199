name: mis-optimal
description: 'Veach''s MIS scene (direct light): the power and balance heuristics
  against optimal MIS weights learned per pixel while the render runs (mis: optimal,
  jaxrt/integrators/optimal_mis.py).  Its first 4 spp use the balance heuristic; the
  weights are solved again after 4, 8, 16, ... spp from every sample so far, so the
  training''s cost is inside each render''s time and samples.

  '
scene: /work/main/scenes/veach-mis.yaml
film:
  width: 160
  height: 90
spp:
- 16
- 64
- 256
repetitions: 3
seed: 0
reference:
  spp: 4096
  seed: 1000
  strategy: power
eps: 0.01
strategies:
- name: power
  mis: power
  mis_beta: 2
- name: balance
  mis: balance
- name: optimal
  mis: optimal
target_relmse: 0.005
baseline: power
