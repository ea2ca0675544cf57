"""One study variant, as a Dask task: the command's pipeline function into the variant's folder,
then its row of figures, written atomically.

:func:`run_variant` is what a worker runs. It calls the same pipeline function as the command
(``tile`` -> :func:`~checker_cad.pipeline.tile.tile_to_folder`, ``panelize`` ->
:func:`~checker_cad.pipeline.saving.panelize`, ``optimize`` ->
:func:`~checker_cad.pipeline.optimize_mesh.optimize_mesh`, ``demo`` ->
:func:`~checker_cad.pipeline.demo.run_demo`) with the keywords of the command's
``options_from_args``, so the folder holds the files the command writes. The folder's
``study_runs.json`` counts the starts and the completions, and ``study_running.json`` is held
by the process running it (so a task left running by a lost client is not started twice); the row goes to ``rows/KEY.json``
by rename, last, so a row on disk is a finished variant and a crash never leaves half a row.
A variant whose function raises gets a ``failed`` row with the error; the study goes on.
"""

from __future__ import annotations

import json
import os
import socket
import time
import traceback
from pathlib import Path
from typing import Any

__all__ = ["CLAIM_FILE", "RUNS_FILE", "pattern_figures", "read_runs", "run_variant"]

#: the per-variant record of how often it started and finished
RUNS_FILE = "study_runs.json"

#: held by the process running the variant: ``{"host", "pid", "created"}``
CLAIM_FILE = "study_running.json"

#: the preview a command writes (the contact sheet's picture)
PREVIEW = {"tile": "pattern.png", "panelize": "preview.png", "optimize": "preview.png",
           "demo": "preview.png"}


def run_variant(task: dict[str, Any]) -> dict[str, Any]:
    """Run one variant (skipped when its row exists) and return its row.

    Parameters
    ----------
    task : dict
        ``key``, ``command``, ``input`` (file or None), ``kwargs``, ``params``, ``folder``,
        ``row`` (the row file).

    Returns
    -------
    dict
        The row: ``key``, ``status`` (ok / missed / failed), ``error``, the parameters and
        the figures (:func:`pattern_figures` and the command's report).
    """
    row_path = Path(task["row"])
    if row_path.is_file():  # finished by an earlier run (or an earlier copy of this task)
        return json.loads(row_path.read_text(encoding="utf-8"))
    folder = Path(task["folder"])
    folder.mkdir(parents=True, exist_ok=True)
    holder = _take(folder)
    if holder is not None:  # a live process on this host runs it (a task left by a lost client)
        return {"key": task["key"], "status": "busy", "held_by": holder}
    try:
        if row_path.is_file():  # finished while we were claiming it
            return json.loads(row_path.read_text(encoding="utf-8"))
        return _run_held(task, folder, row_path)
    finally:
        (folder / CLAIM_FILE).unlink(missing_ok=True)


def _run_held(task: dict[str, Any], folder: Path, row_path: Path) -> dict[str, Any]:
    _count(folder, "starts")
    t0 = time.perf_counter()
    figures: dict[str, Any] = {}
    error = None
    try:
        report = _call(task["command"], task["input"], folder, task["kwargs"])
        figures = _figures(task["command"], report, folder)
        status = "ok" if report.success else "missed"
        if task.get("kit") is not None:  # [kit]: `checker-cad kit` of the pattern, in kit/
            from checker_cad.pipeline.kit import kit_from_pattern

            kit_from_pattern(folder / "pattern.json", folder / "kit", **task["kit"])
            figures.update(_manifest_figures(folder / "kit" / "manifest.json"))
    except Exception as err:  # noqa: BLE001 - a failed variant is a row, the study goes on
        status, error = "failed", f"{type(err).__name__}: {err}"
        from checker_cad.io import atomic_write_text

        atomic_write_text(folder / "error.txt", traceback.format_exc())
    runs = _count(folder, "completions")
    row = {"key": task["key"], "status": status, "error": error, **task["params"], **figures,
           "wall_s": time.perf_counter() - t0, "worker": _worker_name(),
           "starts": runs["starts"], "folder": str(folder),
           "preview": PREVIEW[task["command"]] if (folder / PREVIEW[task["command"]]).is_file() else None}
    from checker_cad.io import atomic_write_json
    from checker_cad.io.jsonsafe import json_safe

    atomic_write_json(row_path, json_safe(row))
    return json_safe(row)


def _call(command: str, input_path: str | None, folder: Path, kwargs: dict[str, Any]) -> Any:
    """The command's pipeline function into ``folder``."""
    if command == "tile":
        from checker_cad.pipeline.tile import tile_to_folder

        return tile_to_folder(folder, **kwargs)
    if command == "panelize":
        from checker_cad.pipeline.saving import panelize

        return panelize(input_path, folder, **kwargs)
    if command == "optimize":
        from checker_cad.pipeline.optimize_mesh import optimize_mesh

        return optimize_mesh(input_path, folder, **kwargs)
    from checker_cad.pipeline.demo import run_demo

    return run_demo(folder, **kwargs)


def read_runs(folder: str | Path) -> dict[str, int]:
    """``{"starts": n, "completions": m}`` of a variant folder (zeros when it never ran)."""
    path = Path(folder) / RUNS_FILE
    if not path.is_file():
        return {"starts": 0, "completions": 0}
    return json.loads(path.read_text(encoding="utf-8"))


