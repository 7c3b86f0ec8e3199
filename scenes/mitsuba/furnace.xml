<?xml version="1.0" encoding="utf-8"?>
<!-- White furnace: a constant environment of radiance 1 around lossless objects (a
     white diffuse sphere, a two-sided white diffuse sheet and a glass sphere).  Every
     pixel is exactly 1 in expectation; paths are unbounded (Mitsuba's default
     max_depth -1) and ended only by Russian roulette. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 0.6, 4" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="128"/>
            <integer name="height" value="128"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <emitter type="constant"><spectrum name="radiance" value="1"/></emitter>
    <shape type="sphere">
        <point name="center" x="-0.8" y="0" z="0"/>
        <float name="radius" value="0.7"/>
        <bsdf type="diffuse"><spectrum name="reflectance" value="1"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0.9" y="0.1" z="0.3"/>
        <float name="radius" value="0.6"/>
        <bsdf type="dielectric"><float name="int_ior" value="1.5"/></bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="2" y="0.6"/>
            <rotate x="1" angle="-70"/>
            <translate y="-0.9" z="0.5"/>
        </transform>
        <bsdf type="twosided">
            <bsdf type="diffuse"><rgb name="reflectance" value="1, 1, 1"/></bsdf>
        </bsdf>
    </shape>
</scene>
