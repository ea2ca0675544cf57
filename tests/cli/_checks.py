"""Independent geometric checks shared by the CLI tests (numpy and OCP, not the package)."""

from __future__ import annotations

import numpy as np


def corner_angles_deg(P: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Interior angles, in degrees, of the quads ``(m, 4)`` over the points ``P (n, 3)``."""
    Q = P[quads]
    a = np.roll(Q, 1, axis=1) - Q
    b = np.roll(Q, -1, axis=1) - Q
    cos = np.einsum("ijk,ijk->ij", a, b) / (np.linalg.norm(a, axis=2) * np.linalg.norm(b, axis=2))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def occ_distance(shape, P: np.ndarray) -> np.ndarray:
    """Distance of every point ``P (n, 3)`` to an OCP shape, by OCP's BRepExtrema."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.gp import gp_Pnt

    return np.array([
        BRepExtrema_DistShapeShape(BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, p))).Vertex(),
                                   shape).Value()
        for p in P
    ])


def planar_panelize(face, d, edge_length: float):
    """``panelize --planar`` of a build123d face (written as STEP into folder ``d``) at
    ``edge_length``: ``(out folder, exit code)``."""
    import build123d as bd

    from checker_cad.cli import main

    bd.export_step(face, str(d / "face.step"))
    code = main(["panelize", str(d / "face.step"), "--edge-length", str(edge_length),
                 "--planar", "--out", str(d / "out"), "--no-progress"])
    return d / "out", code


def read_run(out):
    """The written files of a panelize run: ``(report, pattern, control mesh, pattern
    vertices (p, 3), black quads (m, 4))``."""
    import json

    from checker_cad.io import read_obj

    report = json.loads((out / "report.json").read_text())
    pattern = json.loads((out / "pattern.json").read_text())
    return (report, pattern, read_obj(out / "control.obj"),
            np.asarray(pattern["vertices"], dtype=float),
            np.asarray(pattern["black"], dtype=np.int64))
