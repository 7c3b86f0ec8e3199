<?xml version="1.0" encoding="utf-8"?>
<!-- A floor and a back wall under a spotlight (scenes/fit/room-spot.yaml in Mitsuba 3's format), for configs/fit-spot-mitsuba.yaml: the spot's intensity and cone here are the true ones. jaxrt names them spot.intensity and spot.cutoff_angle (its outer angle). -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <integrator type="path">
        <integer name="max_depth" value="3"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <string name="fov_axis" value="smaller"/>
        <transform name="to_world">
            <lookat origin="0, 1.6, 3.4" target="0, 0.2, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="96"/>
            <integer name="height" value="96"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <bsdf type="diffuse" id="floor-white"><rgb name="reflectance" value="0.75, 0.72, 0.68"/></bsdf>
    <bsdf type="diffuse" id="wall-blue"><rgb name="reflectance" value="0.55, 0.6, 0.7"/></bsdf>
    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="2.5"/>
        </transform>
        <ref id="floor-white"/>
    </shape>
    <shape type="rectangle" id="wall">
        <transform name="to_world">
            <scale value="2.5"/>
            <translate y="2.5" z="-1.5"/>
        </transform>
        <ref id="wall-blue"/>
    </shape>
    <emitter type="spot" id="spot">
        <rgb name="intensity" value="9, 8, 6"/>
        <float name="cutoff_angle" value="28"/>
        <float name="beam_width" value="12"/>
        <transform name="to_world">
            <lookat origin="0.3, 2.4, 0.6" target="0.15, 1.4, 0.35" up="0, 0, 1"/>
        </transform>
    </emitter>
</scene>
