"""CAD-layer benchmark: a 5k-quad freeform facade, remesh + optimise (E_orth + E_plan) + pattern.

    python benchmarks/bench_cad.py [--n-faces 5000] [--depth 900] [--no-planar] [--tolerance 1e-3] [--json OUT]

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
    args = parser.parse_args(argv)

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


if __name__ == "__main__":
    main()
