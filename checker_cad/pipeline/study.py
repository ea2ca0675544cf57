"""Parametric studies on Dask: every variant of a spec through the command's pipeline function,
one Dask task and one folder each, with a results table, a contact sheet and a Pareto plot
(what ``checker-cad study`` does).

The study folder::

    DIR/study.json               the study's id, command, base and variants (refuses another study)
    DIR/variants/KEY/            what the command writes, plus study_runs.json (starts, completions)
    DIR/rows/KEY.json            one finished variant's row, written by rename (the truth)
    DIR/results.parquet, .csv    every finished row, rebuilt from rows/ after every run
    DIR/contact_sheet.png        every variant's preview, labelled, sorted by a figure
    DIR/pareto.png               two figures against each other, the Pareto front marked

A variant's key hashes its command line and its input's sha256, so re-running a spec skips its
finished variants, and an interrupted study (Ctrl-C, a killed worker or client, a lost
scheduler) resumes where it stopped: a row is on disk exactly when its variant finished.

>>> from checker_cad.cli.study import load_spec            # doctest: +SKIP
>>> report = run_study(load_spec("facade.toml"), out="study", workers=2)  # doctest: +SKIP
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from checker_cad.pipeline.study_spec import (
    FIGURES,
    CommandForm,
    StudyError,
    StudySpec,
    Variant,
    load_spec,
)

__all__ = ["CONNECT_TIMEOUT_S", "FIGURES", "CommandForm", "StudyError", "StudyReport",
           "StudySpec", "Variant", "load_spec", "run_study", "write_results"]

log = logging.getLogger("checker_cad.pipeline")

#: seconds to reach a scheduler given by address before giving up
CONNECT_TIMEOUT_S = 3.0
STUDY_FILE = "study.json"
SCHEMA = "checker_cad.study/1"


@dataclass
class StudyReport:
    """What :func:`run_study` did.

    Attributes
    ----------
    out : Path
    total : int
        Variants in the spec.
    skipped : int
        Finished by an earlier run (not run again).
    counts : dict of str to int
        Rows by status (``ok``, ``missed``, ``failed``) after the run.
    lost : list of str
        Keys of variants whose task was lost (a worker or the scheduler died): no row, a
        re-run runs them.
    dashboard : str or None
    seconds : float
    """

    out: Path
    total: int
    skipped: int
    counts: dict[str, int] = field(default_factory=dict)
    lost: list[str] = field(default_factory=list)
    dashboard: str | None = None
    seconds: float = 0.0
    files: list[str] = field(default_factory=list)

    @property
    def success(self) -> bool:
        """Every variant has a row and none missed or failed."""
        return not self.lost and sum(self.counts.values()) == self.total and \
            self.counts.get("ok", 0) == self.total

    def to_json(self) -> dict[str, Any]:
        return {"out": str(self.out), "total": self.total, "skipped": self.skipped,
                "counts": dict(self.counts), "lost": list(self.lost),
                "dashboard": self.dashboard, "seconds": self.seconds, "success": self.success,
                "files": list(self.files)}


def run_study(spec: StudySpec, client: Any = None, *, out: str | Path, workers: int = 2,
              scheduler: str | None = None, force: bool = False,
              on_progress: Callable[[dict[str, Any]], None] | None = None) -> StudyReport:
    """Run every unfinished variant of ``spec`` as a Dask task and write the results.

    Parameters
    ----------
    spec : StudySpec
        From :func:`load_spec` (``checker_cad.cli.study.load_spec`` gives it the CLI's parsers).
    client : distributed.Client, optional
        Use this client; otherwise one to ``scheduler``, or a new ``LocalCluster`` of
        ``workers`` processes with one thread each (closed at the end).
    out : path-like
        The study folder.
    workers : int
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running scheduler.
    force : bool
        Take over a folder that holds another study (its rows and variant folders are removed).
    on_progress : callable, optional
        Called with ``{"total", "done", "failed", "running", "skipped", "dashboard"}`` at the
        start and after each variant.

    Returns
    -------
    StudyReport

    Raises
    ------
    StudyError
        ``out`` holds another study (without ``force``), or the scheduler cannot be reached
        within :data:`CONNECT_TIMEOUT_S` seconds.
    """
    t0 = time.perf_counter()
    out = Path(out)
    _claim(out, spec, force)
    rows_dir, var_dir = out / "rows", out / "variants"
    rows_dir.mkdir(exist_ok=True)
    todo = [v for v in spec.variants if not (rows_dir / f"{v.key}.json").is_file()]
    report = StudyReport(out, len(spec.variants), len(spec.variants) - len(todo))
    tell = on_progress or (lambda state: None)
    try:
        if todo:
            with _connect(client, scheduler, workers) as c:
                report.dashboard = _dashboard(c)
                _run(c, spec, todo, rows_dir, var_dir, report, tell)
        else:
            tell(_state(report, 0, 0, 0))
    finally:
        report.files = write_results(out, spec)
        report.counts = _counts(out, spec)
        report.seconds = time.perf_counter() - t0
    return report


def _run(client: Any, spec: StudySpec, todo: list[Variant], rows_dir: Path, var_dir: Path,
         report: StudyReport, tell: Callable[[dict[str, Any]], None]) -> None:
    """Submit ``todo`` and collect the rows as they come; lost tasks are listed, not rows."""
    from distributed import as_completed

    futures = {client.submit(_task_fn(), _task(spec, v, rows_dir, var_dir),
                             key=f"variant-{v.key}-{spec.study_id[:8]}", pure=False): v.key
               for v in todo}
    done = failed = 0
    tell(_state(report, done, failed, min(len(futures), _threads(client))))
    for fut in as_completed(futures):
        try:
            row = fut.result()
            failed += row.get("status") == "failed"
            if row.get("status") == "busy":  # still running for an earlier, lost client
                report.lost.append(futures[fut])
        except Exception as err:  # noqa: BLE001 - the task catches its own: a worker or the
            key = futures[fut]      # scheduler died (KilledWorker, CancelledError, CommClosed)
            if not (rows_dir / f"{key}.json").is_file():  # else it finished all the same
                log.warning("variant %s lost: %s: %s", key, type(err).__name__, err)
                report.lost.append(key)
        done += 1
        tell(_state(report, done, failed, min(len(futures) - done, _threads(client))))


def _task_fn() -> Callable[[dict[str, Any]], dict[str, Any]]:
    from checker_cad.pipeline.study_variant import run_variant

    return run_variant


def _task(spec: StudySpec, v: Variant, rows_dir: Path, var_dir: Path) -> dict[str, Any]:
    return {"key": v.key, "command": spec.command, "input": spec.input_path,
            "kwargs": v.kwargs, "params": v.params,
            "kit": spec.kit if v.kit is None else v.kit,  # a variant's own kit options
            "folder": str((var_dir / v.key).resolve()),
            "row": str((rows_dir / f"{v.key}.json").resolve())}


def _state(report: StudyReport, done: int, failed: int, running: int) -> dict[str, Any]:
    return {"total": report.total, "skipped": report.skipped, "done": done, "failed": failed,
            "running": running, "dashboard": report.dashboard}


def _threads(client: Any) -> int:
    try:
        return max(1, sum(client.nthreads().values()))
    except Exception:  # noqa: BLE001 - only for the progress display
        return 1


# --------------------------------------------------------------------------- the cluster
class _connect:
    """The given client, a client of ``scheduler``, or a LocalCluster (closed on exit)."""

    def __init__(self, client: Any, scheduler: str | None, workers: int) -> None:
        self.client, self.scheduler, self.workers = client, scheduler, workers
        self.owned: list[Any] = []

    def __enter__(self) -> Any:
        if self.client is not None:
            return self.client
        import dask
        from distributed import Client, LocalCluster

        if self.scheduler:
            try:
                with dask.config.set({"distributed.comm.timeouts.connect": f"{CONNECT_TIMEOUT_S}s"}):
                    c = Client(self.scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
            except (OSError, TimeoutError, ValueError) as err:
                raise StudyError(f"cannot reach the Dask scheduler at {self.scheduler} within "
                                 f"{CONNECT_TIMEOUT_S:g} s ({type(err).__name__}: {err}); is "
                                 "`dask scheduler` running there?") from None
            self.owned = [c]
            return c
        cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.WARNING)
        c = Client(cluster)
        self.owned = [c, cluster]
        return c

    def __exit__(self, *exc: object) -> None:
        for thing in self.owned:
            try:
                thing.close()
            except Exception as err:  # noqa: BLE001 - closing after a lost scheduler
                log.debug("closing %s: %s", type(thing).__name__, err)


def _dashboard(client: Any) -> str | None:
    """The dashboard's address when the scheduler serves one."""
    try:
        if "dashboard" not in client.scheduler_info().get("services", {}):
            return None
        return client.dashboard_link or None
    except Exception:  # noqa: BLE001 - no dashboard (bokeh missing, or none served)
        return None


# --------------------------------------------------------------------------- the folder
def _claim(out: Path, spec: StudySpec, force: bool) -> None:
    """Make ``out`` this study's folder; refuse another study's unless ``force``."""
    from checker_cad.io import atomic_write_json

    if out.exists() and not out.is_dir():
        raise StudyError(f"--out {out} exists and is not a folder")
    path = out / STUDY_FILE
    if path.is_file():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except ValueError:
            old = {}
        if old.get("study_id") != spec.study_id:
            if not force:
                raise StudyError(
                    f"--out {out} holds another study's results (from {old.get('spec', '?')}, "
                    f"{len(old.get('variants', []))} variants); give a new folder, or --force "
                    "to replace them")
            _remove_others(out, {v.key for v in spec.variants})
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, {
        "schema": SCHEMA, "study_id": spec.study_id, "spec": spec.source,
        "command": spec.command, "base": {spec.base_kind: spec.base},
        "input_sha256": spec.input_sha256, "varied": spec.varied, "fixed": spec.fixed,
        "variants": [{"key": v.key, "params": v.params, "argv": v.argv} for v in spec.variants],
    })


