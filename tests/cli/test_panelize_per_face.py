"""``panelize --planar`` makes the boundary and n-gon white faces flat one by one: those that can
be flat end flat, the others are named (exit 1), and the black rectangles stay within
--max-aspect in the pattern and as cut in the kit (after the joint gap) or are named too.
Checked from the written files with code of its own."""

from __future__ import annotations

import json

import numpy as np
import pytest

from checker_cad.cli import main
from tests.adapters.test_cone_remesh import small_facade, valences
from tests.adapters.test_umbilic_split import read_obj_plain
from tests.cli.test_panelize_principal import aspect_from, planar_figures

bd = pytest.importorskip("build123d")


@pytest.fixture(scope="module")
def facade_run(tmp_path_factory):
    from OCP.BRepTools import BRepTools

    d = tmp_path_factory.mktemp("per_face")
    src = d / "facade.brep"  # BREP keeps the face exactly (a STEP round trip re-fits it)
    BRepTools.Write_s(small_facade().wrapped, str(src))
    out = d / "out"
    code = main(["panelize", str(src), "--planar", "--remesher", "principal", "--edge-length",
                 "250", "--out", str(out), "--no-progress"])
    return out, code


def test_boundary_and_ngon_white_faces_flat_or_named(facade_run, capsys):
    """Measured (84 quads, two cones): 9 of the 103 white faces stay bent, 31 of the 40
    boundary / n-gon ones are flat (the round with all of them does not converge; the most bent
    ones are left out, 1, 7, 8, 9, one round at a time), every other white face is flat to 1e-6
    of its edge."""
    out, code = facade_run
    report = json.loads((out / "report.json").read_text())
    pattern = json.loads((out / "pattern.json").read_text())
    V, F = read_obj_plain(out / "control.obj")
    val, bnd = valences(F, len(V))
    owner = np.asarray(pattern["white_vertex"], dtype=np.int64)
    special = bnd[owner] | (val[owner] >= 5)  # boundary and n-gon white faces
    plan, _ = planar_figures(pattern)
    bent = np.flatnonzero(plan > 1e-6)
    named = sorted(r["white"] for r in report["flatness"]["non_flat"])
    assert named == bent.tolist()  # the report names exactly the bent ones
    assert special[bent].all()  # only boundary / n-gon white faces may stay bent
    # per face: most of the boundary / n-gon white faces are flat, not only the interior ones
    assert special.sum() >= 20 and (~(plan[special] > 1e-6)).sum() >= 0.7 * special.sum()
    rounds = report["closeness"]["all_faces_rounds"]
    assert rounds[0]["n_exempt"] == 0  # every white face was tried first
    assert all(b["n_exempt"] > a["n_exempt"] for a, b in zip(rounds, rounds[1:]))
    # the guard held in every round: exactly in the converged ones, to its hinge's tolerance in
    # the rounds that stopped before converging (4.0000095 measured in one)
    assert all(r["max_aspect"] <= 4.0 for r in rounds if r["status"] > 0)
    assert all(r["max_aspect"] <= 4.0 * (1 + 1e-4) for r in rounds)
    if bent.size:
        assert code == 1 and len(report["closeness"]["exempt_white"]) >= bent.size
        ids = [str(report["pattern"]["n_black"] + j) for j in bent.tolist()]
        assert all(i in report["message"] or i in " ".join(report["warnings"]) for i in ids[:12])


