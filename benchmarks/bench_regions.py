"""Per-region cost on a many-face model (issue 15's 306-face assembly): remesh + optimise +
pattern of single plane, cylinder and disc faces, as ``pipeline.regions`` runs them.

    PYTHONPATH=<checkout> OMP_NUM_THREADS=1 python benchmarks/bench_regions.py [--n 20]

Builds the assembly of ``benchmarks/cad_corpus.py`` (57 solids, 306 faces), writes and reads
it as STEP, and times the first ``--n`` faces of each kind at the edge lengths the region plan
gives them (box faces 30, cylinders and caps 25). Prints one JSON line per kind: seconds per
region, quads (and area / L^2), optimiser iterations, regions converged. Run it with the base commit's and the
branch's checkout on ``PYTHONPATH`` one after the other, and note the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main(argv: list[str] | None = None) -> None:
    import cad_corpus

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20)
    args = parser.parse_args(argv)
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.TopoDS import TopoDS

    from checker_cad.adapters.inputs import load_input
    from checker_cad.adapters.regions import face_graph
    from checker_cad.pipeline.pattern import make_pattern
    from checker_cad.pipeline.single import remesh_and_optimise

    with tempfile.TemporaryDirectory() as tmp:
        path, _, _ = cad_corpus.write_shape("assembly57", Path(tmp))
        graph = face_graph(load_input(str(path)))
    kinds: dict[str, list[int]] = {"plane": [], "cylinder": [], "disc": []}
    for i, f in enumerate(graph.faces):
        t = str(BRepAdaptor_Surface(TopoDS.Face_s(f)).GetType())
        kind = "cylinder" if "Cylinder" in t else "disc" if graph.area[i] < 2000 else "plane"
        kinds[kind].append(i)
    remesh_and_optimise(graph.faces[0], edge_length=30.0, max_faces=None, max_iter=200)  # warm
    for kind, idx in kinds.items():
        h = 30.0 if kind == "plane" else 25.0
        rows = []
        t0 = time.perf_counter()
        for i in idx[: args.n]:
            c, o = remesh_and_optimise(graph.faces[i], edge_length=h, max_faces=None, max_iter=200)
            make_pattern(o.mesh, lam=0.5, projector=c.projector, boundary="vertex")
            rows.append((c.mesh.n_faces, o.iterations, bool(o.result.success)))
        s = (time.perf_counter() - t0) / max(len(rows), 1)
        print(json.dumps({"kind": kind, "regions": len(rows), "s_per_region": round(s, 4),
                          "quads": sum(r[0] for r in rows),
                          "area_over_L2": round(float(graph.area[idx[: args.n]].sum()) / h ** 2, 1),
                          "iterations": sum(r[1] for r in rows),
                          "converged": sum(r[2] for r in rows), "load": os.getloadavg()[0]}))


if __name__ == "__main__":
    main()
