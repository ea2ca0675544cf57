"""Pattern JSON: ``{"vertices", "black", "white", "control_face", ...}``.

``black[k]`` comes from control face ``control_face[k]``; ``white[k]`` surrounds control vertex
``white_vertex[k]``. Extra keys (``metrics``, ``units``, ...) may be added by callers.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from checker_cad.errors import MeshFormatError
from checker_cad.io.atomic import atomic_write_json

__all__ = ["write_pattern_json", "read_pattern_json"]


def write_pattern_json(path: str | os.PathLike[str], pattern: Any, extra: dict[str, Any] | None = None) -> Path:
    """Write a :class:`checker_cad.mesh.Pattern` as JSON, atomically.

    Parameters
    ----------
    path : path-like
    pattern : Pattern
    extra : dict, optional
        More top-level keys (must not override the pattern's own).
    """
    data = pattern.to_dict()
    for key, value in (extra or {}).items():
        if key in data:
            raise ValueError(f"extra key {key!r} would overwrite the pattern's own field")
        data[key] = value
    return atomic_write_json(path, data, indent=None)


def read_pattern_json(path: str | os.PathLike[str]) -> Any:
    """Read a pattern JSON file back into a :class:`checker_cad.mesh.Pattern`.

    Raises
    ------
    MeshFormatError
        The file is not JSON or lacks the required keys.
    """
    from checker_cad.mesh.pattern import Pattern

    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, json.JSONDecodeError) as err:
        raise MeshFormatError(f"cannot read pattern JSON {os.fspath(path)!r}: {err}", path=str(path)) from err
    return Pattern.from_dict(data)
