<?xml version="1.0" encoding="utf-8"?>
<!-- A grazing view over a large glossy plane (rough aluminium, GGX alpha 0.05, 2 km
     across): the camera sits 0.15 above it and looks towards the horizon, where the
     Fresnel term and the microfacet shadowing at grazing angles decide the picture.
     A low sun (directional light) and a blue sky (constant) light it. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <integrator type="path">
        <integer name="max_depth" value="4"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world">
            <lookat origin="0, 0.15, 0" target="0, 0.05, -3" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="128"/>
            <integer name="height" value="64"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <emitter type="directional">
        <vector name="direction" x="0.3" y="-0.25" z="1"/>
        <rgb name="irradiance" value="6, 5, 4"/>
    </emitter>
    <emitter type="constant"><rgb name="radiance" value="0.3, 0.45, 0.7"/></emitter>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="1000"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="roughconductor">
            <string name="material" value="Al"/>
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.05"/>
        </bsdf>
    </shape>
    <shape type="cube">
        <transform name="to_world">
            <scale x="0.3" y="0.3" z="0.3"/>
            <translate x="0.4" y="0.3" z="-3"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.3, 0.2"/></bsdf>
    </shape>
</scene>
