"""Issue 15 corpus: self-built CAD files of the classes real public files fail on, run through
``checker-cad panelize`` (plain and ``--planar``) as a new user would.

    python benchmarks/cad_corpus.py [--only NAME] [--planar-only | --plain-only]
        [--time-limit S] [--max-iter N] [--timeout S] [--keep DIR] [--json OUT]

Builds every shape of :data:`SHAPES` with build123d / OCP / trimesh, writes it to STEP, IGES
or STL in a temporary folder (``--keep DIR``: there instead), picks the edge length giving
about 1,000 quads (``sqrt(area / 1000)``) and runs the CLI in a subprocess. Each run is checked
with independent code: the exit code (2 only for bad input), a traceback on stderr, the files
``report.json`` claims against the folder, and the solids of ``kit.step`` re-read with OCP
(count against the manifest, every volume > 0). Prints a markdown table.

Nothing of checker_cad is imported here but the CLI (through a subprocess).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------- the shapes
def _grid_surface(n: int, size: float, amp: float, seed: int, flat_rim: bool,
                  noise: float = 1.0) -> Any:
    """A B-spline through an ``n x n`` grid of heights: a smooth swell of ``2 amp`` plus
    ``noise x amp`` random bumps; ``flat_rim``: the boundary rows at height 0 (straight
    boundary curves: collinear boundary corners). Too much noise on few points makes the fit
    overshoot into cliffs at the rim (slopes of 85 deg), which no terrain file has."""
    import build123d as bd

    rng = np.random.default_rng(seed)
    z = noise * amp * rng.standard_normal((n, n))
    x = np.linspace(0, 1, n)
    z += amp * 2 * np.sin(np.pi * x)[:, None] * np.sin(2 * np.pi * x)[None, :]
    if flat_rim:
        z[0], z[-1], z[:, 0], z[:, -1] = 0, 0, 0, 0
    pts = [[bd.Vector(size * i / (n - 1), size * j / (n - 1), float(z[i, j])) for j in range(n)]
           for i in range(n)]
    return bd.Face.make_surface_from_array_of_points(pts)


def terrain() -> Any:
    """One untrimmed B-spline terrain, 2 x 2 km in mm with straight flat rims."""
    return _grid_surface(12, 2000.0, 40.0, 1, True)


def _bezier_terrain(size: float, amp: float, seed: int) -> Any:
    """A smooth B-spline (Bezier, 6 x 6 poles) terrain ``size`` across: no overshoot."""
    import build123d as bd

    rng = np.random.default_rng(seed)
    z = amp * rng.uniform(-1, 1, (6, 6))
    return bd.Face.make_bezier_surface(
        [[bd.Vector(size * i / 5, size * j / 5, float(z[i, j])) for j in range(6)]
         for i in range(6)])


def terrain_m() -> Any:
    """A smooth terrain 2 x 2 m, built in mm and written to IGES in metres."""
    return _bezier_terrain(2000.0, 300.0, 2)


def offset_terrain() -> Any:
    """An offset (by 50) of a smooth terrain: an offset B-spline surface."""
    import build123d as bd
    from OCP.BRepOffsetAPI import BRepOffsetAPI_MakeOffsetShape

    off = BRepOffsetAPI_MakeOffsetShape()
    off.PerformBySimple(_bezier_terrain(1500.0, 200.0, 3).wrapped, 50.0)
    return bd.Shape.cast(off.Shape())


def torus() -> Any:
    """A closed torus (R 300, r 100) converted to one B-spline face."""
    import build123d as bd
    from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert

    return bd.Solid(BRepBuilderAPI_NurbsConvert(bd.Torus(300, 100).wrapped, True).Shape())


def bottle() -> Any:
    """The classic OCC bottle: a filleted extruded profile, a neck, a hollow (``offset``)."""
    import build123d as bd

    w, t, h = 50.0, 30.0, 70.0
    with bd.BuildPart() as part:
        with bd.BuildSketch():
            with bd.BuildLine():
                a = bd.Line((-w / 2, 0), (-w / 2, t / 4))
                b = bd.ThreePointArc((-w / 2, t / 4), (0, t / 2), (w / 2, t / 4))
                c = bd.Line((w / 2, t / 4), (w / 2, 0))
                bd.mirror(about=bd.Plane.XZ)
            bd.make_face()
        bd.extrude(amount=h)
        bd.fillet(part.edges(), radius=t / 12)
        with bd.Locations((0, 0, h)):
            bd.Cylinder(t / 4, h / 10, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN))
        top = part.faces().sort_by(bd.Axis.Z)[-1]
        bd.offset(amount=-t / 50, openings=top)
    del a, b, c
    return part.part


def bracket() -> Any:
    """An L bracket with filleted inner corner, four holes and chamfered outer edges."""
    import build123d as bd

    with bd.BuildPart() as part:
        bd.Box(120, 80, 10, align=(bd.Align.MIN,) * 3)
        bd.Box(10, 80, 90, align=(bd.Align.MIN,) * 3)
        inner = part.edges().filter_by(bd.Axis.Y).group_by(bd.Axis.X)[1].sort_by(bd.Axis.Z)[0]
        bd.fillet(inner, radius=8)
        with bd.Locations((85, 20, 10), (85, 60, 10)):
            bd.Hole(6)
        with bd.Locations(bd.Plane.YZ.offset(10)):
            with bd.Locations((20, 55), (60, 55)):
                bd.Hole(6)
        bd.chamfer(part.edges().group_by(bd.Axis.X)[-1], length=2)
    return part.part


def hull() -> Any:
    """An open lofted B-spline hull: six spline sections, one face."""
    import build123d as bd

    wires = []
    for k, x in enumerate(np.linspace(0, 3000, 6)):
        s = math.sin(math.pi * (0.15 + 0.7 * k / 5))
        pts = [bd.Vector(x, y * s, z) for y, z in
               [(-400, 300), (-380, 0), (-250, -220), (0, -300), (250, -220), (380, 0), (400, 300)]]
        wires.append(bd.Wire([bd.Edge.make_spline(pts)]))
    from OCP.BRepOffsetAPI import BRepOffsetAPI_ThruSections

    loft = BRepOffsetAPI_ThruSections(False, False)
    for w in wires:
        loft.AddWire(w.wrapped)
    loft.Build()
    return bd.Shape.cast(loft.Shape())


def assembly() -> Any:
    """An assembly of 57 solids (45 boxes, 12 cylinders; 306 faces) as one compound."""
    import build123d as bd

    solids = []
    for k in range(45):
        i, j = divmod(k, 9)
        solids.append(bd.Box(80, 60, 40 + 5 * (k % 4)).moved(bd.Location((i * 120, j * 100, 0))))
    for k in range(12):
        solids.append(bd.Cylinder(25, 80).moved(bd.Location((700 + (k % 3) * 80, (k // 3) * 100, 0))))
    return bd.Compound(children=solids)


def vase() -> Any:
    """A revolved spline vase with a flat bottom (open at the top)."""
    import build123d as bd

    prof = bd.Edge.make_spline([bd.Vector(r, 0, z) for r, z in
                                [(60, 0), (110, 80), (90, 200), (50, 300), (70, 380)]])
    bottom = bd.Edge.make_line(bd.Vector(0, 0, 0), bd.Vector(60, 0, 0))
    faces = [bd.Face.revolve(e, 360, bd.Axis.Z) for e in (prof, bottom)]
    return bd.Shell(faces)


def split_shell(nu: int = 9, nv: int = 5) -> Any:
    """One smooth B-spline surface cut into ``nu * nv`` faces (45 by default), sewn."""
    import build123d as bd
    from OCP.BRep import BRep_Tool
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace, BRepBuilderAPI_Sewing

    base = _grid_surface(7, 1000.0, 30.0, 4, False)
    surf = BRep_Tool.Surface_s(base.wrapped)
    u0, u1, v0, v1 = surf.Bounds()
    sew = BRepBuilderAPI_Sewing(1e-6)
    for i in range(nu):
        for j in range(nv):
            sew.Add(BRepBuilderAPI_MakeFace(surf, u0 + (u1 - u0) * i / nu,
                                            u0 + (u1 - u0) * (i + 1) / nu,
                                            v0 + (v1 - v0) * j / nv,
                                            v0 + (v1 - v0) * (j + 1) / nv, 1e-7).Face())
    sew.Perform()
    return bd.Shape.cast(sew.SewedShape())


def stepped_block() -> Any:
    """A block with a pocket, a narrow step and chamfered top edges (an 18-ish-face solid)."""
    import build123d as bd

    with bd.BuildPart() as part:
        bd.Box(300, 200, 80)
        with bd.Locations((0, 0, 40)):
            bd.Box(120, 80, 30, mode=bd.Mode.SUBTRACT)
        with bd.Locations((0, 97, 40)):
            bd.Box(300, 6, 12, mode=bd.Mode.SUBTRACT)
        bd.chamfer(part.edges().group_by(bd.Axis.Z)[-1].filter_by(bd.Axis.X)
                   .sort_by(bd.Axis.Y)[0], length=4)
    return part.part


def channel() -> Any:
    """An open 7-face channel: narrow flanges, walls, fillets and a base, extruded."""
    import build123d as bd

    with bd.BuildLine() as line:
        bd.Polyline((-110, 80), (-100, 80), (-100, 15))
        bd.RadiusArc((-100, 15), (-85, 0), 15)
        bd.Line((-85, 0), (85, 0))
        bd.RadiusArc((85, 0), (100, 15), 15)
        bd.Polyline((100, 15), (100, 80), (110, 80))
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Sewing

    sew = BRepBuilderAPI_Sewing(1e-4)
    for edge in line.line.edges():
        sew.Add(bd.Face.extrude(edge, (0, 0, 400)).wrapped)
    sew.Perform()
    return bd.Shape.cast(sew.SewedShape())


def plate71() -> Any:
    """A plate with 16 chamfered holes, filleted corners and a rib (about 70 faces)."""
    import build123d as bd

    with bd.BuildPart() as part:
        bd.Box(400, 300, 20)
        bd.fillet(part.edges().filter_by(bd.Axis.Z), radius=20)
        with bd.GridLocations(80, 60, 4, 4):
            bd.Hole(8)
        bd.chamfer(part.edges().filter_by(bd.GeomType.CIRCLE).group_by(bd.Axis.Z)[-1], length=1.5)
        with bd.Locations((0, 0, 10)):
            bd.Box(360, 12, 30, align=(bd.Align.CENTER, bd.Align.CENTER, bd.Align.MIN))
    return part.part


def noisy_sphere() -> Any:
    """A trimesh icosphere (r 500) with 0.5 % radial noise."""
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=4, radius=500.0)
    rng = np.random.default_rng(5)
    m.vertices *= (1 + 0.005 * rng.standard_normal(len(m.vertices)))[:, None]
    return m


def capsule_mesh() -> Any:
    """A trimesh capsule (open-ended: its top cap cut off) with a little noise."""
    import trimesh

    m = trimesh.creation.capsule(height=600.0, radius=200.0, count=[48, 48])
    m.vertices += np.random.default_rng(6).normal(scale=0.5, size=m.vertices.shape)
    keep = m.triangles_center[:, 2] < 400.0
    m.update_faces(keep)
    m.remove_unreferenced_vertices()
    return m


def torus_mesh() -> Any:
    """A trimesh torus (closed triangle mesh)."""
    import trimesh

    return trimesh.creation.torus(major_radius=300.0, minor_radius=100.0,
                                  major_sections=64, minor_sections=32)


#: name -> (builder, file suffix, length unit of the file)
SHAPES: dict[str, tuple[Callable[[], Any], str, str]] = {
    "terrain": (terrain, ".step", "mm"),
    "terrain_m": (terrain_m, ".igs", "m"),
    "offset_terrain": (offset_terrain, ".step", "mm"),
    "torus": (torus, ".step", "mm"),
    "hull": (hull, ".igs", "mm"),
    "vase": (vase, ".step", "mm"),
    "shell45": (split_shell, ".step", "mm"),
    "channel7": (channel, ".step", "mm"),
    "stepped_block": (stepped_block, ".step", "mm"),
    "plate71": (plate71, ".step", "mm"),
    "bracket": (bracket, ".step", "mm"),
    "bottle": (bottle, ".step", "mm"),
    "assembly57": (assembly, ".step", "mm"),
    "sphere_stl": (noisy_sphere, ".stl", "mm"),
    "capsule_stl": (capsule_mesh, ".stl", "mm"),
    "torus_stl": (torus_mesh, ".stl", "mm"),
}


def write_shape(name: str, folder: Path) -> tuple[Path, float, int]:
    """Build shape ``name`` and write it into ``folder``: (path, area, number of faces)."""
    make, suffix, unit = SHAPES[name]
    shape = make()
    path = folder / f"{name}{suffix}"
    if suffix == ".stl":
        shape.export(str(path))
        return path, float(shape.area), int(len(shape.faces))
    if suffix == ".step":
        import build123d as bd

        bd.export_step(shape, str(path))
    else:
        from OCP.IGESControl import IGESControl_Controller, IGESControl_Writer

        IGESControl_Controller.Init_s()
        # the shape is built in mm; a metre file holds its numbers / 1000 (read back in mm)
        writer = IGESControl_Writer("MM" if unit == "mm" else "M", 0)
        writer.AddShape(shape.wrapped)
        writer.ComputeModel()
        assert writer.Write(str(path)), path
    return path, float(shape.area), int(len(shape.faces()))


# -------------------------------------------------------------------------- the checks
def step_volumes(path: Path) -> list[float]:
    """Volume of every solid of a STEP file, re-read with OCP."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    reader = STEPControl_Reader()
    if reader.ReadFile(str(path)) != IFSelect_RetDone:
        return []
    reader.TransferRoots()
    ex = TopExp_Explorer(reader.OneShape(), TopAbs_SOLID)
    out = []
    while ex.More():
        props = GProp_GProps()
        BRepGProp.VolumeProperties_s(ex.Current(), props)
        out.append(props.Mass())
        ex.Next()
    return out


