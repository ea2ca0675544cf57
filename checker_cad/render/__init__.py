"""Rendering of patterns (matplotlib, Agg); matplotlib loads when first used."""

from __future__ import annotations

from typing import Any

__all__ = ["render_preview"]


def render_preview(path: Any, pattern: Any, **kwargs: Any) -> Any:
    """Render ``pattern`` to a PNG; see :func:`checker_cad.render.preview.render_preview`."""
    from checker_cad.render.preview import render_preview as _render

    return _render(path, pattern, **kwargs)
