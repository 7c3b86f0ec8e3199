<?xml version="1.0" encoding="utf-8"?>
<!-- An HDR sky with a small, very bright sun (Poly Haven's hilly terrain, CC0), turned
     about +y.  The textured cow is an OBJ with UVs; the floor is a disk of rough
     plastic; a smooth gold and a smooth plastic sphere mirror the sky. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <integrator type="path">
        <integer name="max_depth" value="6"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <string name="fov_axis" value="larger"/>
        <transform name="to_world">
            <lookat origin="3.3, 1.5, 3.6" target="0, 0.4, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="128"/>
            <integer name="height" value="96"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <emitter type="envmap">
        <string name="filename" value="../lights/env/hilly_terrain_01_1k.hdr"/>
        <float name="scale" value="0.8"/>
        <transform name="to_world">
            <rotate y="1" angle="130"/>
        </transform>
    </emitter>
    <texture type="bitmap" id="spot-texture">
        <string name="filename" value="../meshes/spot/spot_texture.png"/>
    </texture>
    <shape type="obj" id="cow">
        <string name="filename" value="../meshes/spot/spot_triangulated.obj"/>
        <transform name="to_world">
            <rotate y="1" angle="-30"/>
            <translate y="0.72"/>
        </transform>
        <bsdf type="diffuse">
            <ref name="reflectance" id="spot-texture"/>
        </bsdf>
    </shape>
    <shape type="disk">
        <transform name="to_world">
            <scale value="3"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="roughplastic">
            <rgb name="diffuse_reflectance" value="0.35, 0.3, 0.25"/>
            <float name="alpha" value="0.2"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-0.9" y="0.3" z="0.6"/>
        <float name="radius" value="0.3"/>
        <bsdf type="conductor"><string name="material" value="Au"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0.8" y="0.25" z="-0.7"/>
        <float name="radius" value="0.25"/>
        <bsdf type="plastic">
            <rgb name="diffuse_reflectance" value="0.1, 0.25, 0.6"/>
            <string name="int_ior" value="acrylic glass"/>
        </bsdf>
    </shape>
</scene>
