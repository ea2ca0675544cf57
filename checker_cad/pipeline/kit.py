"""The panel kit of a checkerboard result: its defaults and its fallback ladder.

:func:`default_thickness` is the thickness used when none is given
(:data:`DEFAULT_THICKNESS_FRACTION` of the control mesh's mean edge length), :func:`input_units`
the unit of an input file's numbers, and :func:`write_kit_with_fallback` writes the kit with
plate prisms, falling back to panels along the surface normals and then to a joint a quarter
of the thinnest black panel wide (:class:`KitOutcome`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from checker_cad.limits import DEFAULT_MAX_QUADS, TimeBudget

__all__ = ["DEFAULT_THICKNESS_FRACTION", "KIT_OPTION_DEFAULTS", "KitOutcome", "KitReport",
           "default_thickness", "input_units", "kit_from_pattern", "kit_options",
           "read_kit_pattern", "write_kit_with_fallback"]

# the package's one logger
log = logging.getLogger("checker_cad.pipeline")

#: panel thickness when none is given, as a fraction of the control mesh's mean edge length
DEFAULT_THICKNESS_FRACTION = 0.1

#: without a joint gap of the user's, a kit that fails along the normals is tried once more
#: with a joint of this fraction of the thinnest black panel's shortest side
THIN_PANEL_GAP_FRACTION = 0.25


#: the fabrication options of every kit (``checker-cad kit``, ``panelize``, ``demo``) and their
#: defaults, in the order the manifest records them (``write_kit(options=...)``)
KIT_OPTION_DEFAULTS: dict[str, Any] = {
    "joint": "gap",          # gap | mitre (fabrication.joints)
    "offset": None,          # outside (default) | inside | centred
    "sheet": None,           # (W, H) of the cut sheets (default: cutsheets.default_sheet)
    "stl_per": "class",      # panels/: one STL per congruence class | per panel
    "mirror": False,         # congruence classes also group mirror images
    "congruence_tol": None,  # largest corner deviation within a class (default: relative)
}


#: the choices of the kit's string options
KIT_OPTION_CHOICES: dict[str, tuple[str, ...]] = {
    "joint": ("gap", "mitre"), "offset": ("outside", "inside", "centred"),
    "stl_per": ("class", "panel")}


def kit_options(options: Mapping[str, Any] | None = None, **given: Any) -> dict[str, Any]:
    """The kit's fabrication options: every one of :data:`KIT_OPTION_DEFAULTS`, from
    ``options`` and ``given`` where not None and the default otherwise, then any other
    exporter options of ``options`` (``parallel``, ``sheet_spacing``...) as given. The one
    place the kit's defaults are filled in, so ``kit``, ``panelize`` and ``demo`` (CLI or
    Python) pass the same options for the same choices.

    Raises
    ------
    ParameterError
        A ``joint``, ``offset`` or ``stl_per`` not among its choices, or a ``sheet`` that is
        not two positive numbers.
    """
    from checker_cad.errors import ParameterError

    chosen = {**dict(options or {}), **given}
    out = {k: (d if chosen.get(k) is None else chosen[k]) for k, d in KIT_OPTION_DEFAULTS.items()}
    for name, choices in KIT_OPTION_CHOICES.items():
        if out[name] is not None and out[name] not in choices:
            raise ParameterError(f"kit option {name} = {out[name]!r}: choose from "
                                 + ", ".join(choices), name=name, value=out[name])
    if out["sheet"] is not None:
        try:
            sheet = tuple(float(x) for x in out["sheet"])
        except (TypeError, ValueError):
            sheet = ()
        if len(sheet) != 2 or not all(np.isfinite(x) and x > 0 for x in sheet):
            raise ParameterError(f"sheet must be two positive numbers W H, got {out['sheet']!r}",
                                 name="sheet", value=out["sheet"])
        out["sheet"] = sheet
    out["mirror"] = bool(out["mirror"])
    return {**out, **{k: v for k, v in chosen.items() if k not in out}}


def default_thickness(result: Any) -> float:
    """:data:`DEFAULT_THICKNESS_FRACTION` x the mean edge length of the initial control mesh
    (the mean over the regions of a :class:`~checker_cad.pipeline.regions.RegionsResult`)."""
    regions = getattr(result, "regions", None)
    if regions is not None:
        edge = float(np.mean([r.control.mesh.mean_edge_length for r in regions]))
    else:
        edge = float(result.control.mesh.mean_edge_length)
    return DEFAULT_THICKNESS_FRACTION * edge


def input_units(path: str | Path) -> str:
    """Length unit of an input file's numbers (pattern.json and control.obj keep them)."""
    suffix = Path(path).suffix.lower()
    if suffix in (".step", ".stp"):
        from checker_cad.adapters.inputs import step_length_unit

        return step_length_unit(path)[0]
    if suffix in (".iges", ".igs"):
        return "mm"  # OCP's IGES reader converts to mm
    return "model"  # BREP and mesh files carry no unit


