"""Rhombic tiling of an admissible boundary and its 2D pattern, written to a folder (what
``checker-cad tile`` does).

:func:`tile_to_folder` builds the boundary (:func:`make_boundary`), reads the local control
file (:func:`read_control`), runs :func:`checker_cad.tiling.solve.tile_solutions` and writes
:data:`SOLUTION_FILES` (:func:`write_outputs`): ``tiling.json``, ``control.obj`` (the rhombi as
a quad mesh), ``pattern.json``, ``pattern.svg``, ``pattern.png`` and ``pattern.dxf``. With
``solutions > 1`` solution ``k`` (1-based) is also written into ``out/solution_k/`` (the first
solution is in ``out`` itself and in ``out/solution_1``); ``solution_k`` folders left by an
earlier run with more solutions lose their tiling files (a user's own files stay).
"""

from __future__ import annotations

import json
import logging
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence
from checker_cad.fabrication.exporters import file_names

__all__ = ["SOLUTION_FILES", "TileReport", "make_boundary", "read_control", "tile_to_folder",
           "validate_options", "write_outputs"]

# the package's one logger
log = logging.getLogger("checker_cad.pipeline")

#: the files a tiling writes into a solution folder
SOLUTION_FILES = file_names("tiling", "control", "pattern", "svg", "png", "dxf")


@dataclass
class TileReport:
    """What :func:`tile_to_folder` found and wrote.

    Attributes
    ----------
    results : list of TilingResult
        One per distinct solution (fewer than asked when the domain has fewer).
    asked : int
        Solutions asked for.
    out : Path
    seconds : float
    """

    results: list[Any]
    asked: int
    out: Path
    seconds: float

    @property
    def success(self) -> bool:
        return all(r.stats.success for r in self.results)

    @property
    def interrupted(self) -> bool:
        """The run was stopped by Ctrl-C (the files hold the best tiling found until then)."""
        return any(r.stats.interrupted for r in self.results)

    def to_json(self) -> dict[str, Any]:
        """Per solution its statistics and kind counts (the tilings are in the files)."""
        return {
            "asked": self.asked, "out": str(self.out), "seconds": self.seconds,
            "success": self.success,
            "solutions": [{"status": r.stats.status, "proven": bool(r.stats.proven),
                           "method": r.stats.method, "tiles": r.stats.tiles,
                           "kinds": r.kind_counts(), "triangles": r.stats.triangles,
                           "placements": r.stats.placements, "space": r.stats.space,
                           "smooth_pairs": r.stats.smooth_pairs, "solve_s": r.stats.solve_s,
                           "lower_bound": r.stats.lower_bound, "gap": r.stats.gap,
                           "interrupted": r.stats.interrupted}
                          for r in self.results],
        }


def make_boundary(*, boundary: str | None = None, shape: str | None = None,
                  outline: str | Path | None = None, outline_size: int | None = None,
                  holes: Sequence[str] = ()) -> Any:
    """The domain from exactly one of a direction loop (``"0x4,1x4,..."``), a named shape
    (``"12gon:4"``) or an outline file (.svg / .dxf), with the given hole loops."""
    from checker_cad.tiling.boundary import Boundary, parse_dirs, parse_hole

    if boundary is not None:
        b = Boundary(parse_dirs(boundary))
    elif shape is not None:
        from checker_cad.tiling.shapes import shape_boundary

        b = shape_boundary(shape)
    else:
        from checker_cad.tiling.outline import outline_boundary

        kw = {} if outline_size is None else {"size": outline_size}
        b = outline_boundary(outline, **kw)
    if holes:
        b = b.with_holes(*[parse_hole(h) for h in holes])
    return b


def read_control(path: str | Path | None) -> dict[str, Any]:
    """Read a local-control JSON file into ``enforce`` / ``forbid`` / ``weights`` arguments.

    Raises
    ------
    TilingError
        The file cannot be read or a tile is not 3-4 integer 4D corners.
    """
    if path is None:
        return {}
    from checker_cad.errors import TilingError

    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as err:
        raise TilingError(f"--control {path}: {err}; expected JSON with enforce/forbid/weights") from err
    if not isinstance(data, dict):
        raise TilingError(f"--control {path}: expected a JSON object with enforce/forbid/weights")
    out: dict[str, Any] = {
        key: [_tile_corners(path, t, f"{key}[{i}]") for i, t in enumerate(data.get(key, []) or [])]
        for key in ("enforce", "forbid")
    }
    if data.get("weights"):
        weights = []
        for i, item in enumerate(data["weights"]):
            if not (isinstance(item, list) and len(item) == 2 and isinstance(item[1], (int, float))):
                raise TilingError(f"--control {path}: weights[{i}] must be [tile, weight]")
            weights.append((_tile_corners(path, item[0], f"weights[{i}]"), float(item[1])))
        out["weights"] = weights
    return out


