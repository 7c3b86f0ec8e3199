# A floor and a back wall under a spotlight, for configs/fit-spot.yaml: the spot's
# intensity and cone here are the true ones.
camera: {fov: 50, look_at: {origin: [0, 1.6, 3.4], target: [0, 0.2, 0], up: [0, 1, 0]}}
film: {width: 96, height: 96, spp: 16}
integrator: {type: path, max_depth: 3}
materials:
  floor: {type: diffuse, reflectance: [0.75, 0.72, 0.68]}
  wall:  {type: diffuse, reflectance: [0.55, 0.6, 0.7]}
shapes:
  - {name: floor, type: rectangle, material: floor, transform: [{rotate: {axis: [1, 0, 0], angle: -90}}, {scale: 2.5}]}
  - {name: wall, type: rectangle, material: wall, transform: [{scale: 2.5}, {translate: [0, 2.5, -1.5]}]}
emitters:
  - {type: spot, position: [0.3, 2.4, 0.6], direction: [-0.15, -1, -0.25], intensity: [9, 8, 6], inner_angle: 12, outer_angle: 28}
