# Veach's MIS scene: seven weightings of BSDF sampling and light sampling.
name: mis-veach
description: >
  Four rough plates (GGX alpha 0.1 at the front to 0.005 at the back) and four
  sphere lights of equal power (radius 0.9 to 1/30), direct lighting.  Light
  sampling should win on the rough plates and small lights, BSDF sampling on the
  sharp plates and large lights, and the heuristics should keep the better of the
  two everywhere (variance_maps.png).  one_sample is the lecture's "pick a
  technique at random" (one-sample MIS with the balance heuristic).
  technique_images.png splits the balance and power heuristics' renders into
  each technique's weighted contribution (Veach 1997, fig. 9.2).
scene: ../scenes/veach-mis.yaml
film: {width: 160, height: 90}
spp: [4, 16, 64]
repetitions: 2
seed: 0
reference: {spp: 1024, seed: 1000, strategy: power}
eps: 1.0e-2
baseline: power
strategies:
  - {name: bsdf, mis: bsdf}
  - {name: nee, mis: nee}
  - {name: uniform, mis: uniform}
  - {name: balance, mis: balance}
  - {name: power, mis: power, mis_beta: 2}
  - {name: max, mis: max}
  - {name: one_sample, mis: one_sample}
technique_images: [balance, power]
target_relmse: 0.05
