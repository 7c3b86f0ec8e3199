# The Cornell box (scenes/cornell-box.yaml at 96 x 96, depth 4), for
# configs/fit-area.yaml: the light's radiance here is the true one.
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
  - {name: small-box, type: cube, material: white, transform: [{scale: 0.3}, {rotate: {axis: [0, 1, 0], angle: -17}}, {translate: [0.335, -0.7, 0.38]}]}
  - {name: large-box, type: cube, material: white, transform: [{scale: [0.3, 0.61, 0.3]}, {rotate: {axis: [0, 1, 0], angle: 18.25}}, {translate: [-0.33, -0.4, -0.28]}]}
  - name: light
    type: rectangle
    material: white
    transform: [{scale: [0.23, 0.19, 0.19]}, {rotate: {axis: [1, 0, 0], angle: 90}}, {translate: [0, 0.99, 0.01]}]
    emitter: {type: area, radiance: [18.387, 13.9873, 6.75357]}