def check_run(out: Path, proc: subprocess.CompletedProcess) -> dict[str, Any]:
    """The figures and the defects of one finished run."""
    row: dict[str, Any] = {"exit": proc.returncode, "defects": []}
    if "Traceback" in proc.stderr:
        row["defects"].append("traceback")
    if proc.returncode == 2:
        row["defects"].append("exit 2 on good input")
    rep_path = out / "report.json"
    if not rep_path.is_file():
        row["defects"].append("no report.json")
        row["error"] = proc.stderr.strip().splitlines()[-1:] if proc.stderr.strip() else []
        return row
    rep = json.loads(rep_path.read_text())
    row["status"] = rep.get("status")
    row["quads"] = (rep.get("meshing") or {}).get("n_faces")
    row["message"] = str(rep.get("message", ""))[:160]
    row["skipped"] = len(rep.get("skipped_regions") or [])
    claimed = set(rep.get("files") or [])
    missing = sorted(f for f in claimed if not (out / f).exists())
    if missing:
        row["defects"].append(f"claims missing files {missing}")
    if (out / "kit.step").is_file():
        vols = step_volumes(out / "kit.step")
        row["solids"] = len(vols)
        neg = sum(v <= 0 for v in vols)
        if neg:
            row["defects"].append(f"{neg} STEP solids with volume <= 0")
        man = out / "manifest.json"
        if man.is_file():
            n = json.loads(man.read_text()).get("n_panels")
            if n != len(vols):
                row["defects"].append(f"manifest {n} panels, STEP {len(vols)} solids")
    if proc.returncode == 1 and rep.get("success") is True:
        row["defects"].append("exit 1 but success")
    return row