@dataclass(frozen=True)
class KitOutcome:
    """The kit written by :func:`write_kit_with_fallback`.

    Attributes
    ----------
    kit : KitResult
    extrusion : str
        ``"auto"`` (plate prisms) or ``"vertex"`` (along the surface normals, the fallback).
    thickness_reduced_from : float or None
        The default thickness when it was too thick for the pattern (its panels would turn
        over) and the kit was made thinner (``kit.panels[0].thickness``); None otherwise.
    """

    kit: Any
    extrusion: str
    thickness_reduced_from: float | None = None


def write_kit_with_fallback(out: Any, result: Any, thickness: float, *, gap: float | None,
                            units: str, source: str | None, title: str | None,
                            subtitle: str | None = None,
                            progress: Callable[[str, int, int], None] | None = None,
                            run_id: str | None = None, density: float | None = None,
                            extra_files: dict[str, str] | None = None,
                            extra: dict[str, Any] | None = None,
                            thinner: bool = False,
                            options: Mapping[str, Any] | None = None) -> KitOutcome:
    """Write the kit files (:data:`~checker_cad.fabrication.kit.KIT_FILES`) for a result into
    ``out`` (a folder, or the :class:`~checker_cad.io.runfolder.RunFolder` of the whole run).

    ``options`` are the kit's fabrication options (:func:`kit_options`, defaults filled in).

    Planar prisms on an irregular mesh (white triangles, tilted plates) may need a gap larger
    than small panels allow, or fold: the panels are then made along the normals; when that
    fails too and no ``gap`` was given, with a joint of :data:`THIN_PANEL_GAP_FRACTION` of the
    thinnest black panel (orthogonality alone may squeeze some rectangles thinner than the
    default joint). With ``thinner`` (the thickness is the default, not the user's) a pattern
    whose panels turn over below ``thickness`` is made :data:`THINNER_FRACTION` x that limit
    thick instead (down to :data:`MIN_THICKNESS_FRACTION` x ``thickness``).

    Raises
    ------
    ExportError
        No kit could be made (the message says what to try).
    """
    from checker_cad.deadline import expired
    from checker_cad.errors import ExportError, OutputLockedError, ParameterError, WriteError
    from checker_cad.fabrication.kit import write_kit

    kw_thickness = thickness
    kw = dict(gap=gap, units=units, preview=True, control=result.mesh, title=title,
              subtitle=subtitle, progress=progress, run_id=run_id, density=density,
              extra_files=extra_files, options=kit_options(options))

    def attempt(extrusion: str, thickness: float = thickness, **more: Any) -> Any:
        if extrusion != "auto" or more or thickness != kw_thickness:
            if expired():  # a fallback attempt costs a whole kit: not past --time-limit
                raise ExportError("the time limit ran out before the kit's next attempt "
                                  f"(extrusion {extrusion!r}, thickness {thickness:.4g})")
        return write_kit(out, result.pattern, result.normals, thickness, result.metrics,
                         extrusion=extrusion, **{**kw, **more},
                         extra={"source": source, "extrusion_fallback": extrusion != "auto",
                                **dict(extra or {})})

    try:
        return KitOutcome(attempt("auto"), "auto")
    except (OutputLockedError, ParameterError, OSError, WriteError):
        raise  # not the panels' fault: no fallback helps
    except (ExportError, IndexError, ValueError) as err:
        log.warning("panel kit with plate prisms failed (%s); using extrusion='vertex'", err)
    try:
        try:
            return KitOutcome(attempt("vertex"), "vertex")
        except ExportError as err3:
            if gap is not None or kw["options"]["joint"] == "mitre" or expired():
                raise  # the user's gap is kept, mitred panels take none, no time is left
            thin = THIN_PANEL_GAP_FRACTION * _thinnest_side(result.pattern)
            log.warning("%s; retrying with a joint gap of %.3g", err3, thin)
            return KitOutcome(attempt("vertex", gap=thin), "vertex")
    except (ExportError, IndexError, ValueError) as err2:
        if thinner and not expired():
            got = _thinner_kit(result, thickness, attempt, err2)
            if got is not None:
                return got
        got = _kit_without_inverted(attempt, kw["options"], err2) if _inverted(err2) else None
        if got is not None:
            return got
        raise ExportError(
            f"the panel kit could not be made ({err2}); no kit file was written. Try a finer "
            "--edge-length, a thinner --thickness, a "
            "smaller --gap, or --ratio 1 (squares) when the control mesh is far from "
            "orthogonal diagonals"
        ) from err2


