# Recover the intensity scale of a point light with a measured IES profile (true:
# 0.0012 per channel, scenes/fit/room-ies.yaml) from a start 2.5x too bright.
# Format: docs/fitting.md.
name: ies
scene: ../scenes/fit/room-ies.yaml
target: fit-targets/ies.exr
solver: gauss-newton
spp: 4
spp_max: 64
parameters:
  emitters[0].intensity: {init: 0.003}