def run_one(path: Path, area: float, out: Path, planar: bool, args: argparse.Namespace,
            scale: float = 1.0) -> dict[str, Any]:
    """``checker-cad panelize`` on ``path`` at about 1,000 quads."""
    h = math.sqrt(area / 1000.0)
    cmd = [sys.executable, "-m", "checker_cad.cli", "panelize", str(path), "--out", str(out),
           "--edge-length", f"{h:.4g}", "--no-progress"]
    if args.max_iter:
        cmd += ["--max-iter", str(args.max_iter)]
    if args.time_limit:
        cmd += ["--time-limit", str(args.time_limit)]
    if planar:
        cmd.append("--planar")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=str(ROOT),
                              timeout=args.timeout)
    except subprocess.TimeoutExpired:
        return {"exit": None, "defects": [f"no answer in {args.timeout} s"],
                "seconds": time.perf_counter() - t0, "edge_length": h}
    row = check_run(out, proc)
    row["seconds"] = time.perf_counter() - t0
    row["edge_length"] = h
    row["expected"] = area / h ** 2
    return row


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default=None, help="comma-separated shape names")
    parser.add_argument("--planar-only", action="store_true")
    parser.add_argument("--plain-only", action="store_true")
    parser.add_argument("--time-limit", type=float, default=None)
    parser.add_argument("--max-iter", type=int, default=None)
    parser.add_argument("--timeout", type=float, default=900.0)
    parser.add_argument("--keep", default=None, help="write the files and runs here")
    parser.add_argument("--json", default=None)
    parser.add_argument("--build-only", action="store_true")
    args = parser.parse_args(argv)
    names = args.only.split(",") if args.only else list(SHAPES)
    modes = [False, True]
    if args.planar_only:
        modes = [True]
    if args.plain_only:
        modes = [False]
    rows = []
    with tempfile.TemporaryDirectory(prefix="cad_corpus_") as tmp:
        folder = Path(args.keep) if args.keep else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for name in names:
            path, area, n_faces = write_shape(name, folder)
            if args.build_only:
                print(f"{name}: {path.name}, {n_faces} faces, area {area:.4g}", flush=True)
                continue
            for planar in modes:
                tag = "planar" if planar else "plain"
                row = run_one(path, area, folder / f"{name}_{tag}", planar, args)
                row.update(name=name, mode=tag, faces=n_faces, file=path.name)
                rows.append(row)
                print(json.dumps(row), flush=True)
    if rows:
        print("| file | faces | mode | L | exit | quads (expected) | s | defects / message |")
        print("|---|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['file']} | {r['faces']} | {r['mode']} | {r['edge_length']:.3g} | "
                  f"{r['exit']} | {r.get('quads')} ({r.get('expected', 0):.0f}) | "
                  f"{r['seconds']:.0f} | {'; '.join(r['defects']) or r.get('message', '')[:70]} |")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return rows


if __name__ == "__main__":
    main()
