<?xml version="1.0" encoding="utf-8"?>
<!-- Veach's multiple-importance-sampling test: four glossy plates of falling
     roughness, lit by four spherical lights of growing size and equal power (apart,
     not touching: see docs/mitsuba-import.md on intersecting sphere lights).
     Small lights on rough plates favour light sampling, large lights on smooth plates
     BSDF sampling; MIS must handle both.  Plates mix Beckmann and GGX, named and
     explicit complex IORs, and rough plastic. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <integrator type="path">
        <integer name="max_depth" value="4"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="34"/>
        <string name="fov_axis" value="y"/>
        <transform name="to_world">
            <lookat origin="0, 2.2, 7.5" target="0, 0.9, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="128"/>
            <integer name="height" value="96"/>
            <rfilter type="gaussian"/>
        </film>
    </sensor>

    <bsdf type="roughconductor" id="plate1">
        <string name="material" value="Al"/>
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.01"/>
    </bsdf>
    <bsdf type="roughconductor" id="plate2">
        <string name="material" value="Ag"/>
        <float name="alpha" value="0.04"/>
    </bsdf>
    <bsdf type="roughconductor" id="plate3">
        <rgb name="eta" value="0.200438, 0.924033, 1.10221"/>
        <rgb name="k" value="3.91295, 2.45285, 2.14219"/>
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.12"/>
    </bsdf>
    <bsdf type="roughplastic" id="plate4">
        <rgb name="diffuse_reflectance" value="0.05, 0.05, 0.08"/>
        <float name="alpha" value="0.3"/>
        <float name="int_ior" value="1.6"/>
    </bsdf>

    <shape type="rectangle">
        <transform name="to_world">
            <scale x="2.2" y="0.28"/>
            <rotate x="1" angle="-79.2"/>
            <translate y="-0.45" z="1.7"/>
        </transform>
        <ref id="plate1"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="2.2" y="0.28"/>
            <rotate x="1" angle="-74.3"/>
            <translate y="0.05" z="0.9"/>
        </transform>
        <ref id="plate2"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="2.2" y="0.28"/>
            <rotate x="1" angle="-69.0"/>
            <translate y="0.5" z="0.1"/>
        </transform>
        <ref id="plate3"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="2.2" y="0.28"/>
            <rotate x="1" angle="-61.7"/>
            <translate y="0.9" z="-0.75"/>
        </transform>
        <ref id="plate4"/>
    </shape>

    <!-- lights: radiance falls as 1/r^2 so that each sends the same power -->
    <shape type="sphere">
        <point name="center" x="-1.75" y="3.2" z="-1.8"/>
        <float name="radius" value="0.03"/>
        <emitter type="area"><rgb name="radiance" value="800, 760, 700"/></emitter>
    </shape>
    <shape type="sphere">
        <point name="center" x="-0.95" y="3.2" z="-1.8"/>
        <float name="radius" value="0.1"/>
        <emitter type="area"><rgb name="radiance" value="72, 80, 76"/></emitter>
    </shape>
    <shape type="sphere">
        <transform name="to_world">
            <scale value="0.3"/>
            <translate x="-0.05" y="3.2" z="-1.8"/>
        </transform>
        <emitter type="area"><rgb name="radiance" value="8, 8, 9"/></emitter>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.35" y="3.2" z="-1.8"/>
        <float name="radius" value="0.8"/>
        <emitter type="area"><rgb name="radiance" value="1.1, 1.0, 1.2"/></emitter>
    </shape>
    <!-- a dark floor and back wall -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="10"/>
            <rotate x="1" angle="-90"/>
            <translate y="-0.8"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.1"/></bsdf>
    </shape>
    <emitter type="constant">
        <rgb name="radiance" value="0.02"/>
    </emitter>
</scene>
