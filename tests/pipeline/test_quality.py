"""The report's density and coverage figures name a miss (issue 15: a filleted box at 1.42-1.69
x area / L^2 and a torus at 90-98 % coverage exited 0 without a word)."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.pipeline.quality import (COVERAGE_TARGET, DENSITY_FACTOR, coverage_note,
                                          density_note, density_section)


@pytest.mark.parametrize("n, expected", [(384, 227.3), (240, 227.3), (150, 227.3), (6, 3.0),
                                         (1000, 1000.0), (1300, 1000.0)])
def test_density_band_widens_only_for_few_quads(n, expected):
    d = density_section(n, expected, "gmsh")
    low, high = d["band"]
    assert low == pytest.approx(1.0 / high) and high >= DENSITY_FACTOR
    assert high <= DENSITY_FACTOR + 1.5 / np.sqrt(expected) + 1e-12
    assert d["ratio"] == pytest.approx(n / expected)
    assert d["within"] == (low <= n / expected <= high)
    note = density_note(d)
    assert (note is None) == d["within"]
    if note:
        assert str(n) in note and "gmsh" in note and f"{n / expected:.2f}" in note
    assert density_section(10, None, "as-is") is None


def test_coverage_note_says_what_a_shortfall_is():
    assert coverage_note({"coverage": COVERAGE_TARGET}, closed=True) is None
    assert coverage_note({"coverage": None}, closed=False) is None and coverage_note(None, False) is None
    closed = coverage_note({"coverage": 0.984}, closed=True)
    assert "98.4%" in closed and "nothing is uncovered" in closed
    opened = coverage_note({"coverage": 0.97}, closed=False)
    assert "97.0%" in opened and "boundary" in opened and "nothing is uncovered" not in opened
