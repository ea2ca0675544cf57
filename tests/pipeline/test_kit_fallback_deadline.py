"""Issue 15 item 4: ``--time-limit`` bounds the kit too: once it ran out, the kit's fallback
attempts (each a whole kit) are not started."""

from __future__ import annotations

import time
from types import SimpleNamespace

import pytest

from checker_cad.deadline import time_limit
from checker_cad.errors import ExportError


def test_no_kit_fallback_attempt_after_the_time_limit(monkeypatch, tmp_path):
    import checker_cad.fabrication.kit as fkit
    from checker_cad.pipeline.kit import write_kit_with_fallback

    calls = []

    def failing_kit(out, pattern, normals, thickness, metrics, *, extrusion, **kw):
        calls.append((extrusion, kw.get("gap")))
        time.sleep(0.05)  # the first attempt uses up the limit
        raise ExportError("2 pair(s) of neighbouring panels overlap: 1-2 (0.5)")

    monkeypatch.setattr(fkit, "write_kit", failing_kit)
    result = SimpleNamespace(pattern=None, normals=None, metrics=None, mesh=None)
    with time_limit(0.01), pytest.raises(ExportError, match="time limit ran out"):
        write_kit_with_fallback(tmp_path, result, 1.0, gap=None, units="mm", source=None,
                                title=None)
    assert calls == [("auto", None)]  # only the first attempt ran
    calls.clear()
    with pytest.raises(ExportError, match="could not be made"):  # no limit: every fallback
        write_kit_with_fallback(tmp_path, result, 1.0, gap=1.0, units="mm", source=None,
                                title=None)
    assert [c[0] for c in calls] == ["auto", "vertex"]
