<?xml version="1.0" encoding="utf-8"?>
<!-- Delta lights: a spotlight aimed by a lookat transform (cutoff 28 deg, beam 18
     deg), a point light by position and a second one by to_world.  A PLY torus with
     vertex normals and UVs (placed by a row-major matrix, two-sided textured
     diffuse), a PLY gem without normals (rough chromium), a rough-plastic cube, and a
     back wall built facing away and turned round by flip_normals.  The far clip
     plane hides a sphere behind the wall from the camera but not from the lights. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <integrator type="path">
        <integer name="max_depth" value="6"/>
        <integer name="rr_depth" value="3"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="55"/>
        <float name="near_clip" value="0.5"/>
        <float name="far_clip" value="7.5"/>
        <transform name="to_world">
            <lookat origin="0, 2.0, 5.0" target="0, 0.4, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="128"/>
            <integer name="height" value="128"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <emitter type="spot">
        <rgb name="intensity" value="40, 36, 30"/>
        <float name="cutoff_angle" value="28"/>
        <float name="beam_width" value="18"/>
        <transform name="to_world">
            <lookat origin="1.5, 3.5, 2.0" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
    </emitter>
    <emitter type="point">
        <point name="position" x="-2" y="2.5" z="1.0"/>
        <rgb name="intensity" value="4, 6, 9"/>
    </emitter>
    <emitter type="point">
        <transform name="to_world">
            <translate x="2.2" y="0.6" z="-0.6"/>
        </transform>
        <spectrum name="intensity" value="2"/>
    </emitter>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="5"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>
    </shape>
    <shape type="rectangle">
        <!-- faces -z as built (rotated half a turn), flip_normals turns it to face the camera -->
        <transform name="to_world">
            <scale value="5"/>
            <rotate y="1" angle="180"/>
            <translate y="2" z="-2"/>
        </transform>
        <boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.55, 0.6"/></bsdf>
    </shape>
    <shape type="ply">
        <string name="filename" value="assets/torus.ply"/>
        <transform name="to_world">
            <matrix value="0.5 0 0 -0.9  0 0.35355 -0.35355 0.55  0 0.35355 0.35355 0.2  0 0 0 1"/>
        </transform>
        <bsdf type="twosided">
            <bsdf type="diffuse">
                <texture type="bitmap" name="reflectance">
                    <string name="filename" value="assets/checker.png"/>
                </texture>
            </bsdf>
        </bsdf>
    </shape>
    <shape type="ply">
        <string name="filename" value="assets/gem.ply"/>
        <transform name="to_world">
            <scale value="0.45"/>
            <rotate x="1" y="1" angle="25"/>
            <translate x="0.9" y="0.45" z="0.3"/>
        </transform>
        <bsdf type="roughconductor">
            <string name="material" value="Cr"/>
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.2"/>
        </bsdf>
    </shape>
    <shape type="cube">
        <transform name="to_world">
            <scale value="0.3"/>
            <rotate y="1" angle="35"/>
            <translate x="0.1" y="0.3" z="1.4"/>
        </transform>
        <bsdf type="roughplastic">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.08"/>
            <rgb name="diffuse_reflectance" value="0.6, 0.5, 0.1"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="1" z="-3"/>
        <float name="radius" value="0.8"/>
        <bsdf type="diffuse"/>
    </shape>
</scene>
