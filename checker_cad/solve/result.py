"""The optimizer's result object and its status table."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["OptimizeResult", "STATUS_MESSAGES", "Status"]


class Status:
    """Integer status codes of :func:`checker_cad.solve.optimize` (``success = status > 0``)."""

    CONVERGED = 1
    """Every hard target was met (see the tolerances of ``optimize``)."""
    MAX_ITER = 0
    """``max_iter`` steps were taken before the targets were met."""
    CALLBACK = -1
    """The callback raised ``StopIteration`` or returned ``True``."""
    STALLED = -2
    """No step could reduce the energy any more (damping overflow or no progress)."""
    DIVERGED = -3
    """The energy or the geometry became non-finite; the best iterate is returned."""
    CONFLICT = -4
    """A stationary point with residual: the targets conflict (e.g. the topology forces a shape
    change, or planarity and closeness cannot both hold)."""
    TIME_LIMIT = -5
    """``time_limit`` seconds passed before the targets were met."""


STATUS_MESSAGES: dict[int, str] = {
    Status.CONVERGED: "converged: every hard target was met",
    Status.MAX_ITER: "maximum number of iterations reached before the targets were met",
    Status.CALLBACK: "stopped by the callback",
    Status.STALLED: "stalled: no step reduces the energy any more; the best iterate is returned",
    Status.DIVERGED: "diverged: non-finite energy; the best iterate is returned",
    Status.CONFLICT: (
        "stationary point with non-zero residual: the targets conflict (the mesh topology or a "
        "closeness/fixed constraint prevents meeting them); the best iterate is returned"
    ),
    Status.TIME_LIMIT: "time limit reached before the targets were met; the best iterate is "
    "returned",
}


def _finite(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


@dataclass(frozen=True)
class OptimizeResult:
    """Outcome of :func:`checker_cad.solve.optimize`.

    Attributes
    ----------
    V : (n, 3) float64
        Optimised control-mesh coordinates, in the input's units (never NaN).
    mesh : QuadMesh or None
        ``V`` on the input topology, when a ``QuadMesh`` was given.
    status : int
        One of :class:`Status`; ``success`` is ``status > 0``.
    message : str
        Human-readable reason for stopping (plus the reason a target was missed).
    success : bool
    iterations : int
        Number of LM steps tried (accepted or rejected).
    history : dict of str to list of float
        Per iteration: the energy of every term (``orth``, ``close``, ``ratio``, ``planar``,
        ``unit``, ``fair``, ``slide``...), ``max_abs_cos``, ``mu`` and ``total``.
        Index 0 is the initial state.
    max_abs_cos, max_abs_cos_initial : float
        Max |cos| of the angle between the two diagonals of a control quad, after and before.
    max_planarity : float
        Max planarity of the 4-corner white faces (distance of the corners from their best-fit
        plane / mean edge length of the control mesh); 0.0 when there is none.
    max_planarity_face : float
        The same, each face divided by its own mean edge length (as ``white_planarity``).
    max_ratio_error : float
        Max relative error ``| |d1|/|d2| - r | / r`` of the diagonal ratio; 0.0 with no target.
    wall_s : float
        Wall-clock seconds spent in ``optimize``.
    extra : dict
        Further JSON-safe figures (flipped faces, solver, scale, ...), and ``warnings``: a
        list of messages about a result to check although its status may be success (e.g.
        the mesh drifted more than 1 % of the bounding-box diagonal from the input surface).
    """

    V: np.ndarray
    mesh: Any
    status: int
    message: str
    success: bool
    iterations: int
    history: dict[str, list[float]]
    max_abs_cos: float
    max_abs_cos_initial: float
    max_planarity: float
    max_planarity_face: float
    max_ratio_error: float
    wall_s: float
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe figures (no arrays); non-finite floats become ``None``."""
        out: dict[str, Any] = {
            "status": int(self.status),
            "message": self.message,
            "success": bool(self.success),
            "iterations": int(self.iterations),
            "max_abs_cos": _finite(self.max_abs_cos),
            "max_abs_cos_initial": _finite(self.max_abs_cos_initial),
            "max_planarity": _finite(self.max_planarity),
            "max_planarity_face": _finite(self.max_planarity_face),
            "max_ratio_error": _finite(self.max_ratio_error),
            "wall_s": _finite(self.wall_s),
            "n_vertices": int(self.V.shape[0]),
        }
        out.update(self.extra)
        out["history"] = {k: [_finite(v) for v in vals] for k, vals in self.history.items()}
        return out
