"""Shared argparse value types: numbers checked where they are parsed, with clear messages."""

from __future__ import annotations

import argparse
import math

from checker_cad.limits import (
    DEFAULT_MAX_QUADS,
    DEPTH_LIMIT,
    lam_problem,
    ratio_problem,
    seed_problem,
    style_weight_problem,
)

__all__ = [
    "add_guard_options",
    "add_max_quads_option",
    "add_time_limit_option",
    "aspect_ratio",
    "bbox_fraction",
    "depth",
    "finite_float",
    "guard_kwargs",
    "joint_gap",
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
    """A random seed: an integer in [0, 2**31 - 1] (:func:`checker_cad.limits.seed_problem`)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer seed, got {text!r}") from None
    problem = seed_problem(value)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return value


def style_weight(text: str) -> int:
    """The tiler's style weight: an integer in [0, 10000]
    (:func:`checker_cad.limits.style_weight_problem`)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer weight, got {text!r}") from None
    problem = style_weight_problem(value)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return value


def aspect_ratio(text: str) -> float:
    """A black rectangle's aspect ratio, in [0.001, 1000] (as the pipeline's ``--ratios`` check
    and the API's: :func:`checker_cad.limits.ratio_problem`)."""
    value = _number(text)
    problem = ratio_problem(value)
    if problem:
        raise argparse.ArgumentTypeError(problem)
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
    """The pattern parameter lambda: a number strictly between 0 and 1
    (:func:`checker_cad.limits.lam_problem`)."""
    value = _number(text)
    if lam_problem(value):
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
                        help="refuse, before any heavy work, an input or a density estimated "
                        f"to give more than N control quads (default {DEFAULT_MAX_QUADS:,}), "
                        "or more than the available memory holds; the message gives the "
                        "estimate and the limit")


def add_time_limit_option(parser: argparse.ArgumentParser) -> None:
    """``--time-limit S``: the whole command within S seconds (10 %% or 2 s over at most)."""
    parser.add_argument("--time-limit", type=positive_float, default=None, metavar="S",
                        help="seconds for the whole command, within 10%% or 2 s: a limit that "
                        "cannot hold the required stages is refused with the estimate; "
                        "previews are skipped when they do not fit (the report says so)")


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
