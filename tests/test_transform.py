"""jaxrt.transform: 4x4 homogeneous transforms on the host."""

import numpy as np
import pytest

from jaxrt import transform as tf


def test_translate_moves_points_but_not_vectors():
    m = tf.translate([1.0, -2.0, 3.0])
    np.testing.assert_allclose(
        tf.transform_points(m, [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]),
        [[1.0, -2.0, 3.0], [2.0, -1.0, 4.0]],
    )
    np.testing.assert_allclose(tf.transform_vectors(m, [1.0, 1.0, 1.0]), [1.0, 1.0, 1.0])


def test_rotate_90_about_z_maps_x_to_y():
    m = tf.rotate([0.0, 0.0, 1.0], 90.0)
    np.testing.assert_allclose(
        tf.transform_vectors(m, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-15
    )
    np.testing.assert_allclose(
        tf.transform_vectors(m, [0.0, 1.0, 0.0]), [-1.0, 0.0, 0.0], atol=1e-15
    )


def test_rotate_is_right_handed_about_an_unnormalised_axis():
    # 120 degrees about (1, 1, 1) cycles x -> y -> z.
    m = tf.rotate([2.0, 2.0, 2.0], 120.0)
    np.testing.assert_allclose(
        tf.transform_vectors(m, np.eye(3)), [[0, 1, 0], [0, 0, 1], [1, 0, 0]], atol=1e-12
    )


def test_rotate_is_a_proper_rotation():
    r = tf.rotate([0.3, -1.0, 0.5], 37.0)[:3, :3]
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-14)
    assert np.linalg.det(r) == pytest.approx(1.0)


def test_rotate_rejects_zero_axis():
    with pytest.raises(ValueError, match="non-zero"):
        tf.rotate([0.0, 0.0, 0.0], 10.0)


def test_scale_uniform_and_per_axis():
    np.testing.assert_allclose(tf.transform_points(tf.scale(2.0), [1.0, 2.0, 3.0]), [2.0, 4.0, 6.0])
    np.testing.assert_allclose(
        tf.transform_points(tf.scale([1.0, -1.0, 3.0]), [1.0, 2.0, 3.0]), [1.0, -2.0, 9.0]
    )


def test_look_at_maps_plus_z_to_the_target_direction():
    origin, target, up = (
        np.array([1.0, 2.0, 3.0]),
        np.array([4.0, 2.0, -1.0]),
        np.array([0.0, 1.0, 0.0]),
    )
    m = tf.look_at(origin, target, up)
    direction = (target - origin) / np.linalg.norm(target - origin)
    np.testing.assert_allclose(tf.transform_vectors(m, [0.0, 0.0, 1.0]), direction, atol=1e-15)
    np.testing.assert_allclose(tf.transform_points(m, [0.0, 0.0, 0.0]), origin)
    np.testing.assert_allclose(tf.transform_points(m, [0.0, 0.0, 5.0]), target)


def test_look_at_columns_are_left_up_dir_origin():
    m = tf.look_at([0.0, 0.0, 5.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    # Looking down -z with y up: +x in camera space is the image left = world -x.
    np.testing.assert_allclose(m[:3, 0], [-1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(m[:3, 1], [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(m[:3, 2], [0.0, 0.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(m[:3, 0], np.cross([0.0, 1.0, 0.0], m[:3, 2]), atol=1e-15)
    np.testing.assert_allclose(m[:3, :3].T @ m[:3, :3], np.eye(3), atol=1e-15)


def test_look_at_makes_up_orthogonal_but_close_to_the_hint():
    m = tf.look_at([0.0, 0.0, 0.0], [0.0, -1.0, 1.0], [0.0, 1.0, 0.0])
    assert np.dot(m[:3, 1], m[:3, 2]) == pytest.approx(0.0, abs=1e-15)
    assert m[1, 1] > 0.0


@pytest.mark.parametrize(
    "origin, target, up, match",
    [([1, 1, 1], [1, 1, 1], [0, 1, 0], "coincide"), ([0, 0, 0], [0, 3, 0], [0, 1, 0], "parallel")],
)
def test_look_at_rejects_degenerate_frames(origin, target, up, match):
    with pytest.raises(ValueError, match=match):
        tf.look_at(origin, target, up)


def test_matrix_row_major_and_nested_agree():
    rows = [
        [1.0, 2.0, 3.0, 4.0],
        [5.0, 6.0, 7.0, 8.0],
        [9.0, 10.0, 11.0, 12.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
    np.testing.assert_array_equal(tf.matrix(rows), tf.matrix(sum(rows, [])))
    np.testing.assert_allclose(
        tf.transform_points(tf.matrix(rows), [0.0, 0.0, 0.0]), [4.0, 8.0, 12.0]
    )


def test_matrix_rejects_projective_bottom_row_and_wrong_size():
    with pytest.raises(ValueError, match="bottom row"):
        tf.matrix([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 1])
    with pytest.raises(ValueError, match="16 numbers"):
        tf.matrix([1, 2, 3])


def test_compose_applies_the_first_operation_first():
    m = tf.compose([tf.scale(2.0), tf.translate([1.0, 0.0, 0.0])])
    np.testing.assert_allclose(tf.transform_points(m, [1.0, 1.0, 1.0]), [3.0, 2.0, 2.0])
    m = tf.compose([tf.translate([1.0, 0.0, 0.0]), tf.scale(2.0)])
    np.testing.assert_allclose(tf.transform_points(m, [1.0, 1.0, 1.0]), [4.0, 2.0, 2.0])
    np.testing.assert_array_equal(tf.compose([]), np.eye(4))


def test_normals_stay_perpendicular_under_nonuniform_scale():
    m = tf.compose(
        [tf.scale([1.0, 4.0, 0.5]), tf.rotate([1.0, 2.0, 3.0], 40.0), tf.translate([3.0, 1.0, 2.0])]
    )
    # A plane through the origin spanned by t1, t2, with normal n.
    t1, t2 = np.array([1.0, 1.0, 0.0]), np.array([0.0, 1.0, -2.0])
    n = np.cross(t1, t2)
    n_world = tf.transform_normals(m, n)
    for t in (t1, t2):
        assert np.dot(n_world, tf.transform_vectors(m, t)) == pytest.approx(0.0, abs=1e-12)
    # Plain vector transformation would not stay perpendicular here.
    assert abs(np.dot(tf.transform_vectors(m, n), tf.transform_vectors(m, t1))) > 1e-3
