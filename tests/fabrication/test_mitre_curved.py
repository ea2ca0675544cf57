"""``checker-cad demo --joint mitre``: a mitred kit of the curved B-spline facade, re-read.

The facade's folded boundary gives nodes where five panels meet; there the bisector joint
planes do not share a line and corner neighbours overlapped (the clash check failed the run
at every thickness). The kit now puts the corners on one pencil of node axes. Checked here
on kit.step alone, with OCP: every pair of panels sharing a pattern vertex has a common
volume of ~0 (BRepAlgoAPI_Common), every pair sharing an edge has a face on one plane
(no gap across the edge), and at every node the panels' top corners lie on one line (no hole).
"""

from __future__ import annotations

import json
from itertools import combinations

import numpy as np
import pytest

pytest.importorskip("OCP")
pytest.importorskip("build123d")

from tests.fabrication._kit_helpers import occ_valid, occ_volume, self_consistent, step_parts  # noqa: E402

SMALL = ["--edge-length", "600", "--width", "6000", "--height", "3000", "--depth", "700"]
T = 30.0


@pytest.fixture(scope="module")
def mitred_demo(tmp_path_factory):
    from checker_cad.cli import main

    out = tmp_path_factory.mktemp("mitre") / "kit"
    code = main(["demo", "--out", str(out), *SMALL, "--thickness", str(T), "--joint", "mitre",
                 "--no-progress"])
    assert code in (0, 1), code  # 1: the optimiser's targets; the kit must be there either way
    m = json.loads((out / "manifest.json").read_text())
    parts = dict(step_parts(out / "kit.step"))
    return out, m, parts


def _solids_and_corners(m, parts):
    shapes = [parts[f"{p['kind']}_{p['id']}"] for p in m["panels"]]
    corners = [list(p["corners"]) for p in m["panels"]]
    return shapes, corners


def _common_volume(a, b) -> float:
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Common

    op = BRepAlgoAPI_Common(a, b)
    assert op.IsDone()
    return occ_volume(op.Shape())


def _planes(shape) -> list[tuple[np.ndarray, float]]:
    """(unit normal, offset) of every planar face, the normal pointing out of the solid."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_Plane
    from OCP.TopAbs import TopAbs_FACE, TopAbs_REVERSED
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    out, ex = [], TopExp_Explorer(shape, TopAbs_FACE)
    while ex.More():
        face = TopoDS.Face_s(ex.Current())
        surf = BRepAdaptor_Surface(face)
        assert surf.GetType() == GeomAbs_Plane
        ax = surf.Plane().Axis()
        d, p = ax.Direction(), ax.Location()
        n = np.array([d.X(), d.Y(), d.Z()]) * (-1.0 if face.Orientation() == TopAbs_REVERSED else 1.0)
        out.append((n, float(n @ np.array([p.X(), p.Y(), p.Z()]))))
        ex.Next()
    return out


def _vertices(shape) -> np.ndarray:
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_VERTEX
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    pts, ex = [], TopExp_Explorer(shape, TopAbs_VERTEX)
    while ex.More():
        p = BRep_Tool.Pnt_s(TopoDS.Vertex_s(ex.Current()))
        pts.append((p.X(), p.Y(), p.Z()))
        ex.Next()
    return np.unique(np.round(np.array(pts), 9), axis=0)


@pytest.mark.slow
def test_mitred_demo_is_the_hard_case_and_its_kit_is_complete(mitred_demo):
    out, m, parts = mitred_demo
    self_consistent(out)
    assert m["joint"] == "mitre" and m["clash"]["ok"]
    # the bisector planes clashed on this facade: the pencil axes were needed
    assert m["mitre_axes"] == "pencil" and m["bisector_clashes"] > 0
    figures = json.loads((out / "report.json").read_text())["kit_figures"]
    assert figures["mitre_axes"] == "pencil" and figures["n_classes"] == m["classes"]["n_classes"]
    assert figures["n_sheets"] == m["cutsheets"]["n_sheets"] >= 1
    corners = [c for p in m["panels"] for c in p["corners"]]
    assert max(np.bincount(corners)) >= 5  # nodes where five panels meet
    assert len(parts) == m["n_panels"]
    for p in m["panels"]:
        shape = parts[f"{p['kind']}_{p['id']}"]
        assert occ_valid(shape) and occ_volume(shape) == pytest.approx(p["volume"], rel=1e-6)


@pytest.mark.slow
def test_mitred_neighbours_of_the_curved_demo_neither_overlap_nor_leave_gaps(mitred_demo):
    out, m, parts = mitred_demo
    shapes, corners = _solids_and_corners(m, parts)
    median = float(np.median([occ_volume(s) for s in shapes]))
    by_vertex: dict[int, list[int]] = {}
    for i, ring in enumerate(corners):
        for v in ring:
            by_vertex.setdefault(v, []).append(i)
    pairs = sorted({(a, b) for ids in by_vertex.values() for a, b in combinations(sorted(ids), 2)})
    assert len(pairs) > 2 * len(shapes)
    for a, b in pairs:  # corner and edge neighbours: no overlap
        assert _common_volume(shapes[a], shapes[b]) <= 1e-6 * median, (m["panels"][a]["id"],
                                                                       m["panels"][b]["id"])
    P = np.array(json.loads((out / "pattern.json").read_text())["vertices"], dtype=float)
    size = float(np.ptp(P, axis=0).max())
    planes = [_planes(s) for s in shapes]
    edges: dict[tuple[int, int], list[int]] = {}
    for i, ring in enumerate(corners):
        for v, w in zip(ring, ring[1:] + ring[:1]):
            edges.setdefault((min(v, w), max(v, w)), []).append(i)
    shared = [ids for ids in edges.values() if len(ids) == 2]
    assert len(shared) > len(shapes)
    for a, b in shared:  # edge neighbours: a face of each on one plane, facing each other
        assert any(np.linalg.norm(na + nb) <= 1e-7 and abs(da + db) <= 1e-7 * size
                   for na, da in planes[a] for nb, db in planes[b]), (a, b)
    # nodes: the panels' corners above a pattern vertex lie on one line (offset outside: the
    # bottom corners are the vertex itself)
    verts = [_vertices(s) for s in shapes]
    for v, ids in by_vertex.items():
        if len(ids) < 2:
            continue
        tops = []
        for i in ids:
            d = np.linalg.norm(verts[i] - P[v], axis=1)
            assert d.min() <= 1e-6 * size  # a bottom corner on the pattern vertex
            near = verts[i][(d > 0.5 * T) & (d < 3.0 * T)]
            assert len(near) == 1
            tops.append(near[0] - P[v])
        axis = tops[0] / np.linalg.norm(tops[0])
        off_line = [np.linalg.norm(np.cross(t, axis)) for t in tops]
        assert max(off_line) <= 1e-6 * T, (v, off_line)
