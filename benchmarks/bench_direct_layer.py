"""The boundary strip of the principal remesher's direct route (issue 14, umbilic-free faces).

``python benchmarks/bench_direct_layer.py [--only NAME] [--json FILE]`` builds umbilic-free
B-spline faces (a hypar-like saddle, an elongated bump whose curvatures stay apart, a wave, in
mm and in m), checks with the remesher's own umbilic detection that they have none, remeshes
them with ``principal_quad_mesh`` and measures the control mesh with its own code (see
:func:`measure` of ``bench_cone_layer``) plus the interior vertices of valence other than 4 and
the diagonal ratios of the cells touching the boundary. Prints the load average beside every row.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from bench_cone_layer import measure  # noqa: E402


def grid_face(fz, w: float, h: float, n: int = 9, unit: float = 1.0):
    """A B-spline face through ``z = fz(s, t)`` on a ``w x h`` grid (scaled by ``unit``)."""
    from build123d import Face

    s, t = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    z = fz(s, t)
    return Face.make_surface_from_array_of_points(
        [[(float(unit * w * s[i, j]), float(unit * h * t[i, j]), float(unit * z[i, j])) for j in range(n)]
         for i in range(n)])


def saddle(s, t, a=600.0):
    return a * ((s - 0.45) ** 2 - 0.8 * (t - 0.55) ** 2) + 0.1 * a * s * t


def bump(s, t, a=250.0):
    """An elongated elliptic bump: its two curvatures stay apart (the umbilics of such a
    paraboloid lie far outside the face)."""
    return a * (1.0 - 0.6 * (2 * s - 1) ** 2 - (2 * t - 1) ** 2)


def turned_bump(s, t, a=250.0, ang=0.45):
    """The bump with its axes turned against the face's sides."""
    u, v = 2 * s - 1, 2 * t - 1
    c, d = np.cos(ang), np.sin(ang)
    return a * (1.0 - 0.6 * (c * u + d * v) ** 2 - (-d * u + c * v) ** 2)


def wave(s, t, a=200.0):
    return a * np.sin(np.pi * (0.9 * s + 0.05)) * (1 + 0.4 * t) + 150.0 * s * t


CASES = [
    ("saddle 4x3 m (mm)", lambda: grid_face(saddle, 4000.0, 3000.0), (200.0, 120.0)),
    ("bump 3x1.8 m (mm)", lambda: grid_face(bump, 3000.0, 1800.0), (100.0,)),
    ("wave 3x2 m (mm)", lambda: grid_face(wave, 3000.0, 2000.0), (150.0,)),
    ("bump 3x1.8 m (m)", lambda: grid_face(bump, 3000.0, 1800.0, unit=1e-3), (0.1,)),
    ("turned bump 3x2 m (mm)", lambda: grid_face(turned_bump, 3000.0, 2000.0), (100.0,)),
]


def strip_figures(V: np.ndarray, F: np.ndarray) -> dict:
    """Irregular interior vertices, boundary-vertex valences and the strip's diagonal ratios."""
    e = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    edges, cnt = np.unique(e, axis=0, return_counts=True)
    val = np.bincount(edges.ravel(), minlength=len(V))
    onb = np.zeros(len(V), dtype=bool)
    onb[edges[cnt == 1].ravel()] = True
    Q = V[F]
    d1, d2 = np.linalg.norm(Q[:, 2] - Q[:, 0], axis=1), np.linalg.norm(Q[:, 3] - Q[:, 1], axis=1)
    ratio = np.maximum(d1, d2) / np.maximum(np.minimum(d1, d2), 1e-300)
    strip = onb[F].any(axis=1)
    bval = np.bincount(val[onb], minlength=6)
    return {"irregular": int(((val != 4) & ~onb).sum()), "bval2": int(bval[2]), "bval3": int(bval[3]),
            "bval4+": int(bval[4:].sum()), "strip_ratio_max": float(ratio[strip].max()),
            "strip_n_over_2": int((ratio[strip] > 2.0).sum()), "ratio_max": float(ratio.max())}


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", default=None)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    from checker_cad.adapters.principal_remesh import principal_quad_mesh

    rows = []
    for name, make, edges in CASES:
        if args.only and args.only not in name:
            continue
        face = make()
        for h in edges:
            t0 = time.perf_counter()
            try:
                mesh, info = principal_quad_mesh(face, edge_length=h)
            except Exception as err:  # noqa: BLE001 - a row saying why (an umbilic: not a case)
                rows.append({"face": name, "h": h, "error": f"{type(err).__name__}: {str(err)[:100]}"})
                print(rows[-1], flush=True)
                continue
            V, F = np.asarray(mesh.V), np.asarray(mesh.F)
            row = {"face": name, "h": h, "seconds": round(time.perf_counter() - t0, 2),
                   **measure(face.wrapped, V, F), **strip_figures(V, F),
                   "load": round(os.getloadavg()[0], 1)}
            rows.append(row)
            print({k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()}, flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return rows


if __name__ == "__main__":
    main()
