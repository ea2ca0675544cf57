"""Run one gmsh surface-meshing attempt in its own process.

Usage (internal)::

    python -m checker_cad.adapters._gmsh_worker IN.brep OUT.npz --algorithm 6 --size 0.1
        [--transfinite] [--subdivide] [--threads 1]

Reads the BREP, meshes its surfaces (2D) and writes ``OUT.npz`` with

* ``nodes`` (n, 3) float64 and ``tags`` (n,) int64: every node of the surface mesh;
* ``quads`` (q, 4) int64 and ``tris`` (t, 3) int64: node *tags* of the 2D elements;
* ``quad_entity`` (q,) int64 / ``tri_entity`` (t,) int64: the gmsh surface of each element.

It is a separate process because some gmsh algorithms segfault on some shapes
(``Mesh.Algorithm=8`` with recombination on spheres and tori, with gmsh 4.15): a crash
then only ends this worker, and the caller falls back to the next algorithm.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def _mesh(args: argparse.Namespace) -> None:
    import gmsh

    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", args.threads)
        gmsh.option.setNumber("Mesh.MaxNumThreads2D", args.threads)
        gmsh.option.setNumber("Mesh.RandomSeed", 1)  # repeatable meshes
        gmsh.model.add("checker_cad")
        gmsh.model.occ.importShapes(args.input, highestDimOnly=False)
        gmsh.model.occ.synchronize()
        size = float(args.size)
        gmsh.option.setNumber("Mesh.MeshSizeMin", 0.9 * size)
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 1)
        gmsh.option.setNumber("Mesh.Algorithm", int(args.algorithm))
        gmsh.option.setNumber("Mesh.RecombineAll", 1)
        gmsh.option.setNumber("Mesh.RecombinationAlgorithm", 1)  # blossom
        if args.subdivide:
            gmsh.option.setNumber("Mesh.SubdivisionAlgorithm", 1)  # split into all quads
        if args.transfinite:
            _transfinite(gmsh, size)
        gmsh.model.mesh.generate(2)
        gmsh.model.mesh.removeDuplicateNodes()
        tags, coords, _ = gmsh.model.mesh.getNodes(dim=-1, tag=-1, includeBoundary=True)
        quads, tris, q_ent, t_ent = [], [], [], []
        for dim, ent in gmsh.model.getEntities(2):
            etypes, _, enodes = gmsh.model.mesh.getElements(dim, ent)
            for et, nodes in zip(etypes, enodes):
                if et == 3:  # 4-node quadrangle
                    q = np.asarray(nodes, dtype=np.int64).reshape(-1, 4)
                    quads.append(q)
                    q_ent.append(np.full(len(q), ent, dtype=np.int64))
                elif et == 2:  # 3-node triangle
                    t = np.asarray(nodes, dtype=np.int64).reshape(-1, 3)
                    tris.append(t)
                    t_ent.append(np.full(len(t), ent, dtype=np.int64))
        cat = lambda a, k: np.concatenate(a) if a else np.zeros((0, k), dtype=np.int64)  # noqa: E731
        np.savez(
            args.output,
            nodes=np.asarray(coords, dtype=np.float64).reshape(-1, 3),
            tags=np.asarray(tags, dtype=np.int64),
            quads=cat(quads, 4),
            tris=cat(tris, 3),
            quad_entity=np.concatenate(q_ent) if q_ent else np.zeros(0, dtype=np.int64),
            tri_entity=np.concatenate(t_ent) if t_ent else np.zeros(0, dtype=np.int64),
        )
    finally:
        gmsh.finalize()


def _chains(gmsh: object) -> dict[int, list[int]] | None:
    """The transfinite chains of a model of 4-sided surfaces: curves joined through the
    opposite sides of every surface (they must all get the same node count), keyed by a
    representative curve tag; None when a surface has not exactly 4 boundary curves."""
    parent: dict[int, int] = {}

    def find(a: int) -> int:
        while parent.setdefault(a, a) != a:
            parent[a] = parent[parent[a]]  # path halving
            a = parent[a]
        return a

    for _, s in gmsh.model.getEntities(2):
        cs = sorted({abs(t) for _, t in gmsh.model.getBoundary([(2, s)], oriented=False)})
        if len(cs) != 4:
            return None
        ends = {c: {abs(t) for _, t in gmsh.model.getBoundary([(1, c)], oriented=False)}
                for c in cs}
        # opposite sides share no corner point
        pairs = [(a, b) for i, a in enumerate(cs) for b in cs[i + 1:] if not ends[a] & ends[b]]
        if len(pairs) != 2:
            return None
        for a, b in pairs:
            parent[find(a)] = find(b)
    out: dict[int, list[int]] = {}
    for c in list(parent):
        out.setdefault(find(c), []).append(c)
    return out


#: element size factor of gmsh's ``setTransfiniteAutomatic`` fallback (the explicit chain
#: counts take the size as it is)
AUTOMATIC_SIZE_FACTOR = 1.2


def _transfinite(gmsh: object, size: float) -> None:
    """Structured grids on every 4-sided surface, each chain of opposite curves divided into
    ``round(mean length / size)`` segments (at least 1).

    gmsh's ``setTransfiniteAutomatic`` gave the 45 faces of a split B-spline shell (issue 15,
    ``shell45``) 45 x 29 cells on a square-ish surface (cells 22 x 34, diagonals' max |cos|
    0.77): no mesh of that grid has orthogonal diagonals with its boundary on the boundary
    curves (a discrete conformal modulus of 1.55 on a surface of about 1), and the optimiser
    stalled at its input. The mean length of each chain keeps the cells near square. Falls
    back to ``setTransfiniteAutomatic`` when a surface is not bounded by 4 distinct curves."""
    chains = _chains(gmsh)
    if not chains:
        # gmsh's own counts come out finer than the size: a coarser target lands near it
        gmsh.option.setNumber("Mesh.MeshSizeMin", 0.9 * AUTOMATIC_SIZE_FACTOR * size)
        gmsh.option.setNumber("Mesh.MeshSizeMax", AUTOMATIC_SIZE_FACTOR * size)
        gmsh.model.mesh.setTransfiniteAutomatic(recombine=True)
        return
    for curves in chains.values():
        mean = sum(gmsh.model.occ.getMass(1, c) for c in curves) / len(curves)
        n = max(1, int(round(mean / size)))
        for c in curves:
            gmsh.model.mesh.setTransfiniteCurve(c, n + 1)
    for _, s in gmsh.model.getEntities(2):
        gmsh.model.mesh.setTransfiniteSurface(s)
        gmsh.model.mesh.setRecombine(2, s)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="checker_cad.adapters._gmsh_worker")
    parser.add_argument("input")
    parser.add_argument("output")
    parser.add_argument("--algorithm", type=int, required=True)
    parser.add_argument("--size", type=float, required=True)
    parser.add_argument("--transfinite", action="store_true")
    parser.add_argument("--subdivide", action="store_true")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args(argv)
    try:
        _mesh(args)
    except Exception as err:  # reported to the parent through stderr and the exit code
        print(f"gmsh worker: {type(err).__name__}: {err}", file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
