# A diffuse floor, a rough gold sphere and a white cube under the Poly Haven
# "hilly terrain" HDR map, whose sun is tiny (5.6e-5 of the sphere) and holds 28%
# of the map's power: the test case for environment importance sampling
# (experiments/bench_env_sun.py compares the strategies).
camera:
  fov: 40
  look_at: {origin: [0, 1.6, 4.5], target: [0, 0.5, 0], up: [0, 1, 0]}
film: {width: 160, height: 120, spp: 64}
integrator:
  type: path
  max_depth: 5
  env_sampling: importance   # or tessellated, uniform
materials:
  floor: {type: diffuse, reflectance: [0.55, 0.5, 0.45]}
  gold: {type: conductor, material: Au, roughness: 0.15}
  white: {type: diffuse, reflectance: 0.8}
shapes:
  - {type: rectangle, material: floor, transform: [{rotate: {axis: [1, 0, 0], angle: -90}}, {scale: 6}]}
  - {type: sphere, center: [-0.7, 0.6, 0], radius: 0.6, material: gold}
  - {type: cube, material: white, transform: [{scale: 0.45}, {rotate: {axis: [0, 1, 0], angle: 25}}, {translate: [0.8, 0.45, 0.3]}]}
emitters:
  - type: envmap
    file: lights/env/hilly_terrain_01_1k.hdr
    transform: [{rotate: {axis: [0, 1, 0], angle: 120}}]