def _tile_corners(path: Any, t: Any, where: str) -> list[list[int]]:
    """A tile of a control file: its 3 or 4 corners, each an exact 4D lattice point."""
    from checker_cad.errors import TilingError

    ok = isinstance(t, list) and len(t) in (3, 4) and all(
        isinstance(p, list) and len(p) == 4
        and all(isinstance(c, int) and not isinstance(c, bool) for c in p)
        for p in t
    )
    if not ok:
        raise TilingError(
            f"--control {path}: {where} is {json.dumps(t)[:80]}; a tile must be a list of its "
            "3 or 4 corners, each a 4D lattice point [A, B, C, D] of integers, counter-clockwise"
        )
    return [list(p) for p in t]


def _remove_stale_solutions(out: Path, keep: int) -> None:
    """Remove our files from ``solution_k`` folders of an earlier run with ``k > keep``.

    Only our own output files are removed, and a folder only when it is empty afterwards, so
    a user's files are never touched.
    """
    for d in out.glob("solution_*"):
        m = re.fullmatch(r"solution_(\d+)", d.name)
        if not (m and d.is_dir() and int(m.group(1)) > keep):
            continue
        for name in SOLUTION_FILES:
            f = d / name
            if f.is_file():
                f.unlink()
        if not any(d.iterdir()):
            d.rmdir()


def write_outputs(result: Any, out: Path, *, lam: float = 0.5, solution: int = 1) -> list[Path]:
    """Write the six output files of one tiling into ``out`` (each atomically)."""
    from checker_cad.io import write_obj, write_pattern_json
    from checker_cad.tiling.tiling_json import write_tiling_json

    out.mkdir(parents=True, exist_ok=True)
    written = [write_tiling_json(out / "tiling.json", result, solution=solution)]
    V, F = result.quad_mesh()
    written.append(write_obj(out / "control.obj", V, F, header="checker_cad rhombic tiling (rhombi only)"))
    pattern = result.pattern(lam)
    written.append(write_pattern_json(out / "pattern.json", pattern, extra={"tiling": "tiling.json"}))
    tiles_xy = [result.vertices[t] for t in result.tiles]
    try:
        from checker_cad.io.pattern2d import write_pattern_dxf, write_pattern_svg
        from checker_cad.render.pattern2d import render_pattern_png
    except ImportError as err:  # the 2D writers are not part of this build
        log.warning("2D writers unavailable: %s", err)
        return written
    written.append(write_pattern_svg(out / "pattern.svg", pattern, tiles_xy=tiles_xy))
    written.append(render_pattern_png(out / "pattern.png", pattern, tiles_xy=tiles_xy))
    written.append(write_pattern_dxf(out / "pattern.dxf", pattern, tiles_xy=tiles_xy))
    return [Path(w) for w in written]


def _write_staged(results: list[Any], out: Path, *, lam: float, solutions: int) -> None:
    """Write every solution folder into a staging folder inside ``out``, then move the files
    into place: a run that fails while writing leaves an earlier run's files untouched."""
    import shutil
    import tempfile

    out.mkdir(parents=True, exist_ok=True)  # checked before any work (make_folder), made now
    stage = Path(tempfile.mkdtemp(prefix=".tile-staging-", dir=out))
    try:
        folders = [(stage, out, results[0], 1)]
        if solutions > 1:
            folders += [(stage / f"solution_{k}", out / f"solution_{k}", r, k)
                        for k, r in enumerate(results, start=1)]
        for src, _, r, k in folders:
            write_outputs(r, src, lam=lam, solution=k)
        for src, dst, _, _ in folders:
            dst.mkdir(parents=True, exist_ok=True)
            for f in src.iterdir():
                if f.is_file():
                    f.replace(dst / f.name)  # atomic per file, after every file was written
        _remove_stale_solutions(out, len(results) if solutions > 1 else 0)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def validate_options(*, lam: float, time_limit: float, solutions: int, workers: int,
                     style_weight: int, space: str, search: str, seed: int = 0) -> None:
    """Check every option before anything is computed or written.

    Raises
    ------
    ParameterError
        An option outside its range (the message gives the range).
    """
    import math

    from checker_cad.errors import ParameterError
    from checker_cad.limits import lam_problem, seed_problem, style_weight_problem

    checks = [
        (lam_problem(lam) is None, f"--lam: {lam_problem(lam)}"),
        (isinstance(time_limit, (int, float)) and math.isfinite(time_limit) and time_limit > 0,
         f"--time-limit must be a positive number of seconds (got {time_limit})"),
        (int(solutions) >= 1, f"--solutions must be at least 1 (got {solutions})"),
        (int(workers) >= 1, f"--workers must be at least 1 (got {workers})"),
        (style_weight_problem(style_weight) is None,
         f"--style-weight: {style_weight_problem(style_weight)}"),
        (seed_problem(seed) is None, f"--seed: {seed_problem(seed)}"),
        (space in ("auto", "p2", "4d"), f"--space must be auto, p2 or 4d (got {space})"),
        (search in ("auto", "fixed", "portfolio"),
         f"--search must be auto, fixed or portfolio (got {search})"),
    ]
    for ok, message in checks:
        if not ok:
            raise ParameterError(message)


