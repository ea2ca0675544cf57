"""The printed summary of ``checker-cad panelize`` (and of :func:`~checker_cad.pipeline.saving.panelize`
for a script that wants the same lines): :func:`summary_lines` of a
:class:`~checker_cad.pipeline.saving.PanelizeReport`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["summary_lines"]

#: black faces further than this from rectangles (degrees) are not called rectangles
RECTANGLE_DEG = 0.01


def summary_lines(report: Any, out: Path) -> list[str]:
    """The printed summary of a :class:`~checker_cad.pipeline.saving.PanelizeReport`."""
    r = report.to_json()
    m = report.result.metrics
    warnings_, notes = report.warnings, report.notes
    planar = bool(r["planar"])
    return [
        _head_line(report, r, warnings_),
        *[f"  WARNING        {w}" for w in warnings_ + notes],
        f"  control mesh   {report.result.control_summary()}",
        f"  optimizer      {r['iterations']} iterations, max |cos| {r['max_abs_cos_initial']:.3g} -> "
        f"{r['max_abs_cos']:.3g}" + (f", max planarity {r['max_planarity']:.3g} (the white "
                                     f"faces E_plan held)" if planar else ""),
        f"  surface        max distance {r['max_distance']:.4g} {_unit(r)} "
        f"({r['max_distance_rel']:.2e} x bbox diagonal)" + _pattern_distance(r),
        *_closeness_lines(r),
        f"  pattern        {m.n_black} black "
        f"{'rectangles' if m.max_angle_dev_deg <= RECTANGLE_DEG else 'quads, NOT rectangles'} "
        f"(max angle deviation {m.max_angle_dev_deg:.3g} deg), {m.n_white} white faces"
        + (f"; white faces off-plane by at most {m.max_white_planarity:.3g} x their edge"
           if planar else ""),
        *_flatness_lines(r),
        _aspect_line(r["aspect"], planar),
        *_remesh_lines(r),
        *_panel_lines(r),
        f"  files          {', '.join(r['files'])} in {out}",
        *([f"  time           {r['timings']['total']:.1f} s"] if r.get("timings") else []),
    ]


def _head_line(report: Any, r: dict[str, Any], warnings_: list[str]) -> str:
    """The verdict first: a run that exits 1 never opens with "every hard target was met"."""
    if report.success:
        return f"checker-cad panelize: {r['message']}"
    if report.result.success:  # the optimizer met its targets, the run did not
        n = len(warnings_)
        return (f"checker-cad panelize: TARGETS MISSED ({n} warning{'s' if n != 1 else ''} "
                f"below); the optimizer: {r['message']}")
    return f"checker-cad panelize: {r['message']}" + (" -- see the warnings" if warnings_ else "")


def _unit(report: dict[str, Any]) -> str:
    """The length unit of the numbers ("model" for unitless mesh files: printed as "units")."""
    u = str(report.get("units") or "mm")
    return "units" if u == "model" else u


def _panel_lines(report: dict[str, Any]) -> list[str]:
    """The kit's panels and the degenerate faces left out of it, or that no kit was made."""
    if report.get("n_panels") is None:
        return ["  panels         NO KIT (see the warning; report.json: kit_error)"]
    out = [f"  panels         {report['n_panels']} solids in {report.get('n_classes')} congruence "
           f"classes, thickness {report['thickness']:.4g} {_unit(report)}, gap "
           f"{report['gap']:.3g} {_unit(report)}"]
    deg = report.get("degenerate_panels") or {}
    if deg.get("n_dropped") or deg.get("n_simplified"):
        ids = ", ".join(f"{d['id']} ({d['reason']})" for d in deg["dropped"][:12])
        more = f" and {deg['n_dropped'] - 12} more" if deg["n_dropped"] > 12 else ""
        out.append(f"  degenerate     {deg['n_dropped']} pattern face(s) left out of the kit"
                   + (f": panels {ids}{more}" if ids else "")
                   + f"; {deg['n_simplified']} with collinear corners simplified")
    return out