def _remove_others(out: Path, keep: set[str]) -> None:
    """With --force: the other study's rows and variant folders (only ours, by their keys)."""
    for row in (out / "rows").glob("*.json"):
        if row.stem not in keep:
            row.unlink()
    for folder in (out / "variants").glob("*"):
        if folder.is_dir() and folder.name not in keep:
            shutil.rmtree(folder)


def _rows(out: Path, spec: StudySpec) -> list[dict[str, Any]]:
    rows = []
    for index, v in enumerate(spec.variants, start=1):
        p = out / "rows" / f"{v.key}.json"
        if p.is_file():
            rows.append({"variant": index, **json.loads(p.read_text(encoding="utf-8"))})
    return rows


def _counts(out: Path, spec: StudySpec) -> dict[str, int]:
    counts: dict[str, int] = {}
    for r in _rows(out, spec):
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    return counts


def write_results(out: str | Path, spec: StudySpec) -> list[str]:
    """Rebuild ``results.parquet``, ``results.csv``, ``contact_sheet.png`` and ``pareto.png``
    from the rows on disk; returns the file names written (none without a row)."""
    from checker_cad.io.study_results import write_results_csv, write_results_parquet
    from checker_cad.render.study_plots import render_contact_sheet, render_pareto

    out = Path(out)
    rows = _rows(out, spec)
    if not rows:
        return []
    write_results_parquet(out / "results.parquet", rows)
    write_results_csv(out / "results.csv", rows)
    title = f"{spec.command} {spec.base_kind}={spec.base}: {len(rows)} of {len(spec.variants)} variants"
    render_contact_sheet(out / "contact_sheet.png", rows, sort_by=spec.sort_by,
                         params=spec.varied, title=title + f", sorted by {spec.sort_by}")
    render_pareto(out / "pareto.png", rows, *spec.pareto)
    return ["results.parquet", "results.csv", "contact_sheet.png", "pareto.png"]
