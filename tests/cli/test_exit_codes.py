"""``main`` maps what the pipeline raises to exit codes, never a traceback (issue 19)."""

from __future__ import annotations

import pytest

from checker_cad.cli import main


@pytest.mark.parametrize("exc,code", [(RuntimeError("boom"), 2), (OSError(28, "No space left"), 2)])
def test_unexpected_errors_are_one_line_and_exit_2(tmp_path, monkeypatch, capsys, exc, code):
    import checker_cad.pipeline.tile as tile

    def fail(*args, **kwargs):
        raise exc

    monkeypatch.setattr(tile, "tile_to_folder", fail)
    assert main(["tile", "--shape", "hexagon:2", "--out", str(tmp_path / "o")]) == code
    err = capsys.readouterr().err
    assert err.startswith("checker-cad tile: error:") and "Traceback" not in err
    assert str(exc.args[-1]) in err


def test_bad_input_from_the_pipeline_is_exit_2(tmp_path, capsys):
    # the input check lives in the pipeline (pipeline.saving.panelize), the code in main
    assert main(["panelize", str(tmp_path / "missing.step"), "--out", str(tmp_path / "o"),
                 "--no-progress"]) == 2
    assert "input file not found" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_an_internal_error_names_where_it_happened(tmp_path, monkeypatch, capsys):
    # a CI machine's one-line message must be enough to find the bug without --debug
    import checker_cad.pipeline.tile as tile
    from checker_cad.fabrication.preview_kit import _scale_bar

    monkeypatch.setattr(tile, "tile_to_folder", lambda *a, **k: _scale_bar(None, 1.0, "mm"))
    assert main(["tile", "--shape", "hexagon:2", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "unexpected AttributeError" in err and "Traceback" not in err
    assert "at checker_cad/fabrication/preview_kit.py:" in err and "in _scale_bar" in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("argv", [["panelize", "x.step", "--out", "o", "--thickness", "-5"],
                                  ["demo", "--out", "o", "--edge-length", "0"],
                                  ["panelize"], ["no-such-command"]])
def test_a_usage_error_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, argv):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ": error: " in err[0] and "--help" in err[0]
    assert not any(tmp_path.iterdir())


def test_a_panelize_run_that_exits_1_says_so_first():
    from types import SimpleNamespace

    from checker_cad.pipeline.panelize_summary import _head_line

    ok = SimpleNamespace(success=True)
    missed = SimpleNamespace(success=False, result=SimpleNamespace(success=True))
    r = {"message": "converged: every hard target was met"}
    assert _head_line(ok, r, []) == "checker-cad panelize: converged: every hard target was met"
    line = _head_line(missed, r, ["48 white panels are not flat"])
    assert line.startswith("checker-cad panelize: TARGETS MISSED (1 warning below)")
