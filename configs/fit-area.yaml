# Recover the Cornell box light's RGB radiance (true: [18.387, 13.9873, 6.75357],
# scenes/fit/box-area.yaml) from a start 0.4x as bright.  Format: docs/fitting.md.
name: area
scene: ../scenes/fit/box-area.yaml
target: fit-targets/area.exr
solver: gauss-newton
spp: 4
spp_max: 64
parameters:
  shapes[7].emitter.radiance: {init: [7.35, 5.6, 2.7]}
