"""Which white panels are flat: the report section behind "--planar means every white panel
is flat" (issue 14).

:func:`flatness_section` measures every white face of a pattern (largest distance of its
corners from their best-fit plane / its own mean edge length,
:func:`checker_cad.mesh.white_planarity`) and names those above :data:`FLAT_FACE` by the ids
that ``pattern.json`` (index in its ``white`` list) and ``manifest.json`` (panel id: the black
panels first) use, with what kind of white face each is and why it could not be flat.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from checker_cad.pipeline.optimising import FLAT_FACE

__all__ = ["FLAT_FACE", "LISTED_MAX", "GAP_SAMPLES", "boundary_gap", "flatness_section",
           "flatness_failure", "fold_boundary"]

#: panels listed by name in the printed summary (report.json lists all)
LISTED_MAX = 12
#: points per outer pattern edge at which the gap to the boundary curves is measured
#: (fractions of the edge; the chord's largest gap is near its middle)
GAP_SAMPLES = (0.0, 0.25, 0.5, 0.75)

_WHY = {
    "boundary": ("a boundary white face (the exact boundary, --white-boundary exact, or a "
                 "corner of the boundary): its corners on the boundary curve (where the "
                 "boundary vertices are held) span the plane of that curve wherever it is curved, "
                 "and its inner corner lies off that plane while it stays on the surface (such a "
                 "face is flat only where the boundary is straight or an asymptotic curve of the "
                 "surface; --fold-boundary cuts it as flat triangles)"),
    "boundary-edge-points": (
        "a boundary white face whose edge points (the midpoints of its control edges) are not "
        "coplanar: under the projected and chord conventions its boundary vertex is put on (or "
        "left out of) their plane, so such a face is bent only where its boundary vertex lies in "
        "three or more quads or at a corner of the boundary, and the surface's curvature there "
        "does not let those points be coplanar near the surface (--fold-boundary cuts it as flat "
        "triangles)"),
    "n-gon": ("the n-gon white face of an irregular vertex (valence 5 or more): its ring of "
              "neighbours must be coplanar, which the surface's curvature there does not allow "
              "near the surface"),
    "interior": ("an interior 4-corner white face: the control mesh's diagonals do not follow "
                 "the principal curvature directions there (paper Sec. 3.3)"),
}


def flatness_section(pattern: Any, mesh: Any, *, schedule: dict[str, Any] | None = None,
                     limit: float = FLAT_FACE, white_boundary: str | None = None
                     ) -> dict[str, Any]:
    """The ``flatness`` section of report.json.

    Parameters
    ----------
    pattern : Pattern
    mesh : QuadMesh
        The control mesh the pattern was made from (white face ``j`` belongs to its vertex
        ``pattern.white_vertex[j]``).
    schedule : dict, optional
        The optimiser's schedule: ``exempt_white`` (control vertices whose white faces E_plan
        left out after they could not be made flat).
    limit : float
    white_boundary : str, optional
        The pattern's boundary convention (``"projected"``, ``"chord"`` or ``"vertex"``): it
        picks the reason given for non-flat boundary panels.

    Returns
    -------
    dict
        ``limit``, ``n_white``, ``max``, ``n_non_flat`` and ``non_flat``: one entry per white
        panel above ``limit`` (``white``: index in pattern.json's white list, ``panel_id``:
        manifest.json's id, ``control_vertex``, ``corners``, ``kind``, ``planarity``),
        ``exempt_control_vertices`` and ``why`` per kind found.
    """
    from checker_cad.mesh import white_planarity

    P = np.asarray(pattern.vertices, dtype=np.float64)
    pl = white_planarity(P, pattern.white)
    wv = np.asarray(pattern.white_vertex, dtype=np.int64)
    bmask = np.asarray(mesh.boundary_vertex_mask)
    bad = np.flatnonzero(pl > limit)
    n_black = int(pattern.n_black)
    rows, kinds = [], set()
    for j in bad.tolist():
        k = len(pattern.white[j])
        v = int(wv[j])
        kind = "boundary" if bmask[v] else ("n-gon" if k > 4 else "interior")
        kinds.add(kind)
        rows.append({"white": int(j), "panel_id": n_black + int(j), "control_vertex": v,
                     "corners": int(k), "kind": kind, "planarity": float(pl[j])})
    rows.sort(key=lambda r: -r["planarity"])
    ex = (schedule or {}).get("exempt_white") or []
    return {"limit": float(limit), "n_white": int(len(pattern.white)),
            "max": float(pl.max()) if pl.size else 0.0, "n_non_flat": len(rows),
            "non_flat": rows, "exempt_control_vertices": [int(v) for v in ex],
            "why": {k: _why(k, white_boundary) for k in sorted(kinds)}}


def _why(kind: str, white_boundary: str | None) -> str:
    """The reason text for a non-flat white panel of ``kind`` under the boundary convention."""
    if kind == "boundary" and white_boundary in ("projected", "chord"):
        return _WHY["boundary-edge-points"]
    return _WHY[kind]


def flatness_failure(section: dict[str, Any]) -> str | None:
    """The warning that fails a planar run whose white panels are not all flat (None: they
    are)."""
    rows = section["non_flat"]
    if not rows:
        return None
    by_kind: dict[str, int] = {}
    for r in rows:
        by_kind[r["kind"]] = by_kind.get(r["kind"], 0) + 1
    kinds = ", ".join(f"{n} {k}" for k, n in sorted(by_kind.items()))
    shown = ", ".join(f"{r['panel_id']} ({r['planarity']:.1e})" for r in rows[:LISTED_MAX])
    more = f" and {len(rows) - LISTED_MAX} more" if len(rows) > LISTED_MAX else ""
    why = "; ".join(f"{k}: {w}" for k, w in section["why"].items())
    return (f"{len(rows)} of {section['n_white']} white panels are not flat within "
            f"{section['limit']:.0e} x their edge ({kinds}); panel ids (manifest.json; planarity "
            f"x edge): {shown}{more}; largest {section['max']:.2e}. Why: {why}. The list is "
            "report.json's flatness.non_flat")


def fold_boundary(pattern: Any, mesh: Any, section: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Cut every non-flat *boundary* white panel of ``section`` as a fan of flat triangles
    around its boundary vertex (:func:`checker_cad.mesh.fold.fold_white_faces`).

    Parameters
    ----------
    pattern : Pattern
    mesh : QuadMesh
        Its control mesh.
    section : dict
        :func:`flatness_section` of ``pattern``.

    Returns
    -------
    folded : Pattern
        Interior and n-gon white faces are left as they are (folding them would hide a
        failure of the optimisation).
    info : dict
        The report's ``folded`` section: ``n_folded``, ``n_triangles`` and ``panels``
        (``{"white", "panel_id", "planarity", "triangles": [panel ids]}`` per folded face).
    """
    from checker_cad.mesh.fold import fold_white_faces

    rows = [r for r in section["non_flat"] if r["kind"] == "boundary"]
    folded, pieces = fold_white_faces(pattern, [r["white"] for r in rows])
    n_black = int(pattern.n_black)
    panels = [{"white": r["white"], "panel_id": r["panel_id"], "planarity": r["planarity"],
               "triangles": [n_black + i for i in pieces.get(r["white"], [r["white"]])]}
              for r in rows]
    return folded, {"n_folded": len(pieces), "n_triangles": sum(len(v) for v in pieces.values()),
                    "panels": panels, "why": _WHY["boundary"] if rows else None}


def boundary_gap(pattern: Any, projector: Any) -> dict[str, Any] | None:
    """How far the pattern's (the kit's) outer edge is from the surface's boundary curves.

    Under ``"projected"`` (the default of planar runs) the outer edge runs through the boundary
    vertices moved onto their panels' planes: no farther from them than the chord (below), as
    far as the exact boundary where the boundary curves in the surface (geodesic curvature),
    as the chord where it bends normal to it. Under the chord convention
    (``pattern.boundary == "chord"``) the outer edge runs along
    chords between consecutive boundary edge points, about ``h^2 kappa / 4`` inside a curve of
    curvature ``kappa`` (``h`` the control edge: the edge points are the middles of the control
    chords, ``h^2 kappa / 8`` inside, and the chord between two of them passes another
    ``h^2 kappa / 8`` inside the boundary vertex); with the exact boundary it runs through the
    boundary control vertices (held on the curve) along the control edges, ``h^2 kappa / 8``
    at their middles. Measured on the principal hypar and the cone facade: chord / exact gap
    1.9-2.0.

    Parameters
    ----------
    pattern : Pattern
    projector : SurfaceProjector
        With ``project_to_boundary`` (the distance to the nearest boundary curve).

    Returns
    -------
    dict or None
        ``convention``, ``max`` and ``mean`` (model units; mean over the outer edges of each
        edge's largest gap), ``max_rel_edge`` (``max`` / mean length of the outer edges),
        ``n_edges``; None for a pattern without an outer edge or a projector without boundary
        curves.
    """
    seg = pattern.boundary_segments()
    if seg.shape[0] == 0 or not getattr(projector, "curves", None):
        return None
    P = np.asarray(pattern.vertices, dtype=np.float64)
    a, b = P[seg[:, 0]], P[seg[:, 1]]
    t = np.asarray(GAP_SAMPLES, dtype=np.float64)
    pts = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
    d = projector.project_to_boundary(pts.reshape(-1, 3)).distance.reshape(len(seg), len(t))
    per = d.max(axis=1)
    edge = float(np.linalg.norm(b - a, axis=1).mean())
    return {"convention": str(getattr(pattern, "boundary", "vertex")), "max": float(per.max()),
            "mean": float(per.mean()), "max_rel_edge": float(per.max() / edge) if edge else 0.0,
            "n_edges": int(len(seg))}
