"""The boundary layer of the principal remesher's cone route (issue 14 parts 1 and 3).

``python benchmarks/bench_cone_layer.py [--planar] [--only NAME] [--json FILE]`` remeshes three
freeform faces with umbilics (the demo facade, a 3 x 2 m loft through three splines, an
off-centre sine bump on a B-spline grid) at two edge lengths each with
``remesh(method="principal")`` and measures the control mesh with code of its own: the black
aspect (ratio of each control quad's diagonal lengths), ears (quads with three boundary edges),
the alignment of the diagonals to the principal directions (median / p90 deg, all quads and
interior ones), the coverage (mesh area / ``BRepGProp`` face area) and the largest distance of a
boundary vertex to the boundary edges (OCP). ``--planar`` also runs the planar optimiser and the
pattern (:func:`checker_cad.pipeline.optimise`) and gives the aspect, drift and flat whites after,
and the same for the UV grid, in the same run. Prints the load average beside every row.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def demo_facade():
    from checker_cad.adapters.build123d_surface import facade_surface

    return facade_surface(12000.0, 6000.0, 1200.0)


def loft3(w: float = 3000.0, d: float = 2000.0):
    """A face lofted through three splines (mm), with one umbilic."""
    from build123d import Edge, Shell, Vector, Wire
    from OCP.BRepOffsetAPI import BRepOffsetAPI_ThruSections

    ts = BRepOffsetAPI_ThruSections(False, False)
    for j, y in enumerate((0.0, d / 2, d)):
        amp, ph = (300.0, -250.0, 350.0)[j], (0.0, 0.9, 1.7)[j]
        pts = [Vector(x, y, amp * np.sin(np.pi * x / w * 1.3 + ph) + 150 * np.cos(2 * np.pi * y / d))
               for x in np.linspace(0, w, 6)]
        ts.AddWire(Wire([Edge.make_spline(pts)]).wrapped)
    ts.Build()
    return Shell(ts.Shape()).faces()[0]


def sine_bump(w: float = 3000.0, h: float = 2500.0, a: float = 350.0, n: int = 9):
    """A B-spline through an off-centre sine bump on a tilted sheet (mm): umbilics near its top."""
    from build123d import Face

    s, t = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    z = a * np.sin(np.pi * s) ** 2 * np.sin(np.pi * (0.8 * t + 0.1)) ** 2 * (1 + 0.3 * s) + 120 * s * t
    return Face.make_surface_from_array_of_points(
        [[(float(w * s[i, j]), float(h * t[i, j]), float(z[i, j])) for j in range(n)] for i in range(n)])


CASES = [("demo facade", demo_facade, (350.0, 500.0)), ("loft 3x2", loft3, (100.0, 150.0)),
         ("sine bump", sine_bump, (120.0, 200.0))]


def measure(face, V: np.ndarray, F: np.ndarray) -> dict:
    """Figures of a quad mesh on a face, from its vertices and quads."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    from checker_cad.adapters.principal import diagonal_alignment
    from checker_cad.adapters.projector import BrepProjector

    Q = V[F]
    d1, d2 = np.linalg.norm(Q[:, 2] - Q[:, 0], axis=1), np.linalg.norm(Q[:, 3] - Q[:, 1], axis=1)
    asp = np.maximum(d1, d2) / np.maximum(np.minimum(d1, d2), 1e-300)
    e = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    _, inv, cnt = np.unique(e, axis=0, return_inverse=True, return_counts=True)
    nb = (cnt[inv] == 1).reshape(-1, 4).sum(axis=1)
    bverts = np.unique(e[cnt[inv] == 1])
    props = GProp_GProps()
    wrapped = getattr(face, "wrapped", face)
    BRepGProp.SurfaceProperties_s(wrapped, props)
    c = Q.mean(axis=1, keepdims=True)
    area = 0.5 * np.linalg.norm(np.cross(Q - c, np.roll(Q, -1, axis=1) - c), axis=2).sum()
    proj = BrepProjector(wrapped)
    al = diagonal_alignment(V, F, proj).angle_deg
    inner = nb == 0
    bd = boundary_distance(wrapped, V[bverts])
    bb = np.ptp(V, axis=0)
    return {"quads": len(F), "aspect_max": float(asp.max()), "aspect_p99": float(np.percentile(asp, 99)),
            "n_over_3": int((asp > 3).sum()), "n_over_4": int((asp > 4).sum()), "ears": int((nb >= 3).sum()),
            "align_med": float(np.nanmedian(al)), "align_p90": float(np.nanpercentile(al, 90)),
            "align_inner_med": float(np.nanmedian(al[inner])), "align_inner_p90": float(np.nanpercentile(al[inner], 90)),
            "coverage": float(area / props.Mass()), "bdist_rel": float(bd.max() / np.linalg.norm(bb))}