def tile_to_folder(
    out: str | Path,
    *,
    boundary: str | None = None,
    shape: str | None = None,
    outline: str | Path | None = None,
    outline_size: int | None = None,
    holes: Sequence[str] = (),
    triangles: bool = False,
    symmetry: str | None = None,
    style: str | None = None,
    style_weight: int = 1,
    control: str | Path | None = None,
    solutions: int = 1,
    time_limit: float = 60.0,
    seed: int = 0,
    workers: int = 2,
    space: str = "auto",
    search: str = "auto",
    warm_start: bool = True,
    lam: float = 0.5,
    status: Callable[[str], None] | None = None,
    progress: Any = None,
    started: float | None = None,
) -> TileReport:
    """Tile a domain and write the files above into ``out``.

    Parameters
    ----------
    out : path-like
    boundary, shape, outline, outline_size, holes
        The domain (:func:`make_boundary`).
    triangles, symmetry, style, style_weight
        See :func:`checker_cad.tiling.solve.tile`.
    control : path-like, optional
        Local control JSON (:func:`read_control`).
    solutions : int
        Distinct solutions wanted.
    time_limit, seed, workers, search, warm_start
        :class:`~checker_cad.tiling.model.TilingParams`; ``time_limit`` bounds the whole
        call (outline fitting, enumeration, model building, every phase and the writes).
    space : {"auto", "p2", "4d"}
    lam : float
        Pattern parameter.
    status : callable, optional
        ``status(text)`` is called as the run goes.
    progress : ProgressLike, optional
        A progress display (:mod:`checker_cad.pipeline.progress`): the phase, placements,
        triangles / lower bound and elapsed time.
    started : float, optional
        ``time.perf_counter()`` at which the ``time_limit`` starts (the CLI passes its
        process's start, so that start-up counts); default: now.

    Every option is checked before anything is computed or written, and the files are
    written through a staging folder, so a failed run never replaces part of an earlier
    run's files. Ctrl-C keeps the best complete tiling found so far: it is written and
    ``stats.interrupted`` is set.

    Returns
    -------
    TileReport

    Raises
    ------
    ParameterError
        An option out of range (before anything is written).
    TilingSizeError
        The domain would not fit in memory (refused before enumeration).
    TilingTimeoutError
        No complete tiling within the time limit (the message says what was tried).
    """
    from checker_cad.errors import ParameterError
    from checker_cad.pipeline.folders import make_folder
    from checker_cad.tiling.model import TilingParams
    from checker_cad.tiling.solve import tile_solutions

    t0 = time.perf_counter() if started is None else float(started)
    validate_options(lam=lam, time_limit=time_limit, solutions=solutions, workers=workers,
                     style_weight=style_weight, space=space, search=search, seed=seed)
    say, bar, task, on_progress, on_solution = _callbacks(status, progress)
    from checker_cad.tiling.cover import warm_up

    warm_up()  # compile the depth-first kernel while the outline is fitted
    out = Path(out)
    if outline is not None:  # refuse a huge outline before fitting it (the fit is the slow part)
        from checker_cad.tiling.outline import estimate_outline

        kw = {} if outline_size is None else {"size": outline_size}
        _check_size(None, triangles=triangles, shape=None, outline_size=outline_size,
                    estimate=estimate_outline(outline, triangles=triangles, **kw))
    b = make_boundary(boundary=boundary, shape=shape, outline=outline, outline_size=outline_size,
                      holes=holes)
    control_args = read_control(control)
    tiles = _check_size(b, triangles=triangles, shape=shape, outline_size=outline_size)
    make_folder(out, ParameterError, SOLUTION_FILES)
    reserve = write_reserve(time_limit, tiles, solutions)
    params = TilingParams(time_limit=time_limit, reserve=reserve, started=t0, seed=seed,
                          workers=workers, search=search, warm_start=warm_start)
    say(f"tiling: {len(b.dirs)} boundary edges, {len(b.holes)} holes ...")
    results = tile_solutions(
        b, max(1, solutions), triangles=triangles, symmetry=symmetry, style=style,
        style_weight=style_weight, params=params, space=space, on_solution=on_solution,
        on_progress=on_progress, **control_args,
    )
    bar.update(task, description="tiling: writing outputs")
    say("writing outputs ...")
    _write_staged(results, out, lam=lam, solutions=solutions)
    return TileReport(results, solutions, out, time.perf_counter() - t0)


