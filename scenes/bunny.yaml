# The Stanford bunny (research use only, see meshes/LICENSE.md) on a floor, lit by a
# rectangular area light and a dim sky. The bunny file is y-up and about 0.15 units
# tall, so it is scaled by 10 and moved to stand on y = 0, centred on the origin.

camera:
  type: pinhole
  fov: 35
  look_at: {origin: [0, 1.3, 5.0], target: [0, 0.75, 0], up: [0, 1, 0]}

film: {width: 320, height: 256, spp: 16}

integrator: {type: ao}

materials:
  clay:  {type: diffuse, reflectance: [0.78, 0.72, 0.65]}
  floor: {type: diffuse, reflectance: 0.5}
  white: {type: diffuse, reflectance: 0.8}

shapes:
  - name: bunny
    type: mesh
    file: meshes/stanford-bunny.obj
    material: clay
    transform: [{scale: 10}, {translate: [0.17, -0.33, 0.015]}]
  - name: floor
    type: rectangle
    material: floor
    transform: [{scale: 5}, {rotate: {axis: [1, 0, 0], angle: -90}}]
  - name: light
    type: rectangle
    material: white
    transform:
      - {scale: 0.6}
      - {rotate: {axis: [1, 0, 0], angle: 90}}   # normal -y, facing the floor
      - {translate: [0.5, 3.5, 1.5]}
    emitter: {type: area, radiance: 20}

emitters:
  - {type: constant, radiance: 0.2}
