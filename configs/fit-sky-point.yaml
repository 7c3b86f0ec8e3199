# Recover a constant sky's radiance and a point light's intensity together (true:
# sky [0.35, 0.45, 0.6], light [3.0, 2.6, 2.0], scenes/fit/sky-point.yaml) from a
# sky 2.5x too bright and a light 0.4x as bright.  Format: docs/fitting.md.
name: sky-point
scene: ../scenes/fit/sky-point.yaml
target: fit-targets/sky-point.exr
solver: gauss-newton
spp: 4
spp_max: 64
parameters:
  emitters[0].radiance: {init: [0.875, 1.125, 1.5]}
  emitters[1].intensity: {init: [1.2, 1.04, 0.8]}
