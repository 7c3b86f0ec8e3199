"""camera.far_clip: primary rays end at that camera depth; secondary rays do not."""

from __future__ import annotations

import numpy as np
import pytest

import jaxrt
from jaxrt.camera import generate_rays, primary_t_max
from jaxrt.errors import SceneError
from jaxrt.scene import load_description

LE = 5.0


def _scene(far_clip=None):
    camera = {"fov": 70, "look_at": {"origin": [0, 0, 0], "target": [0, 0, 1], "up": [0, 1, 0]}}
    if far_clip is not None:
        camera["far_clip"] = far_clip
    return {
        "camera": camera,
        "film": {"width": 16, "height": 16},
        "integrator": {"type": "path", "max_depth": 2},
        "materials": {"m": {"type": "diffuse", "reflectance": 0.8}},
        "shapes": [
            # A floor at y = -0.5 from depth 0 to 4, facing up.
            {"type": "rectangle", "material": "m", "transform": [{"scale": [2, 2, 1]}, {"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"translate": [0, -0.5, 2]}]},
            # A light standing on it at depth 3, seen by the camera.
            {"type": "rectangle", "material": "m", "emitter": {"type": "area", "radiance": LE, "two_sided": True}, "transform": [{"scale": 0.4}, {"translate": [0, 0, 3]}]},
        ],
    }


def test_object_beyond_far_clip_is_invisible_but_still_lights_the_scene():
    full = jaxrt.render(jaxrt.load_scene(_scene()), spp=8, seed=5, progress=False).image[..., 0]
    clipped = jaxrt.render(jaxrt.load_scene(_scene(2.0)), spp=8, seed=5, progress=False).image[..., 0]
    light = full == LE  # pixels whose every camera ray hits the light (depth 3)
    assert light.sum() >= 4
    assert np.all(clipped[light] == 0)
    # The same random numbers: where every camera ray's hit is kept (the floor in
    # front of depth 2), the whole path, shadow rays to the clipped light included,
    # is unchanged; pixels straddling depth 2 only lose their far samples.
    near = (clipped > 0) & np.isclose(clipped, full, rtol=1e-6, atol=0)
    assert near.sum() >= 40 and clipped[near].mean() > 0.01
    assert np.all(clipped <= full * (1 + 1e-6))
    # The floor beyond depth 2 is clipped too.
    assert np.sum((full > 0) & ~light & (clipped == 0)) >= 10


def test_far_clip_t_max_ends_rays_on_the_plane_and_is_validated():
    desc = load_description(_scene(2.5))
    from jaxrt.camera import camera_from_desc

    params, spec = camera_from_desc(desc.camera, desc.film)
    film = np.stack(np.meshgrid(np.linspace(0, 16, 5), np.linspace(0, 16, 5)), -1).reshape(-1, 2)
    o, d, t_min = generate_rays(params, spec, film)
    t_max = primary_t_max(params, d)
    end = np.asarray(o) + np.asarray(t_max)[:, None] * np.asarray(d)
    np.testing.assert_allclose(end[:, 2], 2.5, rtol=1e-6)  # camera z = world z here
    assert np.all(np.asarray(t_max) > np.asarray(t_min))
    assert load_description(_scene()).camera.far_clip == np.inf
    for bad in (1e-4, 0.0, -1.0):
        with pytest.raises(SceneError, match="camera.far_clip"):
            load_description(_scene(bad))
