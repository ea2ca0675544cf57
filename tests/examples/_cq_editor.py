"""Run scripts and show calls the way CQ-editor 0.7 does, with CQ-editor's own functions."""

from __future__ import annotations

import os
from types import ModuleType
from typing import Any

import pytest


def cq_editor_globals() -> tuple[dict[str, Any], dict[str, Any]]:
    """A ``__cq_main__`` module's globals with CQ-editor's ``show_object`` injected, and the
    dict that collects what the script shows (``name -> SimpleNamespace(shape, options)``)."""
    pytest.importorskip("cq_editor")
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    from cq_editor.widgets.debugger import Debugger

    module = ModuleType("__cq_main__")
    shown, _ = Debugger._inject_locals(Debugger, module)  # CQ-editor's own show_object
    return module.__dict__, shown


def check_shown(shown: dict[str, Any]) -> None:
    """Every shown object converts with CQ-editor's ``make_AIS`` (``to_compound`` inside),
    and black and white panels get different colours (dark and light)."""
    from cq_editor.cq_utils import get_occ_color, make_AIS

    assert shown, "nothing was shown"
    black, white = [], []
    for name, obj in shown.items():
        ais, shape = make_AIS(obj.shape, obj.options)  # raises on what CQ-editor refuses
        assert shape is not None and not shape.wrapped.IsNull(), name
        assert shape.Volume() > 0 or shape.Area() > 0, name
        lightness = get_occ_color(ais).lightnessF()
        if name.endswith(" black"):
            black.append(lightness)
        elif name.endswith(" white"):
            white.append(lightness)
    assert black and white, sorted(shown)
    assert max(black) < 0.25 < 0.75 < min(white)  # dark panels and light panels, not one colour
