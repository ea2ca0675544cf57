"""Shared argparse value types: numbers checked where they are parsed, with clear messages."""

from __future__ import annotations

import argparse
import math

from checker_cad.limits import (
    DEFAULT_MAX_QUADS,
    DEPTH_LIMIT,
    RATIO_MAX,
    RATIO_MIN,
    SEED_MAX,
    STYLE_WEIGHT_MAX,
)

__all__ = [
    "KIT_FLAGS",
    "add_guard_options",
    "add_kit_options",
    "add_max_quads_option",
    "aspect_ratio",
    "bbox_fraction",
    "depth",
    "finite_float",
    "guard_kwargs",
    "joint_gap",
    "kit_args",
    "non_negative",
    "open_unit",
    "positive_float",
    "positive_int",
    "seed",
    "style_weight",
]


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def finite_float(text: str) -> float:
    """Any finite number (``nan`` and ``inf`` are refused, naming the value)."""
    return _number(text)


def depth(text: str) -> float:
    """The demo facade's bulge: a finite number of magnitude at most :data:`DEPTH_LIMIT`."""
    value = _number(text)
    if abs(value) > DEPTH_LIMIT:
        raise argparse.ArgumentTypeError(f"expected a depth within +-{DEPTH_LIMIT:g} mm, got {text!r}")
    return value


def seed(text: str) -> int:
    """A random seed: an integer in [0, 2**31 - 1]."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer seed, got {text!r}") from None
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"a seed is an integer in [0, {SEED_MAX}], got {text!r}")
    return value


def style_weight(text: str) -> int:
    """The tiler's style weight: an integer in [0, :data:`STYLE_WEIGHT_MAX`]."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer weight, got {text!r}") from None
    if not 0 <= value <= STYLE_WEIGHT_MAX:
        raise argparse.ArgumentTypeError(
            f"the style weight is an integer in [0, {STYLE_WEIGHT_MAX}], got {text!r}")
    return value


