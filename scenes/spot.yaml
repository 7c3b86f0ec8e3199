# Keenan Crane's Spot cow (public domain, see meshes/LICENSE.md) with its albedo
# texture, to exercise UVs and bitmap textures. The mesh is y-up, about 1.7 units
# tall, with its feet at y = -0.737; it is lifted onto the floor at y = 0.

camera:
  type: pinhole
  fov: 40
  look_at: {origin: [2.8, 1.5, -3.5], target: [0, 0.8, 0.1], up: [0, 1, 0]}

film: {width: 320, height: 256, spp: 16}

integrator: {type: ao}

materials:
  spot:  {type: diffuse, reflectance: {texture: meshes/spot/spot_texture.png}}
  floor: {type: diffuse, reflectance: 0.5}

shapes:
  - name: spot
    type: mesh
    file: meshes/spot/spot_triangulated.obj
    material: spot
    transform: [{translate: [0, 0.737, 0]}]
  - name: floor
    type: rectangle
    material: floor
    transform: [{scale: 4}, {rotate: {axis: [1, 0, 0], angle: -90}}]

emitters:
  - {type: directional, direction: [-0.4, -1, 0.5], irradiance: 3}
  - {type: constant, radiance: 0.3}
