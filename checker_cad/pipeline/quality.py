"""Shape-quality figures of a run: the ``remesh`` section of report.json and the black aspect check.

* :func:`remesh_section` -- the method (and a fallback's reason), how far the remeshed input's
  diagonals are from the principal curvature directions (median / p90 / max), the umbilics,
  the irregular vertices and the coverage (pattern area / face area);
* :func:`aspect_section` -- the black rectangles' aspect range and the panels over a limit;
  a planar kit of slivers is not a success (:func:`aspect_failure`).

CAD libraries are imported lazily inside the functions.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from numpy.typing import NDArray

from checker_cad.projection import BrepSurfaceProjector

__all__ = ["DEFAULT_MAX_ASPECT", "remesh_section", "aspect_section", "aspect_failure", "pattern_area",
           "kit_aspect"]

log = logging.getLogger("checker_cad.pipeline")

#: a planar run whose black rectangles are longer than this times their width fails
DEFAULT_MAX_ASPECT = 4.0


def pattern_area(vertices: NDArray[np.float64], faces: list[Any]) -> float:
    """Total area of polygons ``faces`` (each fanned from its centroid) over ``(p, 3)`` vertices."""
    total = 0.0
    for f in faces:
        Q = vertices[np.asarray(f, dtype=np.int64)]
        c = Q.mean(axis=0)
        total += 0.5 * float(np.linalg.norm(np.cross(Q - c, np.roll(Q, -1, axis=0) - c), axis=1).sum())
    return total


def _alignment_figures(projector: Any, mesh: Any) -> dict[str, Any] | None:
    """Median / p90 / max angle (degrees) of a mesh's diagonals to the principal directions."""
    if not isinstance(projector, BrepSurfaceProjector):
        return None
    from checker_cad.adapters.principal import diagonal_alignment

    try:
        al = diagonal_alignment(mesh.V, mesh.F, projector)
    except (RuntimeError, ValueError, TypeError) as err:  # a diagnostic never fails a report
        log.info("principal-direction diagnostic failed: %s", err)
        return None
    a = al.angle_deg[np.isfinite(al.angle_deg)]
    inner = ~np.asarray(mesh.boundary_vertex_mask)[mesh.F].any(axis=1) & np.isfinite(al.angle_deg)
    ai = al.angle_deg[inner]

    def fig(x: NDArray) -> dict[str, float | None]:
        if not x.size:
            return {"median_deg": None, "p90_deg": None, "max_deg": None}
        return {"median_deg": float(np.median(x)), "p90_deg": float(np.percentile(x, 90)), "max_deg": float(x.max())}

    return {**fig(a), "interior_quads": fig(ai), "n_near_umbilic_quads": int(al.umbilic.sum())}


def remesh_section(control: Any, pattern: Any) -> dict[str, Any]:
    """The report's ``remesh`` section.

    Parameters
    ----------
    control : ControlMesh
        The remeshed input (its mesh before optimisation).
    pattern : Pattern
        The final pattern (for the coverage).

    Returns
    -------
    dict
        ``method``, ``requested``, ``fallback_reason``, ``alignment`` (of the remeshed input),
        ``umbilics`` (3D points), ``irregular_vertices`` (3D points), ``coverage``,
        ``pattern_area``, ``face_area``, ``boundary_max_distance``, and for the principal
        remesher its ``route`` (``"direct"``, ``"cones"``: irregular vertices at the cross
        field's singularities, or ``"split"``: cut through the umbilics),
        ``n_patches`` and ``seams``; ``guard`` (the remesh check of the accepted control
        mesh before optimisation: :class:`~checker_cad.pipeline.remesh_guard.MeshCheck`) and
        ``rejected_routes`` (the routes that failed it or raised, with their reason and figures).
    """
    info = control.info
    mesh = control.mesh
    irr = info.get("irregular_vertices")
    if irr is None:
        val = np.bincount(mesh.F.ravel(), minlength=mesh.n_vertices)
        irr = mesh.V[(~np.asarray(mesh.boundary_vertex_mask)) & (val != 4)].tolist()
    face_area = None
    if isinstance(control.projector, BrepSurfaceProjector):
        from checker_cad.adapters.inputs import shape_area

        face_area = float(shape_area(control.source))
    p_area = pattern_area(pattern.vertices, [*pattern.black, *pattern.white])
    return {
        "method": control.method,
        "requested": info.get("requested", control.method),
        "fallback_reason": info.get("fallback_reason"),
        "alignment": _alignment_figures(control.projector, mesh),
        "umbilics": info.get("umbilics", []),
        "irregular_vertices": irr,
        "coverage": None if not face_area else p_area / face_area,
        "pattern_area": p_area,
        "face_area": face_area,
        "boundary_max_distance": info.get("boundary_max_distance"),
        "route": info.get("route"),
        "n_patches": info.get("n_patches"),
        "seams": info.get("seams"),
        "guard": info.get("guard"),
        "rejected_routes": info.get("rejected_routes", []),
    }


