"""Fault injection: every sub-command under a failing disk, a folder in the way and interrupts
(issue 18). Each run must end with one error line and the documented exit code, no traceback,
and no partial or stale file: ``optimize`` and ``demo`` stage their files and move them
together, so a failed run leaves the old files exactly as they were.
"""

from __future__ import annotations

import builtins
import errno
import os
import signal
from pathlib import Path

import numpy as np
import pytest

from checker_cad.cli import main

#: the files each command owns in its folder (from the pipeline, the one definition)
from checker_cad.cli.demo import DEMO_FILES
from checker_cad.pipeline.optimize_mesh import OUTPUT_FILES
from checker_cad.pipeline.saving import PANELIZE_FILES
from checker_cad.pipeline.tile import SOLUTION_FILES

OLD = b"old content of a previous run\n"


def grid_obj(path: Path, n: int = 4) -> Path:
    """A gently curved n x n quad grid as OBJ (written with plain numpy)."""
    x = np.linspace(0.0, 1.0, n + 1)
    X, Y = np.meshgrid(x, x, indexing="ij")
    V = np.c_[X.ravel(), Y.ravel(), (0.2 * (X - 0.5) ** 2 - 0.1 * (Y - 0.5) ** 2).ravel()]
    k = lambda i, j: i * (n + 1) + j
    F = [[k(i, j), k(i + 1, j), k(i + 1, j + 1), k(i, j + 1)] for i in range(n) for j in range(n)]
    lines = [f"v {a!r} {b!r} {c!r}" for a, b, c in V.tolist()]
    lines += ["f " + " ".join(str(v + 1) for v in f) for f in F]
    path.write_text("\n".join(lines) + "\n")
    return path


def commands(tmp: Path) -> dict[str, tuple[list[str], tuple[str, ...], bool]]:
    """name -> (argv without --out, the files it owns, whether it stages them)."""
    mesh = grid_obj(tmp / "grid.obj")
    return {
        "optimize": (["optimize", str(mesh), "--max-iter", "3", "--no-progress"],
                     OUTPUT_FILES + ("preview.png",), True),
        "demo": (["demo", "--edge-length", "4000", "--max-iter", "2", "--no-progress"],
                 tuple(DEMO_FILES), True),
        "tile": (["tile", "--shape", "hexagon:2", "--time-limit", "10", "--workers", "1"],
                 tuple(SOLUTION_FILES), False),
        "panelize": (["panelize", str(mesh), "--method", "as-is", "--max-iter", "3",
                      "--no-progress"], tuple(PANELIZE_FILES), True),
    }


class WriteFault:
    """Make the ``k``-th file opened for writing under ``root`` fail with ``exc``."""

    def __init__(self, root: Path, k: int | None, exc: BaseException | None) -> None:
        self.root, self.k, self.exc = str(root) + os.sep, k, exc
        self.count = 0
        self._open = builtins.open

    def __call__(self, file, mode="r", *args, **kwargs):
        if isinstance(file, (str, os.PathLike)) and any(c in mode for c in "wax+"):
            if os.path.abspath(os.fspath(file)).startswith(self.root):
                self.count += 1
                if self.k is not None and self.count == self.k and self.exc is not None:
                    raise self.exc
        return self._open(file, mode, *args, **kwargs)


