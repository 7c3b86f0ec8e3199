<?xml version="1.0" encoding="utf-8"?>
<!-- A glass sphere (BK7 in air, the defaults) on a diffuse floor under a small disk
     light: the caustic under the sphere is reached only through BSDF sampling
     (specular chains), so it is noisy for both renderers alike.  A smooth mirror
     cube (conductor, material none) shows the light in reflection. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <integrator type="path">
        <integer name="max_depth" value="10"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 2.4, 3.4" target="0, 0.4, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="128"/>
            <integer name="height" value="128"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="disk">
        <transform name="to_world">
            <scale value="0.35"/>
            <rotate x="1" angle="90"/>
            <translate x="-0.4" y="2.6" z="-0.2"/>
        </transform>
        <emitter type="area"><rgb name="radiance" value="40, 38, 34"/></emitter>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.5" z="0"/>
        <float name="radius" value="0.5"/>
        <bsdf type="dielectric"/>
    </shape>
    <shape type="cube">
        <transform name="to_world">
            <scale value="0.25"/>
            <rotate y="1" angle="30"/>
            <translate x="1.0" y="0.25" z="-0.5"/>
        </transform>
        <bsdf type="conductor"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.7, 0.65"/></bsdf>
    </shape>
    <emitter type="constant"><rgb name="radiance" value="0.05"/></emitter>
</scene>
