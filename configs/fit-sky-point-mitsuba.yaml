# fit-sky-point across renderers: the scene in Mitsuba 3's format
# (scenes/fit/sky-point.xml), its target rendered by Mitsuba 3.  Recover the sky's
# radiance (true: [0.35, 0.45, 0.6]) and the point light's intensity (true: [3.0, 2.6,
# 2.0]) from a sky 2.5x too bright and a light 0.4x as bright.  Format: docs/fitting.md.
name: sky-point-mitsuba
scene: ../scenes/fit/sky-point.xml
target: fit-targets/mitsuba-sky-point.exr
solver: gauss-newton
spp: 4
spp_max: 64
parameters:
  sky.radiance.value: {init: [0.875, 1.125, 1.5]}
  bulb.intensity.value: {init: [1.2, 1.04, 0.8]}