def _flatness_lines(report: dict[str, Any]) -> list[str]:
    """Planar runs: how many white panels are flat, the others by id, and the shape change."""
    fl = report.get("flatness")
    if fl is None:
        return []
    rows = fl["non_flat"]
    line = (f"  white panels   {fl['n_white'] - len(rows)} of {fl['n_white']} flat within "
            f"{fl['limit']:.0e} x their edge")
    folded = report.get("folded")
    if folded:
        line += (f" ({folded['n_folded']} curved-boundary ones cut as {folded['n_triangles']} "
                 "flat triangles, --fold-boundary)")
    if rows:
        ids = ", ".join(str(r["panel_id"]) for r in rows[:12])
        line += (f"; NOT flat: panels {ids}" + (f" and {len(rows) - 12} more" if len(rows) > 12
                                                 else "") + f" (worst {fl['max']:.2e})")
    out = [line]
    gap = report.get("boundary_gap")
    if gap:
        kind = {"chord": "chords between boundary edge points",
                "projected": "the boundary vertices moved onto their panels' planes",
                }.get(gap["convention"], "through the boundary vertices (exact)")
        out.append(f"  boundary gap   the kit's edge runs along {kind}: {gap['max']:.3g} "
                   f"{_unit(report)} from the boundary curves at most, {gap['mean']:.3g} on "
                   f"average ({gap['max_rel_edge']:.2e} x the kit's mean outer edge)")
    sched = report.get("closeness") or {}
    orth = sched.get("orthogonality_first")
    if orth:
        out.append(f"  orthogonality  first: max |cos| {orth['max_abs_cos_before']:.2e} -> "
                   f"{orth['max_abs_cos']:.2e} in {orth['steps']} E_orth steps from the best "
                   f"planar state (planarity {orth['max_planarity_before']:.2e} -> "
                   f"{orth['max_planarity']:.2e})")
    free = sched.get("free_shape")
    if free:
        out.append(f"  shape change   flat panels needed {free['max_distance_rel']:.2e} x bbox "
                   "of drift; the mesh was held near the surface instead (--free-shape allows it)")
    return out


def _aspect_line(aspect: dict[str, Any], planar: bool) -> str:
    if aspect.get("min") is None:
        return "  black aspect   no black rectangles"
    kit = aspect.get("kit") or {}
    cut = (f"; as cut (after the joint gap) up to {kit['max']:.3g}"
           if kit.get("max") is not None else "")
    return (f"  black aspect   {aspect['min']:.3g} to {aspect['max']:.3g}{cut} (limit "
            f"{aspect['max_allowed']:g}" + ("" if planar else ", for --planar runs") + ")")


def _remesh_lines(report: dict[str, Any]) -> list[str]:
    """The principal remesher's alignment and coverage, or why it was not used."""
    r = report.get("remesh") or {}
    out = []
    if r.get("fallback_reason"):
        out.append(f"  WARNING        {r['requested']} remesher not used: {r['fallback_reason']}")
    al = r.get("alignment") or {}
    if al.get("median_deg") is not None:
        cov = r.get("coverage")
        out.append(f"  remesh         the remeshed input's diagonals {al['median_deg']:.3g} deg "
                   f"(median), {al['p90_deg']:.3g} (p90), {al['max_deg']:.3g} (max) off the "
                   "principal directions, before optimisation"
                   + ("" if cov is None else f"; coverage {100 * cov:.2f}%"))
    return out


def _pattern_distance(report: dict[str, Any]) -> str:
    """The pattern's largest distance to the surface (issue 14), when the report has it."""
    d = report.get("distance") or {}
    if d.get("pattern_max_distance") is None:
        return ""
    return (f"; pattern {d['pattern_max_distance']:.4g} {_unit(report)} "
            f"({d['pattern_max_distance_rel']:.2e})")


def _closeness_lines(report: dict[str, Any]) -> list[str]:
    """The closeness schedule and the principal-direction diagnostic, when they say something."""
    sched = report.get("closeness") or {}
    al = (report.get("distance") or {}).get("alignment") or {}
    out = []
    if sched.get("mode") == "tolerance band":
        dist = float(report.get("max_distance") or 0.0)
        inside = dist <= float(sched["tolerance_abs"]) * (1 + 1e-9)
        out.append(
            f"  closeness      band of {sched['band_abs']:.4g} around the surface (tolerance "
            f"{sched['tolerance_abs']:.4g}) after drifting {sched['drift_at_handover_rel']:.2e} x bbox; "
            f"ends {dist:.4g} from it, " + ("within the tolerance" if inside else "OUTSIDE the tolerance")
            + ("; the targets were NOT reached within it" if sched.get("planarity_blocked")
               else "; the targets were reached within it"))
    if al and al.get("principal_angle_mean_deg") is not None and (
            sched.get("mode") == "tolerance band" or report.get("planarity_blocked")):
        out.append(
            f"  principal dirs the optimised mesh's diagonals off the principal curvature "
            f"directions by {al['principal_angle_mean_deg']:.3g} deg on average (max "
            f"{al['principal_angle_max_deg']:.3g}, {100 * al['fraction_over_10_deg']:.0f}% of "
            "quads over 10 deg)")
    return out
