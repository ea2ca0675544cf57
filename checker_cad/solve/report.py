"""The report of an :func:`~checker_cad.solve.optimize` run: an :class:`OptimizeResult` from the
raw :class:`~checker_cad.solve.lm.LMOutcome` and the :class:`~checker_cad.solve.assemble.Assembly`.

:func:`report` restores the input's scale, measures the registered terms' figures on the
result (:meth:`Term.report_figures`), explains a missed target in the message (the terms'
:meth:`Term.shortfall`, the orientation limit, the diagonal guard, the principal
directions) and collects the further figures and warnings of ``extra``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from checker_cad.errors import NonManifoldError, OrientationError
from checker_cad.mesh.curvature import diagonal_principal_angle
from checker_cad.mesh.topology import SurfaceTopology, surface_topology
from checker_cad.solve.assemble import Assembly
from checker_cad.solve.inputs import quad_normals
from checker_cad.solve.lm import LMOutcome
from checker_cad.solve.projector import TriangleMeshProjector
from checker_cad.solve.residuals.orth import DiagonalGuardTerm, OrientTerm, diagonal_lengths
from checker_cad.solve.residuals.planar import ring_planarity
from checker_cad.solve.residuals.stars import boundary_edges, white_quads
from checker_cad.solve.result import OptimizeResult, Status

__all__ = ["report", "principal_alignment", "ALIGN_NOTE_DEG", "ALIGN_REASON",
           "DRIFT_HINT_SOBOLEV", "DRIFT_HINT_SURFACE", "DRIFT_WARNING_REL_BBOX"]

#: the figures that are fields of :class:`OptimizeResult` (0.0 when not measured); the other
#: terms' figures go to ``extra``
RESULT_FIGURES = ("max_abs_cos", "max_planarity", "max_planarity_face", "max_ratio_error")

DRIFT_WARNING_REL_BBOX = 0.01
"""Drift from the input surface (fraction of its bounding-box diagonal) above which the
result carries a warning (issue 3: a disk-like input with closeness stays within 1 %)."""


DRIFT_HINT_SURFACE = ("measure it to the input surface (reference='input' / --reference "
                      "surface)")
"""Part of the drift warning (the CLI replaces it when it tried this already)."""
DRIFT_HINT_SOBOLEV = ("on inputs far from orthogonal, a constant pull to the input surface with "
                      "the Laplacian-preconditioned method often converges on it (method="
                      "'sobolev', reference='input', decay=1, max_iter=400 / --method sobolev "
                      "--reference surface --decay 1 --max-iter 400)")
"""Part of the drift warning: measured on the botanic-garden bubble, 2.9 % -> 0.00 %."""


def _warnings(extra: dict[str, Any], reference_used: bool = False,
              sobolev_hint: bool = False, topology: SurfaceTopology | None = None
              ) -> list[str]:
    """Warnings about a result that met (or missed) its targets in an unwanted way.

    ``reference_used``: closeness was measured to a reference surface already, so the advice
    does not suggest it. ``sobolev_hint``: also suggest the constant pull to the surface with
    the Laplacian-preconditioned method (:data:`DRIFT_HINT_SOBOLEV`). ``topology``: given for
    runs with prescribed aspect ratios, whose shape change is forced by the topology unless
    the mesh is a disk or a sphere (paper Sec. 3.2 (5), Fig. 24).
    """
    out = []
    rel = extra["max_surface_distance_rel_bbox"]
    if rel > DRIFT_WARNING_REL_BBOX:
        how = ("raise the closeness weight (close / --close) or decay it more slowly (decay / "
               "--decay closer to 1)")
        if not reference_used:
            how += " or " + DRIFT_HINT_SURFACE
        if sobolev_hint:
            how += "; " + DRIFT_HINT_SOBOLEV
        out.append(
            f"the optimised mesh drifted from the input surface: max distance "
            f"{extra['max_surface_distance']:.4g} = {100 * rel:.2f}% of the input's bounding-box "
            f"diagonal (more than {100 * DRIFT_WARNING_REL_BBOX:g}%); to stay closer {how}"
            + ("; with planar white faces the surface may have to change shape"
               if extra.get("n_planar_faces") else "")
            + _alignment_clause(extra)
            + _topology_clause(topology)
        )
    return out


def _alignment_clause(extra: dict[str, Any]) -> str:
    """Why a planar run moved: how far the input's diagonals are from its principal
    directions (when measured and above :data:`ALIGN_NOTE_DEG`); empty otherwise."""
    med = extra.get("diagonal_principal_angle_median_deg")
    if not extra.get("n_planar_faces") or med is None or med <= ALIGN_NOTE_DEG:
        return ""
    return (f": the input's diagonals are a median {med:.0f} deg from its principal curvature "
            f"directions, and {ALIGN_REASON}")


def _topology_clause(topology: SurfaceTopology | None) -> str:
    """What the topology says about the shape change of a run with prescribed aspect ratios
    (paper Sec. 3.2 (5), Fig. 24); empty without one."""
    if topology is None:
        return ""
    if topology.disk_or_sphere:
        return ("; a disk or a sphere can keep its shape with prescribed aspect ratios (paper "
                "Sec. 3.2)")
    return (f"; with prescribed aspect ratios a mesh of this topology ({topology.describe()}) "
            "has to change shape in general: its combinatorics fixes the conformal class (paper "
            "Sec. 3.2, Fig. 24)")


#: a planar run that failed, or that met its targets more than 1 % of the bounding-box
#: diagonal off the input, says how far the input's diagonals are from the principal
#: directions when their median angle is above this (degrees). On the shared meshes (interior
#: quads): hypar 0.6 and knet1 0.02 (both converge with planarity and stay on the surface),
#: the seven others 33-43 (five fail; tubemesh and planarizednormalized_six_quad converge
#: after moving 15-16 % of the bounding-box diagonal)
ALIGN_NOTE_DEG = 5.0

#: why the principal directions matter, in the messages that report them
ALIGN_REASON = ("planar white faces with orthogonal diagonals need the diagonals along the "
                "curvature lines (paper Sec. 3.3)")


#: ... and only when at least this fraction of the quads considered has defined principal
#: directions (a sphere has none: its boundary quads' estimates are noise)
ALIGN_MIN_DEFINED = 0.25


def principal_alignment(V: np.ndarray, F: np.ndarray) -> dict[str, float | int | None]:
    """Median and 90th percentile of :func:`diagonal_principal_angle` on ``(V, F)`` over the
    interior quads (no boundary vertex; all quads if there are none), and how many of them
    have defined principal directions; None where too few have (:data:`ALIGN_MIN_DEFINED`).
    The vertex normals of boundary vertices are one-sided, which biases their quads."""
    ang = diagonal_principal_angle(V, F)
    inner = ~boundary_edges(F)[1][F].any(axis=1)
    if inner.any():
        ang = ang[inner]
    n_used = ang.size
    ang = ang[np.isfinite(ang)]
    has = ang.size > 0 and ang.size >= ALIGN_MIN_DEFINED * n_used
    return {"diagonal_principal_angle_median_deg": float(np.median(ang)) if has else None,
            "diagonal_principal_angle_p90_deg": float(np.percentile(ang, 90)) if has else None,
            "n_principal_defined": int(ang.size)}




@dataclasses.dataclass(frozen=True)
class _Geometry:
    """The result's geometry in the input's units and its shape figures."""

    V_out: np.ndarray
    Xs: np.ndarray
    frac: np.ndarray
    diag_ratio: np.ndarray
    n_guard: int
    flipped: int


def _geometry(out: LMOutcome, asm: Assembly) -> _Geometry:
    """Restore the scale (vertices of no face and fixed ones exactly, not through the scaling
    round trip) and measure the diagonals and flips against the input."""
    ctx, V_in, F = asm.ctx, asm.V_in, asm.F
    Xs, _ = asm.layout.split(out.x)
    V_out = Xs * ctx.scale + ctx.center
    still = ~ctx.used | ctx.fixed
    V_out[still] = V_in[still]
    frac, diag_ratio, n_guard, flipped = diagonal_change(V_in, V_out, F,
                                                        float(ctx.options["min_diagonal"]))
    return _Geometry(V_out, Xs, frac, diag_ratio, n_guard, flipped)


def diagonal_change(V_in: np.ndarray, V_out: np.ndarray, F: np.ndarray, min_diagonal: float
                    ) -> tuple[np.ndarray, np.ndarray, int, int]:
    """How a mesh's diagonals and faces changed from ``V_in`` to ``V_out``.

    Parameters
    ----------
    V_in, V_out : (n, 3) float64
    F : (m, 4) int64
    min_diagonal : float
        The diagonal guard's limit (a fraction of the input length).

    Returns
    -------
    frac : (m, 2) float64
        Each diagonal's length over its input length.
    diag_ratio : (m,) float64
        Long / short diagonal of each quad of ``V_out``.
    n_guard : int
        Quads with a diagonal held by the guard: within its band (the guard's Jacobian rows
        are kept up to ``DiagonalGuardTerm.BAND`` above the limit, where the diagonals it holds
        come to rest).
    flipped : int
        Quads whose normal turned against the input's.
    """
    L_in, L_out = diagonal_lengths(V_in, F), diagonal_lengths(V_out, F)
    frac = L_out / L_in
    n_guard = int(np.count_nonzero((frac < min_diagonal * math.exp(0.5 * DiagonalGuardTerm.BAND)
                                    * (1 + 1e-9)).any(axis=1)))
    with np.errstate(divide="ignore", invalid="ignore"):
        diag_ratio = L_out.max(axis=1) / L_out.min(axis=1)
    flipped = int(np.count_nonzero(
        np.einsum("ij,ij->i", quad_normals(V_in, F), quad_normals(V_out, F)) <= 0))
    return frac, diag_ratio, n_guard, flipped


def _limits_clause(out: LMOutcome, asm: Assembly, geo: _Geometry, need: str, path: str) -> str:
    """What a missed target pressed against: the orientation limit, the diagonal guard."""
    msg = ""
    hinge = out.figures.get("orient", 0.0)
    if hinge > 0:
        s_area = OrientTerm(asm.ctx.X0, asm.F, tau=OrientTerm.TAU).residual(geo.Xs, geo.Xs[:0])
        n_hinge = int(np.count_nonzero(s_area < 0))
        msg += (f"; {n_hinge} quads press against the orientation limit (they would "
                "have to shrink below 3% of their input area or flip): the targets "
                f"{need} a fold here{path}; relax them, or pass orient=0 (--orient 0) "
                "to allow it")
    if geo.n_guard:
        t = asm.ctx.options["min_diagonal"]
        msg += (f"; {geo.n_guard} quads press against the diagonal guard (a diagonal would "
                f"have to shrink below {t:g} of its input length): the "
                f"targets {need} a collapsed quad here{path if not hinge > 0 else ''}; "
                "relax them, or lower "
                "min_diagonal / --min-diagonal (0 disables the guard)")
    return msg


def _failure_message(out: LMOutcome, asm: Assembly, geo: _Geometry, figs: dict[str, float],
                     regularised: bool) -> tuple[str, dict[str, Any]]:
    """The message of a run that did not converge, and the principal-direction figures it
    measured (planar runs)."""
    message = out.message
    parts = []
    for cls in asm.figure_terms:
        tol = asm.choice.tolerances.get(cls.tolerance, 0.0) if cls.tolerance else 0.0
        clause = cls.shortfall(figs, tol, out.figures)
        if clause:
            parts.append(clause)
    if parts:
        message += " (" + "; ".join(parts) + ")"
    # without a soft regulariser the first, large steps can run into a fold or a
    # collapsed diagonal that the targets do not need (bubble mesh, close=0: stuck at
    # max|cos| 0.68 after 200 steps; 14 steps with the default close=1e-2)
    need = "need" if regularised else "may need"
    path = ("" if regularised else
            ", or the steps ran into it (this run had no regulariser, close=0 and fair=0: "
            "the default closeness weight keeps the first steps from folding quads)")
    message += _limits_clause(out, asm, geo, need, path)
    align: dict[str, Any] = {}
    if int(out.status) == Status.CONFLICT and asm.n_normals and figs["max_abs_cos"] <= 1e-8:
        message += (": orthogonality is met but planarity is not; the combinatorics of the "
                    "mesh may force a shape change (paper Fig. 24): lower 'close' or free "
                    "the boundary")
    if asm.n_normals:
        align = principal_alignment(asm.V_in, asm.F)
        med = align["diagonal_principal_angle_median_deg"]
        if med is not None and med > ALIGN_NOTE_DEG:
            message += (f"; the input's diagonals are a median {med:.0f} deg (90 % of the "
                        "quads within "
                        f"{align['diagonal_principal_angle_p90_deg']:.0f} deg) from the "
                        f"principal curvature directions of the input surface: "
                        f"{ALIGN_REASON}, so here they need a large change of shape, or a "
                        "control mesh laid out along the curvature lines")
    return message, align


def _exempt_planarity(asm: Assembly, Xs: np.ndarray) -> dict[str, Any]:
    """The planarity of the boundary white faces that E_plan left out (planar runs without
    ``planar_boundary``)."""
    n_normals = asm.n_normals
    if not n_normals or asm.ctx.options.get("planar_boundary"):
        return {}
    stars = asm.ctx.stars
    wq_all = white_quads(asm.F, asm.V_in.shape[0], boundary=True)
    nb = wq_all.center.shape[0] - stars.center.shape[0]
    exempt = wq_all.poly[stars.center.shape[0]:] if nb > 0 else wq_all.poly[:0]
    if n_normals < wq_all.center.shape[0] and exempt.shape[0]:
        d_b, pf_b = ring_planarity(Xs, exempt)
        return {"n_exempt_boundary_white_quads": int(exempt.shape[0]),
                "max_planarity_boundary": float(d_b.max()),
                "max_planarity_boundary_face": float(pf_b.max())}
    return {}


def _extra(out: LMOutcome, asm: Assembly, geo: _Geometry, method: str) -> dict[str, Any]:
    """The further figures of the result (``OptimizeResult.extra``, without warnings)."""
    V_in, V_out, m = asm.V_in, geo.V_out, asm.F.shape[0]
    surf = TriangleMeshProjector.of(V_in, asm.F, asm.ctx.projector).max_distance(V_out)
    bbox = float(np.linalg.norm(V_in.max(axis=0) - V_in.min(axis=0)))
    extra = {
        "n_faces": int(m),
        "flipped_faces": geo.flipped,
        "accepted_steps": int(out.accepted),
        "method": method,
        "scale": float(asm.ctx.scale),
        "solve_s": float(out.solve_s),
        "factorizations": int(out.n_factor),
        "factorization_reuses": int(out.n_reused),
        "chord_steps": int(out.n_chord),
        "linear_solver": str(out.backend),
        "n_fixed": int(asm.ctx.fixed.sum()),
        "n_planar_faces": int(asm.n_normals),
        "max_surface_distance": surf,
        "max_surface_distance_rel_bbox": surf / bbox if bbox else 0.0,
        "max_displacement": float(np.linalg.norm(V_out - V_in, axis=1).max()),
        "max_diagonal_ratio": float(geo.diag_ratio.max()) if m else 1.0,
        "min_diagonal_fraction": float(geo.frac.min()) if m else 1.0,
        "min_diagonal_guard": float(asm.ctx.options["min_diagonal"]),
        "n_diagonal_guard": geo.n_guard,
    }
    extra.update(_exempt_planarity(asm, geo.Xs))
    return extra


def _topology(asm: Assembly, extra: dict[str, Any]) -> SurfaceTopology | None:
    """The topology, for runs with prescribed aspect ratios or congruence (their shape change
    is forced unless the mesh is a disk or a sphere); recorded in ``extra["topology"]``."""
    if asm.ctx.target_ratio is None and not asm.choice.weights.get("congruent", 0.0) > 0:
        return None
    try:
        topology = surface_topology(asm.F, asm.V_in.shape[0])
    except (NonManifoldError, OrientationError):  # optimize takes such meshes; no genus
        extra["topology"] = None
        return None
    extra["topology"] = dataclasses.asdict(topology)
    return topology


def report(out: LMOutcome, asm: Assembly, *, t_start: float, method: str, decay: float,
           cos0: float) -> OptimizeResult:
    """The :class:`OptimizeResult` of a run (see the module docstring)."""
    geo = _geometry(out, asm)
    figs = asm.figures_of(geo.V_out, geo.Xs)
    status, message = int(out.status), out.message
    regularised = any(w > 0 for w in asm.soft.values()) or bool(
        asm.choice.weights.get("close", 0) > 0 or asm.choice.weights.get("fair", 0) > 0)
    align: dict[str, Any] = {}
    if status != Status.CONVERGED:
        message, align = _failure_message(out, asm, geo, figs, regularised)
    extra = _extra(out, asm, geo, method)
    if (asm.n_normals and not align
            and extra["max_surface_distance_rel_bbox"] > DRIFT_WARNING_REL_BBOX):
        # a planar run that met its targets by moving far: its drift warning says why
        align.update(principal_alignment(asm.V_in, asm.F))
    extra.update(align)
    reference_used = asm.ctx.projector is not None
    # the Sobolev advice only where it applies: not with planar white faces (the surface
    # itself has to change there), not when it was this run
    tried = method == "sobolev" and decay == 1.0 and reference_used
    topology = _topology(asm, extra)
    extra["warnings"] = _warnings(extra, reference_used,
                                  sobolev_hint=not asm.n_normals and not tried, topology=topology)
    extra.update({k: float(v) for k, v in figs.items() if k not in RESULT_FIGURES})
    mesh = asm.mesh
    out_mesh = mesh.copy(V=geo.V_out) if (mesh is not None and hasattr(mesh, "copy")) else None
    return OptimizeResult(
        V=geo.V_out, mesh=out_mesh, status=status, message=message, success=status > 0,
        iterations=int(out.iterations), history=out.history,
        max_abs_cos=figs.get("max_abs_cos", 0.0), max_abs_cos_initial=cos0,
        max_planarity=figs.get("max_planarity", 0.0),
        max_planarity_face=figs.get("max_planarity_face", 0.0),
        max_ratio_error=figs.get("max_ratio_error", 0.0),
        wall_s=time.perf_counter() - t_start, extra=extra)
