"""One kit per run, all or nothing: interruptions (exceptions at several points inside the
writers, a real SIGKILL of a subprocess), the lock, the clean-up of dead runs, a full disk and
bad input all leave the output folder holding one complete, self-consistent kit."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("OCP")
pytest.importorskip("trimesh")

from checker_cad.errors import ExportError, OutputLockedError, ParameterError  # noqa: E402
from checker_cad.fabrication import kit_exporters, write_kit  # noqa: E402
from checker_cad.io import runfolder  # noqa: E402
from tests.fabrication._kit_helpers import (  # noqa: E402
    folder_bytes,
    manifest,
    self_consistent,
    small_pattern,
)

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def small():
    return small_pattern(3, 2)


@pytest.fixture
def first_kit(tmp_path, small):
    """``tmp_path/out`` holding a complete kit (thickness 4) and a foreign file."""
    pattern, normals, metrics, _ = small
    out = tmp_path / "out"
    write_kit(out, pattern, normals, 4.0, metrics)
    (out / "notes.txt").write_text("mine")
    return out, folder_bytes(out), self_consistent(out)


def leftovers(out: Path) -> list[str]:
    """Staging / half-swapped folders, locks and temporary files of runs into ``out``."""
    beside = [p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.")]
    inside = [p.name for p in out.iterdir() if runfolder.TEMP_FILE.match(p.name)] if out.is_dir() else []
    return beside + inside


def _half_stl(self, path, ctx):
    path.write_bytes(b"solid half")
    raise RuntimeError("writer died in kit.stl")


def _manifest_interrupt(self, path, ctx):
    raise KeyboardInterrupt


def _exchange_fails(a, b):
    raise OSError(errno.EIO, "I/O error")


@pytest.mark.parametrize("where", ["stl", "manifest", "swap"])
def test_an_exception_inside_the_writer_leaves_the_previous_kit(first_kit, small, monkeypatch, where):
    out, before, rid = first_kit
    pattern, normals, metrics, _ = small
    if where == "stl":
        monkeypatch.setattr(kit_exporters.StlExporter, "write", _half_stl)
    elif where == "manifest":
        monkeypatch.setattr(kit_exporters.ManifestExporter, "write", _manifest_interrupt)
    else:
        monkeypatch.setattr(runfolder, "_exchange", _exchange_fails)
    with pytest.raises((RuntimeError, KeyboardInterrupt, OSError)):
        write_kit(out, pattern, normals, 5.0, metrics)
    assert folder_bytes(out) == before  # byte for byte the previous kit (and the foreign file)
    assert self_consistent(out) == rid
    assert leftovers(out) == []


def test_a_failed_second_rename_puts_the_previous_kit_back(first_kit, small, monkeypatch):
    # without renameat2: OUT -> .OUT.old, staging -> OUT; the second rename fails
    out, before, rid = first_kit
    pattern, normals, metrics, _ = small
    monkeypatch.setattr(runfolder, "_exchange", lambda a, b: False)
    real = os.rename
    calls = []

    def rename(a, b):
        calls.append((Path(a).name, Path(b).name))
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(a, b)

    monkeypatch.setattr(runfolder.os, "rename", rename)
    with pytest.raises(OSError, match="No space"):
        write_kit(out, pattern, normals, 5.0, metrics)
    assert folder_bytes(out) == before and leftovers(out) == []
    monkeypatch.setattr(runfolder.os, "rename", real)
    kit = write_kit(out, pattern, normals, 5.0, metrics)  # the fallback swap itself works
    assert self_consistent(out) == kit.manifest["run_id"] != rid
    assert (out / "notes.txt").read_text() == "mine"


def test_a_full_disk_fails_cleanly(first_kit, small, monkeypatch):
    out, before, _ = first_kit
    pattern, normals, metrics, _ = small

    def full(path, panels, **kw):
        with open(path, "wb") as fh:
            fh.write(b"PK\x03\x04 partial")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("checker_cad.fabrication.threemf.write_3mf", full)
    with pytest.raises(OSError, match="No space left"):
        write_kit(out, pattern, normals, 5.0, metrics)
    assert folder_bytes(out) == before and leftovers(out) == []


# ---------------------------------------------------------------------------- SIGKILL
CHILD = textwrap.dedent('''
    import os, sys, time
    sys.path.insert(0, {root!r})
    from checker_cad.fabrication import kit_exporters, write_kit
    from checker_cad.io import runfolder
    from tests.fabrication._kit_helpers import small_pattern

    out, point = sys.argv[1], sys.argv[2]

    def hang():
        print("READY", flush=True)
        time.sleep(600)

    if point == "stl":
        def write(self, path, ctx):
            path.write_bytes(b"solid half")
            hang()
        kit_exporters.StlExporter.write = write
    elif point == "step-tmp":  # inside the STEP write: its hidden temporary file exists
        import checker_cad.fabrication.step_writer as step_writer
        real = step_writer._block
        def stop(*args):
            out = real(*args)
            hang()
            return out
        step_writer._block = stop
    elif point == "manifest":
        kit_exporters.ManifestExporter.write = lambda self, path, ctx: hang()
    elif point == "after-swap":  # the new kit is in, the previous one not yet removed
        real_exchange = runfolder._exchange
        def exchange(a, b):
            ok = real_exchange(a, b)
            hang()
            return ok
        runfolder._exchange = exchange
    pattern, normals, metrics, _ = small_pattern(3, 2)
    write_kit(out, pattern, normals, 6.0, metrics)
''')


@pytest.mark.parametrize("point", ["stl", "step-tmp", "manifest", "after-swap"])
def test_sigkill_mid_write_leaves_one_complete_kit(first_kit, small, tmp_path, point):
    out, before, rid = first_kit
    script = tmp_path / "child.py"
    script.write_text(CHILD.format(root=str(ROOT)))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    child = subprocess.Popen([sys.executable, str(script), str(out), point], env=env,
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "READY"
        os.kill(child.pid, signal.SIGKILL)
    finally:
        child.wait(timeout=120)
    assert child.returncode == -signal.SIGKILL
    assert runfolder.lock_path(out).exists()  # the dead run's lock is left behind
    got = self_consistent(out)
    if point == "after-swap":
        assert got != rid and manifest(out)["thickness"] == 6.0  # the new complete kit
    else:
        assert got == rid and folder_bytes(out) == before  # the previous one, untouched
    assert (out / "notes.txt").read_text() == "mine"
    # the next run removes the stale lock and every leftover of the dead run
    stray = out / ".kit.abcd1234.tmp.step"
    stray.write_text("a dead run's temporary STEP file")
    pattern, normals, metrics, _ = small
    kit = write_kit(out, pattern, normals, 7.0, metrics)
    assert leftovers(out) == []
    assert self_consistent(out) == kit.manifest["run_id"]
    assert (out / "notes.txt").read_text() == "mine"


# ---------------------------------------------------------------------------- lock
def test_a_live_lock_refuses_a_second_run(first_kit, small):
    out, before, _ = first_kit
    pattern, normals, metrics, _ = small
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    try:
        runfolder.lock_path(out).write_text(f"{holder.pid}\n")
        with pytest.raises(OutputLockedError, match=f"pid {holder.pid}") as err:
            write_kit(out, pattern, normals, 5.0, metrics)
        assert err.value.pid == holder.pid
        assert folder_bytes(out) == before
    finally:
        holder.kill()
        holder.wait()
    # the holder is dead now: its lock is stale and removed
    write_kit(out, pattern, normals, 5.0, metrics)
    assert manifest(out)["thickness"] == 5.0 and leftovers(out) == []


def test_cli_refuses_a_locked_folder_with_exit_2(first_kit, tmp_path, capsys):
    from checker_cad.cli import main

    out, before, _ = first_kit
    pattern_json = tmp_path / "p.json"
    pattern, *_ = small_pattern(3, 2)
    pattern_json.write_text(json.dumps(pattern.to_dict()))
    runfolder.lock_path(out).write_text(f"{os.getppid()}\n")  # a live process, not us
    try:
        code = main(["kit", str(pattern_json), "--thickness", "3", "--out", str(out)])
    finally:
        runfolder.lock_path(out).unlink()
    assert code == 2
    assert "another checker-cad run" in capsys.readouterr().err
    assert folder_bytes(out) == before


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kw, match", [
    ({"thickness": 0.0}, "thickness must be > 0"),
    ({"thickness": -1.0}, "thickness must be > 0"),
    ({"thickness": 4.0, "gap": 0.0}, "gap must be > 0"),
    ({"thickness": 4.0, "gap": -0.5}, "gap must be > 0"),
    ({"thickness": 4.0, "density": 0.0}, "density must be > 0"),
])
def test_bad_values_are_refused_and_the_kit_kept(first_kit, small, kw, match):
    out, before, _ = first_kit
    pattern, normals, metrics, _ = small
    thickness = kw.pop("thickness")
    with pytest.raises(ParameterError, match=match):
        write_kit(out, pattern, normals, thickness, metrics, **kw)
    assert folder_bytes(out) == before and leftovers(out) == []


def test_a_panel_that_cannot_be_made_solid_is_named(first_kit, small):
    import numpy as np

    out, before, _ = first_kit
    pattern, normals, metrics, _ = small
    bad = pattern.vertices.copy()
    bad[pattern.black[1]] = bad[pattern.black[1][0]]  # black panel 1 collapses to a point
    broken = type(pattern)(**{**pattern.__dict__, "vertices": bad})
    with pytest.raises(ExportError, match=r"panel 1\b|black 1\b|face 1\b"):
        write_kit(out, broken, normals, 4.0, metrics)
    assert folder_bytes(out) == before and leftovers(out) == []
    assert np.isfinite(bad).all()


def test_an_unwritable_output_folder_is_refused(tmp_path, small):
    pattern, normals, metrics, _ = small
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(ExportError, match="cannot write into|not a folder"):
        write_kit(blocker / "out", pattern, normals, 4.0, metrics)
    with pytest.raises(ExportError, match="not a folder"):
        write_kit(blocker, pattern, normals, 4.0, metrics)
    assert blocker.read_text() == "not a folder"


def test_too_thick_for_the_curvature_is_named(tmp_path):
    from checker_cad.fabrication.kit import max_thickness
    from checker_cad.mesh import checkerboard_pattern
    from tests.fabrication.test_panels import grid_mesh, grid_normals

    bend = 1e-2
    pattern = checkerboard_pattern(grid_mesh(4, 3, bend=bend))
    normals = grid_normals(pattern.vertices, bend)
    limit, face = max_thickness(pattern, normals)
    assert 0 < limit < 1e3 and face >= 0
    out = tmp_path / "out"
    write_kit(out, pattern, normals, 0.5 * limit, extrusion="vertex")  # below the limit: fine
    before = folder_bytes(out)
    with pytest.raises(ExportError, match=rf"too thick.*panel {face}\b.*{limit:.4g}"):
        write_kit(out, pattern, normals, 2.5 * limit, extrusion="vertex")
    assert folder_bytes(out) == before and leftovers(out) == []


def test_write_kit_alone_keeps_the_caller_s_files(tmp_path, small):
    # a script writes control.obj, then the kit: the kit's swap keeps control.obj, also when
    # the previous manifest (of a whole run) listed it
    pattern, normals, metrics, _ = small
    out = tmp_path / "out"
    write_kit(out, pattern, normals, 4.0, metrics, extra_files={})
    m = manifest(out)
    m["files"]["control"] = "control.obj"
    (out / "manifest.json").write_text(json.dumps(m))
    (out / "control.obj").write_text("v 0 0 0\n")
    write_kit(out, pattern, normals, 5.0, metrics)
    assert (out / "control.obj").read_text() == "v 0 0 0\n"
    assert manifest(out)["thickness"] == 5.0 and leftovers(out) == []


def test_a_pattern_with_a_non_finite_vertex_is_refused_by_name(tmp_path, small):
    # the CI machine once got NaN preview limits from a diverged demo: the kit names the vertex
    import dataclasses

    import numpy as np

    pattern, normals, metrics, _ = small
    P = np.array(pattern.vertices, dtype=np.float64)
    P[3] = np.nan
    broken = dataclasses.replace(pattern, vertices=P)
    out = tmp_path / "nan"
    with pytest.raises(ExportError, match=r"1 pattern vertices .* non-finite .*first: 3\)"):
        write_kit(out, broken, normals, 4.0, metrics)
    assert not out.exists()
