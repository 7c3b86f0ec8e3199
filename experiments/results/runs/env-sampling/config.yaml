name: env-sampling
description: 'The hilly-terrain HDR map (its sun: 5.6e-5 of the sphere, 28% of the
  power) over a floor, a rough gold sphere and a cube: BSDF sampling only, environment
  importance sampling, the tessellated sky and uniform directions (the last three
  combined with BSDF sampling by the power heuristic), and the lecture''s own tessellated
  sky, which lights with each triangle''s average colour: biased, a labelled baseline.  Changing
  env_sampling recompiles.

  '
scene: /work/main/scenes/sun-envmap.yaml
film:
  width: 96
  height: 72
spp:
- 4
- 16
- 64
repetitions: 2
seed: 0
reference:
  spp: 1024
  seed: 1000
  strategy: importance
eps: 0.01
strategies:
- name: bsdf
  mis: bsdf
  env_sampling: importance
- name: importance
  mis: power
  env_sampling: importance
- name: tessellated
  mis: power
  env_sampling: tessellated
- name: tessellated_average
  mis: power
  env_sampling: tessellated_average
- name: uniform
  mis: power
  env_sampling: uniform
target_relmse: 0.05
baseline: importance
