"""The cross field with cones and its seamless parametrisation on a flat square whose line field
has a -1/2 singularity at its centre (a star umbilic's pattern); the quads extracted from such
maps are checked on B-rep faces (tests/adapters/test_cone_remesh.py)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Delaunay

from checker_cad.mesh import seamless as sm


def star_square(n: int = 31, size: float = 10.0):
    """A triangulated flat square, its line field turning by -1/2 around the centre, the
    anisotropy growing from 0 there."""
    g = np.linspace(-size / 2, size / 2, n)
    xx, yy = np.meshgrid(g, g, indexing="ij")
    P = np.stack([xx.ravel(), yy.ravel()], axis=1)
    P[:, 0] += 1e-3 * np.sin(7.0 * P[:, 1])  # not exactly symmetric
    T = Delaunay(P).simplices.astype(np.int64)
    e1, e2 = P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]
    T = np.where((e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] < 0)[:, None], T[:, ::-1], T)
    X = np.concatenate([P, np.zeros((len(P), 1))], axis=1)
    phi = -0.5 * np.arctan2(P[:, 1] - 0.3, P[:, 0] - 0.2)
    d = np.stack([np.cos(phi), np.sin(phi), np.zeros(len(P))], axis=1)
    gap = np.hypot(P[:, 0] - 0.2, P[:, 1] - 0.3)
    return X, T, P, d, gap


def test_star_gives_two_quarter_cones_and_a_seamless_map():
    X, T, P, d, gap = star_square()
    top = sm.topology(T, len(X))
    ref = np.tile([1.0, 0.0, 0.0], (len(X), 1))
    field = sm.cross_field(X, T, top, ref, d, gap)
    index = sm.field_singularities(T, top, field)
    sing = np.flatnonzero(index)
    # the -1/2 line field is a cross field of index -1/2: two -1/4 singularities near the centre
    assert index.sum() == -2 and sorted(index[sing].tolist()) == [-1, -1]
    assert np.linalg.norm(P[sing] - (0.2, 0.3), axis=1).max() < 3.0
    # far from the centre the field follows the data (the cross of d, measured here)
    far = gap[T].min(axis=1) > 3.0
    f1, _ = field.frames()
    dt = d[T].mean(axis=1)
    off = np.degrees(np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", f1, dt)) / np.linalg.norm(dt, axis=1), 0, 1)))
    off = np.minimum(off, 90.0 - off)
    assert np.median(off[far]) < 2.0
    cuts = sm.cut_to_disk(X, T, top, field, sing)
    assert all(top.boundary[p[-1]] and not top.boundary[p[:-1]].any() for p in cuts.paths)
    smap = sm.seamless_parametrisation(X, T, top, field, cuts, index, 1.0)
    # folds only in the ring of a cone (the rounding turns a corner there), at most a few
    C = smap.C
    e1, e2 = C[:, 1] - C[:, 0], C[:, 2] - C[:, 0]
    folded = np.flatnonzero(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] <= 0)
    assert smap.folds == len(folded) <= 4 and np.isin(T[folded], smap.singular).any(axis=1).all()
    # one lattice cell per edge_length^2 of the patch (10 x 10): the chart's area, measured
    # here (it was 0.36-0.77 of it on B-rep faces before the scale was held)
    a_st = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    assert 0.95 <= a_st / 100.0 <= 1.05
    # the singular vertices sit on lattice points of every chart around them
    for v in smap.singular.tolist():
        rows, cols = np.nonzero(T == v)
        Cv = smap.C[rows, cols]
        assert np.abs(Cv - np.rint(Cv)).max() < 1e-9
    # the map is integer-seamless: across every cut edge the two charts differ by a quarter-turn
    # rotation and an integer translation (checked at both ends of the edge)
    ti, ki, tj, kj = (top.edges[:, c] for c in range(4))
    for e in np.flatnonzero(cuts.is_cut).tolist():
        M = sm.transition_matrix(int(cuts.matching[e]))
        a_i, b_i = C[ti[e], ki[e]], C[ti[e], (ki[e] + 1) % 3]
        b_j, a_j = C[tj[e], kj[e]], C[tj[e], (kj[e] + 1) % 3]
        t1, t2 = a_j - M @ a_i, b_j - M @ b_i
        assert np.allclose(t1, t2, atol=1e-8) and np.abs(t1 - np.rint(t1)).max() < 1e-8
    # and the quads' diagonals (iso-lines of s +- t) follow the field where it is trusted
    P3 = X[T]
    J = np.stack([P3[:, 1] - P3[:, 0], P3[:, 2] - P3[:, 0]], axis=2)
    dC = np.stack([C[:, 1] - C[:, 0], C[:, 2] - C[:, 0]], axis=2)
    G = np.linalg.inv(np.einsum("tci,tcj->tij", J, J))
    grad = [np.einsum("tci,tij,tj->tc", J, G, dC[:, k, :]) for k in range(2)]
    ga = grad[0] - grad[1]  # grad a, along the field's first direction
    f1c, _ = field.frames(cuts.theta)
    cosang = np.abs(np.einsum("ij,ij->i", ga, f1c)) / np.linalg.norm(ga, axis=1)
    assert np.median(np.degrees(np.arccos(np.clip(cosang[far], 0, 1)))) < 1.0


@pytest.mark.parametrize("r", range(-3, 4))
def test_transitions_are_integer_rotations(r):
    M = sm.transition_matrix(r)
    assert np.allclose(M @ M.T, np.eye(2)) and round(np.linalg.det(M)) == 1
    assert np.array_equal(np.linalg.matrix_power(sm.transition_matrix(1), r % 4), M)
