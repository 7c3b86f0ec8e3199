# fit-area across renderers: the Cornell box in Mitsuba 3's format
# (scenes/fit/box-area.xml), its target rendered by Mitsuba 3, the parameter named as
# mi.traverse names it.  Recover the light's RGB radiance (true: [18.387, 13.9873,
# 6.75357]) from a start 0.4x as bright.  Format: docs/fitting.md.
name: area-mitsuba
scene: ../scenes/fit/box-area.xml
target: fit-targets/mitsuba-area.exr
solver: gauss-newton
spp: 4
spp_max: 64
parameters:
  light.emitter.radiance.value: {init: [7.35, 5.6, 2.7]}
