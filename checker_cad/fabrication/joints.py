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
measures what that leaves between the panels.
"""

from __future__ import annotations

import logging
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import ExportError
from checker_cad.fabrication.degenerate import clean_faces

__all__ = ["mitre_panels", "make_panels", "joint_planes", "corner_mismatch", "OFFSET_LEVELS",
           "ALIGN_OF_OFFSET"]

log = logging.getLogger("checker_cad.fabrication.joints")

#: panel levels (bottom, top) in thicknesses above the pattern surface, per offset
OFFSET_LEVELS = {"outside": (0.0, 1.0), "inside": (-1.0, 0.0), "centred": (-0.5, 0.5)}
#: thicken_pattern's ``align`` of every offset (gap joints)
ALIGN_OF_OFFSET = {"outside": "bottom", "inside": "top", "centred": "center"}
#: walls meeting at a corner closer to parallel than this (|sin|) use the panel normal
_PARALLEL = 1e-3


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


def mitre_panels(
    pattern: Any,
    normals: NDArray[np.float64],
    thickness: float,
    *,
    offset: Literal["outside", "inside", "centred"] = "outside",
    planar_tol: float = 1e-6,
    progress: Any = None,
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
    from checker_cad.fabrication.panel_geometry import _outward_faces

    if not (np.isfinite(thickness) and thickness > 0):
        raise ValueError(f"thickness must be > 0, got {thickness!r}")
    if offset not in OFFSET_LEVELS:
        raise ValueError(f"offset must be one of {', '.join(OFFSET_LEVELS)}, got {offset!r}")
    P = np.asarray(pattern.vertices, dtype=np.float64)
    N = _unit(np.asarray(normals, dtype=np.float64))
    if N.shape != P.shape:
        raise ValueError(f"normals has shape {N.shape}, expected {P.shape}")
    planes, n_f, planar = joint_planes(pattern, N, planar_tol=planar_tol)
    faces = _faces(pattern)
    lo, hi = (thickness * x for x in OFFSET_LEVELS[offset])
    control_face = np.asarray(pattern.control_face, dtype=np.int64)
    white_vertex = np.asarray(getattr(pattern, "white_vertex", np.full(len(pattern.white), -1)))
    panels = []
    for pid, (is_black, i, ring) in enumerate(faces):
        V, flip = _corners(P, N, ring, n_f[pid], bool(planar[pid]), planes, lo, hi)
        F, brep = _topology(len(ring), bool(planar[pid]), flip)
        try:
            volume = _manifold_volume(V, F, pid)
        except ExportError as err:
            raise ExportError(f"mitred {err}; try a thinner panel") from err
        brep = _outward_faces(V, brep, F, volume)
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
             planes: dict, lo: float, hi: float) -> tuple[NDArray[np.float64], bool]:
    """Bottom and top corners ``(2 k, 3)`` of one panel on its joint planes, and whether its
    ring runs clockwise about ``n``."""
    k = len(ring)
    Q = P[ring]
    c = Q.mean(axis=0)
    nxt = np.roll(np.arange(k), -1)
    keys = [(min(a, b), max(a, b)) for a, b in zip(ring.tolist(), ring[nxt].tolist())]
    m = np.array([planes[key] for key in keys])  # (k, 3): wall of edge i -> i + 1
    m_prev = m[np.roll(np.arange(k), 1)]
    u = np.cross(m_prev, m)
    sin = np.linalg.norm(u, axis=1)
    axis = n[None] if planar else N[ring]
    # nearly parallel walls: the normal moved into the mean wall plane
    m_avg = _unit(m_prev + m)
    fallback = _unit(axis - np.einsum("ki,ki->k", axis, m_avg)[:, None] * m_avg)
    u = np.where((sin > _PARALLEL)[:, None], u / np.maximum(sin, 1e-300)[:, None], fallback)
    u *= np.where(np.einsum("ki,ki->k", u, axis) < 0, -1.0, 1.0)[:, None]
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
    """The panels without those OCP's STEP reader would read inside out
    (:func:`~checker_cad.fabrication.step.read_inside_out`), and one entry per panel left out."""
    from checker_cad.fabrication.step import read_inside_out

    bad = set(read_inside_out(panels))
    if not bad:
        return panels, []
    gone = [{"id": int(panels[i].id), "kind": panels[i].kind, "volume": float(panels[i].volume),
             "reason": "a thin twisted sliver that OCP's STEP reader turns inside out"}
            for i in sorted(bad)]
    log.warning("%d sliver panel(s) left out of the kit: OCP would read them inside out (ids %s)",
                len(gone), ", ".join(str(g["id"]) for g in gone[:12]))
    return [p for i, p in enumerate(panels) if i not in bad], gone


def make_panels(pattern: Any, normals: NDArray[np.float64], thickness: float, *,
                joint: Literal["gap", "mitre"] = "gap", offset: str | None = None,
                gap: float | None = None, extrusion: str = "auto", align: str = "bottom",
                clash_check: bool = True, progress: Any = None) -> tuple[list[Any], dict]:
    """The panels of a kit for a joint kind, checked for clashes.

    ``joint="gap"``: :func:`~checker_cad.fabrication.thicken_pattern` (``offset``, when given,
    sets its ``align``); ``joint="mitre"``: :func:`mitre_panels` (``gap`` must be None).  With
    ``clash_check`` every pair of neighbouring panels is checked
    (:func:`~checker_cad.fabrication.clash.drop_clashing`: a few clashing slivers are left
    out and named in ``info["clash"]["dropped"]``, more are an error).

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
    if joint == "mitre":
        panels = mitre_panels(cleanup.pattern, normals, thickness, offset=offset or "outside",
                              progress=progress)
    else:
        if offset is not None:
            align = ALIGN_OF_OFFSET[offset]
        panels = thicken_pattern(cleanup.pattern, normals, thickness, gap=gap,
                                 extrusion=extrusion, align=align, progress=progress)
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
        panels, info["clash"] = drop_clashing(panels)
        if info["clash"]["dropped"]:
            log.warning("%d panel(s) overlapping a neighbour left out of the kit (panel ids %s)",
                        len(info["clash"]["dropped"]),
                        ", ".join(str(d["id"]) for d in info["clash"]["dropped"][:12]))
    if joint == "mitre":
        info["corner_mismatch"] = corner_mismatch(panels)
    return panels, info
