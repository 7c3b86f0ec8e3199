<?xml version="1.0" encoding="utf-8"?>
<!-- Two boxes on a floor under a constant sky and a point light (scenes/fit/sky-point.yaml in Mitsuba 3's format), for configs/fit-sky-point-mitsuba.yaml: the sky's radiance and the light's intensity here are the true ones. jaxrt names them sky.radiance and bulb.intensity. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <integrator type="path">
        <integer name="max_depth" value="3"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <string name="fov_axis" value="smaller"/>
        <transform name="to_world">
            <lookat origin="0, 1.8, 3.6" target="0, 0.3, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="96"/>
            <integer name="height" value="96"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <bsdf type="diffuse" id="grey"><rgb name="reflectance" value="0.6, 0.6, 0.6"/></bsdf>
    <bsdf type="diffuse" id="blue"><rgb name="reflectance" value="0.2, 0.3, 0.7"/></bsdf>
    <bsdf type="diffuse" id="orange"><rgb name="reflectance" value="0.8, 0.45, 0.15"/></bsdf>
    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="3"/>
        </transform>
        <ref id="grey"/>
    </shape>
    <shape type="cube" id="left-box">
        <transform name="to_world">
            <scale value="0.4"/>
            <rotate y="1" angle="25"/>
            <translate x="-0.6" y="0.4" z="-0.2"/>
        </transform>
        <ref id="blue"/>
    </shape>
    <shape type="cube" id="right-box">
        <transform name="to_world">
            <scale x="0.3" y="0.6" z="0.3"/>
            <translate x="0.7" y="0.6" z="0.3"/>
        </transform>
        <ref id="orange"/>
    </shape>
    <emitter type="constant" id="sky"><rgb name="radiance" value="0.35, 0.45, 0.6"/></emitter>
    <emitter type="point" id="bulb">
        <point name="position" x="0.2" y="2.2" z="1.2"/>
        <rgb name="intensity" value="3.0, 2.6, 2.0"/>
    </emitter>
</scene>
