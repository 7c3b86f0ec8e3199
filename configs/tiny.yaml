# A smoke test of the experiment runner: seconds on a laptop CPU.
name: tiny
description: Cornell box at 32x32, three unbiased MIS strategies, a few spp.
scene: ../scenes/cornell-box.yaml
film: {width: 32, height: 32}
spp: [1, 2, 4]
repetitions: 2
seed: 0
reference: {spp: 64, seed: 1000, strategy: power}
eps: 1.0e-2
strategies:
  - {name: bsdf, mis: bsdf}
  - {name: nee, mis: nee}
  - {name: power, mis: power, mis_beta: 2}
target_relmse: 0.5
