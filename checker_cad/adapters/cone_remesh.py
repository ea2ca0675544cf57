"""The principal remesher on faces with umbilics: a cross field with cones, integrated seamlessly.

Issue 14's cone route. Where the direct route
(:func:`~checker_cad.adapters.principal_remesh.principal_quad_mesh`) finds umbilics, this one

1. samples the face's UV domain (3D metric via the surface map) and OCP's exact principal
   frames, as the direct route does;
2. fits a smooth 4-RoSy cross field to the principal directions, weighted by the anisotropy
   ``|k1 - k2|`` (:func:`~checker_cad.mesh.seamless.cross_field`): near an umbilic, where
   any orthogonal pair is nearly conjugate, it is free to be smooth, and each -1/2 umbilic
   shows as two -1/4 singularities;
3. cuts the domain to a disk through the singularities and solves the seamless lattice
   coordinates with quarter-turn transitions, the singularities rounded to integer points
   (:func:`~checker_cad.mesh.seamless.seamless_parametrisation`);
4. extracts the cells (:func:`~checker_cad.mesh.cone_extract.extract_cone_lattice`): the
   singularities become valence-3/5 control vertices, the diagonals elsewhere follow the
   principal directions, and the boundary layer is that of the direct route (boundary
   vertices on the boundary curves).

OCP is imported lazily.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import CadInputError

__all__ = ["SAMPLES_PER_EDGE", "cone_quad_mesh"]

log = logging.getLogger("checker_cad.adapters.cone_remesh")

#: field samples per target edge length (the cones need a finer field than the direct route)
SAMPLES_PER_EDGE = 3.0
#: more singularities than this: not a face for the cone route
MAX_SINGULARITIES = 16
#: a re-cut boundary layer whose area is outside this range of the face area (issue 14's
#: coverage target; above 1, cells overlap) gives way to a whole-cell one: on a Gaussian bump
#: (3 x 1.8 m, edge 200 mm) the re-cut layers covered 88.9-111 % (corners cut off, or cells
#: folded over), the whole-cell ones 93-101.5 %
COVERAGE_BAND = (0.99, 1.01)
#: the seamless map's magnitude ranges (times the target; :data:`~checker_cad.mesh.seamless.MAGNITUDE_RANGE`),
#: each solved and extracted, the best layer over all kept. Measured with the chart at one
#: cell per L^2: on the loft through 3 splines (edge 200) the wide range's layer wins and keeps
#: the diagonals within 0.96 / 2.7 deg (median / p90, far from the umbilic and the layer; the
#: narrow one 2.6 / 3.8); on the 12 m demo facade (edge 350) the wide range's layer is not
#: manifold, the narrow one's is (diagonal ratios <= 2.1); on the sine bump (edge 200) the
#: wide one's best covers 97 %, the narrow one's 100 %. They are tried narrow first, and the
#: next one only when no layer so far is sound (:func:`_sound`): the loft's narrow map folds,
#: so the wide one is solved there; the facade and the sine bump stop at the narrow one (each
#: seamless solve is most of the route's time)
MAGNITUDE_RANGES = ((0.8, 1.25), (0.6, 1.6))


def cone_quad_mesh(face: Any, *, edge_length: float, umbilics: NDArray[np.float64] | None = None
                   ) -> tuple[Any, Any]:
    """A principal control mesh of a face with umbilics, with irregular vertices at its cones.

    Parameters
    ----------
    face : build123d / cadquery Face or OCP TopoDS_Face
    edge_length : float
        Target edge length (model units).
    umbilics : (k, 3) float64, optional
        The face's umbilics (reported; the cones come from the field itself).

    Returns
    -------
    mesh : QuadMesh
    info : PrincipalRemeshInfo
        ``route`` ``"cones"``; ``irregular_vertices`` the interior vertices of valence other
        than 4; ``cones`` (in :meth:`to_dict`) the field's singularities with their indices.

    Raises
    ------
    CadInputError
        When the field cannot be cut, the map folds, or the lattice is too coarse.
    """
    from dataclasses import replace

    from checker_cad.adapters.build123d_surface import SurfaceEvaluator
    from checker_cad.adapters.principal_remesh import (
        MIN_QUADS,
        EdgeTooCoarseError,
        PrincipalRemeshInfo,
        _frames_at,
        _irregular,
        _precheck_directions,
        _quad_area,
        _triangulate_domain,
        relax_layer,
    )
    from checker_cad.adapters.projector import BrepProjector
    from checker_cad.adapters.uvgrid import _face_area
    from checker_cad.mesh import QuadMesh
    from checker_cad.mesh.cone_extract import extract_cone_lattice

    L = float(edge_length)
    ev = SurfaceEvaluator(face)
    _precheck_directions(ev)
    dom = _triangulate_domain(ev, L / SAMPLES_PER_EDGE)
    fr = _frames_at(ev, dom.uv)
    proj = BrepProjector(ev.face)
    area = _face_area(ev.face)
    best = None
    # the magnitude ranges in turn until one gives a sound layer (:func:`_sound`) from a map
    # that does not fold; the best layer over those tried (its score). A map that folds is
    # still a candidate: on two Gaussian bumps (16 cones) both ranges fold on one field
    # triangle, and the narrow one's layer is the better (diagonal ratio 3.82 against 4.84)
    for rng in MAGNITUDE_RANGES:
        smap, top, cones = _seamless(fr, dom.T, L, rng)
        ex = extract_cone_lattice(smap, dom.T, top, dom.uv * dom.scale, corners=dom.corners)
        found = _best_layer(ev, proj, dom, ex, area)
        if found is not None and (best is None or found[0] < best[0]):
            best = (*found, cones, ex.n_lost_walks)
        if best is not None and not smap.folds and _sound(best[0]):
            break
    if best is None:
        raise EdgeTooCoarseError(f"edge length {L:g} gives fewer than {MIN_QUADS} quads on this face "
                                 "with cones", float("nan"))
    _, lat, V, cones, n_lost = best
    if cones["folds"]:
        log.warning("the seamless map folds on %d field triangles", cones["folds"])
    bdist = 0.0
    if lat.on_boundary.any() and proj.curves:
        V = relax_layer(V, lat.F, proj)
        bdist = float(proj.project_to_boundary(V[lat.on_boundary]).distance.max())
    F = lat.F[:, ::-1].copy() if ev.reversed else lat.F
    mesh = QuadMesh(V, F)
    um = np.zeros((0, 3)) if umbilics is None else np.asarray(umbilics, float).reshape(-1, 3)
    info = PrincipalRemeshInfo(
        edge_length=L, n_samples=len(dom.uv), n_triangles=len(dom.T),
        n_boundary_vertices=int(lat.on_boundary.sum()), n_dropped_cells=lat.n_dropped,
        face_area=area, mesh_area=_quad_area(mesh.V, mesh.F),
        boundary_max_distance=bdist, umbilics=um, irregular_vertices=_irregular(mesh))
    info = replace(info, route="cones", seams={"cones": cones, "n_lost_walks": n_lost})
    log.info("cone route: %d cone(s) %s, %d quads", len(cones["points"]), cones["index"], len(F))
    return mesh, info


def _best_layer(ev: Any, proj: Any, dom: Any, ex: Any, area: float) -> tuple[tuple, Any, NDArray] | None:
    """``(score, lattice, 3D vertices)`` of the best boundary layer of an extraction (smaller
    score is better), or None when every one has fewer than ``MIN_QUADS`` quads.

    The re-cut layers first, a whole-cell one only where it covers the face within
    :data:`COVERAGE_BAND` and no re-cut layer does; a layer with a flipped or bow-tie cell
    (the mesh check rejects the route for one), or not manifold, ranks last."""
    from checker_cad.adapters.principal_remesh import MIN_QUADS, _quad_area
    from checker_cad.mesh.cone_extract import _manifold
    from checker_cad.mesh.geometry import quad_flips

    best = None
    for whole, lat in [(False, c) for c in ex.candidates] + [(True, c) for c in ex.whole_cells]:
        if len(lat.F) < MIN_QUADS:
            continue
        V = _lift(ev, proj, dom, lat)
        off = not COVERAGE_BAND[0] <= _quad_area(V, lat.F) / area <= COVERAGE_BAND[1]
        if whole and off:  # no better than a re-cut layer (nor than the fallbacks when there is none)
            continue
        bad = sum(quad_flips(V, lat.F, proj(V[lat.F].mean(axis=1))[1])) > 0 or not _manifold(lat.F, len(lat.st))
        score = (bad, off, whole, _loose_boundary(lat), *_surface_score(V, lat.F))
        if best is None or score < best[0]:
            best = (score, lat, V)
    return best


def _sound(score: tuple) -> bool:
    """Whether a :func:`_best_layer` score is a layer the route takes without trying another
    magnitude range: no flipped, bow-tie or non-manifold cell, coverage within
    :data:`COVERAGE_BAND`, no vertex of the mesh boundary off the face's boundary, and no cell
    with nearly parallel diagonals."""
    bad, off, _whole, loose, n_parallel = score[:5]
    return not bad and not off and loose == 0 and n_parallel == 0


def _lift(ev: Any, proj: Any, dom: Any, lat: Any) -> NDArray[np.float64]:
    """3D vertices ``(k, 3)`` of a lattice: on the surface at their UV, boundary ones on the
    boundary curves."""
    idx, wts = lat.weights(dom.T)
    uvq = np.einsum("kj,kjc->kc", wts, dom.uv[idx])
    V = ev.points(uvq[:, 0], uvq[:, 1])
    if lat.on_boundary.any() and proj.curves:
        V[lat.on_boundary] = proj.project_to_boundary(V[lat.on_boundary]).foot
    return V


def _loose_boundary(lat: Any) -> int:
    """Vertices on the mesh boundary that are not on the face's boundary (a notch or a hole)."""
    F = lat.F
    e = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    uniq, cnt = np.unique(e, axis=0, return_counts=True)
    rim = np.unique(uniq[cnt == 1])
    return int(np.count_nonzero(~lat.on_boundary[rim]))


