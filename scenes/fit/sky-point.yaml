# Two boxes on a floor under a constant sky and a point light, for
# configs/fit-sky-point.yaml: the sky's radiance and the light's intensity here
# are the true ones.
camera: {fov: 45, look_at: {origin: [0, 1.8, 3.6], target: [0, 0.3, 0], up: [0, 1, 0]}}
film: {width: 96, height: 96, spp: 16}
integrator: {type: path, max_depth: 3}
materials:
  ground: {type: diffuse, reflectance: [0.6, 0.6, 0.6]}
  blue:   {type: diffuse, reflectance: [0.2, 0.3, 0.7]}
  orange: {type: diffuse, reflectance: [0.8, 0.45, 0.15]}
shapes:
  - {name: ground, type: rectangle, material: ground, transform: [{rotate: {axis: [1, 0, 0], angle: -90}}, {scale: 3}]}
  - {name: left-box, type: cube, material: blue, transform: [{scale: 0.4}, {rotate: {axis: [0, 1, 0], angle: 25}}, {translate: [-0.6, 0.4, -0.2]}]}
  - {name: right-box, type: cube, material: orange, transform: [{scale: [0.3, 0.6, 0.3]}, {translate: [0.7, 0.6, 0.3]}]}
emitters:
  - {type: constant, radiance: [0.35, 0.45, 0.6]}
  - {type: point, position: [0.2, 2.2, 1.2], intensity: [3.0, 2.6, 2.0]}