#: the pattern's area against the face's (issue 14's target): below it the run says so
COVERAGE_TARGET = 0.99


def coverage_note(remesh: dict[str, Any] | None, closed: bool) -> str | None:
    """What a coverage (pattern area / face area, the report's ``remesh`` section) under
    :data:`COVERAGE_TARGET` means, or None when it is met or not measured.

    A closed pattern (no boundary: a torus) leaves nothing uncovered; its area falls short
    only by the sag of its flat panels below the curved surface (the torus at edge 60: 94.8 %,
    its pattern up to 10 mm inside), which a finer edge length reduces. An open one may also
    leave strips along the boundary (chords of curved boundary edges, cells the boundary
    layer left out). Neither fails the run: the kit is still the surface's (issue 15's target
    for closed and trimmed faces is exit 0 with a valid kit), but the figure is named.

    Parameters
    ----------
    remesh : dict or None
        :func:`remesh_section`.
    closed : bool
        The control mesh has no boundary.
    """
    cov = (remesh or {}).get("coverage")
    if cov is None or cov >= COVERAGE_TARGET:
        return None
    head = f"the pattern's area is {cov:.1%} of the surface's (target {COVERAGE_TARGET:.0%}): "
    if closed:
        return head + ("the pattern is closed, so nothing is uncovered; the shortfall is the sag "
                       "of its flat panels below the curved surface (a finer --edge-length "
                       "reduces it)")
    return head + ("the rest is the sag of its flat panels below the curved surface and strips "
                   "along the boundary (chords of curved edges, cells left out of the boundary "
                   "layer); a finer --edge-length reduces both")


#: a quad count off ``area / L^2`` past this factor, widened by this over ``sqrt(area / L^2)``
#: (one quad more per side of a small mesh is a large step), is named (issue 15's band)
DENSITY_FACTOR = 1.25
DENSITY_SMALL = 1.5
#: whether a count outside the band fails the run (exit 1) or is only named: named for now
#: (gmsh's fallbacks put a minimum of quads on each narrow face: a filleted box at edge 25,
#: 384 quads for about 240, whose kit is still valid)
DENSITY_FAILS = False


def density_section(n_quads: int, expected: float | None, method: str) -> dict[str, Any] | None:
    """The control mesh's quad count against the expected ``area / L^2`` (or the region
    plan's estimate): ``n_quads``, ``expected``, ``ratio``, ``band`` (low, high), ``within``,
    ``method``; None when nothing is expected (a mesh file kept as it is)."""
    if not expected or expected <= 0:
        return None
    wide = DENSITY_FACTOR + DENSITY_SMALL / float(np.sqrt(expected))
    ratio = n_quads / expected
    return {"n_quads": int(n_quads), "expected": float(expected), "ratio": float(ratio),
            "band": [1.0 / wide, wide], "within": bool(1.0 / wide <= ratio <= wide), "method": method}


def density_note(density: dict[str, Any] | None) -> str | None:
    """The sentence naming a quad count outside :func:`density_section`'s band, or None."""
    if not density or density["within"]:
        return None
    return (f"the control mesh has {density['n_quads']} quads for about {density['expected']:.0f} "
            f"(area / edge length^2): {density['ratio']:.2f} x, outside the "
            f"{density['band'][0]:.2f}-{density['band'][1]:.2f} band ({density['method']}); narrow "
            "faces (fillet strips) take a minimum of quads each: a finer --edge-length brings "
            "the count nearer")


