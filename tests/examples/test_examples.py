"""Run every ``examples/cad_*.py`` and check what it made (files re-read, geometry re-measured)."""

from __future__ import annotations

import importlib.util
import json
import runpy
from pathlib import Path

import numpy as np
import pytest

from tests.examples._cq_editor import check_shown, cq_editor_globals

EXAMPLES = sorted((Path(__file__).resolve().parents[2] / "examples").glob("cad_*.py"))

pytest.importorskip("build123d")


def _corner_dev_deg(P, quads):
    Q = P[np.asarray(quads)]
    a = np.roll(Q, 1, axis=1) - Q
    b = np.roll(Q, -1, axis=1) - Q
    c = np.einsum("ijk,ijk->ij", a, b) / (np.linalg.norm(a, axis=2) * np.linalg.norm(b, axis=2))
    return np.abs(np.degrees(np.arccos(np.clip(c, -1, 1))) - 90.0)


def _occ_distances(shape, P):
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.gp import gp_Pnt

    return np.array([
        BRepExtrema_DistShapeShape(BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, p))).Vertex(), shape).Value()
        for p in P
    ])


def _check_folder(folder: Path, surface, *, planar: bool) -> None:
    from checker_cad.io import read_obj

    assert (folder / "preview.png").stat().st_size > 1000
    pattern = json.loads((folder / "pattern.json").read_text())
    P = np.asarray(pattern["vertices"], dtype=float)
    assert _corner_dev_deg(P, pattern["black"]).max() < 1e-6  # rectangles to 1e-6 degrees
    control = read_obj(folder / "control.obj")
    d = _occ_distances(surface, control.V)
    diag = np.linalg.norm(control.V.max(0) - control.V.min(0))
    assert d.max() <= 1e-3 * diag  # on the design surface
    if planar:
        # white quads of interior control vertices are planar (distance to best-fit plane / size)
        on_bnd = control.boundary_vertex_mask
        worst = 0.0
        for w, v in zip(pattern["white"], pattern["white_vertex"]):
            if len(w) != 4 or on_bnd[v]:
                continue
            Q = P[w] - P[w].mean(axis=0)
            n = np.linalg.svd(Q)[2][2]
            worst = max(worst, np.abs(Q @ n).max() / np.linalg.norm(np.roll(P[w], -1, 0) - P[w], axis=1).mean())
        assert worst < 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example(path, tmp_path):
    module = runpy.run_path(str(path), run_name="checker_cad_example")
    out = tmp_path / path.stem
    result = module["run"](out)
    _check_outputs(path, module, result, out)
    if importlib.util.find_spec("cq_editor") is not None:
        # the example's own show(), with CQ-editor's show_object, as CQ-editor would call it
        g, shown = cq_editor_globals()
        module["show"].__globals__["show_object"] = g["show_object"]
        module["show"](result, out)
        check_shown(shown)


def _check_outputs(path, module, result, out) -> None:
    if isinstance(result, dict):  # lifted patterns: one LiftResult per surface
        assert result
        for name, res in result.items():
            assert res.result.success, res.result.message
            assert res.max_ratio_error < 1e-6  # each rectangle type keeps its aspect ratio
            assert len(np.unique(res.types)) >= 2
            face = module["surfaces"]()["sphere_cap" if name == "tiling_on_cap" else name]
            _check_folder(out / name, face.wrapped, planar=False)
        return
    if hasattr(result, "regions"):  # a solid with sharp edges, made region by region
        assert result.success, result.message
        assert len(result.regions) >= 2
        _check_folder(out, module["make_pavilion"]().wrapped, planar=False)
        report = json.loads((out / "report.json").read_text())
        assert len(report["regions"]) == len(result.regions)
        assert report["distance"]["max_distance_rel"] <= 1e-3
        manifest = json.loads((out / "manifest.json").read_text())
        assert len(manifest["panels"]) == result.pattern.n_black + result.pattern.n_white
        return
    assert result.success, result.optimised.result.message
    planar = "planar" in path.stem
    _check_folder(out, result.control.source, planar=planar)
    report = json.loads((out / "report.json").read_text())
    assert report["distance"]["max_distance_rel"] <= 1e-3
    if result.thickness is not None:
        manifest = json.loads((out / "manifest.json").read_text())
        assert len(manifest["panels"]) == result.pattern.n_black + result.pattern.n_white
        assert (out / "kit.step").stat().st_size > 0 and (out / "kit.stl").stat().st_size > 0
    if "torus" in path.stem:
        assert not np.any(result.mesh.boundary_edge_mask)  # closed
