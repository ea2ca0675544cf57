"""``panelize --planar`` on a face with curved boundary curves: every white panel flat, the
boundary ones as chords of their edge points (issue 14), the gap to the boundary reported;
checked from the written files with code of its own."""

from __future__ import annotations

import json

import numpy as np
import pytest

from checker_cad.cli import main
from tests.cli._checks import occ_distance
from tests.cli.test_panelize_principal import boundary_edge_distance, grid_face

bd = pytest.importorskip("build123d")


def curved_saddle(w: float = 1500.0, h: float = 1000.0, a: float = 150.0):
    """A B-spline saddle (mm) whose four sides are curved (parabolas in vertical planes) and
    whose principal directions run near the UV diagonals, so the UV grid can be made planar."""
    return grid_face(lambda s, t: a * 4 * (s - 0.5) * (t - 0.5)
                     + 0.3 * a * ((s - 0.5) ** 2 + (t - 0.5) ** 2), w, h)


def svd_planarity(Q: np.ndarray) -> float:
    C = Q - Q.mean(axis=0)
    n = np.linalg.svd(C)[2][-1]
    return float(np.abs(C @ n).max() / np.linalg.norm(np.roll(Q, -1, axis=0) - Q, axis=1).mean())


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("curved_saddle")
    face = curved_saddle()
    step = d / "face.step"
    bd.export_step(face, str(step))
    out = {}
    for name, extra in (("projected", []), ("exact", ["--white-boundary", "exact"])):
        code = main(["panelize", str(step), "--planar", "--remesher", "uv-grid", "--edge-length",
                     "250", "--max-iter", "150", "--out", str(d / name), "--no-progress", *extra])
        out[name] = (d / name, code)
    return face, out


