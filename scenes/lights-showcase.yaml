# Every local light kind of the lecture's "Spots & IES" section in one room: a
# spotlight with a smooth falloff, a point light with a measured IES profile (BEGA
# 50804K3), a sphere light (sampled by the cone it subtends) and a skybox seen
# through the open front.
camera:
  fov: 55
  look_at: {origin: [0, 1.2, 4.2], target: [0, 1.0, 0], up: [0, 1, 0]}
film: {width: 160, height: 120, spp: 64}
integrator: {type: path, max_depth: 6}
materials:
  wall: {type: diffuse, reflectance: 0.7}
  red: {type: diffuse, reflectance: [0.7, 0.15, 0.1]}
  plastic: {type: plastic, reflectance: [0.1, 0.3, 0.7], roughness: 0.2}
shapes:
  - {type: rectangle, material: wall, transform: [{rotate: {axis: [1, 0, 0], angle: -90}}, {scale: 3}]}
  - {type: rectangle, material: wall, transform: [{scale: 3}, {translate: [0, 3, -2]}]}
  - {type: rectangle, material: red, transform: [{rotate: {axis: [0, 1, 0], angle: 90}}, {scale: 3}, {translate: [-2.5, 3, 0]}]}
  - {type: sphere, center: [0.9, 0.5, 0.2], radius: 0.5, material: plastic}
  - {type: sphere, center: [-1.2, 2.2, -1.0], radius: 0.15, material: wall, emitter: {type: area, radiance: 40}}
emitters:
  - {type: spot, position: [1.5, 2.8, 1.5], direction: [-0.5, -1, -0.6], intensity: 12, inner_angle: 12, outer_angle: 28}
  - {type: point, position: [-0.4, 2.6, 0.0], intensity: 0.004, ies: lights/ies/arnoldusd_bega_50804K3.ies, direction: [0, -1, 0]}
  - {type: skybox, folder: lights/cubemap, flip_sides: true, scale: 0.5}
