"""The disk shape: Mitsuba's unit disk as an area-preserving triangle fan, and an
emitting disk casts the irradiance of an analytic Lambertian disk."""

from __future__ import annotations

import math

import numpy as np
import pytest

import jaxrt
from jaxrt.errors import SceneError
from jaxrt.scene import load_description
from jaxrt.scene import shapes as sh


@pytest.mark.parametrize("segments", [8, 256])
def test_disk_fan_has_area_pi_normal_plus_z_and_polar_uvs(segments):
    m = sh.disk(segments)
    v, f = m.vertices, m.faces
    assert len(f) == segments
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert 0.5 * np.linalg.norm(cross, axis=1).sum() == pytest.approx(math.pi, rel=1e-12)
    assert np.all(cross[:, :2] == 0) and np.all(cross[:, 2] > 0)  # winding faces +z
    np.testing.assert_array_equal(m.normals, np.tile([0.0, 0.0, 1.0], (len(v), 1)))
    assert np.all(v[:, 2] == 0) and np.all(v[f[:, 0]] == 0)  # fan around the centre
    r = np.linalg.norm(v[:, :2], axis=1)
    np.testing.assert_allclose(m.uvs[:, 0], np.where(r > 0, 1.0, 0.0))
    phi = np.mod(np.arctan2(v[f[:, 1], 1], v[f[:, 1], 0]), 2 * np.pi)
    np.testing.assert_allclose(m.uvs[f[:, 1], 1], phi / (2 * np.pi), atol=1e-12)
    assert np.all(m.uvs[f[:, 2], 1] > m.uvs[f[:, 1], 1])  # no triangle spans the seam backwards


def test_loader_reads_disk_segments_and_rejects_too_few():
    mat = {"type": "diffuse", "reflectance": 0.5}
    desc = load_description({"camera": {}, "shapes": [{"type": "disk", "material": mat}]})
    assert len(desc.meshes[0].faces) == 256
    desc = load_description({"camera": {}, "shapes": [{"type": "disk", "segments": 12, "material": mat}]})
    assert len(desc.meshes[0].faces) == 12
    with pytest.raises(SceneError, match=r"shapes\[0\]\.segments"):
        load_description({"camera": {}, "shapes": [{"type": "disk", "segments": 7, "material": mat}]})


def test_emitting_disk_casts_the_analytic_on_axis_irradiance():
    """A one-sided Lambertian disk of radiance L and radius R (power pi L pi R^2) gives
    E = pi L R^2 / (R^2 + d^2) on its axis at distance d; a small diffuse receiver of
    albedo a facing it there has radiance a E / pi."""
    radius, d, le, a = 0.5, 1.0, 2.0, 0.5
    scene = {
        # Between the disk and the receiver, looking at the receiver only.
        "camera": {"fov": 2, "look_at": {"origin": [0, 0, 0.5], "target": [0, 0, 1], "up": [0, 1, 0]}},
        "film": {"width": 8, "height": 8},
        "integrator": {"type": "path", "max_depth": 2},
        "materials": {"m": {"type": "diffuse", "reflectance": a}},
        "shapes": [
            {"type": "disk", "material": "m", "emitter": {"type": "area", "radiance": le}, "transform": [{"scale": radius}]},
            {
                "type": "rectangle",
                "material": "m",
                "transform": [{"scale": 0.03}, {"rotate": {"axis": [1, 0, 0], "angle": 180}}, {"translate": [0, 0, d]}],
            },
        ],
    }
    r = jaxrt.render(jaxrt.load_scene(scene), spp=64, seed=4, progress=False)
    e = math.pi * le * radius**2 / (radius**2 + d**2)
    n = r.image.shape[0] * r.image.shape[1]
    mean = r.image.mean(axis=(0, 1))
    se = np.sqrt(r.variance.sum(axis=(0, 1))) / n
    # The receiver's corners sit 0.04 off the axis: E falls by < 0.2 % there.
    assert np.all(np.abs(mean - a * e / math.pi) <= 4.5 * se + 2e-3 * a * e / math.pi), (mean, a * e / math.pi, se)
