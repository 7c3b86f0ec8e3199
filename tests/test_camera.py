"""Cameras: the pinhole's orientation and field of view follow the documented conventions,
and the thin lens reproduces the lecture's depth-of-field claims: a point on the focal
plane images to one pixel, a point off it spreads over the circle of confusion the
thin-lens formula predicts, in the shape of the aperture."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrt import transform
from jaxrt.camera import CameraParams, CameraSpec, camera_from_desc, generate_rays, project_to_film
from jaxrt.errors import JaxrtInputError
from jaxrt.sampling import warp
from jaxrt.scene.description import CameraDesc, FilmDesc

W, H = 64, 48
# eps is a perpendicular distance; a ray tilted by theta off the camera axis crosses P's
# depth up to eps / cos(theta) from P. Here tan(theta) < 0.35, so 1 / cos < 1.06.
TILT_SLACK = 1.1
CHUNK = 2_000_000  # rays per kernel call; one size, so each spec compiles the kernel once
FILM = FilmDesc(width=W, height=H, spp=1)
FOCUS = 2.0
LENS_RADIUS = 0.455  # with the 40 degree fov: a 10 px circle of confusion at z = 2F and z = F / 1.5
# An off-axis, tilted camera, so the world transform is exercised too.
WORLD_FROM_CAMERA = transform.look_at([1.0, 2.0, 3.0], [1.5, 1.8, 5.0], [0.0, 1.0, 0.0])


pytestmark = pytest.mark.usefixtures("strict_promotion")


@pytest.fixture(scope="module")
def rays():
    return jax.jit(generate_rays, static_argnums=1)


def _kept_rays(params, spec, n, key, point, centre, half_window, eps):
    """Rays for n random film positions in a square window around `centre` (pixels) and
    n random lens samples; returns (film_xy, u_lens, mask of rays within eps of point)."""
    k_film, k_lens = jax.random.split(key)
    film_xy = centre[None, :] + half_window * (2 * jax.random.uniform(k_film, (n, 2)) - 1)
    u_lens = jax.random.uniform(k_lens, (n, 2))
    origins, directions, _ = generate_rays(params, spec, film_xy, u_lens)
    v = point[None, :] - origins
    off_ray = v - jnp.sum(v * directions, axis=-1, keepdims=True) * directions
    return film_xy, u_lens, jnp.linalg.norm(off_ray, axis=-1) < eps


@pytest.fixture(scope="module")
def kept_rays():
    return jax.jit(_kept_rays, static_argnums=(1, 2))


def make_camera(kind="pinhole", fov=40.0, fov_axis="x", world_from_camera=WORLD_FROM_CAMERA, **lens):
    desc = CameraDesc(kind=kind, world_from_camera=world_from_camera, fov=fov, fov_axis=fov_axis, **lens)
    return camera_from_desc(desc, FILM)


def thin_lens(**lens):
    lens = dict(aperture_radius=LENS_RADIUS, focus_distance=FOCUS, near_clip=0.01) | lens
    return make_camera("thinlens", **lens)


def world_point(film_xy, depth, params):
    """World point at camera depth `depth` whose pinhole image is `film_xy` (float64)."""
    tx, ty = np.asarray(params.tan_half_fov, dtype=np.float64)
    ndc = np.array([film_xy[0] / W * 2 - 1, film_xy[1] / H * 2 - 1])
    cam = np.array([-ndc[0] * tx * depth, -ndc[1] * ty * depth, depth, 1.0])
    return (WORLD_FROM_CAMERA @ cam)[:3]


def angle_deg(a, b):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return math.degrees(math.acos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1, 1)))


# ------------------------------------------------------------------ pinhole


def test_centre_ray_looks_along_the_camera_forward_axis(rays):
    params, spec = make_camera()
    origins, directions, _ = rays(params, spec, jnp.asarray([[W / 2, H / 2]], jnp.float32), None)
    np.testing.assert_allclose(np.asarray(origins[0]), WORLD_FROM_CAMERA[:3, 3], atol=1e-6)
    np.testing.assert_allclose(np.asarray(directions[0]), WORLD_FROM_CAMERA[:3, 2], atol=1e-6)


@pytest.mark.parametrize("fov_axis", ["x", "y"])
def test_edge_rays_subtend_the_fov_along_fov_axis(rays, fov_axis):
    fov = 50.0
    params, spec = make_camera(fov=fov, fov_axis=fov_axis)
    film = jnp.asarray([[0, H / 2], [W, H / 2], [W / 2, 0], [W / 2, H], [0, 0]], jnp.float32)
    _, d, _ = rays(params, spec, film, None)
    d = np.asarray(d)
    tan_half = math.tan(math.radians(fov / 2))
    # Square pixels: the other axis's half-angle tangent scales with the aspect ratio.
    tan_x, tan_y = (tan_half, tan_half * H / W) if fov_axis == "x" else (tan_half * W / H, tan_half)
    assert angle_deg(d[0], d[1]) == pytest.approx(2 * math.degrees(math.atan(tan_x)), abs=1e-4)
    assert angle_deg(d[2], d[3]) == pytest.approx(2 * math.degrees(math.atan(tan_y)), abs=1e-4)
    axis = 0 if fov_axis == "x" else 2
    assert angle_deg(d[axis], d[axis + 1]) == pytest.approx(fov, abs=1e-4)
    # The top-left corner ray in camera space is (tan_x, tan_y, 1) up to length.
    corner = d[4] @ WORLD_FROM_CAMERA[:3, :3]
    assert corner[0] / corner[2] == pytest.approx(tan_x, rel=1e-5)
    assert corner[1] / corner[2] == pytest.approx(tan_y, rel=1e-5)


def test_camera_plus_x_is_image_left_and_the_top_row_looks_up(rays):
    identity = transform.look_at([0, 0, 0], [0, 0, 1], [0, 1, 0])
    np.testing.assert_allclose(identity, np.eye(4), atol=1e-12)
    params, spec = make_camera(world_from_camera=identity)
    film = jnp.asarray([[0, H / 2], [W, H / 2], [W / 2, 0], [W / 2, H]], jnp.float32)
    _, d, _ = rays(params, spec, film, None)
    d = np.asarray(d)
    assert d[0, 0] > 0.3 and d[1, 0] < -0.3  # left edge looks towards +x
    assert d[2, 1] > 0.2 and d[3, 1] < -0.2  # top row looks up (+y)
    assert np.all(d[:, 2] > 0.9)


def test_directions_are_unit_and_t_min_starts_on_the_near_clip_plane(rays):
    film = jnp.asarray(np.random.default_rng(0).uniform(0, [W, H], (1000, 2)), jnp.float32)
    u = jnp.asarray(np.random.default_rng(1).random((1000, 2)), jnp.float32)
    for params, spec in (make_camera(near_clip=0.5), thin_lens(near_clip=0.5)):
        origins, directions, t_min = rays(params, spec, film, u)
        assert float(jnp.max(jnp.abs(jnp.linalg.norm(directions, axis=-1) - 1))) < 1e-6
        start = np.asarray(origins + t_min[:, None] * directions, np.float64)
        depth = (start - WORLD_FROM_CAMERA[:3, 3]) @ WORLD_FROM_CAMERA[:3, 2]
        np.testing.assert_allclose(depth, 0.5, atol=1e-5)


def test_pinhole_ignores_lens_samples(rays):
    params, spec = make_camera()
    film = jnp.asarray([[3.5, 7.25], [60.0, 1.0]], jnp.float32)
    without = rays(params, spec, film, None)
    with_u = rays(params, spec, film, jnp.full((2, 2), 0.9, jnp.float32))
    for a, b in zip(without, with_u):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_thin_lens_with_zero_radius_is_the_pinhole(rays):
    film = jnp.asarray(np.random.default_rng(2).uniform(0, [W, H], (100, 2)), jnp.float32)
    u = jnp.asarray(np.random.default_rng(3).random((100, 2)), jnp.float32)
    pinhole = rays(*make_camera(near_clip=0.01), film, None)
    lens = rays(*thin_lens(aperture_radius=0.0), film, u)
    for a, b in zip(pinhole, lens):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-6)


def test_project_to_film_inverts_generate_rays(rays):
    params, spec = make_camera()
    film = jnp.asarray(np.random.default_rng(4).uniform(0, [W, H], (1000, 2)), jnp.float32)
    origins, directions, _ = rays(params, spec, film, None)
    back, depth = project_to_film(params, spec, origins + 3.0 * directions)
    assert float(jnp.max(jnp.abs(back - film))) < 1e-3
    assert bool(jnp.all(depth > 0))


# ------------------------------------------------------------------ thin lens


def test_rays_through_one_film_point_meet_on_the_focal_plane(rays):
    params, spec = thin_lens()
    n = 10_000
    film = jnp.broadcast_to(jnp.asarray([[17.3, 40.1]], jnp.float32), (n, 2))
    u = jnp.asarray(np.random.default_rng(5).random((n, 2)), jnp.float32)
    origins, directions, _ = rays(params, spec, film, u)
    focal_point = world_point((17.3, 40.1), FOCUS, params)
    v = focal_point[None, :] - np.asarray(origins, np.float64)
    d = np.asarray(directions, np.float64)
    miss = np.linalg.norm(v - np.sum(v * d, -1, keepdims=True) * d, axis=-1)
    assert np.max(miss) / FOCUS < 1e-5
    # ... from origins spread over the whole lens, not one point.
    assert np.ptp(np.asarray(origins), axis=0).max() > LENS_RADIUS


def test_point_on_the_focal_plane_images_to_one_pixel(kept_rays):
    """Trace rays from random film positions (a +-3 px window around P's image) and
    random lens points; keep those passing within eps of a world point P on the focal
    plane.  All of them come from within eps (in pixels) of P's image: one pixel."""
    params, spec = thin_lens()
    centre = np.array([40.3, 20.7])
    p = world_point(centre, FOCUS, params)
    tan_x = float(params.tan_half_fov[0])
    eps_px = 0.25
    eps = eps_px * 2 * FOCUS * tan_x / W  # one pixel spans 2 F tan_x / W on the focal plane
    film, u, keep = kept_rays(
        params, spec, CHUNK, jax.random.key(0), jnp.asarray(p, jnp.float32), jnp.asarray(centre, jnp.float32), 3.0, eps
    )
    film, u = np.asarray(film)[np.asarray(keep)], np.asarray(u)[np.asarray(keep)]
    assert len(film) > 1000
    offset = np.linalg.norm(film - centre, axis=-1)
    assert offset.max() <= TILT_SLACK * eps_px < 0.5
    assert np.all(np.floor(film) == np.floor(centre))  # literally one pixel
    # The kept rays used the whole lens: focus does not come from a small aperture.
    lens = np.linalg.norm(np.asarray(warp.square_to_uniform_disk_concentric(u)), axis=-1)
    assert lens.max() > 0.98
    assert lens.mean() == pytest.approx(2 / 3, abs=0.03)


def circle_of_confusion(kept_rays, params, spec, depth, seed, chunks=4):
    """Film offsets (pixels, from P's pinhole image) of the rays passing within eps of a
    point P at `depth`, for random film positions around the image and random lens points.

    Returns (offsets (k, 2), predicted radius r_px, eps in pixels)."""
    tan_x = float(params.tan_half_fov[0])
    r_px = LENS_RADIUS * abs(depth - FOCUS) / depth * (W / 2) / (FOCUS * tan_x)
    centre = np.array([40.3, 20.7])
    p = world_point(centre, depth, params)
    eps_px = 0.03 * r_px
    eps = eps_px * 2 * depth * tan_x / W  # a pixel's footprint at this depth
    offsets = []
    for i in range(chunks):
        film, _, keep = kept_rays(
            params, spec, CHUNK, jax.random.key(seed + i),
            jnp.asarray(p, jnp.float32), jnp.asarray(centre, jnp.float32), r_px + 2, eps,
        )
        offsets.append(np.asarray(film)[np.asarray(keep)] - centre)
    return np.concatenate(offsets), r_px, eps_px


@pytest.mark.parametrize("depth", [2 * FOCUS, FOCUS / 1.5], ids=["behind_focus", "before_focus"])
def test_point_off_the_focal_plane_spreads_over_the_predicted_circle_of_confusion(kept_rays, depth):
    """Prediction.  The lens point L = (lx, ly, 0) and the point P = (px, py, z) define a
    ray that meets the focal plane z = F at Q = L + (P - L) F / z = P F / z + L (1 - F / z).
    As L covers the disc of radius R, Q covers a disc centred on P's pinhole image
    P F / z with radius R |z - F| / z, uniformly (an affine image of a uniform disc).
    A pixel spans 2 F tan_x / W on the focal plane, so in pixels

        r_px = R |z - F| / z * (W / 2) / (F tan_x).

    Kept rays pass within eps of P, which blurs each Q by at most eps_px (3% of r_px,
    times TILT_SLACK): the kept film positions fill a uniform disc, max radius in
    [0.98 r_px, r_px + TILT_SLACK eps_px],
    mean radius 2/3 r_px and a quarter of them inside r_px / 2."""
    params, spec = thin_lens()
    offsets, r_px, eps_px = circle_of_confusion(kept_rays, params, spec, depth, seed=10)
    assert r_px == pytest.approx(10.0, rel=1e-3)  # the setup is what the comment claims
    assert len(offsets) > 2000
    radius = np.linalg.norm(offsets, axis=-1)
    assert 0.98 * r_px <= radius.max() <= r_px + TILT_SLACK * eps_px
    assert radius.mean() == pytest.approx(2 / 3 * r_px, rel=0.02)
    assert np.mean(radius < r_px / 2) == pytest.approx(0.25, abs=0.025)
    # Centred on the pinhole image, with no preferred direction.
    assert np.linalg.norm(offsets.mean(axis=0)) < 0.05 * r_px


def test_ngon_aperture_spreads_a_defocused_point_into_the_ngon(kept_rays):
    """As above, the focal-plane offset of a kept ray is L (1 - F / z): the aperture
    scaled by (1 - F / z), with film x and y mirrored against camera x and y.  Undoing
    that must land every kept ray inside the unit 5-gon (up to the eps blur) and reach
    its vertices.  A rotation of 9 degrees makes the pentagon differ from its mirror
    images in x, in y and through the centre, so a wrong orientation fails too."""
    blades, rotation_deg = 5, 9.0
    params, spec = thin_lens(aperture="ngon", blades=blades, aperture_rotation=rotation_deg)
    depth = 2 * FOCUS
    offsets, r_px, eps_px = circle_of_confusion(kept_rays, params, spec, depth, seed=20, chunks=2)
    assert len(offsets) > 1500
    pixel = 2 * FOCUS * float(params.tan_half_fov[0]) / W  # focal-plane size of a pixel
    lens = -offsets * pixel / (1 - FOCUS / depth) / LENS_RADIUS  # unit-aperture coordinates
    rotation = math.radians(rotation_deg)
    shrink = 1 / (1 + TILT_SLACK * eps_px / r_px)
    inside = warp.square_to_uniform_ngon_pdf(jnp.asarray(lens * shrink, jnp.float32), blades, rotation)
    assert bool(jnp.all(inside > 0))
    angles = rotation + 2 * np.pi * np.arange(blades) / blades
    vertices = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    nearest = np.min(np.linalg.norm(lens[:, None, :] - vertices[None], axis=-1), axis=0)
    assert np.all(nearest < 0.12), nearest
    # The mirrored pentagon would put kept points outside: check it really differs.
    mirrored = warp.square_to_uniform_ngon_pdf(jnp.asarray(lens * [[-1, 1]] * shrink, jnp.float32), blades, rotation)
    assert not bool(jnp.all(mirrored > 0))


# ------------------------------------------------------------------ from the description


def test_camera_from_desc_derives_the_other_axis_from_the_aspect():
    params, _ = make_camera(fov=60.0, fov_axis="x")
    np.testing.assert_allclose(np.asarray(params.tan_half_fov), [math.tan(math.pi / 6), math.tan(math.pi / 6) * H / W], rtol=1e-6)
    params, _ = make_camera(fov=60.0, fov_axis="y")
    np.testing.assert_allclose(np.asarray(params.tan_half_fov), [math.tan(math.pi / 6) * W / H, math.tan(math.pi / 6)], rtol=1e-6)


def test_camera_from_desc_converts_units_and_makes_float32_arrays():
    params, spec = thin_lens(aperture="ngon", blades=7, aperture_rotation=30.0, near_clip=0.25)
    assert spec == CameraSpec(kind="thinlens", aperture="ngon", blades=7, width=W, height=H)
    assert float(params.aperture_rotation) == pytest.approx(math.pi / 6)
    assert float(params.lens_radius) == pytest.approx(LENS_RADIUS)
    assert float(params.focus_distance) == pytest.approx(FOCUS)
    assert float(params.near_clip) == pytest.approx(0.25)
    leaves = jax.tree_util.tree_leaves(params)
    assert float(params.far_clip) == math.inf  # the default; a box filter has no table
    assert len(leaves) == 7 and all(leaf.dtype == jnp.float32 for leaf in leaves)
    assert params.world_from_camera.shape == (4, 4) and params.tan_half_fov.shape == (2,)


def test_pinhole_spec_is_canonical_so_equal_cameras_share_a_compile():
    _, a = make_camera(aperture="ngon", blades=5)
    _, b = make_camera()
    assert a == b and hash(a) == hash(b)
    assert a == CameraSpec(kind="pinhole", aperture="disc", blades=0, width=W, height=H)


def test_sweeping_camera_params_does_not_retrace():
    traces = []

    def traced(params: CameraParams, film, u):
        traces.append(1)
        return generate_rays(params, spec, film, u)

    params, spec = thin_lens(aperture="ngon", blades=6)
    fn = jax.jit(traced)
    film = jnp.zeros((8, 2), jnp.float32)
    u = jnp.full((8, 2), 0.5, jnp.float32)
    fn(params, film, u)
    swept = dataclasses.replace(
        params,
        lens_radius=jnp.float32(0.1),
        focus_distance=jnp.float32(5.0),
        aperture_rotation=jnp.float32(1.0),
        tan_half_fov=params.tan_half_fov * 2,
        near_clip=jnp.float32(0.3),
    )
    fn(swept, film, u)
    assert len(traces) == 1


@pytest.mark.parametrize(
    "change, key",
    [
        (dict(fov=0.0), "camera.fov"),
        (dict(fov=180.0), "camera.fov"),
        (dict(fov_axis="z"), "camera.fov_axis"),
        (dict(kind="fisheye"), "camera.kind"),
        (dict(kind="thinlens", focus_distance=0.0), "camera.focus_distance"),
        (dict(kind="thinlens", aperture_radius=-1.0), "camera.aperture_radius"),
        (dict(kind="thinlens", aperture="ngon", blades=2), "camera.blades"),
        (dict(kind="thinlens", aperture="star"), "camera.aperture"),
    ],
)
def test_camera_from_desc_rejects_bad_input_naming_the_key(change, key):
    desc = dataclasses.replace(
        CameraDesc(kind="pinhole", world_from_camera=np.eye(4), fov=40.0, fov_axis="x"), **change
    )
    with pytest.raises(JaxrtInputError) as info:
        camera_from_desc(desc, FILM)
    assert info.value.key == key


def test_thin_lens_without_lens_samples_is_an_error(rays):
    params, spec = thin_lens()
    with pytest.raises(ValueError, match="u_lens"):
        rays(params, spec, jnp.zeros((1, 2), jnp.float32), None)

