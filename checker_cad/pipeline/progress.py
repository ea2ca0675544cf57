"""Progress reporting for the pipeline's file-to-folder functions, kept out of their logic.

Every long-running pipeline function takes an optional ``progress`` object with the two
methods of :class:`rich.progress.Progress` that it uses, ``add_task(description, total=...,
**fields)`` and ``update(task_id, **fields)``; the command line passes a rich ``Progress``, a
script passes nothing (:class:`NullProgress`) or its own object.
"""

from __future__ import annotations

from typing import Any, Protocol

__all__ = ["ProgressLike", "NullProgress", "figures_text"]


class ProgressLike(Protocol):
    """What the pipeline calls on a progress display (a subset of rich's ``Progress``)."""

    def add_task(self, description: str, *, total: float | None = ..., **fields: Any) -> Any: ...

    def update(self, task_id: Any, **fields: Any) -> None: ...


class NullProgress:
    """A progress display that shows nothing."""

    def add_task(self, description: str, *, total: float | None = None, **fields: Any) -> int:
        return 0

    def update(self, task_id: Any, **fields: Any) -> None:
        return None


def or_null(progress: ProgressLike | None) -> ProgressLike:
    """``progress``, or a :class:`NullProgress` when it is None."""
    return NullProgress() if progress is None else progress


def figures_text(figures: dict[str, float]) -> str:
    """One line of an optimizer step's figures for a progress bar."""
    text = f"max|cos| {figures.get('max_abs_cos', float('nan')):.2e}"
    if "max_planarity" in figures:
        text += f"  planarity {figures['max_planarity']:.2e}"
    if "max_ratio_error" in figures:
        text += f"  ratio err {figures['max_ratio_error']:.2e}"
    return text + f"  E {figures.get('total', float('nan')):.2e}"
