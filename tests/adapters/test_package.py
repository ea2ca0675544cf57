"""The adapters package: every public name resolves, and importing it stays light."""

import subprocess
import sys


def test_every_public_name_resolves():
    import checker_cad.adapters as adapters

    missing = [n for n in adapters.__all__ if getattr(adapters, n, None) is None]
    assert not missing


def test_import_is_light_and_top_level_checkerboard_is_lazy():
    code = (
        "import sys, checker_cad, checker_cad.adapters\n"
        "heavy = [m for m in ('build123d', 'cadquery', 'OCP', 'gmsh') if m in sys.modules]\n"
        "f = checker_cad.checkerboard\n"
        "print(heavy, f.__module__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    # checkerboard() is defined in checker_cad.pipeline.one_call (re-exported by checker_cad.pipeline)
    assert out.stdout.strip() == "[] checker_cad.pipeline.one_call"
