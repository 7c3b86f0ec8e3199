# fit-point across renderers: the box in Mitsuba 3's format (scenes/fit/box-point.xml),
# its target rendered by Mitsuba 3.  Recover the point light's position (true: [-0.25,
# 0.55, 0.2]) and RGB intensity (true: [1.6, 1.3, 1.0]) from 0.32 away and 2.5x too
# bright.  Format: docs/fitting.md.
name: point-mitsuba
scene: ../scenes/fit/box-point.xml
target: fit-targets/mitsuba-point.exr
solver: gauss-newton
spp: 4
spp_max: 64
parameters:
  bulb.position: {init: [-0.05, 0.35, 0.35]}
  bulb.intensity.value: {init: [4.0, 3.25, 2.5]}
