<?xml version="1.0" encoding="utf-8"?>
<!-- Precision far from the origin: a floor, a 3 cm slab hovering 1.5 cm above it, a
     ball 2 cm above the slab and a 2 cm gap between two blocks, under a rectangular
     light.  Every object and the camera are translated by ($ox, $oy, $oz).  The stored
     reference is Mitsuba at the origin; jaxrt must render the copy at (1e4, 1e4, 1e4)
     like it (in float32 the spacing of representable coordinates there is ~1 mm). -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="ox" value="0"/>
    <default name="oy" value="0"/>
    <default name="oz" value="0"/>
    <integrator type="path">
        <integer name="max_depth" value="6"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="42"/>
        <transform name="to_world">
            <lookat origin="0.3, 0.9, 2.0" target="0, 0.1, 0" up="0, 1, 0"/>
            <translate x="$ox" y="$oy" z="$oz"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="128"/>
            <integer name="height" value="128"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <bsdf type="diffuse" id="grey"><rgb name="reflectance" value="0.7"/></bsdf>
    <shape type="rectangle">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <translate x="$ox" y="$oy" z="$oz"/>
        </transform>
        <ref id="grey"/>
    </shape>
    <shape type="cube">
        <!-- slab: 3 cm thick, its underside 1.5 cm above the floor -->
        <transform name="to_world">
            <scale x="0.35" y="0.015" z="0.3"/>
            <translate x="-0.15" y="0.03" z="0.05"/>
            <translate x="$ox" y="$oy" z="$oz"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.4, 0.2"/></bsdf>
    </shape>
    <shape type="sphere">
        <!-- 2 cm above the slab's top (y = 0.045) -->
        <point name="center" x="-0.1" y="0.215" z="0.05"/>
        <float name="radius" value="0.15"/>
        <transform name="to_world">
            <translate x="$ox" y="$oy" z="$oz"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.6, 0.3"/></bsdf>
    </shape>
    <shape type="cube">
        <transform name="to_world">
            <scale value="0.1"/>
            <translate x="0.35" y="0.1" z="0.1"/>
            <translate x="$ox" y="$oy" z="$oz"/>
        </transform>
        <ref id="grey"/>
    </shape>
    <shape type="cube">
        <!-- 2 cm gap to its neighbour -->
        <transform name="to_world">
            <scale value="0.1"/>
            <translate x="0.57" y="0.1" z="0.1"/>
            <translate x="$ox" y="$oy" z="$oz"/>
        </transform>
        <ref id="grey"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="0.25"/>
            <rotate x="1" angle="90"/>
            <translate x="0.2" y="1.2" z="0.3"/>
            <translate x="$ox" y="$oy" z="$oz"/>
        </transform>
        <emitter type="area"><rgb name="radiance" value="12, 11, 10"/></emitter>
    </shape>
    <emitter type="constant"><rgb name="radiance" value="0.05"/></emitter>
</scene>
