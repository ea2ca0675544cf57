"""write_kit: thicken a pattern and write kit.step, kit.stl and manifest.json (+ preview.png)."""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal, Mapping

import numpy as np
from numpy.typing import NDArray

from checker_cad.fabrication.exporters import EXPORTERS, KIT_KEYS, PANEL_FORMATS, file_names

__all__ = ["KitResult", "write_kit", "KIT_FILES"]

log = logging.getLogger("checker_cad.fabrication.kit")

#: the file names write_kit owns in its output folder (from the exporters registry)
KIT_FILES = dict(zip(KIT_KEYS, file_names(*KIT_KEYS)))

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class KitResult:
    """What :func:`write_kit` wrote.

    Attributes
    ----------
    panels : list of Panel
    paths : dict of str to Path
        ``step``, ``stl``, ``manifest`` (and ``preview`` when rendered).
    gap : float
        Joint gap used.
    total_volume : float
    timings : dict of str to float
        Seconds per stage (``thicken``, ``step``, ``stl``, ``manifest``, ``preview``).
    """

    panels: list = field(repr=False)
    paths: dict
    gap: float
    total_volume: float
    timings: dict

    @property
    def n_panels(self) -> int:
        return len(self.panels)


def write_kit(
    out_dir: str | os.PathLike[str],
    pattern: Any,
    normals: NDArray[np.float64],
    thickness: float,
    metrics: Any = None,
    *,
    gap: float | None = None,
    extrusion: Literal["auto", "vertex"] = "auto",
    align: Literal["bottom", "center", "top"] = "bottom",
    units: str = "mm",
    step: bool = True,
    stl: bool = True,
    step_names: bool = True,
    preview: bool = False,
    control: Any = None,
    title: str | None = None,
    extra: Mapping[str, Any] | None = None,
    extra_files: Mapping[str, str] | None = None,
    progress: Progress | None = None,
) -> KitResult:
    """Thicken ``pattern`` into panels and write the fabrication kit into ``out_dir``.

    Writes (atomically, overwriting only these names) ``kit.step`` (one solid per panel),
    ``kit.stl`` (all panels, watertight), ``manifest.json`` and, with ``preview=True``,
    ``preview.png``.  Other files in ``out_dir`` are never touched.

    Parameters
    ----------
    out_dir : path-like
        Output folder (created if missing).
    pattern : checker_cad.mesh.Pattern
    normals : (p, 3) float64
        Unit surface normal at every pattern vertex, consistently oriented (panels grow along it).
    thickness : float
        Panel thickness (> 0, model units).
    metrics : PatternMetrics or mapping, optional
        Stored under ``"metrics"`` in the manifest (``.to_dict()`` is used when present).
    gap, extrusion, align
        See :func:`checker_cad.fabrication.thicken_pattern`.
    units : str
        Length unit recorded in the manifest (STEP is written in mm).
    step, stl : bool
        Write ``kit.step`` / ``kit.stl`` (STEP costs ~10 ms per panel; skip it for quick
        iterations on large kits).
    step_names : bool
        Name and colour every STEP solid (an XCAF assembly), see :func:`write_step`.
    preview : bool
        Also render ``preview.png`` (:func:`checker_cad.render.render_preview`).
    control : QuadMesh, optional
        Control mesh drawn thinly in the preview.
    title : str, optional
        Preview title.
    extra : mapping, optional
        More top-level manifest entries.
    extra_files : mapping, optional
        More entries for the manifest's ``"files"`` map (e.g. ``{"pattern": "pattern.json"}``
        for files the caller writes into the same folder).
    progress : callable, optional
        ``progress(stage, n_done, n_total)`` with stages ``"panels"`` and ``"step"``.

    Returns
    -------
    KitResult

    Raises
    ------
    ExportError
        A panel that is not a closed manifold / valid OCP solid, or a writer failing.

    Examples
    --------
    >>> kit = write_kit("out", pattern, normals, thickness=40.0, metrics=pattern_metrics(pattern))  # doctest: +SKIP
    >>> kit.paths["step"]  # doctest: +SKIP
    PosixPath('out/kit.step')
    """
    from checker_cad.fabrication.manifest import build_manifest, write_manifest
    from checker_cad.fabrication.panels import thicken_pattern

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}

    def stage(name: str) -> Callable[[int, int], None] | None:
        if progress is None:
            return None
        return lambda done, total: progress(name, done, total)

    t0 = time.perf_counter()
    panels = thicken_pattern(pattern, normals, thickness, gap=gap, extrusion=extrusion,
                             align=align, progress=stage("panels"))
    timings["thicken"] = time.perf_counter() - t0
    used_gap = float(panels[0].gap) if panels else float(gap or 0.0)
    formats = {**{key: True for key in PANEL_FORMATS}, "step": step, "stl": stl}
    options: dict[str, dict[str, Any]] = {"step": {"names": step_names, "progress": stage("step")}}
    wanted = {**formats, "manifest": True}
    paths = {key: out / KIT_FILES[key] for key, on in wanted.items() if on}

    # the panel formats of the registry, each with its own info in the manifest
    infos: dict[str, dict[str, Any] | None] = {key: None for key in PANEL_FORMATS}
    for key in PANEL_FORMATS:
        if formats[key]:
            t0 = time.perf_counter()
            infos[key] = EXPORTERS[key].write(paths[key], panels, **options.get(key, {}))
            timings[key] = time.perf_counter() - t0
    if preview:
        from checker_cad.render import render_preview

        t0 = time.perf_counter()
        paths["preview"] = out / KIT_FILES["preview"]
        render_preview(paths["preview"], pattern, control=control, title=title)
        timings["preview"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    files = {key: path.name for key, path in paths.items() if key != "manifest"}
    files.update(dict(extra_files or {}))
    manifest = build_manifest(
        panels,
        metrics if metrics is not None else {},
        files=files,
        units=units,
        extra={
            "gap": used_gap,
            "extrusion": extrusion,
            "align": align,
            **infos,
            "timings_s": dict(timings),
            **dict(extra or {}),
        },
    )
    write_manifest(paths["manifest"], manifest)
    timings["manifest"] = time.perf_counter() - t0
    total_volume = float(sum(p.volume for p in panels))
    log.info("kit: %d panels into %s (%s)", len(panels), out,
             ", ".join(f"{k} {v:.2f}s" for k, v in timings.items()))
    return KitResult(panels=panels, paths=paths, gap=used_gap, total_volume=total_volume,
                     timings=timings)
