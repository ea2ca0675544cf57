"""The bounds of every option that appears in more than one place, and the size estimates.

One definition, no import at module level (the command line's ``--help`` reads it): the
command line's argument types (:mod:`checker_cad.cli._args`), the pipeline's checks and the
Python API (``checkerboard(ratio=...)``, ``optimize_mesh``, ``tile_to_folder``) all call the
``*_problem`` functions below, so that ``optimize --ratios``, ``panelize --ratio`` and
``solve.optimize(ratio=...)`` refuse the same values with the same words.

Size: :func:`check_size` refuses, before any heavy work, a run estimated to exceed
``--max-quads`` or the available memory (:func:`optimizer_memory`, :func:`available_memory`),
giving the estimate and the limit. :func:`time_slack` is how far ``--time-limit`` may be
overrun (10 % or 2 s).
"""

from __future__ import annotations

__all__ = [
           "DEFAULT_MAX_QUADS",
           "DEPTH_LIMIT",
           "MAX_STUDY_VARIANTS",
           "RATIO_LIMIT",
           "RATIO_MAX",
           "RATIO_MIN",
           "SEED_MAX",
           "STYLE_WEIGHT_MAX",
           "TimeBudget",
           "available_memory",
           "check_size",
           "lam_problem",
           "optimizer_memory",
           "process_started",
           "ratio_problem",
           "seed_problem",
           "style_weight_problem",
           "time_slack",
]

#: a black rectangle's aspect ratio (diagonal ratio target) lies in [1/RATIO_LIMIT, RATIO_LIMIT]:
#: 1000 times longer than wide is no panel
RATIO_LIMIT = 1e3
RATIO_MIN = 1.0 / RATIO_LIMIT
RATIO_MAX = RATIO_LIMIT

#: the tiler's style weight is an integer objective coefficient: beyond this CP-SAT's int64
#: objective overflows on large domains ("internal error" at 1e18)
STYLE_WEIGHT_MAX = 10_000

#: random seeds (CP-SAT and numpy want a non-negative 31-bit integer)
SEED_MAX = 2**31 - 1

#: control quads a command builds before refusing (``--max-quads``; panelize and demo)
DEFAULT_MAX_QUADS = 500_000

#: variants one study may hold ([grid] combinations x [sample] draws), counted before any is
#: made: a spec of 10 keys x 10 values is 10^10 variants, not a study
MAX_STUDY_VARIANTS = 10_000

#: the demo facade's bulge, in mm, is a finite number of at most this size
DEPTH_LIMIT = 1e7

#: bytes of memory the optimizer needs per control quad (the sparse normal equations, their
#: factor, the energy terms and the pattern): measured 12.2 kB / quad peak RSS at 100k quads
#: (1.22 GB), rounded up for the factor's fill growing faster than linearly
OPTIMIZER_BYTES_PER_QUAD = 16_000
#: with planar white faces (E_plan adds a row block per white face): 1.5 times that
PLANAR_FACTOR = 1.5
#: the interpreter, numpy, scipy and the CAD kernel before any mesh
BASE_BYTES = 300 * 2**20


def _is_number(value: object) -> bool:
    """A finite int or float (not a bool)."""
    import math

    return isinstance(value, (int, float)) and not isinstance(value, bool) \
        and math.isfinite(value)


def ratio_problem(value: object) -> str | None:
    """Why ``value`` is no black-rectangle aspect ratio (None: it is one, in
    [:data:`RATIO_MIN`, :data:`RATIO_MAX`])."""
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return f"a black rectangle's aspect ratio is a number, got {value!r}"
    if not RATIO_MIN <= v <= RATIO_MAX:  # nan compares False
        return (f"a black rectangle's aspect ratio must lie in [{RATIO_MIN:g}, {RATIO_MAX:g}], "
                f"got {value!r}")
    return None


def lam_problem(value: object) -> str | None:
    """Why ``value`` is no pattern parameter lambda (None: a number strictly between 0 and 1;
    ``--lam`` of tile, demo and panelize, ``--lambda`` of optimize)."""
    ok = _is_number(value) and 0.0 < float(value) < 1.0  # type: ignore[arg-type]
    return None if ok else f"lambda must lie strictly between 0 and 1, got {value!r}"


def seed_problem(value: object) -> str | None:
    """Why ``value`` is no random seed (None: an integer in [0, :data:`SEED_MAX`])."""
    if isinstance(value, bool) or not isinstance(value, int) and not (
            _is_number(value) and float(value) == int(value)):  # type: ignore[arg-type]
        return f"a seed is an integer in [0, {SEED_MAX}], got {value!r}"
    if not 0 <= int(value) <= SEED_MAX:  # type: ignore[arg-type]
        return f"a seed is an integer in [0, {SEED_MAX}], got {value!r}"
    return None


def style_weight_problem(value: object) -> str | None:
    """Why ``value`` is no tiler style weight (None: an integer in [0,
    :data:`STYLE_WEIGHT_MAX`])."""
    ok = not isinstance(value, bool) and _is_number(value) and float(value) == int(value) \
        and 0 <= int(value) <= STYLE_WEIGHT_MAX  # type: ignore[arg-type]
    return None if ok else (f"the style weight is an integer in [0, {STYLE_WEIGHT_MAX}], "
                            f"got {value!r}")


def time_slack(time_limit: float) -> float:
    """How far a command may overrun ``time_limit``: 10 % of it or 2 s, whichever is more."""
    return max(0.1 * float(time_limit), 2.0)