def _surface_score(V: NDArray[np.float64], F: NDArray[np.int64]) -> tuple[int, float, float]:
    """``(cells with |cos| of the diagonals above 0.8, max |cos|, -smallest corner angle)`` of a
    quad mesh in 3D (smaller is better): a cell with nearly parallel diagonals stalls the planar
    optimiser."""
    Q = V[F]
    d1, d2 = Q[:, 2] - Q[:, 0], Q[:, 3] - Q[:, 1]
    cos = np.abs(np.einsum("mc,mc->m", d1, d2)) / np.maximum(np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1), 1e-300)
    a, b = np.roll(Q, -1, axis=1) - Q, np.roll(Q, 1, axis=1) - Q
    ca = np.einsum("mkc,mkc->mk", a, b) / np.maximum(np.linalg.norm(a, axis=2) * np.linalg.norm(b, axis=2), 1e-300)
    return (int(np.count_nonzero(cos > 0.8)), float(np.round(cos.max(), 3)),
            -float(np.degrees(np.arccos(np.clip(ca, -1, 1))).min()))


def _seamless(fr: dict[str, NDArray], T: NDArray[np.int64], L: float, magnitude_range: tuple[float, float]
              ) -> tuple[Any, Any, dict[str, Any]]:
    """The cross field, its cones and the seamless map of the sampled face (gradient
    magnitudes within ``magnitude_range`` of the target).

    Raises
    ------
    CadInputError
    """
    from checker_cad.mesh import seamless as sm

    X = fr["X"]
    top = sm.topology(T, len(X))
    gap = np.abs(fr["k_max"] - fr["k_min"])
    undefined = np.linalg.norm(fr["d_max"], axis=1) < 0.5
    field = sm.cross_field(X, T, top, fr["Su"], np.where(undefined[:, None], 0.0, fr["d_max"]), gap)
    index = sm.field_singularities(T, top, field)
    sing = np.flatnonzero(index)
    if len(sing) == 0:
        raise CadInputError("the cross field of this face has no singularity: use the direct route")
    if len(sing) > MAX_SINGULARITIES:
        raise CadInputError(f"the cross field has {len(sing)} singularities (more than "
                            f"{MAX_SINGULARITIES}): the face is too wavy for the cone route at this "
                            "edge length")
    try:
        cuts = sm.cut_to_disk(X, T, top, field, sing)
        smap = sm.seamless_parametrisation(X, T, top, field, cuts, index, L, magnitude_range=magnitude_range)
    except ValueError as err:
        raise CadInputError(f"the cone route could not integrate the cross field: {err}") from err
    if smap.folds:
        log.debug("the seamless map (magnitudes %s) folds on %d of %d field triangles", magnitude_range,
                  smap.folds, len(T))
    cones = {"points": X[smap.singular].tolist(), "index": (smap.index / 4.0).tolist(),
             "folds": smap.folds}
    return smap, top, cones