def _inverted(err: BaseException | None) -> bool:
    """Whether an error, or one it was raised from, is a panel of non-positive volume."""
    from checker_cad.errors import InvertedPanelError

    seen = 0
    while err is not None and seen < 8:
        if isinstance(err, InvertedPanelError):
            return True
        err, seen = err.__cause__ or err.__context__, seen + 1
    return False


def _kit_without_inverted(attempt: Callable[..., Any], options: Mapping[str, Any],
                          err: Exception) -> KitOutcome | None:
    """The last resort of :func:`write_kit_with_fallback`: the kit without its panels of
    non-positive volume, each named in the manifest's ``inside_out`` list (issue 15: a kit is
    written whenever the pattern converged), plate prisms first, then along the normals;
    None when that fails too or no time is left."""
    from checker_cad.deadline import expired
    from checker_cad.errors import ExportError

    for extrusion in ("auto", "vertex"):
        if expired():
            return None
        try:
            got = attempt(extrusion, options={**dict(options), "drop_inverted": True})
        except (ExportError, IndexError, ValueError) as err2:
            log.warning("kit without its inverted panels (%s) failed: %s", extrusion, err2)
            continue
        log.warning("%s; the kit leaves out its panels of non-positive volume (report.json "
                    "inside_out_dropped)", err)
        return KitOutcome(got, extrusion)
    return None


#: a default thickness too thick for the pattern is replaced by this fraction of its limit
THINNER_FRACTION = 0.8
#: ... but not below this fraction of the default (thinner panels are not worth making)
MIN_THICKNESS_FRACTION = 0.2


def _thinner_kit(result: Any, thickness: float, attempt: Callable[..., Any],
                 err: Exception) -> KitOutcome | None:
    """The kit at :data:`THINNER_FRACTION` x the thickness from which a panel turns over, when
    that is below ``thickness`` and above :data:`MIN_THICKNESS_FRACTION` of it; None when it
    is not or the kit fails there too."""
    from checker_cad.errors import ExportError
    from checker_cad.fabrication.kit import max_thickness

    limit, face = max_thickness(result.pattern, result.normals)
    thin = THINNER_FRACTION * float(limit)
    if not (MIN_THICKNESS_FRACTION * thickness <= thin < thickness):
        return None
    log.warning("%s; the default thickness %.4g is too thick for this pattern (panel %d turns "
                "over from %.4g): %.4g instead", err, thickness, face, limit, thin)
    for extrusion in ("auto", "vertex"):
        try:
            return KitOutcome(attempt(extrusion, thickness=thin), extrusion, float(thickness))
        except (ExportError, IndexError, ValueError) as err2:
            log.warning("thinner kit (%s) failed: %s", extrusion, err2)
    return None