def optimizer_memory(n_faces: int, *, planar: bool = False) -> int:
    """Estimated peak bytes of an optimizer run on ``n_faces`` control quads (with its
    pattern and files): :data:`BASE_BYTES` + :data:`OPTIMIZER_BYTES_PER_QUAD` per quad."""
    per = OPTIMIZER_BYTES_PER_QUAD * (PLANAR_FACTOR if planar else 1.0)
    return int(BASE_BYTES + per * max(int(n_faces), 0))


def available_memory() -> int:
    """Bytes of memory available to this process (``MemAvailable``; 4 GiB if unknown).

    ``CHECKER_CAD_MEMORY_GB`` caps it (a smaller budget on a shared machine, and the tests).
    """
    import os

    avail = 4 * 2**30
    try:
        import psutil

        avail = int(psutil.virtual_memory().available)
    except Exception:  # noqa: BLE001 - psutil missing or unsupported platform
        try:
            with open("/proc/meminfo", encoding="ascii") as fh:
                for line in fh:
                    if line.startswith("MemAvailable:"):
                        avail = int(line.split()[1]) * 1024
                        break
        except (OSError, ValueError):
            pass
    env = os.environ.get("CHECKER_CAD_MEMORY_GB")
    if env:
        try:
            avail = min(avail, int(float(env) * 2**30))
        except ValueError:
            pass
    return avail


def check_size(what: str, n_quads: int, max_quads: int | None, *, memory: int | None = None,
               hint: str = "") -> None:
    """Refuse, before any heavy work, ``n_quads`` beyond ``max_quads`` or ``memory`` bytes
    beyond :func:`available_memory`; the message gives the estimate and the limit.

    Parameters
    ----------
    what : str
        What is counted, e.g. ``"the mesh 'big.obj' has 1,000,000 control quads"``... the
        message starts with it.
    n_quads : int
        The (estimated) number of control quads (or panels).
    max_quads : int or None
        The limit (``--max-quads``; None: none).
    memory : int, optional
        The estimated peak bytes (:func:`optimizer_memory`); None: not checked.
    hint : str
        What to do instead (appended).

    Raises
    ------
    TooDenseError
        With ``estimate`` (quads) and ``limit``; ``memory`` / ``available`` in bytes when it is
        the memory that does not suffice.
    """
    from checker_cad.errors import TooDenseError

    tail = f": {hint}" if hint else ""
    if max_quads is not None and n_quads > max_quads:
        raise TooDenseError(f"{what}: about {int(n_quads):,} control quads, the limit is "
                            f"{int(max_quads):,} (--max-quads){tail}",
                            estimate=int(min(n_quads, 2**62)), limit=int(max_quads))
    if memory is not None:
        avail = available_memory()
        if memory > avail:
            raise TooDenseError(
                f"{what}: about {int(n_quads):,} control quads need an estimated "
                f"{memory / 2**30:.1f} GiB of memory, {avail / 2**30:.1f} GiB are available"
                f"{tail}", estimate=int(min(n_quads, 2**62)),
                limit=int(n_quads * avail / max(memory, 1)), memory=int(memory),
                available=int(avail))


class TimeBudget:
    """The seconds a command has left of its ``--time-limit`` (None: no limit), shared by its
    stages: a stage starts only when its estimate fits, an optional output (a preview) is
    skipped when it does not, and a limit that cannot hold the required stages is refused up
    front with the estimate.

    Parameters
    ----------
    limit : float or None
        Seconds for the whole command.
    start : float
        ``time.perf_counter()`` when the command started.
    """

    def __init__(self, limit: float | None, start: float) -> None:
        self.limit = None if limit is None else float(limit)
        self.start = float(start)
        #: optional outputs left out for the limit: name -> why (the report says so)
        self.skipped: dict[str, str] = {}

    def elapsed(self) -> float:
        import time

        return time.perf_counter() - self.start

    def remaining(self) -> float | None:
        """Seconds left (None: no limit; never below 0)."""
        return None if self.limit is None else max(self.limit - self.elapsed(), 0.0)

    def require(self, need_s: float, what: str, *, option: str = "--time-limit") -> None:
        """Refuse when ``need_s`` more seconds overrun the limit by more than
        :func:`time_slack`.

        Raises
        ------
        ParameterError
            With the estimate (``estimate``, seconds from the start) and the limit.
        """
        from checker_cad.errors import ParameterError

        if self.limit is None:
            return
        total = self.elapsed() + float(need_s)
        if total > self.limit + time_slack(self.limit):
            raise ParameterError(
                f"{option} {self.limit:g} s cannot hold {what}: the command would take about "
                f"{total:.3g} s on this machine; give {option} {total * 1.2:.2g} or more, or "
                "leave it out", time_limit=self.limit, estimate=total)

    def allows(self, name: str, need_s: float, *, after_s: float = 0.0) -> bool:
        """Whether the optional output ``name`` (``need_s`` seconds) fits in what is left
        once the required ``after_s`` seconds are kept; when it does not it is recorded in
        :attr:`skipped`."""
        left = self.remaining()
        if left is None or need_s + after_s <= left:
            return True
        self.skipped[name] = (f"skipped for --time-limit {self.limit:g} s: it takes about "
                              f"{need_s:.2g} s, {max(left - after_s, 0.0):.2g} s were left")
        return False


def process_started() -> float:
    """The ``time.perf_counter()`` reading at which this process started (its interpreter
    start and imports count towards a command's ``--time-limit``); now if unknown."""
    import os
    import time

    now = time.perf_counter()
    try:
        with open("/proc/self/stat", encoding="ascii") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        with open("/proc/uptime", encoding="ascii") as fh:
            uptime = float(fh.read().split()[0])
        age = uptime - int(fields[19]) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        try:
            import psutil

            age = time.time() - psutil.Process().create_time()
        except Exception:  # noqa: BLE001 - psutil missing or unsupported platform
            age = 0.0
    return now - min(max(age, 0.0), 3600.0)
