"""Mitre joints: panels whose side faces lie on the bisector planes of their neighbours.

For every pattern edge ``e`` shared by panels ``A`` and ``B`` the **joint plane** contains the
edge and the bisector ``d = unit(n_A + n_B)`` of the two panels' normals next to it (its normal
``m_e = unit(t_e x d)``); a boundary edge's plane stands square on its panel (``d = n_A``).
``A`` and ``B`` both put their side face on that plane, one on each side, so they meet on it
with neither a gap nor an overlap.  Each panel corner lies on the line where its two joint
planes meet (through the pattern vertex):

* a **planar** panel (every black one, and white faces whose corners are within
  ``planar_tol`` of a plane) is cut by two planes parallel to its own plane, at the levels of
  ``offset``: a flat plate whose caps are planar and whose walls are planar quads on the joint
  planes;
* any other white panel takes its corners along those lines up to the levels measured along
  the vertex normals (caps triangulated, walls still planar on the joint planes).

``offset``: ``outside`` (the pattern is the panels' inner face, they grow along the normals),
``inside`` (it is their outer face) or ``centred``.

Where four joint planes meet at a pattern vertex their corner lines differ slightly on a
curved pattern (no common node axis), so edge neighbours touch on a plane but their faces'
corners there are apart by up to :func:`corner_mismatch`; :mod:`checker_cad.fabrication.clash`
measures what that leaves between the panels.  Where it leaves overlaps (at irregular nodes:
five panels around a vertex, the folded boundary triangles of a B-spline facade), the
**pencil** axes (``axes="pencil"``, :func:`pencil_axes`) give every vertex one node axis, all
axes through one point (or parallel): the joint plane of an edge is the plane through the edge
and that point, which holds both end axes, so every panel at a vertex has its corner on the
same line and neighbours meet on one plane with neither gap nor overlap, at any valence. The
walls then lean from the bisector by the angle between the axis and the surface normal
(``axis_angle`` in the manifest).
"""

from __future__ import annotations

import logging
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import ExportError
from checker_cad.fabrication.degenerate import clean_faces

__all__ = ["mitre_panels", "make_panels", "joint_planes", "corner_mismatch", "pencil_axes",
           "OFFSET_LEVELS", "ALIGN_OF_OFFSET"]

log = logging.getLogger("checker_cad.fabrication.joints")

#: panel levels (bottom, top) in thicknesses above the pattern surface, per offset
OFFSET_LEVELS = {"outside": (0.0, 1.0), "inside": (-1.0, 0.0), "centred": (-0.5, 0.5)}
#: thicken_pattern's ``align`` of every offset (gap joints)
ALIGN_OF_OFFSET = {"outside": "bottom", "inside": "top", "centred": "center"}
#: walls meeting at a corner closer to parallel than this (|sin|) use the panel normal
_PARALLEL = 1e-3
#: pencil axes further than this from a vertex normal (degrees) are refused
MAX_AXIS_ANGLE = 60.0


def _unit(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-300)


def _faces(pattern: Any) -> list[tuple[bool, int, NDArray[np.int64]]]:
    """``(is_black, index, ring)`` of every pattern face, blacks first (panel id order)."""
    black = np.asarray(pattern.black, dtype=np.int64).reshape(-1, 4)
    out = [(True, i, black[i]) for i in range(len(black))]
    out += [(False, i, np.asarray(w, dtype=np.int64)) for i, w in enumerate(pattern.white)]
    return out


