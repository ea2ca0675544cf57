"""Exact lattice maps: rotations, reflections, P^2 directions, point keys."""

import numpy as np
import pytest

from checker_cad.tiling.lattice import (
    DIRECTIONS_4D,
    DIRECTIONS_P2,
    is_lattice_vector,
    linear_map_4d,
    point_keys,
    to_p2,
    to_xy,
)


@pytest.mark.parametrize("m", range(12))
@pytest.mark.parametrize("mirror", [False, True])
def test_linear_map_acts_on_directions(m, mirror):
    M, den = linear_map_4d(m, mirror)
    img = DIRECTIONS_4D @ M.T
    assert not (img % den).any()
    img //= den
    k = np.arange(12)
    want = (m + (-k if mirror else k)) % 12
    np.testing.assert_array_equal(img, DIRECTIONS_4D[want])
    # independent float check: an isometry of the Euclidean plane
    ang = np.deg2rad(30 * m)
    R = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    if mirror:
        R = R @ np.diag([1.0, -1.0])
    np.testing.assert_allclose(to_xy(img), to_xy(DIRECTIONS_4D) @ R.T, atol=1e-12)


def test_rotation_is_exact_on_random_lattice_points():
    rng = np.random.default_rng(1)
    P = rng.integers(-50, 50, size=(500, 4))
    P = P[is_lattice_vector(P)]
    M, den = linear_map_4d(1)
    Q = P @ M.T
    assert not (Q % den).any()
    Q //= den
    ang = np.deg2rad(30)
    R = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    np.testing.assert_allclose(to_xy(Q), to_xy(P) @ R.T, atol=1e-9)


def test_p2_directions_keep_cyclic_order():
    np.testing.assert_array_equal(DIRECTIONS_P2, to_p2(DIRECTIONS_4D))
    ang = np.arctan2(DIRECTIONS_P2[:, 1], DIRECTIONS_P2[:, 0]) % (2 * np.pi)
    assert (np.diff(ang) > 0).all()


def test_point_keys_injective_and_out_of_box():
    g = np.stack(np.meshgrid(*[np.arange(-2, 3)] * 4, indexing="ij"), -1).reshape(-1, 4)
    k = point_keys(g, [-2] * 4, [5] * 4)
    assert len(np.unique(k)) == len(g) and (k >= 0).all()
    assert point_keys(np.array([[3, 0, 0, 0]]), [-2] * 4, [5] * 4)[0] == -1
