# A slide projector (the lecture's projective spotlight) throwing the RadeonProRender
# test grid onto a wall; the camera stands behind the projector, so the slide reads
# the right way up and not mirrored (cells A1..H8 as in the image file).
camera:
  fov: 50
  look_at: {origin: [0, 1.2, 4.0], target: [0, 1.2, 0], up: [0, 1, 0]}
film: {width: 160, height: 120, spp: 32}
integrator: {type: path, max_depth: 4}
materials:
  wall: {type: diffuse, reflectance: 0.8}
  floor: {type: diffuse, reflectance: 0.4}
shapes:
  - {type: rectangle, material: wall, transform: [{scale: 3}, {translate: [0, 1.5, -1]}]}
  - {type: rectangle, material: floor, transform: [{rotate: {axis: [1, 0, 0], angle: -90}}, {scale: 3}]}
emitters:
  - {type: projector, position: [0, 1.2, 2.5], direction: [0, 0, -1], up: [0, 1, 0], fov: 35, intensity: 12,
     image: lights/gobo/rprsdk_textest.png}
  - {type: point, position: [1.5, 2.5, 2.0], intensity: 0.5}
