"""``checker-cad study``: bad input gets one clear line and exit code 2, never a traceback."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

from checker_cad.cli import main

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}


def _spec(tmp_path, text: str) -> Path:
    p = tmp_path / "spec.toml"
    p.write_text(text)
    return p


def test_unknown_key_is_named_with_the_valid_ones(tmp_path, capsys):
    p = _spec(tmp_path, '[base]\ntile = "hexagon:2"\n[grid]\nlamda = [0.3, 0.5]\n')
    assert main(["study", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("checker-cad study: error: unknown option 'lamda' in [grid]")
    assert "valid keys:" in err and " lam," in err and "time_limit" in err
    assert "Traceback" not in err and not (tmp_path / "o").exists()


def test_wrong_value_and_missing_spec(tmp_path, capsys):
    p = _spec(tmp_path, '[base]\nsurface = "demo"\n[options]\nthickness = -4\n')
    assert main(["study", str(p), "--out", str(tmp_path / "o")]) == 2
    assert "thickness = -4: expected a positive number" in capsys.readouterr().err
    assert main(["study", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "cannot read the study spec" in capsys.readouterr().err


def test_another_studys_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "study.json").write_text(json.dumps({"study_id": "0" * 64, "spec": "other.toml",
                                                "variants": [{"key": "abc"}]}))
    p = _spec(tmp_path, '[base]\ntile = "hexagon:2"\n[grid]\nlam = [0.3, 0.5]\n')
    assert main(["study", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds another study's results (from other.toml, 1 variants)" in err and "--force" in err
    assert json.loads((out / "study.json").read_text())["study_id"] == "0" * 64  # untouched


def test_unreachable_scheduler_exits_with_a_message(tmp_path):
    with socket.socket() as s:  # a free port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    p = _spec(tmp_path, '[base]\ntile = "hexagon:2"\n[grid]\nlam = [0.3, 0.5]\n')
    r = subprocess.run([sys.executable, "-m", "checker_cad.cli", "study", str(p), "--out",
                        str(tmp_path / "o"), "--scheduler", f"tcp://127.0.0.1:{port}",
                        "--no-progress"], env=ENV, capture_output=True, text=True, timeout=120,
                       check=False)
    assert r.returncode == 2
    assert f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port} within 3 s" in r.stderr
    assert "Traceback" not in r.stderr


def test_study_help_imports_no_dask():
    code = ("import sys\nfrom checker_cad.cli import main\ntry:\n    main(['study', '--help'])\n"
            "except SystemExit:\n    pass\nprint(sorted({m.split('.')[0] for m in sys.modules}))")
    out = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True, text=True,
                         check=True).stdout
    assert "SPEC.toml" in out and "--scheduler" in out
    roots = out.strip().splitlines()[-1]
    for heavy in ("'dask'", "'distributed'", "'pyarrow'", "'numpy'", "'matplotlib'"):
        assert heavy not in roots, heavy
