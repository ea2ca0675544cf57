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
