# Recover a point light's position and RGB intensity in a Cornell-style box
# (scenes/fit/box-point.yaml holds the true values: position [-0.25, 0.55, 0.2],
# intensity [1.6, 1.3, 1.0]).  The start is 2.5x too bright and 0.32 (16 % of the
# box) away.  Format: docs/fitting.md.
name: point
scene: ../scenes/fit/box-point.yaml
target: fit-targets/point.exr
solver: gauss-newton
spp: 4
spp_max: 64
parameters:
  emitters[0].position: {init: [-0.05, 0.35, 0.35]}
  emitters[0].intensity: {init: [4.0, 3.25, 2.5]}
