"""Boundary vertices that slide along the exact boundary curves (a hard term).

:class:`~checker_cad.solve.residuals.close.SlideTerm` keeps the boundary vertices on the input
mesh's boundary polyline, the chords of the curves: a vertex that slides along a chord leaves
the curve by up to ``h^2 k / 8``. :class:`CurveSlideTerm` keeps them on the curves themselves,
through a foot-and-tangent callable refreshed at every accepted iterate (issue 14: the planar
rounds of the direct principal route, whose boundary white faces cannot all be flat with the
boundary vertices held).
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from checker_cad.errors import SolverError
from checker_cad.solve.residuals.base import TermContext
from checker_cad.solve.residuals.close import ScaledProjector, SlideTerm

__all__ = ["CurveSlideTerm"]

#: ``curve(P (k, 3)) -> (foot (k, 3), unit tangent (k, 3))`` in the input's units
CurveFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


class CurveSlideTerm(SlideTerm):
    """The boundary vertices that are not fixed slide along curves given by a callable.

    Two rows per vertex, as :class:`SlideTerm`: the components of ``v_i - f_i`` orthogonal
    to the curve's unit tangent at the foot ``f_i`` (refreshed at every accepted iterate, by
    :meth:`SlideTerm.refresh`); the Jacobian is those two unit vectors.
    Switched on by the option ``boundary_curve``, a callable
    ``P (k, 3) -> (foot (k, 3), unit tangent (k, 3))`` in the input's units, with
    ``boundary="free"`` (``"slide"`` would hold them on the polyline too).
    """

    name = "curve_slide"
    key = "curve_slide"
    weight_option = None  # weight 1, switched by boundary_curve
    default_weight = 1.0
    options = {"boundary_curve": None}

    @classmethod
    def check_options(cls, options: dict[str, Any], n_faces: int) -> None:
        fn = options.get("boundary_curve")
        if fn is not None and not callable(fn):
            raise SolverError(f"boundary_curve={fn!r}: expected a callable "
                              "P (k, 3) -> (foot (k, 3), unit tangent (k, 3)) or None")

    @classmethod
    def enabled(cls, ctx: TermContext, weight: float) -> bool:
        return (ctx.options.get("boundary_curve") is not None and ctx.boundary == "free"
                and bool(np.any(ctx.boundary_mask & ~ctx.fixed)))

    @classmethod
    def build(cls, ctx: TermContext, weight: float) -> list[Any]:
        slide_v = np.flatnonzero(ctx.boundary_mask & ~ctx.fixed)
        scaled = ScaledProjector(ctx.options["boundary_curve"], ctx.scale, ctx.center)
        return [cls(scaled, slide_v)]