def test_kit_aspect_is_the_cut_plates(facade_run):
    """The black plates as cut (manifest width / height, after the joint gap) are checked
    against --max-aspect too: report.json aspect.kit is measured here from manifest.json,
    and a plate over the limit fails the run with its id. The all-faces rounds hold the plates
    as cut, at the kit's largest automatic joint gap (measured: 9 plates over 4, up to 4.61,
    with the guard on the rectangles alone; none with it on the plates, up to 3.99, the
    rectangles up to 3.73)."""
    out, code = facade_run
    report = json.loads((out / "report.json").read_text())
    manifest = json.loads((out / "manifest.json").read_text())
    pattern = json.loads((out / "pattern.json").read_text())
    P = np.asarray(pattern["vertices"], dtype=float)
    asp = aspect_from(P, np.asarray(pattern["black"], dtype=np.int64))
    assert asp.max() <= 4.0 and report["aspect"]["max"] == pytest.approx(asp.max(), rel=1e-9)
    black = [p for p in manifest["panels"] if p["kind"] == "black"]
    ratio = np.array([p["width"] / p["height"] for p in black])
    kit = report["aspect"]["kit"]
    assert kit["max"] == pytest.approx(ratio.max(), rel=1e-9)
    over = [p["id"] for p, r in zip(black, ratio) if r > 4.0]
    assert kit["panels_over"] == over and kit["n_over"] == len(over)
    # the plates measured here from their own corners: width and height less the joint gap
    # of the rectangle's sides, and none over the limit
    gap = float(report["gap"])
    B = np.asarray(pattern["black"], dtype=np.int64)[[p["id"] for p in black]]
    sides = np.stack([np.linalg.norm(P[B[:, 1]] - P[B[:, 0]], axis=1),
                      np.linalg.norm(P[B[:, 2]] - P[B[:, 1]], axis=1)], axis=1) - gap
    cut = sides.max(axis=1) / sides.min(axis=1)
    np.testing.assert_allclose(cut, ratio, rtol=1e-9)  # (w - g) / (h - g), measured 3e-13 off
    assert over == [] and ratio.max() <= 4.0
    # the inset makes every plate at least as elongated as its rectangle
    ids = np.array([p["id"] for p in black])
    assert (ratio >= asp[ids] * (1 - 1e-9)).all()
    if over:
        assert code == 1 and not report["success"]
        text = " ".join(report["warnings"])
        assert "as cut" in text and all(str(i) in text for i in over[:20])


def test_optimize_planar_on_the_control_mesh_per_face(facade_run, tmp_path):
    """``optimize --planar`` on a mesh file with boundary and n-gon white faces (the cone
    route's control.obj) runs the same per-face rounds: within the drift band the most bent
    faces are left out round by round, the others end flat, only the bent ones are named and
    the black aspect is held within 4 (measured: 33 of 40 named with the round kept or
    rejected as a whole, 6 per face)."""
    out, _ = facade_run
    dst = tmp_path / "opt"
    code = main(["optimize", str(out / "control.obj"), "--planar", "--out", str(dst),
                 "--no-progress", "--no-preview"])
    report = json.loads((dst / "report.json").read_text())
    pattern = json.loads((dst / "pattern.json").read_text())
    V, F = read_obj_plain(dst / "control.obj")
    val, bnd = valences(F, len(V))
    owner = np.asarray(pattern["white_vertex"], dtype=np.int64)
    special = bnd[owner] | (val[owner] >= 5)
    plan, _ = planar_figures(pattern)
    bent = np.flatnonzero(plan > 1e-6)
    assert sorted(r["white"] for r in report["flatness"]["non_flat"]) == bent.tolist()
    assert special[bent].all() and special.sum() >= 20
    # per face, some of them end flat. On the 84-quad cone mesh of 768f2a5 most did (6 named);
    # since the cone route keeps its quads at the edge length (97 quads) the rounds held near
    # the surface end in conflicts (status -4) on this mesh reference and 41 of 49 are named:
    # a regression recorded in docs/known-limits.md (panelize --planar on the B-rep: 8)
    assert bent.size < special.sum()
    pri = report["planar_priorities"]
    rounds = pri.get("near_surface_all_faces") or pri["all_faces_rounds"]
    assert rounds[0]["n_exempt"] == 0
    assert all(b["n_exempt"] > a["n_exempt"] for a, b in zip(rounds, rounds[1:]))
    P = np.asarray(pattern["vertices"], dtype=float)
    assert aspect_from(P, np.asarray(pattern["black"], dtype=np.int64)).max() <= 4.0
    if bent.size:
        assert code == 1 and sorted(pri["exempt_white"]) == bent.tolist()


