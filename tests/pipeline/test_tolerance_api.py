"""``optimise(..., tolerance=)`` / ``checkerboard(tolerance=)``: bad values are refused."""

from __future__ import annotations

import math

import pytest

bd = pytest.importorskip("build123d")


@pytest.mark.parametrize("bad", [0.0, -1.0, 1.0, 2.0, math.nan, math.inf])
def test_bad_tolerance_is_refused(bad):
    from checker_cad.pipeline import checkerboard

    face = bd.Face.make_rect(1000.0, 500.0)
    with pytest.raises(ValueError, match="fraction of the bounding-box diagonal"):
        checkerboard(face, n_faces=20, planar=True, tolerance=bad)


@pytest.mark.parametrize("bad", [2.0, 0.0])
def test_bad_tolerance_is_refused_for_a_solid_with_sharp_edges(bad):
    """The per-region path scales the tolerance to each region: it checks it first."""
    from checker_cad.pipeline import checkerboard

    with pytest.raises(ValueError, match="fraction of the bounding-box diagonal"):
        checkerboard(bd.Box(1000.0, 500.0, 400.0), n_faces=60, planar=True, tolerance=bad)
