"""Run a kit's file writers in two lanes: the renderers in a forked child process, the rest here.

The two PNG renderers (``preview.png``, ``kit_preview.png``, :attr:`KitExporter.side_lane`)
are matplotlib-bound and independent of the other files, so on a machine with two or more
cores they run in a child made by ``os.fork`` (it inherits the panels, the classes and the
imported modules; nothing is pickled) while this process writes STEP, STL, 3MF, the BOM, the
cut sheets and the panel STLs. The child writes into the same staging folder and sends back
each writer's info and seconds as JSON through a pipe.

Nothing changes in the files: the writers are the same functions on the same data. Any
failure of the child (an exception, a crash, a signal) makes this process run those writers
itself afterwards, so an error surfaces here with its own exception and message. The child
dies with this process (``PR_SET_PDEATHSIG``), so a killed kit run leaves no renderer behind.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

__all__ = ["PARALLEL_MIN_PANELS", "Lane", "run_writers", "start_lane", "stop_lane", "use_side_lane"]

#: ``options["parallel"] = "auto"`` forks the renderers from this many panels (a fork and the
#: pipe cost a few ms; small kits gain nothing)
PARALLEL_MIN_PANELS = 400

Chosen = Sequence[tuple[str, Any, Any]]  # (key, registry entry, writer)


def use_side_lane(setting: Any, n_panels: int) -> bool:
    """Whether to fork: ``setting`` True / False, or ``"auto"`` / None: Linux, at least
    :data:`PARALLEL_MIN_PANELS` panels, and a core to spare (two or more usable cores and a
    1-minute load average below ``cores - 0.5``), outside daemonic worker processes (a Dask
    worker runs its kits in one process). On a saturated machine a child only takes CPU from
    the parent (the kernel shares a session's CPU among its processes) and imports matplotlib
    a second time, so the kit stays in one process."""
    if setting is False or not hasattr(os, "fork") or not sys.platform.startswith("linux"):
        return False
    if setting is True:
        return True
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    cores = cores or 1
    import multiprocessing

    if multiprocessing.current_process().daemon:  # e.g. a study's Dask worker
        return False
    return cores > 1 and n_panels >= PARALLEL_MIN_PANELS and os.getloadavg()[0] < cores - 0.5


def run_writers(chosen: Chosen, ctx: Any, timings: dict[str, float], *, fork: bool,
                early: Lane | None = None) -> None:
    """Run every writer of ``chosen`` (the manifest excluded) into ``ctx.folder``; record each
    one's info in ``ctx.infos``, its file in ``ctx.files`` and its seconds in ``timings``.

    With ``fork`` the side-lane writers run in a child process meanwhile (see the module);
    ``early`` is a lane started before the panels were made (:func:`start_lane`), whose
    writers are then not run again.
    """
    started = [] if early is None else [early]
    taken = {key for lane in started for key in lane.keys}
    side = [c for c in chosen if fork and getattr(c[2], "side_lane", False)
            and c[0] not in taken]
    main = [c for c in chosen if c not in side and c[0] not in taken]
    try:
        if side:
            started.append(start_lane(side, ctx))
        for key, entry, writer in main:
            _run_one(key, entry, writer, ctx, timings)
    except BaseException:
        for lane in started:
            stop_lane(lane)
        raise
    done: dict[str, Any] = {}
    for lane in started:
        done.update(_join(lane))
    for key, entry, writer in chosen:  # in registry order, whichever lane wrote them
        if key not in taken and (key not in {c[0] for c in side}):
            continue
        if key in done:
            info = done[key]["info"]
            ctx.infos[key] = None if info is None else dict(info)
            ctx.files[key] = entry.filename
            timings[key] = float(done[key]["seconds"])
        else:  # the child failed: write it here (its own error, if any, is raised here)
            _run_one(key, entry, writer, ctx, timings)
    if started:  # registry order in ctx.files / ctx.infos, as the single lane gives
        order = [c[0] for c in chosen]
        for table in (ctx.infos, ctx.files, timings):
            moved = {k: table.pop(k) for k in order if k in table}
            table.update(moved)


def _run_one(key: str, entry: Any, writer: Any, ctx: Any, timings: dict[str, float]) -> None:
    t0 = time.perf_counter()
    info = writer.write(ctx.folder / entry.filename, ctx)
    ctx.infos[key] = None if info is None else dict(info)
    ctx.files[key] = entry.filename
    timings[key] = time.perf_counter() - t0


@dataclass
class Lane:
    """A forked child writing ``keys``: its pid and the read end of its result pipe."""

    pid: int
    fd: int
    keys: tuple[str, ...]
    closed: bool = False


def start_lane(side: Chosen, ctx: Any) -> Lane:
    """Fork a child that runs the writers ``side`` into ``ctx.folder`` (see the module)."""
    read, write = os.pipe()
    parent = os.getpid()
    pid = os.fork()
    if pid == 0:  # the child: never returns
        os.close(read)
        _child(side, ctx, write, parent)
    os.close(write)
    return Lane(pid, read, tuple(c[0] for c in side))


def _child(side: Chosen, ctx: Any, fd: int, parent: int) -> None:
    """Write the side lane's files, send ``{key: {info, seconds}}`` (or an error), exit."""
    payload: dict[str, Any]
    try:
        _die_with(parent)
        ctx.progress = None  # the parent owns the terminal
        from checker_cad.io.jsonsafe import json_safe

        done = {}
        for key, entry, writer in side:
            t0 = time.perf_counter()
            info = writer.write(Path(ctx.folder) / entry.filename, ctx)
            done[key] = {"info": json_safe(info), "seconds": time.perf_counter() - t0}
        payload = {"done": done}
    except BaseException as err:  # noqa: BLE001 - reported; the parent redoes the lane
        payload = {"error": f"{type(err).__name__}: {err}"}
    try:
        data = json.dumps(payload).encode()
        while data:
            data = data[os.write(fd, data):]
    finally:
        os._exit(0)  # no atexit handlers, no flush of the parent's buffers


def _die_with(parent: int) -> None:
    """Ask the kernel for SIGKILL when the parent dies (Linux); exit if it already has."""
    try:
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:
        os._exit(1)


def _join(lane: Lane) -> dict[str, Any]:
    """The child's results (empty when it failed), once it has exited."""
    pid, fd = lane.pid, lane.fd
    lane.closed = True
    chunks = []
    try:
        while True:
            chunk = os.read(fd, 1 << 16)
            if not chunk:
                break
            chunks.append(chunk)
    finally:
        os.close(fd)
        os.waitpid(pid, 0)
    try:
        payload = json.loads(b"".join(chunks) or b"{}")
    except ValueError:
        return {}
    if "error" in payload:
        import logging

        logging.getLogger("checker_cad.fabrication.kit").info(
            "kit renderers failed in the side process (%s); rendering here", payload["error"])
    return dict(payload.get("done") or {})


def stop_lane(lane: Lane) -> None:
    """Kill and reap a lane's child (the run failed); nothing when already joined or stopped."""
    if lane.closed:
        return
    lane.closed = True
    pid, fd = lane.pid, lane.fd
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    os.close(fd)
    os.waitpid(pid, 0)
