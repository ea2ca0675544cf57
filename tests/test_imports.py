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


#: what ``checker-cad --help`` must not load (the issue's list: each costs 0.1-2 s to import)
HELP_FORBIDDEN = {"build123d", "cadquery", "OCP", "gmsh", "ortools", "manifold3d", "trimesh",
                  "scipy", "matplotlib"}


def _help_modules(argv: list[str]) -> set[str]:
    stmt = ("from checker_cad.cli import main\n"
            "try:\n"
            f"    main({argv!r})\n"
            "except SystemExit:\n"
            "    pass")
    return {m.split(".")[0] for m in _modules_after(stmt)}


def test_cli_help_is_light():
    roots = _help_modules(["--help"])
    assert not roots & HELP_FORBIDDEN, roots & HELP_FORBIDDEN
    assert "checker_cad" in roots


def test_every_subcommand_help_is_light():
    from checker_cad.cli import COMMANDS

    for name in COMMANDS:
        roots = _help_modules([name, "--help"])
        assert not roots & HELP_FORBIDDEN, (name, roots & HELP_FORBIDDEN)
