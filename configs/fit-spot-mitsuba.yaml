# fit-spot across renderers: the room in Mitsuba 3's format (scenes/fit/room-spot.xml,
# Mitsuba's linear falloff from beam_width to cutoff_angle), its target rendered by
# Mitsuba 3.  Recover the spot's RGB intensity (true: [9, 8, 6]) and cutoff angle
# (true: 28 degrees) from 2.5x too bright and 8 degrees too wide.  Format: docs/fitting.md.
name: spot-mitsuba
scene: ../scenes/fit/room-spot.xml
target: fit-targets/mitsuba-spot.exr
solver: gauss-newton
spp: 4
spp_max: 64
parameters:
  spot.intensity.value: {init: [22.5, 20, 15]}
  spot.cutoff_angle: {init: 36, lower: 13, upper: 80}
