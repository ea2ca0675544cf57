"""Every example under CQ-editor's own conversion, and with ocp_vscode but no viewer.

CQ-editor runs a script as module ``__cq_main__`` with its ``show_object`` injected into the
globals (``cq_editor.widgets.debugger.Debugger._inject_locals``), then turns every shown object
into an AIS object with ``cq_editor.cq_utils.make_AIS`` (which calls ``to_compound``). The
tests do exactly that, with CQ-editor's own functions, and check that every object converts
and that black and white panels get different colours.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tests.examples._cq_editor import check_shown, cq_editor_globals

ROOT = Path(__file__).resolve().parents[2]
TILING = sorted((ROOT / "examples").glob("tiling_*.py"))

pytest.importorskip("build123d")


def test_tokyo_example_executed_as_cq_editor_executes_a_script(tmp_path, monkeypatch):
    # the whole script, as module __cq_main__ with CQ-editor's globals: its own main block runs
    path = ROOT / "examples" / "tiling_tokyo.py"
    g, shown = cq_editor_globals()
    out = tmp_path / "out"
    monkeypatch.setenv("CHECKER_CAD_OUT", str(out))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.chdir(tmp_path)
    g["__file__"] = str(path)
    exec(compile(path.read_text(), str(path), "exec"), g, g)
    check_shown(shown)
    assert len(shown) == 2  # the ring's black and white faces
    assert (out / "tiling_tokyo" / "tiling.json").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("path", TILING, ids=[p.stem for p in TILING])
def test_tiling_example_shows_black_and_white_faces_in_cq_editor(path, tmp_path):
    # each tiling example's run() and its own show(), with CQ-editor's show_object and make_AIS;
    # the examples that solve one design after another get a shorter solver limit per design
    # (the shown faces are what is checked; the outline examples need their default limits)
    import runpy

    module = runpy.run_path(str(path), run_name="checker_cad_example")
    kwargs = {"time_limit": 10.0} if path.stem in ("tiling_fig14", "tiling_paralympic") else {}
    result = module["run"](tmp_path / "out", **kwargs)
    g, shown = cq_editor_globals()
    module["show"].__globals__["show_object"] = g["show_object"]
    module["show"](result, tmp_path / "out")
    check_shown(shown)


def test_show_without_viewer_says_where_the_files_are(capsys, tmp_path):
    # ocp_vscode installed, nothing listening: one short line, no traceback
    pytest.importorskip("ocp_vscode")
    from checker_cad.cad import show
    from checker_cad.cad.viewers import ocp_viewer_port
    from checker_cad.mesh import checkerboard_pattern
    from checker_cad.mesh.primitives import rhombic_grid

    if ocp_viewer_port() is not None:
        pytest.skip("an ocp_vscode viewer is listening on this machine")
    pattern = checkerboard_pattern(rhombic_grid(3, 3))
    assert show(pattern, out_dir=tmp_path) == "none"
    out, err = capsys.readouterr()
    assert out.strip() == f"no ocp_vscode viewer; files written to {tmp_path}"
    assert err == ""


def test_example_with_ocp_vscode_and_no_viewer_prints_no_traceback(tmp_path):
    pytest.importorskip("ocp_vscode")
    from checker_cad.cad.viewers import ocp_viewer_port

    if ocp_viewer_port() is not None:
        pytest.skip("an ocp_vscode viewer is listening on this machine")
    script = textwrap.dedent(f"""
        import runpy, sys
        mod = runpy.run_path({str(ROOT / 'examples' / 'tiling_tokyo.py')!r}, run_name="example")
        result = mod["run"]({str(tmp_path / 'tokyo')!r})
        mod["show"](result, {str(tmp_path / 'tokyo')!r})
    """)
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout
    assert "Unexpected error" not in proc.stdout
    lines = [ln for ln in proc.stdout.splitlines() if "viewer" in ln]
    assert lines == [f"no ocp_vscode viewer; files written to {tmp_path / 'tokyo'}"]
    assert "+" * 10 not in proc.stdout


def test_show_hands_cq_editor_cadquery_shapes_with_colours(tmp_path):
    # a plain show_object stand-in records what show() passes: cadquery shapes and options
    cq = pytest.importorskip("cadquery")
    from checker_cad.cad import show
    from checker_cad.mesh import checkerboard_pattern
    from checker_cad.mesh.primitives import rhombic_grid

    calls = []
    pattern = checkerboard_pattern(rhombic_grid(4, 3))
    assert show(pattern, name="grid", show_object=lambda o, name, options: calls.append(
        (o, name, options))) == "cq-editor"
    assert [c[1] for c in calls] == ["grid black", "grid white"]
    for obj, _, options in calls:
        assert isinstance(obj, cq.Shape)
        assert set(options) == {"color", "alpha"} and all(isinstance(c, int) for c in options["color"])
    assert len(calls[0][0].Faces()) == pattern.n_black
    assert calls[0][2]["color"] != calls[1][2]["color"]
