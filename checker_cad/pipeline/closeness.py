"""The closeness schedule of :func:`~checker_cad.pipeline.optimising.optimise` (issue 5).

The optimizer's closeness term is soft: its weight decays to zero so that the hard targets
(orthogonal diagonals, planar white faces) always converge. When the surface's principal
directions do not follow the control mesh's diagonals, planar white faces can only be had by
changing the shape, and the decayed pull lets the mesh drift off the surface (the bulging
facade: 2.5e-3 x its bounding-box diagonal). Two helpers keep it within a distance tolerance:

* :class:`TrackedReference` wraps the optimizer's reference projector. It records the largest
  distance of the vertices from the surface at every refresh and can turn the point-to-plane
  pull into a *dead band*: rows of vertices within ``band`` of the surface get a zero normal
  (no residual, no Jacobian: free to move), the others are pulled back to the band's edge.
* :class:`ProgressStop` is the optimizer callback that ends a run early: when the drift
  passes a limit, when the hard targets are nearly met, or when the hard energy stalls.

Pure numpy; the reference it wraps may be any ``projector(P) -> (foot, normal)``.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

__all__ = ["TrackedReference", "ProgressStop"]


#: the untracked view's dead band (the solver's edge-midpoint rows, the pattern's vertices) is
#: this x the control vertices': 1.25 x 0.8 x the tolerance is the tolerance itself. At 1 the
#: midpoint rows outside the control vertices' band pulled against the hard terms, and every
#: per-face round of the two-cone facade at --gap 20 stopped unconverged (status -4, max |cos|
#: 8e-10 in the last), leaving plates as cut at 5.06:1; at 1.25 the fifth round converged,
#: the interior midpoints 1.19e-3 x bbox off (3.11e-3 without midpoint rows)
UNTRACKED_BAND_FACTOR = 1.25


class TrackedReference:
    """A reference projector that records the drift and optionally acts as a dead band.

    Parameters
    ----------
    reference : callable
        ``reference(P (k, 3)) -> (foot (k, 3), normal (k, 3))`` in model units.
    band : float or None
        Half-width of the dead band (model units); None is the plain pull.

    Attributes
    ----------
    max_distance : float
        ``max |P - foot|`` at the last call (the drift of the current iterate).
    calls : int
    on_curve : (n,) bool or None
        Passed through from ``reference`` (vertices kept on boundary / feature curves).

    Notes
    -----
    With the band, the foot of a vertex at signed distance ``s = n . (P - foot)`` becomes
    ``foot + clip(s, -band, band) n``: the optimizer's point-to-plane residual is then
    ``s - clip(s, -band, band)``, a squared hinge that is zero inside the band; inside it the
    normal is set to zero so that the row has no Jacobian either (a zero-residual row with a
    Jacobian would act as a proximal brake on every normal motion). Point-to-point rows
    (boundary vertices) keep their unit Jacobian: inside the band their residual is only the
    tangential part of ``P - foot``, which is zero for a closest point.
    """

    def __init__(self, reference: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
                 band: float | None = None) -> None:
        self.reference = reference
        self.band = band
        self.max_distance = 0.0
        self.calls = 0
        self.on_curve = getattr(reference, "on_curve", None)

    def __call__(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self._project(P, track=True)

    def untracked(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The same feet and normals (the band too), without recording the drift: for
        further points than the control vertices (the solver's edge-midpoint rows), so that
        ``max_distance`` stays the control mesh's; the band is
        :data:`UNTRACKED_BAND_FACTOR` x ``band``."""
        return self._project(P, track=False)

    def _project(self, P: np.ndarray, track: bool) -> tuple[np.ndarray, np.ndarray]:
        P = np.asarray(P, dtype=np.float64)
        foot, normal = self.reference(P)
        foot = np.asarray(foot, dtype=np.float64)
        normal = np.asarray(normal, dtype=np.float64)
        d = P - foot
        if track:
            self.calls += 1
            self.max_distance = float(np.linalg.norm(d, axis=1).max(initial=0.0))
        if self.band is None:
            return foot, normal
        band = self.band if track else self.band * UNTRACKED_BAND_FACTOR
        s = np.einsum("ij,ij->i", d, normal)
        outside = np.abs(s) > band
        return foot + np.clip(s, -band, band)[:, None] * normal, normal * outside[:, None]


class ProgressStop:
    """Optimizer callback: stop a run on drift, near-convergence or stalled progress.

    Parameters
    ----------
    reference : TrackedReference, optional
        Its ``max_distance`` is compared with ``drift_limit`` after every accepted step.
    drift_limit : float, optional
        Stop (``reason = "drift"``) when the drift exceeds this (model units).
    near_cos, near_planarity : float, optional
        Stop (``reason = "near"``) once ``max |cos| <= near_cos`` and the max white-face
        planarity ``<= near_planarity``: the rest is left to a run on the hard terms alone.
    stall_window : int
        Stop (``reason = "stall"``) when, with no soft weight left or ``stall_soft`` true, the
        hard energy of the last accepted step is above ``stall_factor`` times the one
        ``stall_window`` accepted steps before.
    stall_factor : float
    stall_soft : bool
        Also apply the stall test while a soft term (closeness) is still weighted.
    per_run : bool
        Start the stall test afresh when a new optimizer run begins (its iteration count
        restarts): one callback for a round and its snap round, which starts from a jump in
        the hard energy (the curve vertices put back on their curves).

    Attributes
    ----------
    reason : str or None
        Why the run was stopped (None: it was not).
    accepted : int
    """

    def __init__(self, *, reference: TrackedReference | None = None, drift_limit: float | None = None,
                 near_cos: float | None = None, near_planarity: float | None = None,
                 stall_window: int = 10, stall_factor: float = 0.5, stall_soft: bool = False,
                 per_run: bool = False) -> None:
        self.reference = reference
        self.drift_limit = drift_limit
        self.near_cos = near_cos
        self.near_planarity = near_planarity
        self.stall_window = int(stall_window)
        self.stall_factor = float(stall_factor)
        self.stall_soft = bool(stall_soft)
        self.per_run = bool(per_run)
        self.reason: str | None = None
        self.accepted = 0
        self._merits: list[float] = []
        self._last_iteration = -1

    def __call__(self, info: Any) -> bool:
        it = int(getattr(info, "iteration", self._last_iteration + 1))
        if self.per_run and it <= self._last_iteration:  # a new run: its own stall test
            self._merits = []
        self._last_iteration = it
        if not info.accepted:
            return False
        self.accepted += 1
        f = info.figures
        merit = float(f.get("merit", math.inf))
        self._merits.append(merit)
        if (self.drift_limit is not None and self.reference is not None
                and self.reference.max_distance > self.drift_limit):
            self.reason = "drift"
            return True
        if self.near_cos is not None and f.get("max_abs_cos", math.inf) <= self.near_cos and (
            self.near_planarity is None or f.get("max_planarity", 0.0) <= self.near_planarity
        ):
            self.reason = "near"
            return True
        soft_left = float(f.get("total", merit)) > merit * (1.0 + 1e-12) + 1e-300
        w = self.stall_window
        if (self.stall_soft or not soft_left) and len(self._merits) > w:
            if merit > self.stall_factor * self._merits[-w - 1]:
                self.reason = "stall"
                return True
        return False
