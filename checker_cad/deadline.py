"""One time limit for a whole run, seen by every layer (a context variable, no imports).

:func:`time_limit` sets the deadline of the code run inside it; :func:`remaining` is the
seconds left (None without a limit), :func:`expired` whether they are gone, and
:func:`stage` / :func:`current_stage` record and read how far the run got, so that a run
stopped at the limit can say so (``report.json``'s ``stage``). The gmsh worker's timeout and
the optimiser's callback read it; nothing polls a clock in between.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar

__all__ = ["current_stage", "expired", "remaining", "stage", "time_limit", "tighter"]

_DEADLINE: ContextVar[float | None] = ContextVar("checker_cad_deadline", default=None)
_STAGE: ContextVar[list[str] | None] = ContextVar("checker_cad_stage", default=None)
_LISTENER: ContextVar[Callable[[str], None] | None] = ContextVar("checker_cad_stage_listener",
                                                                 default=None)


@contextmanager
def time_limit(seconds: float | None,
               on_stage: Callable[[str], None] | None = None) -> Iterator[None]:
    """Run the body with a deadline ``seconds`` from now (None: no limit, stages still kept);
    ``on_stage(name)`` is called at every :func:`stage` (a progress display)."""
    tok = _DEADLINE.set(None if seconds is None else time.perf_counter() + float(seconds))
    tok2 = _STAGE.set(["start"])
    tok3 = _LISTENER.set(on_stage)
    try:
        yield
    finally:
        _DEADLINE.reset(tok)
        _STAGE.reset(tok2)
        _LISTENER.reset(tok3)


@contextmanager
def tighter(seconds: float | None) -> Iterator[None]:
    """Run the body with the deadline moved to at most ``seconds`` from now (None, or a later
    time than the current deadline: unchanged); stages and the listener stay the outer run's.
    A stage that must leave time for a later one (the regions before their kit) runs inside."""
    end = _DEADLINE.get()
    if seconds is not None:
        mine = time.perf_counter() + max(float(seconds), 0.0)
        end = mine if end is None else min(end, mine)
    tok = _DEADLINE.set(end)
    try:
        yield
    finally:
        _DEADLINE.reset(tok)


def remaining() -> float | None:
    """Seconds left before the deadline (never below 0), None without one."""
    end = _DEADLINE.get()
    return None if end is None else max(end - time.perf_counter(), 0.0)


def expired() -> bool:
    """True once the deadline has passed."""
    left = remaining()
    return left is not None and left <= 0.0


def stage(name: str) -> None:
    """Record that the run has reached ``name`` (a no-op outside :func:`time_limit`)."""
    box = _STAGE.get()
    if box is not None:
        box[0] = str(name)
    listener = _LISTENER.get()
    if listener is not None:
        listener(str(name))


def current_stage() -> str:
    """The last stage recorded by :func:`stage` (``"start"`` before any)."""
    box = _STAGE.get()
    return box[0] if box else "start"