def test_every_white_panel_is_flat_and_the_gap_is_reported(runs):
    face, out = runs
    folder, code = out["projected"]
    report = json.loads((folder / "report.json").read_text())
    pattern = json.loads((folder / "pattern.json").read_text())
    manifest = json.loads((folder / "manifest.json").read_text())
    P = np.asarray(pattern["vertices"], dtype=float)
    # the kit's white panels are the pattern's white faces (corners re-read from the manifest)
    whites = [p for p in manifest["panels"] if p["kind"] == "white"]
    assert len(whites) == len(pattern["white"])
    n_black = len(pattern["black"])
    simplified = set(manifest["degenerate"]["simplified"])
    for p in whites:
        full = pattern["white"][p["id"] - n_black]
        if p["id"] not in simplified:
            assert p["corners"] == full
            continue
        # the kit left out its straight corners (the polygon keeps its shape): each one turns
        # by a sine of at most 1e-6 (1e-6 measured on one whose boundary vertex came to rest
        # within 1e-6 of its chord)
        assert set(p["corners"]) < set(full) and [c for c in full if c in p["corners"]] == p["corners"]
        for k, c in enumerate(full):
            if c not in p["corners"]:
                u, v = P[full[k - 1]] - P[c], P[full[(k + 1) % len(full)]] - P[c]
                assert np.linalg.norm(np.cross(u, v)) <= 1e-6 * np.linalg.norm(u) * np.linalg.norm(v)
    pl = np.array([svd_planarity(P[np.asarray(p["corners"])]) for p in whites])
    assert pl.max() <= 1e-6  # every one: boundary ones included
    assert report["flatness"]["n_non_flat"] == 0 and report["white_boundary"] == "projected"
    # a boundary white panel: its boundary vertex moved off the control vertex (onto the
    # plane of its three edge points), not farther than to the chord between them
    from checker_cad.io import read_obj

    control = read_obj(folder / "control.obj")
    wv = np.asarray(pattern["white_vertex"])
    b = control.boundary_vertex_mask[wv]
    val = np.bincount(control.F.ravel(), minlength=control.n_vertices)
    E = len(control.edges)
    moved = 0
    for w, v in zip(np.array(pattern["white"], dtype=object)[b], wv[b]):
        own = P[w[0]]
        assert w[0] >= E and max(w[1:]) < E  # [v', p1, ..., pk]
        if val[v] == 1:  # the face's corners stay where they are
            np.testing.assert_allclose(own, control.V[v], atol=1e-9)
            continue
        p1, p3 = P[w[1]], P[w[-1]]
        u = (control.V[v] - p1) - np.dot(control.V[v] - p1, p3 - p1) / np.dot(p3 - p1, p3 - p1) * (p3 - p1)
        assert np.linalg.norm(own - control.V[v]) <= np.linalg.norm(u) + 1e-9
        moved += np.linalg.norm(own - control.V[v]) > 1e-9
    assert moved > 8
    # the gap: the kit's outer edge (edges of one face only) against the face's boundary
    # edges, measured here with OCP (BRepExtrema) along each outer edge
    faces = [*pattern["black"], *pattern["white"]]
    cnt: dict[tuple[int, int], int] = {}
    for f in faces:
        for a, c in zip(f, f[1:] + f[:1]):
            cnt[(min(a, c), max(a, c))] = cnt.get((min(a, c), max(a, c)), 0) + 1
    outer = np.array([e for e, k in cnt.items() if k == 1])
    t = np.array([0.0, 0.25, 0.5, 0.75])[:, None, None]
    pts = (P[outer[:, 0]] + t * (P[outer[:, 1]] - P[outer[:, 0]])).reshape(-1, 3)
    gap = boundary_edge_distance(face, pts)
    g = report["boundary_gap"]
    assert g["convention"] == "projected" and g["n_edges"] == len(outer)
    # (the run's projector seeds each point on one curve: never closer than OCP's exact
    # distance, and measured 2 % above it near the face's corners)
    assert gap.max() * (1 - 1e-6) <= g["max"] <= 1.05 * gap.max()
    # of order h^2 kappa / 4 (h ~ 250 mm, kappa of the sides ~ 1e-4 / mm; 1.4 mm measured)
    edge = np.linalg.norm(P[outer[:, 0]] - P[outer[:, 1]], axis=1).mean()
    assert 0 < g["max"] < 0.02 * edge and g["mean"] <= g["max"]
    # the pattern is on the face
    assert occ_distance(face.wrapped, P).max() <= 1e-2 * report["distance"]["bbox_diagonal"]
    # the kit: one panel per face, none dropped, every panel file a closed solid
    import trimesh

    assert len(manifest["panels"]) == n_black + len(pattern["white"])
    assert not manifest["degenerate"]["dropped"]
    files = sorted((folder / "panels").glob("*.stl"))
    assert len(files) == len({p["class"] for p in manifest["panels"]})
    for f in files:
        m = trimesh.load(f, force="mesh")
        assert m.is_watertight and m.volume > 0, f.name
    # the exit code follows the targets: flatness is met, so only the aspect can fail it
    assert code == (0 if report["aspect"]["max"] <= 4.0 and report["optimizer"]["success"]
                    and report["max_distance_rel"] <= 0.01 else 1)


def test_exact_boundary_keeps_the_old_faces_and_names_them(runs):
    face, out = runs
    folder, code = out["exact"]
    report = json.loads((folder / "report.json").read_text())
    pattern = json.loads((folder / "pattern.json").read_text())
    P = np.asarray(pattern["vertices"], dtype=float)
    pl = np.array([svd_planarity(P[np.asarray(w)]) for w in pattern["white"]])
    from checker_cad.io import read_obj

    control = read_obj(folder / "control.obj")
    b = control.boundary_vertex_mask[np.asarray(pattern["white_vertex"])]
    sizes = np.array([len(w) for w in pattern["white"]])
    assert report["white_boundary"] == "vertex" and np.all(sizes[b] >= 3)
    bent = np.flatnonzero(pl > 1e-6)
    assert bent.size and np.all(b[bent])  # curved sides: the exact boundary faces bend
    assert sorted(r["white"] for r in report["flatness"]["non_flat"]) == bent.tolist()
    assert code == 1
    # the exact boundary runs through the boundary vertices on the curve: a smaller gap
    assert report["boundary_gap"]["convention"] == "vertex"
    assert report["boundary_gap"]["max"] < json.loads(
        (out["projected"][0] / "report.json").read_text())["boundary_gap"]["max"]
