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

__all__ = ["TimeLimitReport", "write_time_limited"]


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
            figures = self.result.report()
            for key in ("meshing", "regions", "skipped_regions", "merged_regions",
                        "finer_regions", "region_plan", "iterations", "max_abs_cos",
                        "max_planarity", "pattern"):
                if key in figures:
                    out[key] = figures[key]
        out["files"] = sorted({*self.files, "report.json", "manifest.json"})
        out.update(self.seal)
        return json_safe(out)


def write_time_limited(run: Any, input_path: Path, stage: str, time_limit: float,
                       elapsed: float, result: Any = None) -> TimeLimitReport:
    """Write the report (and the preview of ``result``, if any) of a run stopped at its
    time limit into the entered :class:`~checker_cad.io.runfolder.RunFolder` ``run``."""
    from checker_cad.pipeline.folders import finish_run, run_id

    report = TimeLimitReport(str(input_path), stage, float(time_limit), float(elapsed), result)
    files: dict[str, str] = {}
    if result is not None:
        from checker_cad.render import render_preview

        render_preview(run.staging / "preview.png", result.pattern, control=result.mesh,
                       title=f"checker-cad panelize {input_path.name}",
                       subtitle=f"time limit reached during {stage}: not finished")
        files["preview"] = "preview.png"
        report.files.append("preview.png")
    rid = run_id("panelize-time-limit", [input_path], stage=stage, time_limit=time_limit)
    finish_run(run, report, files=files, rid=rid)
    return report