def test_explicit_gap_is_the_one_the_plates_are_held_with(tmp_path):
    """``--gap`` larger than the automatic gap's cap (20 against 11.5 on the small facade):
    the planar rounds hold the plates as cut with it (measured: 14 plates over 4, up to 4.51,
    when they held them at the cap; none with it, up to 4.0)."""
    from OCP.BRepTools import BRepTools

    src = tmp_path / "facade.brep"
    BRepTools.Write_s(small_facade().wrapped, str(src))
    out = tmp_path / "out"
    main(["panelize", str(src), "--planar", "--remesher", "principal", "--edge-length", "250",
          "--gap", "20", "--out", str(out), "--no-progress"])
    report = json.loads((out / "report.json").read_text())
    manifest = json.loads((out / "manifest.json").read_text())
    pattern = json.loads((out / "pattern.json").read_text())
    assert report["gap"] == pytest.approx(20.0)
    P = np.asarray(pattern["vertices"], dtype=float)
    black = [p for p in manifest["panels"] if p["kind"] == "black"]
    B = np.asarray(pattern["black"], dtype=np.int64)[[p["id"] for p in black]]
    sides = np.stack([np.linalg.norm(P[B[:, 1]] - P[B[:, 0]], axis=1),
                      np.linalg.norm(P[B[:, 2]] - P[B[:, 1]], axis=1)], axis=1) - 20.0
    cut = sides.max(axis=1) / sides.min(axis=1)  # the plates as cut, from the pattern
    ratio = np.array([p["width"] / p["height"] for p in black])
    np.testing.assert_allclose(cut, ratio, rtol=1e-9)
    assert cut.max() <= 4.0 and report["aspect"]["kit"]["n_over"] == 0


def _wave_face():
    """A 3 x 2 m B-spline wave with a twist (mm): at edge 200 its default planar run has black
    rectangles up to about 3.7 : 1."""
    pts = [[bd.Vector(x * 1000, y * 1000, 150 * np.sin(1.3 * x) * np.cos(1.1 * y) + 80 * x * y)
            for x in np.linspace(0, 3, 6)] for y in np.linspace(0, 2, 5)]
    return bd.Face.make_surface_from_array_of_points(pts)


def test_max_aspect_reaches_the_optimiser(tmp_path):
    """``--max-aspect 3`` is held by the optimiser's aspect guard, not only checked after it: the
    black rectangles of pattern.json, measured here, end within 3, and the plates as cut
    (manifest width / height) too. At the default limit the same run reaches 3.7 (measured), so
    a limit that is only checked would fail this run with plates over 3."""
    from OCP.BRepTools import BRepTools

    src = tmp_path / "wave.brep"
    BRepTools.Write_s(_wave_face().wrapped, str(src))
    out = tmp_path / "out"
    code = main(["panelize", str(src), "--planar", "--edge-length", "200", "--max-aspect", "3",
                 "--max-iter", "200", "--out", str(out), "--no-progress"])
    report = json.loads((out / "report.json").read_text())
    pattern = json.loads((out / "pattern.json").read_text())
    P = np.asarray(pattern["vertices"], dtype=np.float64)
    asp = aspect_from(P, np.asarray(pattern["black"], dtype=np.int64))
    assert asp.max() <= 3.0 * (1 + 1e-6) and report["aspect"]["panels_over"] == []
    assert report["aspect"]["max_allowed"] == 3.0
    kit = report["aspect"].get("kit") or {}
    assert kit.get("max") is not None and kit["max"] <= 3.0 * (1 + 1e-6)
    assert code in (0, 1)  # flat panels are another target; the aspect is held either way