def aspect_section(pattern: Any, max_aspect: float = DEFAULT_MAX_ASPECT,
                   panels: Any = None) -> dict[str, Any]:
    """Black aspect range and the black panels (ids as in manifest.json) over ``max_aspect``.

    ``panels``: the kit's panels (:class:`~checker_cad.fabrication.panels.Panel`), whose
    black plates as cut (after the joint gap inset, manifest.json's ``width`` / ``height``)
    are measured too (``kit``, :func:`kit_aspect`): the inset makes a plate longer for its
    width than its pattern rectangle, and what is written is what is checked.
    """
    from checker_cad.mesh.metrics import black_aspect_ratio

    black = np.asarray(pattern.black, dtype=np.int64)
    asp = black_aspect_ratio(pattern.vertices, black) if len(black) else np.ones(0)
    over = np.flatnonzero(asp > max_aspect)
    out: dict[str, Any] = {
        "min": float(asp.min()) if asp.size else None,
        "max": float(asp.max()) if asp.size else None,
        "max_allowed": float(max_aspect),
        "n_over": int(over.size),
        "panels_over": over.tolist(),
    }
    if panels is not None:
        out["kit"] = kit_aspect(panels, max_aspect)
    return out


def kit_aspect(panels: Any, max_aspect: float = DEFAULT_MAX_ASPECT) -> dict[str, Any]:
    """The black plates' aspect as cut: width / height of each black panel's bottom rectangle
    after the joint gap (manifest.json's ``width`` / ``height``,
    :func:`~checker_cad.fabrication.kit_exporters.panel_sizes`).

    Returns
    -------
    dict
        ``min``, ``max`` (None without black panels), ``n_over`` and ``panels_over`` (panel
        ids, as in manifest.json, of the plates longer than ``max_aspect`` x their width).
    """
    from checker_cad.fabrication.kit_exporters import panel_sizes

    ids, ratio = [], []
    for p in panels:
        w, h = panel_sizes(p)
        if w is not None and h is not None and h > 0:
            ids.append(int(p.id))
            ratio.append(float(w) / float(h))
    r = np.asarray(ratio, dtype=np.float64)
    over = np.flatnonzero(r > max_aspect)
    return {"min": float(r.min()) if r.size else None, "max": float(r.max()) if r.size else None,
            "n_over": int(over.size), "panels_over": [ids[i] for i in over.tolist()]}


def aspect_failure(aspect: dict[str, Any], planar: bool, method: str | None = None) -> str | None:
    """The warning that fails a planar run with black rectangles over the limit, in the
    pattern or as cut in the kit (``aspect["kit"]``, after the joint gap), else None
    (``method``: the remesher used, which the advice then does not suggest again)."""
    kit = aspect.get("kit") or {}
    if not planar or not (aspect.get("n_over") or kit.get("n_over")):
        return None
    advice = ("Try a finer --edge-length, "
              + ("" if method == "principal" else "the principal remesher (--remesher principal), ")
              + "or raise --max-aspect")
    parts = []
    if aspect.get("n_over"):
        shown = _shown(aspect["panels_over"])
        parts.append(f"{aspect['n_over']} black rectangle(s) are longer than "
                     f"{aspect['max_allowed']:g} x their width (up to {aspect['max']:.3g}): "
                     f"slivers are not panels a fabricator wants; black panel ids {shown}")
    if kit.get("n_over"):
        shown = _shown(kit["panels_over"])
        parts.append(f"{kit['n_over']} black plate(s) as cut (after the joint gap, manifest.json "
                     f"width / height) are longer than {aspect['max_allowed']:g} x their width "
                     f"(up to {kit['max']:.3g}): panel ids {shown}")
    return "; ".join(parts) + ". " + advice


def _shown(ids: list[int], most: int = 20) -> str:
    """The first ``most`` panel ids, comma-separated, with ", ..." when there are more."""
    return ", ".join(str(i) for i in ids[:most]) + (", ..." if len(ids) > most else "")
