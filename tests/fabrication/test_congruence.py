"""Congruence classes: black rectangles by width x height, other panels by rigid fit."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("manifold3d")

from checker_cad.fabrication import thicken_pattern  # noqa: E402
from checker_cad.fabrication.congruence import congruence_classes  # noqa: E402

from tests.fabrication.kitfab_cases import (  # noqa: E402
    flat_normals, random_rotation, ring_panel, tiler_pattern)


@pytest.fixture(scope="module")
def tiler_panels(tmp_path_factory):
    pattern = tiler_pattern(tmp_path_factory.mktemp("tile"), "12gon:2")
    return pattern, thicken_pattern(pattern, flat_normals(pattern), 0.05)


def test_tiler_pattern_has_exactly_three_black_classes(tiler_panels):
    pattern, panels = tiler_panels
    res = congruence_classes(panels)
    black = [c for c in res.classes if c.kind == "black"]
    assert len(black) == res.n_kind("black") == 3
    assert sum(c.count for c in black) == pattern.n_black
    # independent: the rhombi's rectangles have aspect 1, tan 60 and tan 75 (30, 60, 90 deg tiles)
    P = np.array([p.V[:4] for p in panels if p.kind == "black"])
    e = np.linalg.norm(np.roll(P, -1, axis=1) - P, axis=-1)
    aspect = np.maximum(e[:, 0], e[:, 1]) / np.minimum(e[:, 0], e[:, 1])
    assert len(np.unique(aspect.round(6))) == 3
    for c in black:  # class dimensions are the members' cut outlines
        members = [panels[i] for i in c.members]
        for p in members:
            side = np.linalg.norm(np.roll(p.V[:4], -1, axis=0) - p.V[:4], axis=1)
            assert sorted([side.max(), side.min()]) == pytest.approx([c.height, c.width], abs=1e-9)
    names = res.names()
    assert len(names) == len(panels) and set(names) == {c.name for c in res.classes}
    assert res.to_json()["n_black_classes"] == 3


def test_moved_copies_share_a_class_and_a_changed_one_does_not():
    rng = np.random.default_rng(3)
    bottom = np.array([[0, 0, 0], [4, 0, 0.3], [5, 3, -0.2], [1, 2.5, 0.1], [-0.5, 1, 0]], float)
    top = bottom + np.array([0.1, -0.05, 1.0]) + rng.normal(0, 0.05, bottom.shape)
    panels = [ring_panel(0, bottom, top)]
    for i in range(1, 5):  # rigid motions, with the corners relabelled cyclically
        R, t = random_rotation(rng), rng.normal(size=3) * 10
        s = i % 5
        panels.append(ring_panel(i, np.roll(bottom @ R.T + t, -s, 0), np.roll(top @ R.T + t, -s, 0)))
    bent = bottom.copy()
    bent[2, 2] += 0.01  # 10x the tolerance
    panels.append(ring_panel(5, bent, top))
    panels.append(ring_panel(6, bottom + 1e-4, top + 1e-4))  # a translation within tolerance
    res = congruence_classes(panels, tol=1e-3)
    names = res.names()
    assert names[:5] == [names[0]] * 5 and names[6] == names[0]
    assert names[5] != names[0]
    assert res.classes[0].count == 6


def test_mirror_images_group_only_with_mirror():
    bottom = np.array([[0, 0, 0], [4, 0, 0.5], [4.5, 3, -0.4], [0.5, 2, 0.2]], float)
    top = bottom + np.array([[0.3, 0, 1], [0, 0.2, 1], [-0.1, 0, 1.2], [0, 0, 0.9]])
    flip = np.diag([-1.0, 1.0, 1.0])
    panels = [ring_panel(0, bottom, top), ring_panel(1, bottom @ flip, top @ flip)]
    assert congruence_classes(panels, tol=1e-6).n_classes == 2
    assert congruence_classes(panels, tol=1e-6, mirror=True).n_classes == 1


def test_black_rectangles_group_by_width_and_height():
    def rect(pid, w, h, angle):
        c, s = np.cos(angle), np.sin(angle)
        B = np.array([[0, 0, 0], [w * c, w * s, 0], [w * c - h * s, w * s + h * c, 0],
                      [-h * s, h * c, 0]])
        return ring_panel(pid, B, B + [0, 0, 2.0], kind="black")

    panels = [rect(0, 10, 4, 0.0), rect(1, 4, 10, 1.0), rect(2, 10.0005, 4, 2.0),
              rect(3, 10.01, 4, 0.0), rect(4, 7, 7, 0.3)]
    res = congruence_classes(panels, tol=1e-3)
    assert res.names() == ["B1", "B1", "B1", "B2", "B3"]
    assert (res.classes[0].width, res.classes[0].height) == pytest.approx((10, 4))


def test_bad_tolerance_is_refused():
    with pytest.raises(ValueError, match="tolerance"):
        congruence_classes([], tol=0.0)