def seed_old_files(out: Path, names: tuple[str, ...]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        if Path(name).suffix:  # a file (names without a suffix are output folders)
            (out / name).write_bytes(OLD)


def check_clean(out: Path, names: tuple[str, ...], staged: bool, err: str, code: int,
                want: int, command: str) -> None:
    """One error line, the exit code, no traceback; no temporary file, and with staging the
    old files untouched."""
    assert code == want, err
    assert "Traceback" not in err
    assert [line for line in err.splitlines() if "error:" in line] == \
        [err.strip().splitlines()[-1]]
    assert err.strip().splitlines()[-1].startswith(f"checker-cad {command}: error:")
    left = sorted(os.listdir(out)) if out.exists() else []
    assert [n for n in left if n.startswith(".")] == [], left  # no temp file or staging folder
    beside = [n for n in os.listdir(out.parent) if n.startswith(f".{out.name}.")]
    assert beside == [], beside  # no staging folder, half swap or lock beside it
    assert set(left) <= set(names) | {f"solution_{k}" for k in range(2, 10)}, left
    if staged:
        files = [n for n in names if Path(n).suffix]
        assert sorted(left) == sorted(files)
        for name in files:
            assert (out / name).read_bytes() == OLD, name


def count_writes(tmp: Path, name: str) -> int:
    """How many files the command opens for writing in a clean run."""
    argv, names, _ = commands(tmp)[name]
    out = tmp / f"count_{name}" / "out"
    fault = WriteFault(out.parent, None, None)
    mp = pytest.MonkeyPatch()
    mp.setattr(builtins, "open", fault)
    try:
        code = main(argv + ["--out", str(out)])
    finally:
        mp.undo()
    assert code in (0, 1)
    assert (out / "control.obj").is_file() and (out / "pattern.json").is_file()
    return fault.count


#: the write faults: errno, exit code
FAULTS = {
    "eio": (lambda: OSError(errno.EIO, "Input/output error"), 2),
    "enospc": (lambda: OSError(errno.ENOSPC, "No space left on device"), 2),
    "interrupt": (lambda: KeyboardInterrupt(), 130),
}


def positions(n: int, cheap: bool) -> list[int]:
    """Every write (cheap commands), else the first, a middle one and the last."""
    return list(range(1, n + 1)) if cheap else sorted({1, (n + 1) // 2, n})


@pytest.mark.slow
@pytest.mark.parametrize("name", ["optimize", "tile", "panelize", "demo"])
def test_write_faults_leave_no_partial_file(tmp_path, capsys, name):
    argv, names, staged = commands(tmp_path)[name]
    n = count_writes(tmp_path, name)
    capsys.readouterr()
    assert n >= 3
    for kind, (make, want) in FAULTS.items():
        for k in positions(n, cheap=name in ("optimize", "tile")):
            out = tmp_path / f"{name}_{kind}_{k}" / "out"
            seed_old_files(out, names)
            mp = pytest.MonkeyPatch()
            # the run's staging folder sits beside out: every write below the parent counts
            mp.setattr(builtins, "open", WriteFault(out.parent, k, make()))
            try:
                code = main(argv + ["--out", str(out)])
            finally:
                mp.undo()
            err = capsys.readouterr().err
            check_clean(out, names, staged, err, code, want, name)
            if kind == "enospc":
                assert "no space left" in err.lower()


@pytest.mark.parametrize("name", ["optimize", "tile", "panelize", "demo"])
def test_a_folder_in_the_way_is_refused_before_any_work(tmp_path, capsys, name):
    argv, names, _ = commands(tmp_path)[name]
    files = [n for n in names if Path(n).suffix]
    for blocked in (files[0], files[-1]):
        out = tmp_path / f"{name}_{blocked}"
        (out / blocked).mkdir(parents=True)
        code = main(argv + ["--out", str(out)])
        err = capsys.readouterr().err
        assert code == 2 and "Traceback" not in err
        assert "in the way" in err and blocked in err
        assert sorted(os.listdir(out)) == [blocked]  # nothing written
        assert os.listdir(out / blocked) == []


@pytest.mark.parametrize("where", ["file", "under_file", "proc"])
@pytest.mark.parametrize("name", ["optimize", "tile", "panelize", "demo"])
def test_an_unwritable_out_is_refused(tmp_path, capsys, name, where):
    argv, _, _ = commands(tmp_path)[name]
    regular = tmp_path / "regular"
    regular.write_text("x")
    out = {"file": regular, "under_file": regular / "sub",
           "proc": Path("/proc/checker-cad-test")}[where]
    code = main(argv + ["--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and "error:" in err
    assert regular.read_text() == "x"


#: a function each command calls at one of its stages (module, attribute)
STAGES = {
    "optimize": [("checker_cad.io.obj", "read_obj_flat"), ("checker_cad.solve", "optimize"),
                 ("checker_cad.mesh", "checkerboard_pattern")],
    "tile": [("checker_cad.pipeline.tile", "make_boundary"),
             ("checker_cad.tiling.solve", "tile_solutions")],
    "panelize": [("checker_cad.pipeline.one_call", "checkerboard"),
                 ("checker_cad.pipeline.saving", "save")],
    "demo": [("checker_cad.adapters", "facade_surface"), ("checker_cad.solve", "optimize")],
}


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("name", ["optimize", "tile", "panelize", "demo"])
def test_a_signal_at_each_stage_exits_cleanly(tmp_path, capsys, monkeypatch, name, signum):
    import importlib

    argv, names, _staged = commands(tmp_path)[name]
    for i, (module, attr) in enumerate(STAGES[name]):
        mod = importlib.import_module(module)
        if not hasattr(mod, attr):
            pytest.fail(f"{module}.{attr} is gone: update STAGES")
        real = getattr(mod, attr)

        def stage(*args, _real=real, **kwargs):
            os.kill(os.getpid(), signum)  # the handler of main raises here
            return _real(*args, **kwargs)

        out = tmp_path / f"{name}_{i}"
        seed_old_files(out, names)
        with monkeypatch.context() as mp:
            mp.setattr(mod, attr, stage)
            code = main(argv + ["--out", str(out)])
        err = capsys.readouterr().err
        check_clean(out, names, True, err, code, 128 + signum, name)
        assert "interrupted" in err


def test_debug_shows_the_traceback(tmp_path, capsys):
    bad = tmp_path / "flat.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3 4\n")
    assert main(["optimize", str(bad), "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "parallel diagonals" in err
    assert main(["--debug", "optimize", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and "DegenerateFaceError" in err
    assert err.strip().splitlines()[-1].startswith("checker-cad optimize: error:")
    assert not (tmp_path / "o").exists()