def _thinnest_side(pattern: Any) -> float:
    """The shortest side of any black rectangle."""
    P = pattern.vertices
    B = np.asarray(pattern.black)
    return float(np.linalg.norm(P[np.roll(B, -1, axis=1)] - P[B], axis=2).min())


# ---------------------------------------------------------------------------- checker-cad kit
#: the files of ``checker-cad kit``: the pattern it was made from, the kit and the report
KIT_RUN_FILES = ("pattern.json", "report.json")


@dataclass
class KitReport:
    """What :func:`kit_from_pattern` wrote; :meth:`to_json` is ``report.json``.

    Attributes
    ----------
    input : str
    out : Path
    kit : KitResult
    units : str
    planar_input : bool
        The pattern was flat (a tiler's 2D facade): the panels are flat plates along +z.
    timings : dict of str to float
    seal : dict
        ``run_id`` and ``manifest_sha256`` once written.
    time_limit : float or None
    skipped : dict of str to str
        Optional outputs left out for ``time_limit`` (name -> why).
    """

    input: str
    out: Path
    kit: Any
    units: str
    planar_input: bool
    timings: dict[str, float]
    seal: dict[str, Any]
    time_limit: float | None = None
    skipped: dict[str, str] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return True

    @property
    def files(self) -> list[str]:
        return sorted({*self.kit.files.values(), *KIT_RUN_FILES})

    def to_json(self) -> dict[str, Any]:
        from checker_cad.io.jsonsafe import json_safe

        m = self.kit.manifest
        return json_safe({
            "status": "ok", "success": True, "input": self.input, "units": self.units,
            "planar_input": self.planar_input, "n_panels": self.kit.n_panels,
            "n_black": m.get("n_black"), "n_white": m.get("n_white"),
            "thickness": m.get("thickness"), "gap": self.kit.gap,
            "total_volume": self.kit.total_volume, "total_area": m.get("total_area"),
            "density": m.get("density"), "files": self.files,
            "n_classes": (m.get("classes") or {}).get("n_classes"),
            "n_black_classes": (m.get("classes") or {}).get("n_black_classes"),
            "joint": m.get("joint"), "n_sheets": (m.get("cutsheets") or {}).get("n_sheets"),
            "sheet_outlines": (m.get("cutsheets") or {}).get("n_outlines"),
            "sheet_skipped": (m.get("cutsheets") or {}).get("n_skipped"),
            "timings": dict(self.timings), "time_limit": self.time_limit,
            "skipped": dict(self.skipped), **self.seal})


