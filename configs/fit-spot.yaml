# Recover a spotlight's RGB intensity and cone (true: intensity [9, 8, 6], outer
# angle 28 degrees, scenes/fit/room-spot.yaml) from a start 2.5x too bright with a
# cone 8 degrees too wide.  Format: docs/fitting.md.
name: spot
scene: ../scenes/fit/room-spot.yaml
target: fit-targets/spot.exr
solver: gauss-newton
spp: 4
spp_max: 64
parameters:
  emitters[0].intensity: {init: [22.5, 20, 15]}
  emitters[0].outer_angle: {init: 36, lower: 13, upper: 80}
