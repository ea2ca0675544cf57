"""``import checker_cad`` must stay free of CAD kernels and solvers (checked in a fresh process)."""

import json
import subprocess
import sys

HEAVY = ["build123d", "cadquery", "OCP", "gmsh", "ortools", "manifold3d", "trimesh"]


def _modules_after(stmt: str) -> set[str]:
    code = f"import sys, json\n{stmt}\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def test_import_checker_cad_is_light():
    mods = _modules_after("import checker_cad")
    roots = {m.split(".")[0] for m in mods}
    assert not roots & set(HEAVY), roots & set(HEAVY)


def test_core_subpackages_are_light():
    mods = _modules_after("import checker_cad.mesh, checker_cad.io, checker_cad.tiling.lattice")
    roots = {m.split(".")[0] for m in mods}
    assert not roots & set(HEAVY)
    assert "checker_cad.mesh.quadmesh" in mods


def test_cli_help_is_light():
    mods = _modules_after("import checker_cad.cli as c; c.build_parser()")
    roots = {m.split(".")[0] for m in mods}
    assert not roots & {"build123d", "cadquery", "OCP", "gmsh", "ortools"}
