"""The principal parametrisation core on analytic surfaces (numpy only, no CAD)."""

from __future__ import annotations

import numpy as np

from checker_cad.mesh.principal_param import (
    boundary_loop_edges,
    comb_directions,
    extract_lattice,
    line_field_singularities,
    principal_parametrisation,
    triangle_gradients,
)


def grid_triangulation(nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """``(nu*nv, 2)`` parameters in [0, 1]^2 and counter-clockwise triangles."""
    u, v = np.meshgrid(np.linspace(0, 1, nu), np.linspace(0, 1, nv), indexing="ij")
    uv = np.stack([u.ravel(), v.ravel()], axis=1)
    idx = np.arange(nu * nv).reshape(nu, nv)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    T = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return uv, T


def cylinder_patch(R: float = 10.0, n: int = 31):
    """A cylinder patch (angle 1.2 rad, height 12) with its principal directions per triangle."""
    uv, T = grid_triangulation(n, n)
    ang, z = 1.2 * uv[:, 0], 12.0 * uv[:, 1]
    X = np.stack([R * np.cos(ang), R * np.sin(ang), z], axis=1)
    c = X[T].mean(axis=1)
    phi = np.arctan2(c[:, 1], c[:, 0])
    d1 = np.stack([-np.sin(phi), np.cos(phi), 0 * phi], axis=1)  # around (curvature 1/R)
    d2 = np.tile([0.0, 0.0, 1.0], (len(T), 1))  # along the axis (curvature 0)
    return uv, T, X, d1, d2


def test_gradient_operator_is_exact_on_linear_functions():
    uv, T = grid_triangulation(5, 4)
    X = np.concatenate([uv * (3.0, 2.0), np.zeros((len(uv), 1))], axis=1)
    G, area, normal = triangle_gradients(X, T)
    g = (G @ (2.0 * X[:, 0] - X[:, 1])).reshape(-1, 3)
    np.testing.assert_allclose(g, np.tile([2.0, -1.0, 0.0], (len(T), 1)), atol=1e-12)
    assert area.sum() == np.float64(6.0) or abs(area.sum() - 6.0) < 1e-12
    np.testing.assert_allclose(np.abs(normal[:, 2]), 1.0)


def test_parametrisation_follows_the_principal_directions():
    uv, T, X, d1, d2 = cylinder_patch()
    a, b = principal_parametrisation(X, T, d1, d2)
    G, _, _ = triangle_gradients(X, T)
    ga, gb = (G @ a).reshape(-1, 3), (G @ b).reshape(-1, 3)
    cos_a = np.abs(np.einsum("ij,ij->i", ga, d2)) / np.linalg.norm(ga, axis=1)
    cos_b = np.abs(np.einsum("ij,ij->i", gb, d1)) / np.linalg.norm(gb, axis=1)
    assert np.degrees(np.arcsin(cos_a.max())) < 0.5 and np.degrees(np.arcsin(cos_b.max())) < 0.5
    # unit speed on average: a measures arc length around, b along the axis
    assert abs(np.ptp(a) - 12.0) < 0.5 and abs(np.ptp(b) - 12.0) < 0.5


def test_comb_flips_signs_into_one_vector_field():
    uv, T, X, d1, _ = cylinder_patch(n=9)
    rng = np.random.default_rng(0)
    dv = np.stack([-X[:, 1], X[:, 0], 0 * X[:, 0]], axis=1) / 10.0
    noisy = dv * rng.choice([-1.0, 1.0], size=(len(dv), 1))
    combed = comb_directions(T, noisy)
    s = np.einsum("ij,ij->i", combed, dv)
    assert np.all(s > 0) or np.all(s < 0)


def test_singularities_of_a_lemon_and_of_a_smooth_field():
    uv, T = grid_triangulation(21, 21)
    p = uv - 0.52  # the centre off the vertices
    theta_lemon = 0.5 * np.arctan2(p[:, 1], p[:, 0])  # index 1/2 (lemon-like umbilic)
    sing = line_field_singularities(uv, T, theta_lemon)
    assert sing.size == 1
    assert np.linalg.norm(uv[T[sing[0]]].mean(axis=0) - 0.52) < 0.1
    assert line_field_singularities(uv, T, 0.3 * uv[:, 0]).size == 0


def lattice_case(angle_deg: float, size: float = 6.3):
    """A planar square patch whose (s, t) coordinates are its positions turned by ``angle_deg``."""
    uv, T = grid_triangulation(41, 41)
    P = uv * size
    c, s = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    st = P @ np.array([[c, -s], [s, c]])
    corners = np.array([0, 40, 41 * 41 - 1, 41 * 40])
    return P, T, st, corners


def _boundary_distance(q: np.ndarray, P: np.ndarray, edges: np.ndarray) -> np.ndarray:
    a, b = P[edges[:, 0]], P[edges[:, 1]]
    ab = b - a
    tau = np.clip(np.einsum("qkc,kc->qk", q[:, None] - a, ab) / np.einsum("kc,kc->k", ab, ab), 0, 1)
    return np.linalg.norm(a + tau[..., None] * ab - q[:, None], axis=2).min(axis=1)


def _mesh_positions(lat, P, T):
    idx, w = lat.weights(T)
    return np.einsum("kj,kjc->kc", w, P[idx])


def test_lattice_covers_the_patch_with_boundary_vertices_on_the_boundary():
    for angle in (0.0, 45.0, 20.0):
        P, T, st, corners = lattice_case(angle)
        lat = extract_lattice(st - st[0], T, corners=corners)
        X = _mesh_positions(lat, P, T)
        Q = X[lat.F]
        area = 0.5 * np.abs(np.sum(Q[..., 0] * np.roll(Q[..., 1], -1, 1) - np.roll(Q[..., 0], -1, 1) * Q[..., 1], 1))
        assert area.sum() / 6.3**2 > 0.97, angle
        # every vertex of the quad mesh boundary sits on the patch boundary
        e = np.stack([lat.F, np.roll(lat.F, -1, axis=1)], axis=2).reshape(-1, 2)
        key = np.minimum(e[:, 0], e[:, 1]) * len(X) + np.maximum(e[:, 0], e[:, 1])
        _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
        bverts = np.unique(e[cnt[inv] == 1])
        d = _boundary_distance(X[bverts], P, boundary_loop_edges(T))
        assert d.max() < 1e-9, angle
        # no ears (three boundary edges) and no cell collapsed below a fifth of a lattice cell
        assert (cnt[inv] == 1).reshape(-1, 4).sum(axis=1).max() <= 2, angle
        S = lat.st[lat.F]
        st_area = 0.5 * np.sum(S[..., 0] * np.roll(S[..., 1], -1, 1) - np.roll(S[..., 0], -1, 1) * S[..., 1], 1)
        assert st_area.min() > 0.2, angle


def _cells_per_vertex(F: np.ndarray, n: int) -> np.ndarray:
    return np.bincount(F.ravel(), minlength=n)


def test_boundary_has_no_notches_half_cells_or_doublets():
    """Lattices at 45 degrees (half cells along the sides), at small angles (steps) and
    shifted: every boundary vertex off the patch corners is in two cells or more (a lone one on
    a straight run would give a collinear white face), no interior vertex is in two cells, the
    irregular ones have valence 3 or 5, and the quads cover 99 % of the square."""
    for angle, shift in ((45.0, 0.0), (45.0, 0.37), (7.0, 0.2), (20.0, 0.55), (0.0, 0.5)):
        P, T, st, corners = lattice_case(angle)
        lat = extract_lattice(st - st[0] + shift, T, corners=corners)
        X = _mesh_positions(lat, P, T)
        F = lat.F
        Q = X[F]
        area = 0.5 * np.sum(Q[..., 0] * np.roll(Q[..., 1], -1, 1) - np.roll(Q[..., 0], -1, 1) * Q[..., 1], 1)
        assert area.min() > 0 and area.sum() / 6.3**2 >= 0.99, (angle, shift)
        e = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
        key = np.minimum(e[:, 0], e[:, 1]) * len(X) + np.maximum(e[:, 0], e[:, 1])
        _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
        bmask = np.zeros(len(X), dtype=bool)
        bmask[e[cnt[inv] == 1].ravel()] = True
        cells = _cells_per_vertex(F, len(X))
        at_corner = np.linalg.norm(X[:, None] - P[corners][None], axis=2).min(axis=1) < 1e-9
        assert not np.any(bmask & (cells == 1) & ~at_corner), (angle, shift)
        assert set(cells[~bmask].tolist()) <= {3, 4, 5}, (angle, shift)


def test_smooth_direction_field_keeps_trusted_and_fills_untrusted():
    """Trusted vertices keep their direction; untrusted ones are interpolated smoothly."""
    from scipy.spatial import Delaunay

    from checker_cad.mesh.principal_param import smooth_direction_field

    g = np.linspace(-1.0, 1.0, 21)
    P = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    T = Delaunay(P).simplices.astype(np.int64)
    ang = 0.4 * P[:, 0]  # a slowly turning field
    d = np.stack([np.cos(ang), np.sin(ang), np.zeros(len(P))], axis=1)
    r = np.linalg.norm(P, axis=1)
    noisy = d.copy()
    rng = np.random.default_rng(1)
    hole = r < 0.3
    noisy[hole] = np.stack([*rng.normal(size=(2, int(hole.sum()))), np.zeros(int(hole.sum()))], axis=1)
    w = np.where(hole, 0.0, 1.0)
    normal = np.tile([0.0, 0.0, 1.0], (len(P), 1))
    out = smooth_direction_field(T, noisy, normal, w, smoothness=0.05)
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
    assert np.abs(out[:, 2]).max() < 1e-12  # tangent
    cosang = np.einsum("ij,ij->i", out, d)
    assert cosang[~hole & (r > 0.5)].min() > 0.999  # trusted: kept
    assert cosang[hole].min() > 0.99  # untrusted: the smooth field, not the noise
