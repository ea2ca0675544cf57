"""The cad package: every public name resolves, and importing it stays light."""

import subprocess
import sys

import pytest


def test_import_is_light():
    code = (
        "import sys, checker_cad.cad\n"
        "print([m for m in ('build123d', 'cadquery', 'OCP', 'gmsh') if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_every_public_name_resolves():
    pytest.importorskip("build123d")
    pytest.importorskip("cadquery")
    import checker_cad.cad as cad

    missing = [n for n in cad.__all__ if getattr(cad, n, None) is None]
    assert not missing
    assert cad.register_cadquery_plugin.__module__ == "checker_cad.cad.cadquery_plugin"
    with pytest.raises(AttributeError):
        cad.no_such_name  # noqa: B018
