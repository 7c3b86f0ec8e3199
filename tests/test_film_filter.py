"""The Gaussian pixel filter: its offset sampler draws from the documented density,
and a render of a sharp edge is blurred by the filter's profile."""

from __future__ import annotations

import jax
import numpy as np
import pytest

import jaxrt
from jaxrt.camera import CameraSpec, film_offsets
from jaxrt.errors import SceneError
from jaxrt.film.filters import filter_offset_pdf, filter_table, gaussian_filter, gaussian_filter_cdf
from jaxrt.scene import load_description
from jaxrt.testing.chi2 import chi2_test


def _params(stddev):
    desc = load_description(
        {"camera": {}, "film": {"width": 4, "height": 4, "filter": "gaussian", "filter_stddev": stddev}, "shapes": [{"type": "rectangle", "material": {"type": "diffuse", "reflectance": 0.5}}]}
    )
    from jaxrt.camera import camera_from_desc

    return camera_from_desc(desc.camera, desc.film)


@pytest.mark.parametrize("stddev", [0.5, 1.3])
def test_gaussian_offsets_pass_chi2_against_their_density(stddev):
    params, spec = _params(stddev)
    assert spec.filter == "gaussian"
    r = float(params.filter_radius)
    assert r == pytest.approx(4 * stddev)

    # The 2-D offset (both axes, as the camera draws them), mapped from [-r, r]^2 to
    # the unit square.
    sample = jax.jit(lambda u: (film_offsets(params, spec, u) - 0.5 + r) / (2 * r))

    def pdf(p):
        x, y = p[:, 0] * 2 * r - r, p[:, 1] * 2 * r - r
        return 4 * r * r * filter_offset_pdf(params.filter_pdf, r, x) * filter_offset_pdf(params.filter_pdf, r, y)

    result = chi2_test(sample, pdf, "square", res=40)
    assert result.passed(test_count=2), result.summary()


def test_tabulated_density_is_mitsubas_gaussian_normalised():
    stddev = 0.5
    pdf, cdf, r = filter_table(stddev)
    x = np.linspace(-r, r, 3001)
    exact = gaussian_filter(x, stddev) / _integral(stddev)
    table = np.asarray(filter_offset_pdf(pdf, r, x))
    assert np.max(np.abs(table - exact)) < 1e-5 * exact.max()
    assert cdf[0] == 0 and cdf[-1] == pytest.approx(1.0, abs=1e-7)
    assert float(filter_offset_pdf(pdf, r, np.float32(r + 0.01))) == 0.0
    # The exact CDF used by the edge test agrees with the table's.
    nodes = np.linspace(-r, r, len(cdf))
    np.testing.assert_allclose(cdf, gaussian_filter_cdf(nodes, stddev), atol=5e-6)


def _integral(stddev):
    x = np.linspace(-4 * stddev, 4 * stddev, 200001)
    return np.trapezoid(gaussian_filter(x, stddev), x)


def test_box_stays_the_default_and_stddev_needs_gaussian():
    shapes = [{"type": "rectangle", "material": {"type": "diffuse", "reflectance": 0.5}}]
    desc = load_description({"camera": {}, "shapes": shapes})
    assert (desc.film.filter, desc.film.filter_stddev) == ("box", 0.5)
    with pytest.raises(SceneError, match="film.filter_stddev"):
        load_description({"camera": {}, "film": {"filter_stddev": 1.0}, "shapes": shapes})
    with pytest.raises(SceneError, match="film.filter_stddev"):
        load_description({"camera": {}, "film": {"filter": "gaussian", "filter_stddev": 0}, "shapes": shapes})
    assert CameraSpec(kind="pinhole", aperture="disc", blades=0, width=2, height=2).filter == "box"


def _half_plane(filt: str, stddev: float = 1.0):
    width = 16
    return {
        # The emitter covers camera x < 0, i.e. film x > width / 2 (camera +x is image left).
        "camera": {"fov": 60, "look_at": {"origin": [0, 0, 0], "target": [0, 0, 1], "up": [0, 1, 0]}},
        "film": {"width": width, "height": 2, "filter": filt} | ({"filter_stddev": stddev} if filt == "gaussian" else {}),
        "integrator": {"type": "path", "max_depth": 1},
        "shapes": [
            {
                "type": "rectangle",
                "material": {"type": "diffuse", "reflectance": 0.5},
                "emitter": {"type": "area", "radiance": 1.0, "two_sided": True},
                "transform": [{"scale": [10, 10, 1]}, {"translate": [-10, 0, 1]}],
            }
        ],
    }


def test_sharp_edge_is_blurred_by_the_filter_profile():
    """Pixel i (centre c = i + 0.5) of a half-plane edge at film x = 8 sees the
    emitter with probability P(c + offset > 8) = CDF(c - 8)."""
    stddev, spp = 1.0, 4096
    r = jaxrt.render(jaxrt.load_scene(_half_plane("gaussian", stddev)), spp=spp, seed=3, progress=False)
    value = r.image[..., 0].mean(axis=0)  # both rows see the same profile
    centres = np.arange(16) + 0.5
    expected = gaussian_filter_cdf(centres - 8, stddev)
    se = np.sqrt(np.maximum(expected * (1 - expected), 1e-12) / (2 * spp))
    assert np.all(np.abs(value - expected) <= 4.5 * se + 1e-6), np.stack([value, expected, se])
    # The box filter keeps the edge sharp: every pixel is all or nothing.
    box = jaxrt.render(jaxrt.load_scene(_half_plane("box")), spp=16, seed=3, progress=False)
    np.testing.assert_allclose(box.image[..., 0].mean(axis=0), centres > 8, atol=1e-6)
