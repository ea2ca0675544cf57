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