def boundary_distance(shape, P: np.ndarray) -> np.ndarray:
    """Distance (OCP ``BRepExtrema``) of points to the face's boundary edges."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS_Compound
    from OCP.gp import gp_Pnt

    comp, b = TopoDS_Compound(), BRep_Builder()
    b.MakeCompound(comp)
    ex = TopExp_Explorer(shape, TopAbs_EDGE)
    while ex.More():
        b.Add(comp, ex.Current())
        ex.Next()
    return np.array([BRepExtrema_DistShapeShape(BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, p))).Vertex(),
                                                comp).Value() for p in P])


def planar_run(face, h: float, method: str):
    """``remesh_and_optimise`` as ``panelize --planar`` runs it (with its principal diagonal
    guard and fallbacks); ``(control, opt, seconds)``."""
    from checker_cad.pipeline.single import remesh_and_optimise

    t0 = time.perf_counter()
    control, opt = remesh_and_optimise(face, edge_length=h, method=method, planar=True, max_iter=200)
    return control, opt, time.perf_counter() - t0


def planar_figures(control, opt, seconds: float) -> dict:
    """The planar run's figures: steps, convergence, flat whites, black aspect, drift."""
    from checker_cad.mesh.metrics import white_planarity
    from checker_cad.pipeline import make_pattern
    from checker_cad.pipeline.quality import aspect_section

    pattern, metrics, _ = make_pattern(opt.mesh, projector=control.projector)
    pl = white_planarity(pattern.vertices, pattern.white)
    d = control.projector.distance(opt.mesh.V)
    return {"run_s": seconds, "iter": int(opt.iterations), "conv": bool(opt.result.success),
            "interior_plan": float(opt.result.max_planarity), "whites_flat": int((pl <= 1e-6).sum()),
            "whites": int(len(pl)), "aspect_after": aspect_section(pattern)["max"],
            "drift_rel": float(d.max() / control.bbox_diagonal)}


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--planar", action="store_true")
    p.add_argument("--only", default=None)
    p.add_argument("--methods", default="principal")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    from checker_cad.pipeline import remesh

    rows = []
    for name, make, edges in CASES:
        if args.only and args.only not in name:
            continue
        face = make()
        for h in edges:
            for method in args.methods.split(","):
                t0 = time.perf_counter()
                try:
                    if args.planar:
                        c, opt, secs = planar_run(face, h, method)
                    else:
                        c = remesh(face, edge_length=h, method=method, planar=True)
                except Exception as err:  # noqa: BLE001 - a row saying why
                    rows.append({"face": name, "h": h, "method": method, "error": str(err)[:120]})
                    print(rows[-1], flush=True)
                    continue
                row = {"face": name, "h": h, "method": c.method, "route": c.info.get("route"),
                       # without --planar the remesh alone; with it, remesh and planar run
                       "seconds": round(time.perf_counter() - t0, 2), **measure(face, c.mesh.V, c.mesh.F)}
                if args.planar:
                    row.update(planar_figures(c, opt, secs))
                row["load"] = round(os.getloadavg()[0], 1)
                rows.append(row)
                print({k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()}, flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return rows


if __name__ == "__main__":
    main()
