"""One JSON-safe conversion for every report and manifest the package writes."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["json_safe"]


def json_safe(obj: Any) -> Any:
    """Recursively: str keys, lists for tuples and arrays, Python scalars for numpy ones,
    ``obj.to_dict()`` for objects that have it, None for non-finite floats."""
    kind = type(obj)  # the plain types first: a 10k-panel manifest has ~500k values
    if kind is str or kind is int or kind is bool or obj is None:
        return obj
    if kind is float:
        return obj if math.isfinite(obj) else None
    if kind is dict:
        return {str(k): json_safe(v) for k, v in obj.items()}
    if kind is list or kind is tuple:
        return [json_safe(v) for v in obj]
    if isinstance(obj, Mapping):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if hasattr(obj, "to_dict"):
        return json_safe(obj.to_dict())
    return obj
