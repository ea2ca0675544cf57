"""A ``panelize`` run stopped by its time limit: the report of how far it got.

:func:`write_time_limited` writes ``report.json`` (``status: "time limit"``, the ``stage``
reached, the seconds) and, when the run had a pattern already, ``preview.png`` of it, into
the run's folder (one swap, like every run; the previous run's kit files are not kept next
to a report that did not make them). ``checker-cad panelize`` then exits 1.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["WRITE_RESERVE_FRACTION", "WRITE_RESERVE_S", "TimeLimitReport", "compute_limit",
           "write_time_limited"]

#: seconds of a ``--time-limit`` kept for writing the time-limited report and its preview
#: (:func:`~checker_cad.render.preview.render_quick_preview`: 0.1-0.3 s for up to a thousand
#: quads at load 5, and the report), and for the stage running at the deadline to notice it
#: (0.3-0.5 s measured: the region plan, a region's optimiser) ...
WRITE_RESERVE_S = 2.5

#: ... but never more than this fraction of the limit
WRITE_RESERVE_FRACTION = 0.25


def compute_limit(time_limit: float | None) -> float | None:
    """The seconds of ``time_limit`` the computing stages (reading, meshing, optimising, the
    kit's start) may use: the rest is kept for :func:`write_time_limited`, so that a run
    stopped at its limit still ends by it (None: no limit)."""
    if time_limit is None:
        return None
    return float(time_limit) - min(WRITE_RESERVE_S, WRITE_RESERVE_FRACTION * float(time_limit))


@dataclass
class TimeLimitReport:
    """What a time-limited run wrote; :meth:`to_json` is ``report.json``.

    Attributes
    ----------
    input : str
    stage : str
        The stage reached when the limit ran out (:func:`checker_cad.deadline.current_stage`).
    time_limit, elapsed : float
        Seconds.
    result : CheckerboardResult or RegionsResult or None
        What the run had made (its regions so far), None when it stopped before a pattern.
    files : list of str
        The files written.
    """

    input: str
    stage: str
    time_limit: float
    elapsed: float
    result: Any = None
    files: list[str] = field(default_factory=list)
    seal: dict[str, Any] = field(default_factory=dict)
    time_limited: bool = True

    success = False

    @property
    def message(self) -> str:
        had = "no pattern yet" if self.result is None else \
            f"a pattern of {self.result.mesh.n_faces} quads so far (preview.png), no kit"
        return (f"time limit of {self.time_limit:g} s reached during '{self.stage}' after "
                f"{self.elapsed:.1f} s: {had}; give a larger --time-limit or a coarser "
                "--edge-length")

    def to_json(self) -> dict[str, Any]:
        from checker_cad.io.jsonsafe import json_safe

        out: dict[str, Any] = {"status": "time limit", "success": False, "stage": self.stage,
                               "time_limit": self.time_limit, "elapsed": self.elapsed,
                               "message": self.message, "input": self.input,
                               "kit": "not written"}
        if self.result is not None:
            out.update(_cheap_figures(self.result))
        out["files"] = sorted({*self.files, "report.json", "manifest.json"})
        out.update(self.seal)
        return json_safe(out)


def _cheap_figures(result: Any) -> dict[str, Any]:
    """What the run had made, from the result's fields only: ``result.report()`` projects
    every pattern vertex and measures the principal alignment again (seconds on a
    multi-face shape), which a run out of time cannot spend."""
    mesh = result.mesh
    out: dict[str, Any] = {"pattern": result.metrics.to_dict(),
                           "meshing": {"n_faces": int(mesh.n_faces),
                                       "n_vertices": int(mesh.n_vertices)}}
    if hasattr(result, "region_reports"):  # RegionsResult
        out["meshing"].update(method="regions", n_regions=len(result.regions))
        out.update(regions=result.region_reports(), skipped_regions=list(result.skipped),
                   merged_regions=list(result.plan.get("merged", [])),
                   finer_regions=list(result.plan.get("finer", [])),
                   region_plan={k: v for k, v in result.plan.items()
                                if k not in ("merged", "finer", "skipped")},
                   iterations=int(result.iterations),
                   max_abs_cos=max(float(r.optimised.result.max_abs_cos) for r in result.regions),
                   max_planarity=max(float(r.optimised.result.max_planarity)
                                     for r in result.regions))
        return out
    res = result.optimised.result
    out["meshing"].update(method=result.control.method,
                          edge_length=float(result.control.edge_length))
    out.update(iterations=int(result.optimised.iterations), max_abs_cos=float(res.max_abs_cos),
               max_planarity=float(result._max_planarity()))
    return out


def write_time_limited(run: Any, input_path: Path, stage: str, time_limit: float,
                       elapsed: float, result: Any = None) -> TimeLimitReport:
    """Write the report (and the preview of ``result``, if any) of a run stopped at its
    time limit into the entered :class:`~checker_cad.io.runfolder.RunFolder` ``run``."""
    from checker_cad.pipeline.folders import finish_run, run_id

    report = TimeLimitReport(str(input_path), stage, float(time_limit), float(elapsed), result)
    files: dict[str, str] = {}
    if result is not None:  # the fast preview: matplotlib's took 4.3 s of a 10 s limit (load 5)
        from checker_cad.render.preview import render_quick_preview

        render_quick_preview(run.staging / "preview.png", result.pattern,
                             title=f"checker-cad panelize {input_path.name}",
                             subtitle=f"time limit reached during {stage}: not finished")
        files["preview"] = "preview.png"
        report.files.append("preview.png")
    rid = run_id("panelize-time-limit", [input_path], stage=stage, time_limit=time_limit)
    finish_run(run, report, files=files, rid=rid)
    return report