def _count(folder: Path, what: str) -> dict[str, int]:
    from checker_cad.io import atomic_write_json

    runs = read_runs(folder)
    runs[what] = int(runs.get(what, 0)) + 1
    atomic_write_json(folder / RUNS_FILE, runs)
    return runs


def _take(folder: Path) -> dict[str, Any] | None:
    """Claim the variant (create CLAIM_FILE exclusively); the holder when a live process on
    this host has it. A claim of a dead process (same pid and start time gone) is taken over,
    and so is one from another host (its liveness cannot be checked from here)."""
    import psutil

    me = psutil.Process()
    mine = json.dumps({"host": socket.gethostname(), "pid": me.pid, "created": me.create_time()})
    path = folder / CLAIM_FILE
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                held = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):  # being written, or gone: look again
                held = {}
            if held and held.get("host") == socket.gethostname() and _alive(held):
                return held
            path.unlink(missing_ok=True)
            continue
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(mine)
        return None
    return {"host": "?", "pid": None}


def _alive(held: dict[str, Any]) -> bool:
    import psutil

    try:
        return abs(psutil.Process(int(held["pid"])).create_time() - float(held["created"])) < 1e-3
    except (psutil.Error, KeyError, TypeError, ValueError):
        return False


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


# --------------------------------------------------------------------------- figures
def _figures(command: str, report: Any, folder: Path) -> dict[str, Any]:
    """The row's figures: the pattern's, then the command's report and the kit manifest."""
    out = pattern_figures(folder / "pattern.json")
    r = report.to_json()
    if command == "tile":
        s = report.results[0].stats
        out.update(tiles=int(s.tiles), tiler_status=str(s.status), smooth_pairs=int(s.smooth_pairs))
    elif command == "panelize":
        out.update(max_planarity=r.get("max_planarity") if r.get("planar") else None,
                   max_distance=r.get("max_distance"), max_distance_rel=r.get("max_distance_rel"),
                   n_panels=r.get("n_panels"))
    elif command == "optimize":
        out.update(max_planarity=r.get("max_planarity") if r.get("options", {}).get("planar")
                   else None, max_distance=r.get("max_surface_distance"),
                   max_distance_rel=r.get("max_surface_distance_rel_bbox"))
    else:
        out.update(max_distance=r.get("max_distance"), n_panels=r.get("n_panels"))
    out.update(_manifest_figures(folder / "manifest.json"))
    return out


def _manifest_figures(path: Path) -> dict[str, Any]:
    """A kit manifest's panels, total area, congruence classes, cut sheets and mass (with a
    density); nothing for a run manifest."""
    if not path.is_file():
        return {}
    m = json.loads(path.read_text(encoding="utf-8"))
    if "n_panels" not in m:  # a run manifest (checksums), not a kit's
        return {}
    mass = None
    if m.get("density") is not None and m.get("total_volume") is not None:
        mass = float(m["density"]) * float(m["total_volume"])
    return {"n_panels": m.get("n_panels"), "total_area": m.get("total_area"),
            "classes": (m.get("classes") or {}).get("n_classes"),
            "sheets": (m.get("cutsheets") or {}).get("n_sheets"), "mass": mass}


def pattern_figures(path: str | Path) -> dict[str, Any]:
    """Figures of a written pattern.json, measured from its vertices.

    Returns
    -------
    dict
        ``max_angle_dev_deg`` (largest corner-angle deviation from 90 degrees of the black
        rectangles), ``aspect_min`` / ``aspect_max`` (long side / short side),
        ``rect_classes`` (black rectangles' congruence classes: sorted sides equal to 1e-6 of
        the mean side; the kit's panel classes are ``classes``),
        ``n_black``, ``n_white``; empty when the file is missing.
    """
    import numpy as np

    path = Path(path)
    if not path.is_file():
        return {}
    data = json.loads(path.read_text(encoding="utf-8"))
    P = np.asarray(data["vertices"], dtype=float)
    black = [f for f in data["black"] if len(f) == 4]
    out: dict[str, Any] = {"n_black": len(data["black"]), "n_white": len(data["white"])}
    if not black:
        return {**out, "max_angle_dev_deg": None, "aspect_min": None, "aspect_max": None,
                "rect_classes": 0}
    Q = P[np.asarray(black)]                                    # (n, 4, 3) or (n, 4, 2)
    e = np.roll(Q, -1, axis=1) - Q                              # (n, 4, d) edges
    lengths = np.linalg.norm(e, axis=2)                         # (n, 4)
    prev = np.roll(e, 1, axis=1)
    cos = -np.einsum("nkd,nkd->nk", prev, e) / np.maximum(
        np.roll(lengths, 1, axis=1) * lengths, 1e-300)
    dev = np.abs(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))) - 90.0)
    sides = np.sort(np.stack([(lengths[:, 0] + lengths[:, 2]) / 2,
                              (lengths[:, 1] + lengths[:, 3]) / 2], axis=1), axis=1)  # (n, 2)
    aspect = sides[:, 1] / np.maximum(sides[:, 0], 1e-300)
    scale = 1e-6 * float(sides.mean())
    classes = len(np.unique(np.round(sides / scale).astype(np.int64), axis=0))
    out.update(max_angle_dev_deg=float(dev.max()), aspect_min=float(aspect.min()),
               aspect_max=float(aspect.max()), rect_classes=int(classes))
    return out
