name: mis-sample-counts
description: 'Direct light on Veach''s four plates under four sphere lights.  The
  balance and power heuristics with 1, 2 and 4 light samples per vertex (the weights
  count the samples: N p_light / (N p_light + p_bsdf)), and one-sample MIS, which
  picks light or BSDF sampling at random at each vertex.  More light samples cost
  a shadow ray each; compare efficiency per ray as well as per second.  Each nee_samples
  value is a program of its own.

  '
scene: /work/main/scenes/veach-mis.yaml
film:
  width: 160
  height: 90
spp:
- 8
- 32
repetitions: 4
seed: 0
reference:
  spp: 1024
  seed: 1000
  strategy: power
eps: 0.01
strategies:
- name: power
  mis: power
- name: balance
  mis: balance
- name: one_sample
  mis: one_sample
- name: power-2
  mis: power
  nee_samples: 2
- name: balance-2
  mis: balance
  nee_samples: 2
- name: power-4
  mis: power
  nee_samples: 4
- name: balance-4
  mis: balance
  nee_samples: 4
baseline: power
