"""Upstream kernel behaviour the kit code relies on or works around (pinned, like build123d's
test_occt_bugs.py). If one of these starts failing, revisit the code named in the test."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("OCP")


def _major(module) -> int:
    from importlib.metadata import version

    return int(version(module).split(".")[0])


def test_manifold3d_mesh64_read_only_arrays_by_version():
    """Arrays returned by manifold3d are read-only views. manifold3d 3.x's Mesh64 refuses
    read-only input (a TypeError about incompatible arguments), 4.x accepts it; panels.py
    always passes fresh arrays, which both accept."""
    manifold3d = pytest.importorskip("manifold3d")
    cube = manifold3d.Manifold.cube([1.0, 2.0, 3.0]).to_mesh64()
    v = np.ascontiguousarray(cube.vert_properties, dtype=np.float64)
    t = np.ascontiguousarray(cube.tri_verts, dtype=np.uint64)
    assert not v.flags.writeable
    if _major("manifold3d") < 4:
        with pytest.raises(TypeError):
            manifold3d.Mesh64(v, t)
    else:
        assert manifold3d.Manifold(manifold3d.Mesh64(v, t)).volume() == pytest.approx(6.0)
    solid = manifold3d.Manifold(manifold3d.Mesh64(v.copy(), t.copy()))
    assert solid.status() == manifold3d.Error.NoError
    assert solid.volume() == pytest.approx(6.0)


def test_points_to_bspline_surface_is_chord_length_parametrised():
    """Interpolated build123d surfaces are already roughly arc-length parametrised, so the
    UV-grid spacing test uses an explicit Bezier surface (x = u^3) instead."""
    bd = pytest.importorskip("build123d")
    from checker_cad.adapters import SurfaceEvaluator

    s = np.linspace(0.0, 1.0, 9)
    pts = [[(3000.0 * si**3, 1000.0 * tj, 0.0) for tj in (0.0, 0.5, 1.0)] for si in s]
    ev = SurfaceEvaluator(bd.Face.make_surface_from_array_of_points(pts))
    u = np.linspace(ev.bounds[0], ev.bounds[1], 11)
    P = ev.points(u, np.full_like(u, 0.5 * (ev.bounds[2] + ev.bounds[3])))
    steps = np.linalg.norm(np.diff(P, axis=0), axis=1)
    assert steps.max() / steps.min() < 1.2