def _callbacks(status: Callable[[str], None] | None, progress: Any):
    """``(say, bar, task, on_progress, on_solution)``: the run's reporting, on a status
    callback and a progress display (either may be None)."""
    from checker_cad.pipeline.progress import or_null

    say = status or (lambda text: None)
    bar = or_null(progress)
    task = bar.add_task("tiling", total=None, info="")

    def on_progress(phase: str, fig: dict) -> None:
        info = _progress_text(fig)
        bar.update(task, description=f"tiling: {phase}", info=info)
        say(f"tiling: {phase} {info}")

    def on_solution(obj: float, t: float) -> None:
        say(f"tiling: solution with objective {obj:g} after {t:.1f} s ...")

    return say, bar, task, on_progress, on_solution


#: seconds the writes of one solution take per tile (pattern.json, SVG, DXF, PNG): 2.3 ms
#: measured at 1,235 tiles under load 5-6, with a margin
WRITE_S_PER_TILE = 0.003


def write_reserve(time_limit: float, tiles: int, solutions: int = 1) -> float:
    """Seconds of the one time limit kept for the writes: 5 % of it or the estimated write
    time of ``solutions`` tilings of ``tiles`` tiles, whichever is more, at least 0.3 s and
    at most a quarter of the limit."""
    need = max(0.3, 0.05 * float(time_limit),
               WRITE_S_PER_TILE * max(int(tiles), 0) * max(int(solutions), 1))
    return float(min(need, 0.25 * float(time_limit)))


def _check_size(b: Any, *, triangles: bool, shape: str | None, outline_size: int | None,
                estimate: Any = None) -> int:
    """The tiler's size guard, with the largest ``--shape`` / ``--outline-size`` that fits;
    returns the expected number of tiles (``estimate``: judge it instead of ``b``'s)."""
    import re

    from checker_cad.errors import TilingSizeError
    from checker_cad.tiling.bounds import estimate_size
    from checker_cad.tiling.solve import check_size

    try:
        check_size(b, triangles=triangles, estimate=estimate)
    except TilingSizeError as err:
        scale = err.scale or 0.0
        m = re.fullmatch(r"\s*([A-Za-z0-9]+):([0-9.]+)(?:x([0-9.]+))?\s*", shape or "")
        if m:
            dims = [float(g) for g in m.groups()[1:] if g]
            fit = "x".join(f"{max(1, int(d * scale))}" for d in dims)
            hint = f"; the largest that fits is about --shape {m.group(1)}:{fit}"
        elif outline_size is not None:
            hint = f"; the largest that fits is about --outline-size {max(4, int(outline_size * scale))}"
        else:
            hint = ""
        raise TilingSizeError(str(err) + hint, estimate=err.estimate, available=err.available,
                              scale=err.scale) from None
    return int((estimate or estimate_size(b, triangles=triangles)).tiles)


def _progress_text(fig: dict) -> str:
    """One line of the search's figures: placements, triangles / bound, elapsed time."""
    parts = []
    if fig.get("placements") is not None:
        parts.append(f"{fig['placements']:,} placements")
    if fig.get("triangles") is not None:
        lb = fig.get("lower_bound")
        parts.append(f"{fig['triangles']} triangles" + (f" (bound {lb})" if lb is not None else ""))
    elif fig.get("lower_bound") is not None:
        parts.append(f"triangle bound {fig['lower_bound']}")
    if fig.get("detail"):
        parts.append(str(fig["detail"]))
    if fig.get("elapsed") is not None:
        parts.append(f"{fig['elapsed']:.1f} s")
    return ", ".join(parts)
