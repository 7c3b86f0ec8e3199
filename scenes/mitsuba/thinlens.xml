<?xml version="1.0" encoding="utf-8"?>
<!-- Depth of field: a thin-lens camera focused on the middle sphere, a textured
     checkerboard floor (PNG, sRGB) running away from the camera, spheres in front of
     and behind the focal plane.  Lit by a directional sun and a constant sky; the
     film keeps Mitsuba's default Gaussian filter; fov is given along the diagonal. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <integrator type="path">
        <integer name="max_depth" value="5"/>
    </integrator>
    <sensor type="thinlens">
        <float name="fov" value="50"/>
        <string name="fov_axis" value="diagonal"/>
        <float name="aperture_radius" value="0.08"/>
        <float name="focus_distance" value="4.0"/>
        <transform name="to_world">
            <lookat origin="0, 1.0, 4.2" target="0, 0.3, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="128"/>
            <integer name="height" value="128"/>
        </film>
    </sensor>
    <emitter type="directional">
        <vector name="direction" x="-0.4" y="-1" z="-0.3"/>
        <rgb name="irradiance" value="3, 2.8, 2.5"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.25, 0.3, 0.4"/>
    </emitter>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="assets/checker.png"/>
                <string name="filter_type" value="nearest"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-0.9" y="0.35" z="1.8"/>
        <float name="radius" value="0.35"/>
        <bsdf type="plastic"><rgb name="diffuse_reflectance" value="0.7, 0.15, 0.1"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.4" z="0.2"/>
        <float name="radius" value="0.4"/>
        <bsdf type="roughconductor">
            <string name="material" value="Cu"/>
            <float name="alpha" value="0.15"/>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.1" y="0.5" z="-1.8"/>
        <float name="radius" value="0.5"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.5, 0.25"/></bsdf>
    </shape>
</scene>