def aspect_ratio(text: str) -> float:
    """A black rectangle's aspect ratio, in [:data:`RATIO_MIN`, :data:`RATIO_MAX`] (as the
    pipeline's ``--ratios`` check)."""
    value = _number(text)
    if not RATIO_MIN <= value <= RATIO_MAX:
        raise argparse.ArgumentTypeError(
            f"a black rectangle's aspect ratio must lie in [{RATIO_MIN:g}, {RATIO_MAX:g}], got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def non_negative(text: str) -> float:
    """A finite number >= 0."""
    value = _number(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def joint_gap(text: str) -> float:
    """A joint gap: a finite number > 0 (with no gap the panels touch: kit.stl would not be
    watertight)."""
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(
            f"the joint gap must be > 0 (with no gap neighbouring panels touch and kit.stl is "
            f"not watertight), got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def bbox_fraction(text: str) -> float:
    """A distance as a fraction of the bounding-box diagonal: a number in (0, 1)."""
    value = _number(text)
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(
            f"--tolerance is a fraction of the bounding-box diagonal in (0, 1), e.g. 0.001; got {text!r}")
    return value


def open_unit(text: str) -> float:
    """The pattern parameter lambda: a number strictly between 0 and 1."""
    value = _number(text)
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(f"--lam must be in (0, 1), got {text!r}")
    return value


def add_guard_options(parser: argparse.ArgumentParser, *, orient: float | None = 1.0,
                      min_diagonal: float | None = 0.1) -> None:
    """The optimizer's escape hatches ``--orient`` and ``--min-diagonal`` (optimize, panelize).

    ``None`` defaults leave the library's defaults (1 and 0.1) in force without passing them.
    """
    parser.add_argument("--orient", type=non_negative, default=orient, metavar="W",
                        help="weight of the orientation hinge against flipped or vanishing quads "
                             "(default 1; 0 allows folds)")
    parser.add_argument("--min-diagonal", type=non_negative, default=min_diagonal, metavar="F",
                        help="diagonal guard: every diagonal of a control quad keeps at least F "
                             "times its input length, so orthogonality is not met by collapsing "
                             "a diagonal (default 0.1; 0 disables it; must be < 1)")


def add_max_quads_option(parser: argparse.ArgumentParser) -> None:
    """``--max-quads N``: refuse, before any work, a density estimated to exceed N quads."""
    parser.add_argument("--max-quads", type=positive_int, default=DEFAULT_MAX_QUADS, metavar="N",
                        help="refuse, before meshing, a density that would give more than N "
                        f"control quads (default {DEFAULT_MAX_QUADS:,}; the message gives the "
                        "estimate and the smallest edge length within the limit)")


def guard_kwargs(args: argparse.Namespace) -> dict[str, float]:
    """``orient`` / ``min_diagonal`` for the optimizer, as given (checked: the guard < 1).

    Raises
    ------
    SolverError
        ``--min-diagonal`` is 1 or more.
    """
    from checker_cad.errors import SolverError

    kw: dict[str, float] = {}
    if args.orient is not None:
        kw["orient"] = float(args.orient)
    if args.min_diagonal is not None:
        if not 0.0 <= args.min_diagonal < 1.0:
            raise SolverError(f"--min-diagonal {args.min_diagonal} must be in [0, 1) (0 disables "
                              "the diagonal guard)")
        kw["min_diagonal"] = float(args.min_diagonal)
    return kw


#: the fabrication options of :func:`add_kit_options` that go to the kit as ``options``
#: (``checker_cad.pipeline.kit.KIT_OPTION_DEFAULTS`` fills in the defaults)
KIT_FLAGS = ("joint", "offset", "sheet", "stl_per", "mirror", "congruence_tol")


def add_kit_options(parser: argparse.ArgumentParser) -> None:
    """The panel kit's options, the same for ``kit``, ``panelize`` and ``demo``: ``--gap``,
    ``--density``, ``--joint``, ``--offset``, ``--sheet``, ``--stl-per``, ``--mirror`` and
    ``--congruence-tol``. Unset options are None: the pipeline fills in the defaults
    (:func:`checker_cad.pipeline.kit.kit_options`)."""
    parser.add_argument("--gap", type=joint_gap, default=None, metavar="G",
                        help="joint gap between panels, > 0 so that kit.stl stays watertight "
                        "(default 0.2%% of the mean pattern edge, raised where tilted panels "
                        "need it)")
    parser.add_argument("--density", type=positive_float, default=None, metavar="RHO",
                        help="mass per cubed unit, for the mass column of manifest.csv")
    parser.add_argument("--joint", choices=("gap", "mitre"), default=None,
                        help="gap: panels inset by the joint gap (default); mitre: side faces "
                        "on the bisector planes of neighbouring panels, meeting without a gap")
    parser.add_argument("--offset", choices=("outside", "inside", "centred"), default=None,
                        help="where the pattern surface lies in the panels' thickness "
                        "(default outside: panels grow along the normals)")
    parser.add_argument("--sheet", type=positive_float, nargs=2, default=None,
                        metavar=("W", "H"), help="stock sheet size for cutsheets.dxf "
                        "(default 2500 x 1250 mm when the outlines fit)")
    parser.add_argument("--stl-per", choices=("class", "panel"), default=None,
                        help="panels/: one STL per congruence class (default) or per panel")
    parser.add_argument("--mirror", action="store_true", default=None,
                        help="congruence classes also group mirror images")
    parser.add_argument("--congruence-tol", type=positive_float, default=None, metavar="TOL",
                        help="largest corner deviation within a congruence class, model units")


def kit_args(args: argparse.Namespace) -> dict[str, object]:
    """``gap``, ``density`` and ``kit_options`` of :func:`add_kit_options`, for the pipeline's
    kit functions: ``kit_options`` holds the :data:`KIT_FLAGS` given (None when none is, the
    pipeline functions' own default)."""
    options = {name: getattr(args, name) for name in KIT_FLAGS
               if getattr(args, name) is not None}
    if "sheet" in options:
        options["sheet"] = tuple(options["sheet"])
    return {"gap": args.gap, "density": args.density, "kit_options": options or None}
