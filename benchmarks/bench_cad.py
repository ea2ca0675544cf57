"""CAD-layer benchmark: a 5k-quad freeform facade, remesh + optimise (E_orth + E_plan) + pattern.

    python benchmarks/bench_cad.py [--n-faces 5000] [--depth 900] [--no-planar] [--tolerance 1e-3] [--json OUT]
    python benchmarks/bench_cad.py --compare [--json OUT]

``--compare`` runs the principal remesher, the UV grid and gmsh on the same faces in one run
(remesh + planar optimisation + pattern each) and prints a markdown table (see
:func:`compare`).

Prints the time of every stage and the distance of the optimised control mesh to the CAD
surface (absolute, and relative to the bounding-box diagonal), measured independently of
the projector with OCP's ``GeomAPI_ProjectPointOnSurf`` on every vertex. Targets (issue 5):
total <= 10 s on the 2-core machine, distance <= 1e-3 x bbox diagonal. ``--tolerance 0``
runs the old schedule (the closeness pull decays freely, no tolerance band) for comparison.
The last lines give the closeness schedule's runs and the angle between the control mesh's
diagonals and the surface's principal directions (the cause of drift with planar faces).
"""

from __future__ import annotations

import argparse
import json
import time


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-faces", type=int, default=5000)
    parser.add_argument("--width", type=float, default=12000.0)
    parser.add_argument("--height", type=float, default=6000.0)
    parser.add_argument("--depth", type=float, default=900.0)
    parser.add_argument("--no-planar", action="store_true")
    parser.add_argument("--surface", choices=["facade", "hypar"], default="facade",
                        help="facade: facade_surface(width, height, depth); hypar: z = x y / (2 depth) roof")
    parser.add_argument("--tolerance", type=float, default=1e-3,
                        help="distance tolerance of optimise() as a fraction of the bbox diagonal (0: none)")
    parser.add_argument("--json", default=None, help="also write the figures to this file")
    parser.add_argument("--only", default=None,
                        help="with --compare: only the faces whose name contains this (e.g. umbilic)")
    parser.add_argument("--compare", action="store_true",
                        help="principal vs uv-grid vs gmsh on the same faces (markdown table)")
    args = parser.parse_args(argv)
    if args.compare:
        return compare(args.json, only=args.only)

    t_import = time.perf_counter()
    import numpy as np
    from OCP.BRep import BRep_Tool
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    from checker_cad.adapters.build123d_surface import facade_surface
    from checker_cad.adapters.principal import diagonal_alignment
    from checker_cad.pipeline import make_pattern, optimise, remesh

    t_import = time.perf_counter() - t_import
    if args.surface == "facade":
        face = facade_surface(args.width, args.height, args.depth)
    else:
        from build123d import Face

        xs = np.linspace(-args.width / 2, args.width / 2, 5)
        ys = np.linspace(-args.height / 2, args.height / 2, 5)
        c = args.width * args.height / (8.0 * args.depth)
        face = Face.make_surface_from_array_of_points([[(x, y, x * y / c) for y in ys] for x in xs])
    t0 = time.perf_counter()
    c0 = time.process_time()
    control = remesh(face, n_faces=args.n_faces)
    t1 = time.perf_counter()
    opt = optimise(control, planar=not args.no_planar, tolerance=args.tolerance or None)
    t2 = time.perf_counter()
    pattern, metrics, normals = make_pattern(opt.mesh, projector=control.projector)
    t3 = time.perf_counter()
    cpu = time.process_time() - c0

    surf = BRep_Tool.Surface_s(face.wrapped)
    d = np.array([GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, p)), surf).LowerDistance() for p in opt.mesh.V])
    r = opt.result
    out = {
        "n_faces": int(control.mesh.n_faces),
        "n_vertices": int(control.mesh.n_vertices),
        "planar": not args.no_planar,
        "depth": args.depth,
        "remesh_s": t1 - t0,
        "optimise_s": t2 - t1,
        "pattern_s": t3 - t2,
        "total_s": t3 - t0,
        "cpu_s": cpu,
        "surface": args.surface,
        "import_s": t_import,
        "iterations": int(r.iterations),
        "status": r.message,
        "max_abs_cos": float(r.max_abs_cos),
        "max_planarity": float(r.max_planarity),
        "max_angle_dev_deg": float(metrics.max_angle_dev_deg),
        "max_distance": float(d.max()),
        "max_distance_rel": float(d.max() / control.bbox_diagonal),
        "projector_max_distance_rel": opt.max_distance_rel,
        "iterations_total": int(opt.iterations),
        "success": bool(r.success),
        "closeness": opt.schedule.get("mode", "decaying pull"),
        "planarity_blocked": bool(opt.schedule.get("planarity_blocked", False)),
    }
    sched_runs = opt.schedule.get("runs", [])
    align = diagonal_alignment(opt.mesh.V, opt.mesh.F, control.projector).summary()
    out["closeness_runs"] = [(run["iterations"], run["stopped"]) for run in sched_runs]
    out.update(align)
    for k, v in out.items():
        print(f"{k:26s} {v:.4g}" if isinstance(v, float) else f"{k:26s} {v}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return out


def _grid_face(fz, w: float, h: float, n: int = 7):
    import numpy as np
    from build123d import Face

    s, t = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    z = fz(s, t)
    return Face.make_surface_from_array_of_points(
        [[(float(w * s[i, j]), float(h * t[i, j]), float(z[i, j])) for j in range(n)] for i in range(n)])


def _loft3(w: float = 3000.0, d: float = 2000.0):
    """A face lofted through three splines (mm), with one umbilic."""
    import numpy as np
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


def compare_faces() -> list[tuple[str, object, float]]:
    """``(name, face, edge length)``: freeform faces with and without umbilics, trimmed, large."""
    import numpy as np
    from build123d import Plane, Solid

    from checker_cad.adapters.build123d_surface import facade_surface

    def twist(s, t, a=500.0):
        return a * 4 * (s - 0.5) * (t - 0.5) + 0.15 * a * (s - 0.3) ** 2

    def saddle(s, t, a=600.0):
        return a * ((s - 0.45) ** 2 - 0.8 * (t - 0.55) ** 2) + 0.1 * a * s * t

    def wave(s, t, a=300.0):
        return a * np.sin(np.pi * s) * (1 + 0.3 * t) + 0.7 * a * np.sin(np.pi * t * 0.8 + 0.3) * (1 - 0.2 * s)

    tw = _grid_face(twist, 4000.0, 3000.0)
    trimmed = tw.intersect(Solid.make_cylinder(1300, 2000, Plane((2000, 1500, -1000)))).faces()[0]
    big = _grid_face(lambda s, t: twist(s, t, 1500.0), 12000.0, 6000.0)
    return [
        ("twist 4x3 m (no umbilics)", tw, 200.0),
        ("saddle 4x3 m (no umbilics)", _grid_face(saddle, 4000.0, 3000.0), 200.0),
        ("twist trimmed round (no umbilics)", trimmed, 200.0),
        ("wave 4x3 m (elliptic, fanning lines)", _grid_face(wave, 4000.0, 3000.0), 200.0),
        ("facade 4x2 m (umbilics)", facade_surface(4000.0, 2000.0, 400.0, nu=6, nv=5), 200.0),
        ("loft 3x2 m through 3 splines (umbilics)", _loft3(), 150.0),
        ("twist 12x6 m, ~5k quads", big, 120.0),
    ]


def _one_run(face, method: str, h: float) -> dict:
    """Remesh with ``method``, optimise with planar white faces, make the pattern; the figures."""

    from checker_cad.adapters.inputs import shape_area
    from checker_cad.mesh.metrics import white_planarity
    from checker_cad.pipeline import make_pattern, optimise, remesh
    from checker_cad.pipeline.quality import aspect_section, remesh_section

    t0 = time.perf_counter()
    try:
        control = remesh(face, edge_length=h, method=method, planar=True)
    except Exception as err:  # a method that cannot mesh this face: say so in the table
        return {"method": method, "error": f"{type(err).__name__}: {str(err)[:70]}"}
    t1 = time.perf_counter()
    opt = optimise(control, planar=True, max_iter=200)
    t2 = time.perf_counter()
    pattern, metrics, _ = make_pattern(opt.mesh, projector=control.projector)
    t3 = time.perf_counter()
    rem = remesh_section(control, pattern)
    pl = white_planarity(pattern.vertices, pattern.white)
    d = control.projector.distance(opt.mesh.V)
    return {
        "method": control.method, "requested": method, "n_faces": int(control.mesh.n_faces),
        "remesh_s": t1 - t0, "optimise_s": t2 - t1, "pattern_s": t3 - t2,
        "iterations": int(opt.iterations), "success": bool(opt.result.success),
        "align": rem["alignment"], "coverage": float(pattern_area_ratio(pattern, shape_area(face))),
        "max_planarity_interior": float(opt.result.max_planarity), "max_planarity_all": float(pl.max()),
        "max_angle_dev_deg": float(metrics.max_angle_dev_deg), "aspect_max": aspect_section(pattern)["max"],
        "drift_rel": float(d.max() / control.bbox_diagonal), "fallback": rem["fallback_reason"],
        "n_umbilics": len(rem["umbilics"] or []), "route": rem.get("route"), "n_patches": rem.get("n_patches"),
    }


def pattern_area_ratio(pattern, face_area: float) -> float:
    from checker_cad.pipeline.quality import pattern_area

    return pattern_area(pattern.vertices, [*pattern.black, *pattern.white]) / face_area


def compare(json_out: str | None = None, only: str | None = None) -> dict:
    """Principal vs uv-grid vs gmsh, same faces, same run: a markdown table on stdout.

    On a face with umbilics, ``principal`` (asked for explicitly) is the cone route: a
    principal cross field whose singularities become valence-3/5 vertices (``principal
    (cones)``), or where that fails the split route, one lattice per patch between cuts
    (``principal (split, k patches)``)."""
    import os

    rows = []
    print(f"load average at start: {os.getloadavg()[0]:.1f}")
    print("| face | method | quads | diag-principal angle median / p90 / max (deg) | remesh s | "
          "planar LM s (iter) | converged | interior planarity | all white faces planarity | "
          "max black corner error (deg) | max aspect | drift / bbox | coverage |")
    print("|---|---|---:|---|---:|---:|---|---:|---:|---:|---:|---:|---:|")
    for name, face, h in compare_faces():
        if only and only not in name:
            continue
        for method in ("principal", "uv-grid", "gmsh"):
            r = _one_run(face, method, h)
            r["face"] = name
            rows.append(r)
            if "error" in r:
                print(f"| {name} | {method} | - | {r['error']} | | | | | | | | | |")
                continue
            al = r["align"] or {}
            ang = "/".join(f"{al.get(k) or float('nan'):.2f}" for k in ("median_deg", "p90_deg", "max_deg"))
            meth = r["method"] if r["method"] == method else f"{method} -> {r['method']} ({r['n_umbilics']} umbilics)"
            if r.get("route") == "split":
                meth = f"principal (split, {r['n_patches']} patches)"
            elif r.get("route") == "cones":
                meth = "principal (cones)"
            print(f"| {name} | {meth} | {r['n_faces']} | {ang} | {r['remesh_s']:.2f} | "
                  f"{r['optimise_s']:.1f} ({r['iterations']}) | {'yes' if r['success'] else 'NO'} | "
                  f"{r['max_planarity_interior']:.1e} | {r['max_planarity_all']:.1e} | "
                  f"{r['max_angle_dev_deg']:.1e} | {r['aspect_max']:.2f} | {r['drift_rel']:.1e} | "
                  f"{100 * r['coverage']:.2f}% |", flush=True)
    print(f"load average at end: {os.getloadavg()[0]:.1f}")
    if json_out:
        with open(json_out, "w") as fh:
            json.dump(rows, fh, indent=1, default=str)
    return {"rows": rows}


if __name__ == "__main__":
    main()