def _face_normals(P: NDArray, N: NDArray, rings: list[NDArray[np.int64]], planar_tol: float
                  ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Oriented unit Newell normal ``(f, 3)`` and planarity ``(f,)`` of every face."""
    n_f = np.zeros((len(rings), 3))
    planar = np.zeros(len(rings), dtype=bool)
    sizes = np.array([len(r) for r in rings])
    for k in np.unique(sizes):
        sel = np.flatnonzero(sizes == k)
        R = np.stack([rings[i] for i in sel])
        Q = P[R]
        c = Q.mean(axis=1, keepdims=True)
        n = _unit(np.cross(Q - c, np.roll(Q, -1, axis=1) - c).sum(axis=1))
        n *= np.where(np.einsum("gi,gi->g", n, N[R].sum(axis=1)) < 0, -1.0, 1.0)[:, None]
        dist = np.abs(np.einsum("gki,gi->gk", Q - c, n)).max(axis=1)
        scale = np.linalg.norm(np.roll(Q, -1, axis=1) - Q, axis=-1).mean(axis=1)
        n_f[sel], planar[sel] = n, (dist <= planar_tol * scale) & (k >= 3)
    return n_f, planar


def joint_planes(pattern: Any, normals: NDArray[np.float64], *, planar_tol: float = 1e-6
                 ) -> tuple[dict[tuple[int, int], NDArray[np.float64]], NDArray, NDArray]:
    """The joint plane normal of every pattern edge.

    Returns
    -------
    planes : dict of (a, b) -> (3,) float64
        Unit normal ``m_e`` of the plane through edge ``a < b`` (it contains both vertices).
    n_f : (f, 3) float64
        Oriented panel normals (blacks first, then whites).
    planar : (f,) bool
    """
    P = np.asarray(pattern.vertices, dtype=np.float64)
    N = _unit(np.asarray(normals, dtype=np.float64))
    faces = _faces(pattern)
    rings = [r for _, _, r in faces]
    n_f, planar = _face_normals(P, N, rings, planar_tol)
    side: dict[tuple[int, int], list[NDArray[np.float64]]] = {}
    for j, ring in enumerate(rings):
        for a, b in zip(ring.tolist(), np.roll(ring, -1).tolist()):
            n_edge = n_f[j] if planar[j] else _unit(N[a] + N[b])
            side.setdefault((min(a, b), max(a, b)), []).append(n_edge)
    planes = {}
    for (a, b), ns in side.items():
        d = _unit(np.sum(ns, axis=0))
        planes[(a, b)] = _unit(np.cross(_unit(P[b] - P[a]), d))
    return planes, n_f, planar


def pencil_axes(points: NDArray[np.float64], normals: NDArray[np.float64], thickness: float
                ) -> tuple[NDArray[np.float64], dict[str, Any]]:
    """Node axes ``(p, 3)`` through one point: the point nearest to every vertex normal line
    (least squares), or parallel axes along the mean normal, whichever leans less from the
    normals.

    Any two axes of a pencil are coplanar, so the plane through a pattern edge and the pencil's
    point holds both end axes: panels whose corners lie on the axes meet on those planes
    exactly, whatever the pattern's twist or valence.

    Parameters
    ----------
    points, normals : (p, 3) float64
        Pattern vertices and their unit normals.
    thickness : float
        The pencil's point must lie at least ``20 x thickness`` from every vertex.

    Returns
    -------
    axes : (p, 3) float64
        Unit axes, each oriented along its vertex normal.
    info : dict
        ``pencil`` (``"point"`` or ``"parallel"``), ``centre`` (or None) and ``axis_angle``
        (largest angle to a vertex normal, degrees).

    Raises
    ------
    ExportError
        When every candidate leans more than :data:`MAX_AXIS_ANGLE` from some normal.
    """
    P = np.asarray(points, dtype=np.float64)
    N = _unit(np.asarray(normals, dtype=np.float64))
    mean = _unit(N.sum(axis=0))
    candidates = [("parallel", None, np.broadcast_to(mean, P.shape))]
    proj = np.eye(3)[None] - N[:, :, None] * N[:, None, :]  # (p, 3, 3)
    A, b = proj.sum(axis=0), np.einsum("pij,pj->i", proj, P)
    w = np.linalg.eigvalsh(A)
    if w[0] > 1e-6 * w[-1]:
        centre = np.linalg.solve(A, b)
        far = np.linalg.norm(P - centre, axis=1).min() >= 20.0 * thickness
        if far and np.isfinite(centre).all():
            candidates.append(("point", centre, _unit(P - centre)))
    best = None
    for kind, centre, ax in candidates:
        ax = ax * np.where(np.einsum("pi,pi->p", ax, N) < 0, -1.0, 1.0)[:, None]
        angle = float(np.degrees(np.arccos(np.clip(np.einsum("pi,pi->p", ax, N), -1, 1))).max())
        if best is None or angle < best[1]["axis_angle"]:
            best = (np.ascontiguousarray(ax), {"pencil": kind, "axis_angle": angle,
                    "centre": None if centre is None else [float(x) for x in centre]})
    if not (np.isfinite(best[0]).all() and np.isfinite(best[1]["axis_angle"])):
        raise ExportError("mitred joints: the pencil of node axes is not finite (NaN or "
                          "infinite normals?); use --joint gap")
    if best[1]["axis_angle"] > MAX_AXIS_ANGLE:
        raise ExportError(
            f"mitred joints: no pencil of node axes fits this pattern (the best leans "
            f"{best[1]['axis_angle']:.0f} degrees from a vertex normal, limit "
            f"{MAX_AXIS_ANGLE:.0f}); use --joint gap")
    return best


def mitre_panels(
    pattern: Any,
    normals: NDArray[np.float64],
    thickness: float,
    *,
    offset: Literal["outside", "inside", "centred"] = "outside",
    planar_tol: float = 1e-6,
    axes: Literal["bisector", "pencil"] = "bisector",
    progress: Any = None,
    info: dict[str, Any] | None = None,
) -> list[Any]:
    """Thicken every pattern face into a panel with mitred side faces.

    Parameters
    ----------
    pattern : checker_cad.mesh.Pattern
    normals : (p, 3) float64
        Consistently oriented normals at the pattern vertices.
    thickness : float
        Panel thickness (> 0, model units).
    offset : {"outside", "inside", "centred"}
        Where the pattern surface lies in the panels' thickness.
    planar_tol : float
        White faces within ``planar_tol x`` their mean edge of a plane are flat plates.
    axes : {"bisector", "pencil"}
        The corner lines: where the bisector joint planes of the edges meet, or the node axes
        of :func:`pencil_axes` (joint planes through the pencil's point; exact at any node).
    info : dict, optional
        Filled with the pencil's description (``axes="pencil"``).

    Returns
    -------
    list of Panel
        Ids as :func:`~checker_cad.fabrication.thicken_pattern` (blacks first), ``gap = 0``.

    Raises
    ------
    ExportError
        A panel that is not a closed solid of positive volume (too thick for its shape).
    ValueError
        Bad thickness, offset or normals.
    """
    from checker_cad.fabrication.panels import Panel, _manifold_volume
    from checker_cad.fabrication.panel_geometry import _outward_faces, faces_volumes

    if not (np.isfinite(thickness) and thickness > 0):
        raise ValueError(f"thickness must be > 0, got {thickness!r}")
    if offset not in OFFSET_LEVELS:
        raise ValueError(f"offset must be one of {', '.join(OFFSET_LEVELS)}, got {offset!r}")
    P = np.asarray(pattern.vertices, dtype=np.float64)
    N = _unit(np.asarray(normals, dtype=np.float64))
    if N.shape != P.shape:
        raise ValueError(f"normals has shape {N.shape}, expected {P.shape}")
    if axes not in ("bisector", "pencil"):
        raise ValueError(f"axes must be 'bisector' or 'pencil', got {axes!r}")
    planes, n_f, planar = joint_planes(pattern, N, planar_tol=planar_tol)
    node_axes = None
    if axes == "pencil":
        node_axes, pencil = pencil_axes(P, N, thickness)
        if info is not None:
            info.update(pencil)
    faces = _faces(pattern)
    lo, hi = (thickness * x for x in OFFSET_LEVELS[offset])
    control_face = np.asarray(pattern.control_face, dtype=np.int64)
    white_vertex = np.asarray(getattr(pattern, "white_vertex", np.full(len(pattern.white), -1)))
    built = []
    for pid, (is_black, i, ring) in enumerate(faces):
        V, flip = _corners(P, N, ring, n_f[pid], bool(planar[pid]), planes, lo, hi, node_axes)
        F, brep = _topology(len(ring), bool(planar[pid]), flip)
        try:
            volume = _manifold_volume(V, F, pid)
        except ExportError as err:
            raise ExportError(f"mitred {err}; try a thinner panel") from err
        built.append((V, F, brep, volume))
    got = faces_volumes([b[0] for b in built], [b[2] for b in built])  # one batch
    panels = []
    for pid, ((is_black, i, ring), (V, F, brep, volume)) in enumerate(zip(faces, built)):
        brep = _outward_faces(V, brep, F, volume, got=got[pid])
        Q = P[ring]
        c = Q.mean(axis=0)
        area = 0.5 * float(np.linalg.norm(np.cross(Q - c, np.roll(Q, -1, axis=0) - c), axis=1).sum())
        panels.append(Panel(
            id=pid, kind="black" if is_black else "white", area=area, thickness=float(thickness),
            volume=volume, V=V, F=F, faces=brep, planar=bool(planar[pid]),
            control_face=int(control_face[i]) if is_black else -1,
            control_vertex=-1 if is_black else int(white_vertex[i]),
            pattern_face=ring.copy(), gap=0.0))
        if progress is not None and (pid % 64 == 0 or pid == len(faces) - 1):
            progress(pid + 1, len(faces))
    log.info("mitred %d panels, thickness %.4g, offset %s", len(panels), thickness, offset)
    return panels


def _corners(P: NDArray, N: NDArray, ring: NDArray[np.int64], n: NDArray, planar: bool,
             planes: dict, lo: float, hi: float, node_axes: NDArray | None = None
             ) -> tuple[NDArray[np.float64], bool]:
    """Bottom and top corners ``(2 k, 3)`` of one panel on its joint planes (on
    ``node_axes[ring]`` when given), and whether its ring runs clockwise about ``n``."""
    k = len(ring)
    Q = P[ring]
    c = Q.mean(axis=0)
    nxt = np.roll(np.arange(k), -1)
    axis = n[None] if planar else N[ring]
    if node_axes is None:
        u = _corner_lines(ring, planes, axis)
    else:
        u = node_axes[ring]
    u = u * np.where(np.einsum("ki,ki->k", u, axis) < 0, -1.0, 1.0)[:, None]
    rise = np.einsum("ki,ki->k", u, axis)
    if planar:
        h0 = (Q - c) @ n  # the corners' heights above the panel plane (~0)
        bottom = Q + u * ((lo - h0) / rise)[:, None]
        top = Q + u * ((hi - h0) / rise)[:, None]
    else:
        bottom = Q + u * (lo / rise)[:, None]
        top = Q + u * (hi / rise)[:, None]
    newell = np.cross(Q - c, Q[nxt] - c).sum(axis=0)
    return np.ascontiguousarray(np.concatenate([bottom, top])), bool(newell @ n < 0)


def _corner_lines(ring: NDArray[np.int64], planes: dict, axis: NDArray) -> NDArray[np.float64]:
    """Directions ``(k, 3)`` of the lines where a panel's consecutive joint planes meet."""
    k = len(ring)
    nxt = np.roll(np.arange(k), -1)
    keys = [(min(a, b), max(a, b)) for a, b in zip(ring.tolist(), ring[nxt].tolist())]
    m = np.array([planes[key] for key in keys])  # (k, 3): wall of edge i -> i + 1
    m_prev = m[np.roll(np.arange(k), 1)]
    u = np.cross(m_prev, m)
    sin = np.linalg.norm(u, axis=1)
    # nearly parallel walls: the normal moved into the mean wall plane
    m_avg = _unit(m_prev + m)
    fallback = _unit(axis - np.einsum("ki,ki->k", axis, m_avg)[:, None] * m_avg)
    return np.where((sin > _PARALLEL)[:, None], u / np.maximum(sin, 1e-300)[:, None], fallback)


def _topology(k: int, planar: bool, flip: bool) -> tuple[NDArray[np.int64], tuple]:
    """Triangles ``(t, 3)`` and B-rep faces of a ``k``-corner panel (bottom ring ``0..k-1``,
    top ``k..2k-1``): caps fanned from corner 0, walls as quads split ``(a, b, k+b)``."""
    ring = np.arange(k)
    nxt = np.roll(ring, -1)
    j = np.arange(1, k - 1)
    bot = np.stack([np.zeros(k - 2, np.int64), j + 1, j], axis=1)
    top = np.stack([np.full(k - 2, k), k + j, k + j + 1], axis=1)
    side = np.concatenate([np.stack([ring, nxt, k + nxt], 1), np.stack([ring, k + nxt, k + ring], 1)])
    F = np.concatenate([bot, top, side]).astype(np.int64)
    walls = [np.array([a, b, k + b, k + a], dtype=np.int64) for a, b in zip(ring, nxt)]
    caps = [ring[::-1].copy(), k + ring] if planar else [*bot, *top]
    faces = [np.asarray(f, dtype=np.int64) for f in caps] + walls
    if flip:
        F = F[:, ::-1].copy()
        faces = [f[::-1].copy() for f in faces]
    return np.ascontiguousarray(F), tuple(faces)


def corner_mismatch(panels: list[Any]) -> float:
    """Largest distance between the corners that panels sharing a pattern vertex put on the
    same level there (bottom with bottom, top with top): 0 where the joint planes meet in one
    line; on a curved pattern the gap a mitred kit can leave at its nodes."""
    vid = np.concatenate([p.pattern_face for p in panels])
    bot = np.concatenate([p.V[: len(p.pattern_face)] for p in panels])
    top = np.concatenate([p.V[len(p.pattern_face): 2 * len(p.pattern_face)] for p in panels])
    order = np.argsort(vid, kind="stable")
    vid, bot, top = vid[order], bot[order], top[order]
    starts = np.flatnonzero(np.r_[True, vid[1:] != vid[:-1]])
    worst = 0.0
    for X in (bot, top):
        lo = np.minimum.reduceat(X, starts, axis=0)
        hi = np.maximum.reduceat(X, starts, axis=0)
        worst = max(worst, float(np.linalg.norm(hi - lo, axis=1).max()))
    return worst


def _renumbered(panels: list[Any], cleanup: Any) -> list[Any]:
    """The panels of a cleaned pattern with the input pattern's ids (black first, white
    after; dropped faces leave gaps in the numbering)."""
    import dataclasses

    n_black = len(cleanup.black_ids)
    return [dataclasses.replace(p, id=cleanup.panel_id(p.id < n_black, p.id if p.id < n_black
                                                       else p.id - n_black)) for p in panels]


def _without_inside_out(panels: list[Any]) -> tuple[list[Any], list[dict[str, Any]]]:
    """The panels without those OCP's STEP reader would read inside out: a face crossing
    itself (:func:`~checker_cad.fabrication.step.crossed_panels`) or a thin twisted sliver
    (:func:`~checker_cad.fabrication.step.read_inside_out`), and one entry per panel left out."""
    from checker_cad.fabrication.step import crossed_panels, read_inside_out

    inverted = {i for i, p in enumerate(panels) if not p.volume > 0.0}
    crossed = set(crossed_panels(panels)) - inverted
    rest = [i for i in range(len(panels)) if i not in crossed | inverted]
    twisted = {rest[k] for k in read_inside_out([panels[i] for i in rest])}
    bad = crossed | twisted | inverted
    if not bad:
        return panels, []

    def why(i: int) -> str:
        if i in inverted:
            return ("a solid of non-positive volume: its pattern face folds over, or its "
                    "normals point the wrong way")
        if i in crossed:
            return "a face crossing itself (bow-tie), which OCP's STEP reader splits and reads inside out"
        return "a thin twisted sliver that OCP's STEP reader turns inside out"

    gone = [{"id": int(panels[i].id), "kind": panels[i].kind, "volume": float(panels[i].volume),
             "reason": why(i)} for i in sorted(bad)]
    log.warning("%d panel(s) left out of the kit: OCP would read them inside out (ids %s)",
                len(gone), ", ".join(str(g["id"]) for g in gone[:12]))
    return [p for i, p in enumerate(panels) if i not in bad], gone


def make_panels(pattern: Any, normals: NDArray[np.float64], thickness: float, *,
                joint: Literal["gap", "mitre"] = "gap", offset: str | None = None,
                gap: float | None = None, extrusion: str = "auto", align: str = "bottom",
                clash_check: bool = True, progress: Any = None,
                drop_inverted: bool = False) -> tuple[list[Any], dict]:
    """The panels of a kit for a joint kind, checked for clashes.

    ``joint="gap"``: :func:`~checker_cad.fabrication.thicken_pattern` (``offset``, when given,
    sets its ``align``); ``joint="mitre"``: :func:`mitre_panels` (``gap`` must be None).  With
    ``clash_check`` every pair of neighbouring panels is checked
    (:func:`~checker_cad.fabrication.clash.drop_clashing`: a few clashing slivers are left
    out and named in ``info["clash"]["dropped"]``, more are an error). With ``drop_inverted``
    a panel of non-positive volume is left out and named in ``info["inside_out"]`` too,
    instead of failing the kit (the last resort of the pipeline's kit fallbacks).

    Returns
    -------
    panels : list of Panel
    info : dict
        ``joint``, ``offset`` and the clash report (``clash``), for the manifest.

    Raises
    ------
    ExportError
        Clashing panels (their ids), or a panel that cannot be made solid.
    ParameterError
        An unknown joint or offset, or a gap given with mitred joints.
    """
    from checker_cad.errors import ParameterError
    from checker_cad.fabrication.clash import drop_clashing
    from checker_cad.fabrication.panels import thicken_pattern

    if joint not in ("gap", "mitre"):
        raise ParameterError(f"joint must be 'gap' or 'mitre', got {joint!r}")
    if offset is not None and offset not in OFFSET_LEVELS:
        raise ParameterError(f"offset must be one of {', '.join(OFFSET_LEVELS)}, got {offset!r}")
    if joint == "mitre" and gap is not None:
        raise ParameterError("mitred panels meet without a joint gap: drop --gap")
    # degenerate faces (collinear / coincident corners, no or folded area) are cleaned first
    cleanup = clean_faces(pattern, normals)
    mitre_info: dict[str, Any] = {}
    if joint == "mitre":
        panels, mitre_info = _mitred(cleanup.pattern, normals, thickness, offset or "outside",
                                     clash_check, progress)
    else:
        if offset is not None:
            align = ALIGN_OF_OFFSET[offset]
        panels = thicken_pattern(cleanup.pattern, normals, thickness, gap=gap,
                                 extrusion=extrusion, align=align, progress=progress,
                                 keep_inverted=drop_inverted)
    if cleanup.changed:
        panels = _renumbered(panels, cleanup)
        # a dropped face is news (a warning), a straight corner removed is not
        (log.warning if cleanup.dropped else log.info)(
            "%d degenerate pattern face(s) left out of the kit (panel ids %s); %d simplified "
            "(collinear corners removed)", len(cleanup.dropped),
            ", ".join(str(d["id"]) for d in cleanup.dropped[:12]) or "none",
            len(cleanup.simplified))
    info: dict[str, Any] = {"joint": joint, "offset": offset or {
        "bottom": "outside", "top": "inside", "center": "centred"}.get(align, align),
        "degenerate": cleanup.to_json()}
    panels, info["inside_out"] = _without_inside_out(panels)
    if clash_check:
        info["clash"] = mitre_info.pop("clash", None)
        if info["clash"] is None and joint == "mitre":
            info["clash"] = _checked(panels, joint)
        elif info["clash"] is None:  # gap joints: a few clashing slivers are left out, named
            panels, info["clash"] = drop_clashing(panels)
            if info["clash"]["dropped"]:
                log.warning("%d panel(s) overlapping a neighbour left out of the kit (panel ids "
                            "%s)", len(info["clash"]["dropped"]),
                            ", ".join(str(d["id"]) for d in info["clash"]["dropped"][:12]))
    if joint == "mitre":
        info["corner_mismatch"] = corner_mismatch(panels)
        info.update(mitre_info)
    return panels, info


def _mitred(pattern: Any, normals: NDArray[np.float64], thickness: float, offset: str,
            clash_check: bool, progress: Any) -> tuple[list[Any], dict[str, Any]]:
    """Mitred panels on the bisector planes; when those clash (irregular nodes of a curved
    pattern), on the pencil axes (:func:`pencil_axes`), which meet exactly at every node."""
    from checker_cad.fabrication.clash import find_clashes

    panels = mitre_panels(pattern, normals, thickness, offset=offset, progress=progress)
    if not clash_check:
        return panels, {"mitre_axes": "bisector"}
    report = find_clashes(panels)
    if report.ok:
        return panels, {"mitre_axes": "bisector", "clash": report.to_json()}
    info: dict[str, Any] = {"mitre_axes": "pencil", "bisector_clashes": len(report.pairs)}
    log.info("mitred joints: %d pair(s) of corner neighbours overlap on the bisector planes "
             "(first %s); using one pencil of node axes", len(report.pairs),
             ", ".join(f"{a}-{b}" for a, b, _ in report.pairs[:5]))
    try:
        panels = mitre_panels(pattern, normals, thickness, offset=offset, axes="pencil",
                              info=info)
    except ExportError as err:
        shown = ", ".join(f"{a}-{b} ({v:.3g})" for a, b, v in report.pairs[:10])
        more = f" and {len(report.pairs) - 10} more" if len(report.pairs) > 10 else ""
        raise ExportError(
            f"mitred joints: on the bisector planes {len(report.pairs)} pair(s) of neighbouring "
            f"panels overlap: {shown}{more} (panel ids, overlap volume; the joint planes of "
            f"their nodes do not meet in one line), and the pencil of node axes does not fit "
            f"({err})") from err
    return panels, info


def _checked(panels: list[Any], joint: str) -> dict[str, Any]:
    """The clash report of ``panels`` (raising with the panel ids when a pair overlaps)."""
    from checker_cad.fabrication.clash import check_clashes

    try:
        return check_clashes(panels).to_json()
    except ExportError as err:
        if joint != "mitre":
            raise
        pairs = getattr(err, "clashes", [])
        shown = ", ".join(f"{a}-{b} ({v:.3g})" for a, b, v in pairs[:10])
        raise ExportError(
            f"mitred joints: {len(pairs)} pair(s) of neighbouring panels overlap even on one "
            f"pencil of node axes: {shown} (panel ids, overlap volume); use --joint gap, "
            "thinner panels or a smoother control mesh") from err
