# A Cornell-style box lit by one point light, for configs/fit-point.yaml: the values
# here are the true ones the target was rendered with.
camera: {fov: 39.3077, look_at: {origin: [0, 0, 3.9], target: [0, 0, 0], up: [0, 1, 0]}}
film: {width: 96, height: 96, spp: 16}
integrator: {type: path, max_depth: 4}
materials:
  white: {type: diffuse, reflectance: [0.885809, 0.698859, 0.666422]}
  red:   {type: diffuse, reflectance: [0.570068, 0.0430135, 0.0443706]}
  green: {type: diffuse, reflectance: [0.105421, 0.37798, 0.076425]}
shapes:
  - {name: floor, type: rectangle, material: white, transform: [{rotate: {axis: [1, 0, 0], angle: -90}}, {translate: [0, -1, 0]}]}
  - {name: ceiling, type: rectangle, material: white, transform: [{rotate: {axis: [1, 0, 0], angle: 90}}, {translate: [0, 1, 0]}]}
  - {name: back, type: rectangle, material: white, transform: [{translate: [0, 0, -1]}]}
  - {name: green-wall, type: rectangle, material: green, transform: [{rotate: {axis: [0, 1, 0], angle: -90}}, {translate: [1, 0, 0]}]}
  - {name: red-wall, type: rectangle, material: red, transform: [{rotate: {axis: [0, 1, 0], angle: 90}}, {translate: [-1, 0, 0]}]}
  - {name: box, type: cube, material: white, transform: [{scale: 0.3}, {rotate: {axis: [0, 1, 0], angle: -17}}, {translate: [0.335, -0.7, 0.38]}]}
emitters:
  - {type: point, position: [-0.25, 0.55, 0.2], intensity: [1.6, 1.3, 1.0]}
