# A floor and two walls lit by a point light with a measured IES profile, for
# configs/fit-ies.yaml: the light's intensity scale here is the true one.
camera: {fov: 55, look_at: {origin: [0, 1.4, 3.2], target: [0, 0.6, 0], up: [0, 1, 0]}}
film: {width: 96, height: 96, spp: 16}
integrator: {type: path, max_depth: 3}
materials:
  white: {type: diffuse, reflectance: [0.8, 0.8, 0.8]}
  tan:   {type: diffuse, reflectance: [0.7, 0.6, 0.45]}
shapes:
  - {name: floor, type: rectangle, material: white, transform: [{rotate: {axis: [1, 0, 0], angle: -90}}, {scale: 2.5}]}
  - {name: back, type: rectangle, material: tan, transform: [{scale: 2.5}, {translate: [0, 2.5, -1.2]}]}
  - {name: left, type: rectangle, material: white, transform: [{scale: 2.5}, {rotate: {axis: [0, 1, 0], angle: 90}}, {translate: [-1.6, 2.5, 0]}]}
emitters:
  - {type: point, position: [0.0, 1.5, -0.7], intensity: 0.0012, ies: ../lights/ies/arnoldusd_bega_50804K3.ies, direction: [0, -1, 0]}