def read_kit_pattern(path: str | Path) -> tuple[Any, np.ndarray, bool, dict[str, Any]]:
    """A pattern.json for a kit: the pattern, its vertex normals, whether it is flat, and the
    file's other keys (``units``...).

    2D vertices (``(p, 2)``) get ``z = 0``. Normals: the area-weighted normals of the faces
    around each vertex (faces are consistently oriented); a flat pattern gets ``+z`` (or
    ``-z`` when its faces run clockwise).

    Raises
    ------
    MeshFormatError
        Not JSON, a missing field (named), non-finite or badly shaped vertices, an index out
        of range, or a face of zero area (named).
    """
    import json

    from checker_cad.errors import MeshFormatError
    from checker_cad.mesh.pattern import Pattern

    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise MeshFormatError(f"cannot read pattern JSON {str(path)!r}: {err}",
                              path=str(path)) from err
    if not isinstance(data, dict):
        raise MeshFormatError(f"{path}: a pattern JSON is an object with vertices, black, "
                              "white and control_face", path=str(path))
    missing = [k for k in ("vertices", "black", "white", "control_face") if k not in data]
    if missing:
        raise MeshFormatError(f"{path}: the pattern JSON has no {', '.join(map(repr, missing))} "
                              "field (a pattern.json of checker-cad has vertices, black, white "
                              "and control_face)", path=str(path))
    try:
        P = np.asarray(data["vertices"], dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise MeshFormatError(f"{path}: vertices are not a list of points ({err})") from err
    if P.ndim != 2 or P.shape[1] not in (2, 3) or not np.isfinite(P).all():
        raise MeshFormatError(f"{path}: vertices must be finite (p, 2) or (p, 3) points, got "
                              f"shape {P.shape}", path=str(path))
    if P.shape[1] == 2:
        P = np.column_stack([P, np.zeros(len(P))])
    data = {**data, "vertices": P.tolist()}
    data.setdefault("white_vertex", [-1] * len(data["white"]))
    try:
        pattern = Pattern.from_dict(data)
    except (TypeError, ValueError) as err:
        raise MeshFormatError(f"{path}: {err}", path=str(path)) from err
    normals, flat = _pattern_normals(pattern, str(path))
    rest = {k: v for k, v in data.items() if k not in ("vertices", "black", "white",
                                                      "control_face", "white_vertex")}
    return pattern, normals, flat, rest


def _pattern_normals(pattern: Any, where: str) -> tuple[np.ndarray, bool]:
    """Area-weighted vertex normals of the pattern's faces, and whether it is flat."""
    from checker_cad.errors import MeshFormatError

    P = pattern.vertices
    faces = [np.asarray(f) for f in np.asarray(pattern.black)] + list(pattern.white)
    N = np.zeros_like(P)
    for k, f in enumerate(faces):
        q, r = P[f], P[np.roll(f, -1)]
        n = 0.5 * np.cross(q, r).sum(axis=0)  # the polygon's vector area
        if not np.linalg.norm(n) > 0:
            kind = "black" if k < len(pattern.black) else "white"
            raise MeshFormatError(f"{where}: {kind} face {k} has zero area (no panel can be "
                                  "made of it)", path=where)
        N[f] += n
    size = float(np.ptp(P, axis=0).max()) or 1.0
    flat = bool(np.ptp(P[:, 2]) <= 1e-9 * size)
    if flat:
        up = 1.0 if N[:, 2].sum() >= 0 else -1.0
        return np.tile([0.0, 0.0, up], (len(P), 1)), True
    length = np.linalg.norm(N, axis=1)
    if not (length > 0).all():
        raise MeshFormatError(f"{where}: vertex {int(np.argmin(length))} is in no face", path=where)
    return N / length[:, None], False


def kit_from_pattern(pattern_path: str | Path, out: str | Path, *, thickness: float,
                     gap: float | None = None, density: float | None = None,
                     units: str | None = None, options: dict[str, Any] | None = None,
                     progress: Callable[[str, int, int], None] | None = None,
                     max_quads: int | None = DEFAULT_MAX_QUADS,
                     time_limit: float | None = None,
                     started: float | None = None) -> KitReport:
    """A fabrication kit from any pattern.json (what ``checker-cad kit`` does).

    Writes ``pattern.json`` (the input, as read), the kit files
    (:data:`~checker_cad.fabrication.kit.KIT_FILES`) and ``report.json`` into ``out``, all or
    nothing, with the same writers as ``panelize`` and ``demo``.

    Parameters
    ----------
    pattern_path : path-like
        A pattern.json (``checker-cad tile``'s flat facade, or ``optimize``/``panelize``'s 3D
        pattern).
    out : path-like
    thickness : float
        Panel thickness (> 0, the pattern's units).
    gap : float, optional
        Joint gap (> 0; default: 0.2 % of the mean pattern edge).
    density : float, optional
        Mass per cubed unit (the BOM's mass).
    units : str, optional
        Default: the pattern file's ``units``, else ``model``.
    options : dict, optional
        The kit's fabrication options (:func:`kit_options`: joint, offset, sheet, stl_per,
        mirror, congruence_tol; defaults filled in) and any other exporter options.
    max_quads : int or None
        Refuse, before parsing, a pattern file larger than the memory holds, and, before any
        panel is made, one of more black rectangles (= control quads) than this or whose kit
        would need more than the available memory.
    time_limit : float, optional
        Seconds for the whole command (within 10 % or 2 s): refused up front when the kit is
        estimated (per panel, :func:`kit_seconds`) not to fit; the
        previews are skipped when only they do not (``skipped`` says so).
    started : float, optional
        ``time.perf_counter()`` when the command started (default: this call).

    Raises
    ------
    MeshFormatError
        A bad pattern file (before any work).
    OutputPathError
        ``out`` cannot receive the files (a file, a folder named like one of them; before
        any work).
    TooDenseError
        Beyond ``max_quads`` or the memory (with the estimate and the limit).
    ParameterError
        thickness or gap not > 0.
    ExportError
        A panel that cannot be made solid (named), a locked or unwritable folder; the
        previous kit is left as it was.
    """
    from checker_cad.fabrication.kit import write_kit
    from checker_cad.io import write_pattern_json
    from checker_cad.pipeline.folders import finish_run, run_folder, run_id

    t0 = time.perf_counter() if started is None else float(started)
    budget, options, (pattern, normals, flat, rest) = _preflight(
        pattern_path, out, thickness, gap, density, options, max_quads, time_limit, t0)
    units = units or str(rest.get("units") or "model")
    rid = run_id("kit", [pattern_path], thickness=thickness, gap=gap, density=density,
                 units=units, options=options)
    with run_folder(Path(out), rid) as run:
        write_pattern_json(run.staging / "pattern.json", pattern, extra={"units": units})
        kit = write_kit(run, pattern, normals, thickness, rest.get("metrics"), gap=gap, units=units,
                        preview="preview" not in budget.skipped, density=density, run_id=rid,
                        options=options, title=f"checker-cad kit {Path(pattern_path).name}",
                        extra={"source": str(pattern_path), "planar_input": flat,
                               **({"skipped": dict(budget.skipped)} if budget.skipped else {})},
                        extra_files={"pattern": "pattern.json"}, progress=progress)
        timings = {**kit.timings, "total": time.perf_counter() - t0}
        report = KitReport(str(pattern_path), Path(out), kit, units, flat, timings, {},
                           budget.limit, dict(budget.skipped))
        done = finish_run(run, report, rid=rid)
    report.kit = kit.moved(done)
    return report


#: the time limit's estimates of a kit, measured on the shared 2-core machine (load 8; 352
#: panels: thickening 0.31 s, STEP 0.15, STL 0.85, 3MF 0.07, cut sheets 1.08, panel STLs
#: 0.32, preview.png 3.6 and kit_preview.png 1.0; 1,278 panels: 15.9 s in all), rounded up:
#: seconds per panel without and of the previews, and the previews' fixed cost
KIT_S_PER_PANEL = 0.008
PREVIEW_S_PER_PANEL = 0.004
PREVIEW_FIXED_S = 3.0
#: seconds of every kit regardless of its size: the writers' set-up, report.json, the folder
#: swap and the interpreter's exit (3 s after the demo's last stage at load 8)
KIT_FIXED_S = 2.5
#: bytes per control quad of the kit (two panels: their OCP solids, STEP and STL buffers)
KIT_BYTES_PER_QUAD = 20_000


def kit_seconds(n_panels: int) -> tuple[float, float]:
    """Estimated seconds of a kit of ``n_panels`` panels: without its previews, and of the
    previews (``preview.png``, ``kit_preview.png``)."""
    return (KIT_FIXED_S + KIT_S_PER_PANEL * n_panels,
            PREVIEW_FIXED_S + PREVIEW_S_PER_PANEL * n_panels)


#: bytes of the parsed pattern per byte of its JSON text (Python lists of floats and ints,
#: then numpy arrays): measured 6-7 on a 20k-quad pattern.json, rounded up
JSON_BYTES_PER_BYTE = 10


def _preflight(pattern_path: str | Path, out: str | Path, thickness: float, gap: float | None,
               density: float | None, options: dict[str, Any] | None, max_quads: int | None,
               time_limit: float | None,
               t0: float) -> tuple[TimeBudget, dict[str, Any] | None, tuple[Any, ...]]:
    """:func:`kit_from_pattern`'s checks before any work, and the pattern read.

    The values, the output folder, the file's size, then (once read) the pattern's size, memory
    and time against ``max_quads`` and the time limit, in that order.

    Parameters
    ----------
    pattern_path, out, thickness, gap, density, options, max_quads, time_limit
        As in :func:`kit_from_pattern`.
    t0 : float
        ``time.perf_counter()`` when the command started.

    Returns
    -------
    budget : TimeBudget
        The command's time budget (``skipped`` names what will not fit).
    options : dict
        The kit options, defaults filled in (previews off when only they do not fit).
    read : tuple
        :func:`read_kit_pattern`'s ``(pattern, normals, flat, rest)``.

    Raises
    ------
    MeshFormatError, OutputPathError, TooDenseError, ParameterError
        As in :func:`kit_from_pattern`.
    """
    from checker_cad.fabrication.exporters import KIT_KEYS, file_names
    from checker_cad.fabrication.kit import _check_values
    from checker_cad.io import check_output_folder

    _check_values(thickness, gap, density)
    budget = TimeBudget(_checked_limit(time_limit), t0)
    check_output_folder(out, file_names("pattern", *KIT_KEYS, "report"))  # a folder in the way
    _check_file_size(Path(pattern_path))
    options = kit_options(options)
    read = read_kit_pattern(pattern_path)
    return budget, _kit_budget(read[0], max_quads, budget, options), read


def _checked_limit(time_limit: float | None) -> float | None:
    """``time_limit`` if it is a finite number > 0 (or None).

    Raises
    ------
    ParameterError
    """
    import math

    from checker_cad.errors import ParameterError

    if time_limit is None:
        return None
    if not (isinstance(time_limit, (int, float)) and math.isfinite(time_limit)
            and time_limit > 0):
        raise ParameterError(f"--time-limit must be a positive number of seconds, got "
                             f"{time_limit!r}", time_limit=time_limit)
    return float(time_limit)


def _check_file_size(path: Path) -> None:
    """Refuse, before parsing, a pattern file whose parsed form would not fit in memory.

    Raises
    ------
    TooDenseError
    """
    from checker_cad.errors import TooDenseError
    from checker_cad.limits import available_memory

    try:
        size = path.stat().st_size
    except OSError:
        return  # read_kit_pattern names the missing file
    need, avail = size * JSON_BYTES_PER_BYTE, available_memory()
    if need > avail:
        raise TooDenseError(
            f"{path.name!r}: a pattern file of {size / 2**20:,.0f} MiB needs an estimated "
            f"{need / 2**30:.1f} GiB to read, {avail / 2**30:.1f} GiB are available: split it",
            estimate=0, limit=0, memory=int(need), available=int(avail))


def _kit_budget(pattern: Any, max_quads: int | None, budget: TimeBudget,
                options: dict[str, Any] | None) -> dict[str, Any] | None:
    """Refuse a pattern beyond ``max_quads`` black rectangles, the memory or the time limit;
    the kit options, with the previews off when only they do not fit.

    Raises
    ------
    TooDenseError, ParameterError
    """
    from checker_cad.limits import check_size

    n_black, n_panels = len(pattern.black), len(pattern.black) + len(pattern.white)
    check_size(f"the pattern has {n_black:,} black rectangles ({n_panels:,} panels)", n_black,
               max_quads, memory=n_black * KIT_BYTES_PER_QUAD,
               hint="split the pattern or use a coarser control mesh")
    kit_s, preview_s = kit_seconds(n_panels)
    budget.require(kit_s, f"the kit of {n_panels:,} panels")
    if budget.allows("preview", preview_s, after_s=kit_s):
        return options
    budget.skipped["kit_preview"] = budget.skipped["preview"]
    return {**dict(options or {}), "kit_preview": False}
