# Veach's multiple-importance-sampling test scene (Veach 1997, fig. 9.2), rebuilt:
# four rough metal plates, roughest at the front (GGX alpha 0.1, 0.05, 0.02, 0.005),
# tilted so that they mirror the lights towards the camera, and four sphere lights
# of radius 0.9, 0.3, 0.1 and 1/30 with equal power (radiance x radius^2 = 1).
# BSDF sampling wins on the sharp plates and the large lights, light sampling on
# the rough plates and the small lights; MIS combines the two
# (configs/mis-veach.yaml).  Direct lighting only (max_depth 2).
camera:
  fov: 45
  look_at: {origin: [0, 1.2, 6], target: [0, 1.6, -1.0], up: [0, 1, 0]}
film: {width: 192, height: 108, spp: 64}
integrator: {type: path, max_depth: 2, rr: "off", mis: power}
materials:
  plate0: {type: conductor, material: Ag, roughness: 0.1}
  plate1: {type: conductor, material: Ag, roughness: 0.05}
  plate2: {type: conductor, material: Ag, roughness: 0.02}
  plate3: {type: conductor, material: Ag, roughness: 0.005}
  black: {type: diffuse, reflectance: 0.0}
  back: {type: diffuse, reflectance: 0.05}
shapes:
  - {type: rectangle, material: plate0, transform: [{scale: [3.2, 0.28, 1]}, {rotate: {axis: [1, 0, 0], angle: -68.979}}, {translate: [0, 0.1, 0.0]}]}
  - {type: rectangle, material: plate1, transform: [{scale: [3.2, 0.28, 1]}, {rotate: {axis: [1, 0, 0], angle: -64.638}}, {translate: [0, 0.5, -0.7]}]}
  - {type: rectangle, material: plate2, transform: [{scale: [3.2, 0.28, 1]}, {rotate: {axis: [1, 0, 0], angle: -59.808}}, {translate: [0, 0.95, -1.4]}]}
  - {type: rectangle, material: plate3, transform: [{scale: [3.2, 0.28, 1]}, {rotate: {axis: [1, 0, 0], angle: -53.836}}, {translate: [0, 1.45, -2.1]}]}
  - {type: sphere, center: [-3.0, 4.0, -3.0], radius: 0.900000, subdivisions: 4, material: black, emitter: {type: area, radiance: 1.2346}}
  - {type: sphere, center: [-1.0, 4.0, -3.0], radius: 0.300000, subdivisions: 4, material: black, emitter: {type: area, radiance: 11.1111}}
  - {type: sphere, center: [1.0, 4.0, -3.0], radius: 0.100000, subdivisions: 4, material: black, emitter: {type: area, radiance: 100.0000}}
  - {type: sphere, center: [3.0, 4.0, -3.0], radius: 0.033333, subdivisions: 4, material: black, emitter: {type: area, radiance: 900.0000}}
  - {type: rectangle, material: back, transform: [{scale: 12}, {translate: [0, 0, -6]}]}
