"""write_kit: thicken a pattern and write the fabrication kit, all or nothing.

The files are those of the kit rows of the exporters registry
(:func:`~checker_cad.fabrication.exporters.kit_exporters`): ``kit.step``, ``kit.stl``,
``kit.3mf``, ``manifest.csv``, ``preview.png`` and ``manifest.json`` (last: it holds the run id
and the sha256 of every other file). They are written into a staging folder and swapped in
(:class:`~checker_cad.io.runfolder.RunFolder`), so the output folder holds either the previous
complete kit or the new one.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Collection, Literal, Mapping

import numpy as np
from numpy.typing import NDArray

from checker_cad.fabrication.kit_lanes import run_writers, start_lane, stop_lane, use_side_lane
from checker_cad.fabrication.exporters import (
    EXPORTERS,
    KIT_KEYS,
    KitContext,
    file_names,
    kit_exporters,
)

__all__ = ["KitResult", "write_kit", "KIT_FILES", "KIT_OWNED"]

log = logging.getLogger("checker_cad.fabrication.kit")

#: the file names write_kit owns in its output folder (from the exporters registry)
KIT_FILES = dict(zip(KIT_KEYS, file_names(*KIT_KEYS)))
#: every name a run may own in an output folder: the registry's files, and ``panels/``
KIT_OWNED = frozenset({e.filename for e in EXPORTERS.values()} | {"panels"})

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class KitResult:
    """What :func:`write_kit` wrote.

    Attributes
    ----------
    panels : list of Panel
    files : dict of str to str
        Key -> file name in :attr:`folder` (``step``, ``stl``, ..., ``manifest``).
    folder : Path
        Where the files are (the output folder once committed).
    gap : float
        Joint gap used.
    total_volume : float
    timings : dict of str to float
        Seconds per stage (``thicken`` and one per file key).
    manifest : dict
        The manifest as written.
    """

    panels: list = field(repr=False)
    files: dict
    folder: Path
    gap: float
    total_volume: float
    timings: dict
    manifest: dict = field(default_factory=dict, repr=False)

    @property
    def n_panels(self) -> int:
        return len(self.panels)

    @property
    def paths(self) -> dict[str, Path]:
        """Key -> path of every file written (the manifest included)."""
        return {key: self.folder / name for key, name in self.files.items()}

    def moved(self, folder: Path) -> KitResult:
        """The same kit, its files now in ``folder`` (after the staging folder is swapped in)."""
        import dataclasses

        return dataclasses.replace(self, folder=Path(folder))


def write_kit(
    out_dir: Any,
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
    subtitle: str | None = None,
    density: float | None = None,
    run_id: str | None = None,
    formats: Collection[str] | None = None,
    options: Mapping[str, Any] | None = None,
    extra: Mapping[str, Any] | None = None,
    extra_files: Mapping[str, str] | None = None,
    progress: Progress | None = None,
) -> KitResult:
    """Thicken ``pattern`` into panels and write the fabrication kit into ``out_dir``.

    Writes the kit exporters' files (``kit.step``, ``kit.stl``, ``kit.3mf``, ``manifest.csv``,
    ``preview.png`` with ``preview=True``, and ``manifest.json``) all or nothing: into a staging
    folder swapped in as ``out_dir`` at the end; other files in ``out_dir`` (e.g. a
    ``control.obj`` the caller wrote) are kept, the previous kit's files are replaced as a
    whole. Given a
    :class:`~checker_cad.io.runfolder.RunFolder` (a caller writing more files in the same
    run), the kit goes into its staging folder and the caller commits.

    Parameters
    ----------
    out_dir : path-like or RunFolder
        Output folder (created if missing).
    pattern : checker_cad.mesh.Pattern
    normals : (p, 3) float64
        Unit surface normal at every pattern vertex, consistently oriented (panels grow along it).
    thickness : float
        Panel thickness (> 0, model units).
    metrics : PatternMetrics or mapping, optional
        Stored under ``"metrics"`` in the manifest (``.to_dict()`` is used when present).
    gap, extrusion, align
        See :func:`checker_cad.fabrication.thicken_pattern` (``gap`` must be > 0 when given).
    units : str
        Length unit recorded in the manifest, the BOM and the 3MF (STEP is written in mm).
    step, stl : bool
        Write ``kit.step`` / ``kit.stl``.
    step_names : bool
        Name and colour every STEP solid (an XCAF assembly), see :func:`write_step`.
    preview : bool
        Also render ``preview.png`` (:func:`checker_cad.render.render_preview`).
    control : QuadMesh, optional
        Control mesh drawn thinly in the preview.
    title : str, optional
        Preview title.
    subtitle : str, optional
        Preview subtitle (default: the face counts).
    density : float, optional
        Mass per cubed length unit: the BOM's ``mass`` column.
    run_id : str, optional
        Recorded in the manifest (default: a hash of the panels and options, so the same kit
        gets the same id).
    formats : collection of str, optional
        Only these kit keys (``manifest`` is always written).
    options : mapping, optional
        More exporter options (:attr:`KitContext.options`), e.g. those of added exporters.
    extra : mapping, optional
        More top-level manifest entries.
    extra_files : mapping, optional
        Files the caller wrote into the same (staging) folder, key -> name, e.g.
        ``{"pattern": "pattern.json"}``: listed and checksummed in the manifest.
    progress : callable, optional
        ``progress(stage, n_done, n_total)`` with stages ``"panels"`` and ``"step"``.

    Returns
    -------
    KitResult

    Raises
    ------
    ExportError
        A panel that is not a closed manifold / valid OCP solid (named), a writer failing, a
        locked output folder; the previous kit is then left as it was.
    ParameterError
        ``thickness <= 0`` or ``gap <= 0``.
    """
    from checker_cad.io.runfolder import RunFolder

    args = dict(gap=gap, extrusion=extrusion, align=align, units=units, step=step, stl=stl,
                step_names=step_names, preview=preview, control=control, title=title,
                subtitle=subtitle, density=density, run_id=run_id, formats=formats, options=options, extra=extra,
                extra_files=extra_files, progress=progress)
    _check_values(thickness, gap, density)
    _check_geometry(pattern, normals)
    if isinstance(out_dir, RunFolder):
        return _write_into(out_dir.staging, pattern, normals, thickness, metrics, **args)
    # alone, the kit replaces only the kit's files: the caller's others (control.obj...) stay
    owned = {e.filename for _, e in kit_exporters()} | {"panels"}
    with RunFolder(out_dir, owned=owned, run_id=run_id or "kit", inherit=False) as run:
        kit = _write_into(run.staging, pattern, normals, thickness, metrics, **args)
        run.commit()
    return kit.moved(run.out)


def _check_values(thickness: float, gap: float | None, density: float | None) -> None:
    from checker_cad.errors import ParameterError

    if not np.isfinite(thickness) or thickness <= 0:
        raise ParameterError(f"thickness must be > 0, got {thickness!r}")
    if gap is not None and (not np.isfinite(gap) or gap <= 0):
        raise ParameterError(f"the joint gap must be > 0 (panels would touch and the STL "
                             f"would not be watertight), got {gap!r}")
    if density is not None and (not np.isfinite(density) or density <= 0):
        raise ParameterError(f"density must be > 0, got {density!r}")


def _check_geometry(pattern: Any, normals: Any) -> None:
    """:class:`ExportError` naming the pattern vertices whose position or normal is not finite
    (a kit of them would be garbage, and its previews cannot be drawn)."""
    from checker_cad.errors import ExportError

    P = np.asarray(pattern.vertices, dtype=np.float64)
    N = np.asarray(normals, dtype=np.float64)
    bad = ~np.isfinite(P).all(axis=1)
    if N.shape == P.shape:
        bad |= ~np.isfinite(N).all(axis=1)
    if np.any(bad):
        ids = np.flatnonzero(bad)
        raise ExportError(f"{len(ids)} pattern vertices have a non-finite position or normal "
                          f"(first: {', '.join(str(int(i)) for i in ids[:5])}): no panel can be "
                          "made from them; the optimisation diverged or the input is broken")


def _write_into(folder: Path, pattern: Any, normals: Any, thickness: float, metrics: Any, *,
                gap: float | None, extrusion: str, align: str, units: str, step: bool,
                stl: bool, step_names: bool, preview: bool, control: Any, title: str | None,
                subtitle: str | None, density: float | None, run_id: str | None, formats: Collection[str] | None,
                options: Mapping[str, Any] | None, extra: Mapping[str, Any] | None,
                extra_files: Mapping[str, str] | None, progress: Progress | None
                ) -> KitResult:
    """Thicken, build the manifest, run the kit exporters into ``folder``."""
    o = dict(options or {})  # joints: options joint, offset, clash_check (fabrication.joints)
    opts: dict[str, Any] = {"step": step, "stl": stl, "step_names": step_names,
                            "preview": preview, "control": control, "title": title,
                            "subtitle": subtitle, "density": density, **o}
    n_faces = len(np.asarray(pattern.black).reshape(-1, 4)) + len(pattern.white)
    fork = use_side_lane(o.get("parallel", "auto"), n_faces)
    # preview.png needs the pattern only: rendered in a child while the panels are made
    early = _start_preview(folder, pattern, normals, units, float(thickness), opts, formats,
                           fork)
    try:
        return _make_and_write(folder, pattern, normals, thickness, metrics, gap=gap,
                               extrusion=extrusion, align=align, units=units, run_id=run_id,
                               formats=formats, options=options, opts=opts, extra=extra,
                               extra_files=extra_files, progress=progress, fork=fork,
                               early=early)
    except BaseException:
        if early is not None:
            stop_lane(early)  # (a no-op when the writers stopped it)
        raise


def _make_and_write(folder: Path, pattern: Any, normals: Any, thickness: float, metrics: Any,
                    *, gap: float | None, extrusion: str, align: str, units: str,
                    run_id: str | None, formats: Collection[str] | None,
                    options: Mapping[str, Any] | None, opts: dict[str, Any],
                    extra: Mapping[str, Any] | None, extra_files: Mapping[str, str] | None,
                    progress: Progress | None, fork: bool, early: Any) -> KitResult:
    """The panels, the manifest, and every kit file (``early``: the lane already rendering
    ``preview.png``)."""
    from checker_cad.errors import ExportError
    from checker_cad.fabrication.joints import make_panels
    from checker_cad.fabrication.manifest import build_manifest

    o = dict(options or {})
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    stage = None if progress is None else (lambda d, t: progress("panels", d, t))
    try:
        panels, joint_info = make_panels(
            pattern, normals, thickness, joint=o.get("joint") or "gap", offset=o.get("offset"),
            gap=gap, extrusion=extrusion, align=align, clash_check=o.get("clash_check", True),
            progress=stage, drop_inverted=bool(o.get("drop_inverted", False)))
    except ExportError as err:
        limit, face = max_thickness(pattern, normals)
        # a face that turns over at once is degenerate, not too thin: keep the panel's message
        if 0.01 * thickness < limit <= thickness:
            raise ExportError(
                f"thickness {thickness:g} is too thick for this pattern: along the normals the "
                f"top face of panel {face} turns over (self-intersects) from a thickness of "
                f"{limit:.4g}; use a thickness below that or a smoother pattern ({err})") from err
        raise
    timings["thicken"] = time.perf_counter() - t0
    # the joint actually used: slivers get less than the nominal gap (their panels say so)
    used_gap = max(float(p.gap) for p in panels) if panels else float(gap or 0.0)
    # the exporters' own options (scalars) go under "options", away from the manifest's keys
    # (not ``parallel``: how the files are written, not what they hold)
    extra_opts = {k: v for k, v in (options or {}).items()
                  if isinstance(v, (str, int, float, bool, type(None))) and k != "parallel"}
    recorded = {"gap": used_gap, "extrusion": extrusion, "align": align,
                "density": opts["density"],
                **({"options": extra_opts} if extra_opts else {})}
    rid = run_id or kit_run_id(panels, units, recorded)
    joints = {"gap_min": min((float(p.gap) for p in panels), default=used_gap),
              "reduced_joints": [int(p.id) for p in panels if p.gap < used_gap]}
    manifest = build_manifest(panels, metrics if metrics is not None else {}, units=units,
                              extra={"run_id": rid, **recorded, **joint_info, **joints,
                                     **dict(extra or {})})
    ctx = KitContext(folder=Path(folder), pattern=pattern, normals=normals, panels=panels,
                     units=units, thickness=float(thickness), gap=used_gap, options=opts,
                     manifest=manifest, files=dict(extra_files or {}), progress=progress)
    chosen = [(key, e, e.kit_writer()) for key, e in kit_exporters(formats)
              if key != "manifest"]
    chosen = [(key, e, w) for key, e, w in chosen if w.enabled(ctx)]
    last = EXPORTERS["manifest"]
    chosen.append(("manifest", last, last.kit_writer()))
    # the renderers in forked children meanwhile, from 400 panels on 2+ cores (kit_lanes)
    for _, _, writer in chosen:
        writer.prepare(ctx)
    run_writers(chosen[:-1], ctx, timings, fork=fork, early=early)
    for key in ("step", "stl", "3mf"):  # the panel formats' info, None when not written
        manifest[key] = ctx.infos.get(key)
    manifest.update(ctx.infos)  # every exporter's info under its key
    chosen[-1][2].write(ctx.folder / last.filename, ctx)
    files = {**ctx.files, "manifest": last.filename}
    total_volume = float(sum(p.volume for p in panels))
    log.info("kit: %d panels into %s (%s)", len(panels), folder,
             ", ".join(f"{k} {v:.2f}s" for k, v in timings.items()))
    return KitResult(panels=panels, files=files, folder=Path(folder), gap=used_gap,
                     total_volume=total_volume, timings=timings, manifest=ctx.manifest)


def _start_preview(folder: Path, pattern: Any, normals: Any, units: str, thickness: float,
                   opts: dict[str, Any], formats: Collection[str] | None, fork: bool) -> Any:
    """The lane rendering ``preview.png`` (a forked child), or None (no fork, no preview)."""
    if not fork:
        return None
    chosen = [(key, e, e.kit_writer()) for key, e in kit_exporters(formats) if key == "preview"]
    ctx = KitContext(folder=Path(folder), pattern=pattern, normals=normals, panels=[],
                     units=units, thickness=thickness, gap=0.0, options=opts)
    chosen = [c for c in chosen if c[2].enabled(ctx)]
    return start_lane(chosen, ctx) if chosen else None


def max_thickness(pattern: Any, normals: NDArray[np.float64]) -> tuple[float, int]:
    """The thickness from which a panel's top face, its corners moved along ``normals``,
    turns over (self-intersects), and that panel's id (``inf, -1`` when none does).

    For a face with corners ``p_i`` and normals ``d_i`` the vector area of ``p_i + s d_i`` is
    ``A + s B + s^2 C``; its component along ``A`` is a quadratic in ``s`` whose smallest
    positive root is where the face turns over.
    """
    P = np.asarray(pattern.vertices, dtype=np.float64)
    D = np.asarray(normals, dtype=np.float64)
    faces = [np.asarray(f, np.int64) for f in np.asarray(pattern.black)] + \
        [np.asarray(f, np.int64) for f in pattern.white]
    best, which = np.inf, -1
    for k, f in enumerate(faces):
        p, d = P[f], D[f]
        pn, dn = np.roll(p, -1, axis=0), np.roll(d, -1, axis=0)
        A = 0.5 * np.cross(p, pn).sum(axis=0)
        B = 0.5 * (np.cross(p, dn) + np.cross(d, pn)).sum(axis=0)
        C = 0.5 * np.cross(d, dn).sum(axis=0)
        roots = np.roots([C @ A, B @ A, A @ A]) if abs(C @ A) + abs(B @ A) > 0 else []
        pos = [float(r.real) for r in roots if abs(r.imag) < 1e-12 and r.real > 0]
        if pos and min(pos) < best:
            best, which = min(pos), k
    return best, which


def kit_run_id(panels: Any, units: str, options: Mapping[str, Any]) -> str:
    """A run id made from the kit's content: the hash of every panel's vertices and faces, the
    units and the options (16 hex digits). The same input and options give the same id, so
    the manifest is byte-reproducible."""
    import hashlib
    import json

    digest = hashlib.sha256()
    digest.update(json.dumps({"units": units, **options}, sort_keys=True, default=str).encode())
    for p in panels:
        digest.update(np.ascontiguousarray(p.V, dtype=np.float64).tobytes())
        digest.update(np.ascontiguousarray(p.F, dtype=np.int64).tobytes())
    return digest.hexdigest()[:16]
