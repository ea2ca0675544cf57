"""Thicken a checkerboard pattern into closed solid panels (checked with manifold3d).

Every black rectangle and every white face becomes one closed solid:

* **bottom** = the pattern polygon inset by ``gap / 2`` in its own plane (a mitred offset of
  every edge), so neighbouring panels never touch and each is fabricable alone;
* **top** = bottom moved by ``thickness`` along the extrusion direction;
* **side walls** = one quad (two triangles) per polygon edge.

Extrusion directions (``extrusion="auto"``):

* every black face (a parallelogram, always planar) and every white face with at least four
  corners within ``planar_tol x`` its mean edge length of their best-fit plane is flattened
  onto its plane and extruded along the plane normal (oriented by the given vertex normals):
  a true prism, i.e. a flat plate of constant thickness with planar faces;
* the other white faces are *fitted*: each wall is parallel to the wall of the black panel
  across it (free boundary walls follow the vertex normals), each corner moves along the
  intersection of its two walls and rises by ``thickness`` along its vertex normal.  The joint
  between a black and a fitted white panel therefore keeps its width ``gap`` through the
  whole thickness, however curved the surface.

With ``extrusion="vertex"`` every panel uses the vertex normals, so with ``gap=0`` neighbouring
panels share their walls exactly (for boolean union use).

Caps are triangulated identically on both sides: black faces and triangles by a fan from
their first corner, other quads along their shorter diagonal, larger polygons by a fan from
their centroid (ear clipping where a fan would fold over).
"""

from __future__ import annotations

import functools
import logging
import warnings
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import ExportError, InvertedPanelError
from checker_cad.fabrication.panel_geometry import (
    brep_faces_batch,
    _corner_gap,
    _ear_panel,
    _group_build,
    _needed_gap,
    _outward_faces,
    faces_volumes,
    _unit,
)

__all__ = ["Panel", "thicken_pattern", "default_gap", "DEFAULT_GAP_FRACTION", "MAX_AUTO_GAP_FRACTION"]

log = logging.getLogger("checker_cad.fabrication.panels")

#: default joint gap as a fraction of the pattern's mean edge length
DEFAULT_GAP_FRACTION = 0.002
#: the default gap is raised for tilted panels up to this fraction of the mean edge length
MAX_AUTO_GAP_FRACTION = 0.05


@dataclass(frozen=True)
class Panel:
    """One closed solid panel.

    Attributes
    ----------
    id : int
        Black panels are ``0 .. n_black - 1`` (in pattern order), white ones follow.
    kind : {"black", "white"}
    area : float
        Area of the pattern (mid-surface) polygon, before the joint gap.
    thickness : float
    volume : float
        Volume of the closed manifold3d solid.
    V : (k, 3) float64
        Panel vertices: ``k0`` bottom corners, ``k0`` top corners, then cap centroids (if any).
    F : (t, 3) int64
        Outward oriented triangles.
    faces : tuple of (s,) int64
        Outward oriented B-rep faces: planar polygons for prism panels (bottom, top, sides),
        the triangles otherwise.  Used for the STEP solid.
    planar : bool
        True for prism panels (every face in ``faces`` is planar).
    control_face : int
        Control face of a black panel, -1 for white ones.
    control_vertex : int
        Control vertex of a white panel, -1 for black ones.
    pattern_face : (k0,) int64
        Pattern vertex ids of the polygon this panel was made from.
    gap : float
        The joint gap this panel got: the kit's, or less on a sliver narrower than twice it.
    """

    id: int
    kind: Literal["black", "white"]
    area: float
    thickness: float
    volume: float
    V: NDArray[np.float64]
    F: NDArray[np.int64]
    faces: tuple[NDArray[np.int64], ...]
    planar: bool
    control_face: int
    control_vertex: int
    pattern_face: NDArray[np.int64]
    gap: float = 0.0

    def to_dict(self, flat_cut: bool | None = None, bevelled: bool = False) -> dict[str, Any]:
        """Manifest entry of this panel (``corners``: its pattern vertex ids; ``centroid``: the
        mean of its bottom and top corners).

        ``planar`` is ``flat_cut``: the cut outline (the bottom face) is flat, so the panel is
        cut from flat sheet (every prism, every triangle; default: ``self.planar``);
        ``prism`` is ``self.planar`` (square walls, planar B-rep); ``bevelled``: a flat cut
        outline whose walls are fitted to the neighbours' walls; ``cut_area``: the area of the
        bottom face (the cut outline; ``area`` is the pattern face's, before the gap)."""
        return {
            "id": self.id,
            "kind": self.kind,
            "area": self.area,
            "thickness": self.thickness,
            "volume": self.volume,
            "planar": bool(self.planar if flat_cut is None else flat_cut),
            "prism": bool(self.planar),
            "cut_area": _ring_area(self.V[: len(self.pattern_face)]),
            "bevelled": bool(bevelled),
            "control_face": self.control_face,
            "control_vertex": self.control_vertex,
            "n_corners": int(len(self.pattern_face)),
            "corners": [int(v) for v in self.pattern_face],
            "centroid": [float(x) for x in self.V[: 2 * len(self.pattern_face)].mean(axis=0)],
        }


def _ring_area(B: NDArray[np.float64]) -> float:
    """Area of a (k, 3) ring (the bottom face: the cut outline of a flat panel, inset by the
    joint gap from the pattern face whose area is ``area``)."""
    B = np.asarray(B, dtype=np.float64)
    c = B.mean(axis=0)
    return float(0.5 * np.linalg.norm(np.cross(B - c, np.roll(B, -1, axis=0) - c).sum(axis=0)))


def default_gap(pattern: Any) -> float:
    """The default joint gap: ``DEFAULT_GAP_FRACTION x`` the mean edge length of the pattern."""
    P = np.asarray(pattern.vertices, dtype=np.float64)
    B = np.asarray(pattern.black, dtype=np.int64)
    if len(B) == 0:
        return 0.0
    e = np.linalg.norm(P[np.roll(B, -1, axis=1)] - P[B], axis=-1)
    return DEFAULT_GAP_FRACTION * float(e.mean())
def _manifold_volume(V: NDArray[np.float64], F: NDArray[np.int64], panel_id: int,
                     keep_inverted: bool = False) -> float:
    import manifold3d

    centre = V.mean(axis=0)
    mesh = manifold3d.Mesh64(
        np.ascontiguousarray(V - centre, dtype=np.float64), np.ascontiguousarray(F, dtype=np.uint64)
    )
    solid = manifold3d.Manifold(mesh)
    status = solid.status()
    if status != manifold3d.Error.NoError:
        raise ExportError(f"panel {panel_id} is not a closed manifold solid (manifold3d: {status.name})")
    volume = float(solid.volume())
    if not volume > 0.0 and not keep_inverted:
        raise InvertedPanelError(
            f"panel {panel_id} has volume {volume:.3g} <= 0: its pattern face folds over "
            "(a flipped control quad), its normals point the wrong way, or the thickness is too "
            "large for it", panel_id=panel_id, volume=volume)
    return volume


def thicken_pattern(
    pattern: Any,
    normals: NDArray[np.float64],
    thickness: float,
    *,
    gap: float | None = None,
    extrusion: Literal["auto", "vertex"] = "auto",
    align: Literal["bottom", "center", "top"] = "bottom",
    planar_tol: float = 1e-6,
    progress: Any = None,
    keep_inverted: bool = False,
) -> list[Panel]:
    """Turn every black and white face of a pattern into a closed solid panel.

    Parameters
    ----------
    pattern : checker_cad.mesh.Pattern
        ``vertices (p, 3)``, ``black (m, 4)``, ``white`` (list of ``(s,)``), ``control_face
        (m,)``, ``white_vertex (w,)``.
    normals : (p, 3) float64
        Surface normal at every pattern vertex (normalised here), consistently oriented; panels
        grow along them from the pattern surface (``align="bottom"``).
    thickness : float
        Panel thickness (> 0, model units).
    gap : float, optional
        Joint width between neighbouring panels, >= 0: each polygon's edges are offset inwards
        by ``gap / 2`` in its plane (by a quarter of its shortest edge on slivers narrower
        than ``2 x gap``, with a warning).  Default :func:`default_gap` (0.2 % of the mean pattern edge).
        ``gap=0`` makes panels touch (for union use; a merged STL is then not watertight).
    extrusion : {"auto", "vertex"}
        See the module docstring.
    align : {"bottom", "center", "top"}
        Where the pattern surface lies in the panel's thickness.
    planar_tol : float
        A white face is treated as planar when its corners are within ``planar_tol x`` its mean
        edge length of their best-fit plane.
    progress : callable, optional
        Called as ``progress(n_done, n_total)`` while the solids are checked.
    keep_inverted : bool
        Return a panel of non-positive volume (with that volume) instead of raising, for the
        caller to leave out and name (:func:`~checker_cad.fabrication.joints.make_panels`).

    Returns
    -------
    list of Panel
        Black panels first (pattern order), then white panels.

    Raises
    ------
    ExportError
        A panel that is not a closed manifold (``Manifold.status() != NoError``), has
        non-positive volume (inverted normals), or is narrower than the joint gap.
    ValueError
        Bad shapes or values of ``normals``, ``thickness`` or ``gap``.
    """
    P = np.asarray(pattern.vertices, dtype=np.float64)
    N = np.asarray(normals, dtype=np.float64)
    auto_gap = gap is None
    gap = default_gap(pattern) if gap is None else gap
    _check_arguments(P, N, thickness, gap, extrusion, align)
    th = _Thickener(pattern, P, _unit(N), dict(thickness=float(thickness), extrusion=extrusion,
                                               planar_tol=planar_tol, align=align))
    built, gap = _settle_gap(th, pattern, float(gap), auto_gap, float(thickness), extrusion)
    if th.n_reduced:
        warnings.warn(
            f"{th.n_reduced} panel(s) are too narrow or badly shaped for the joint gap "
            f"{gap:.4g}: their joints were reduced (slivers in the pattern)",
            stacklevel=2,
        )
    panels = th.panels(built, float(thickness), progress, keep_inverted)
    log.info("thickened %d panels (%d black), thickness %.4g, gap %.4g", len(panels),
             len(th.black), thickness, gap)
    return panels


def _settle_gap(th: Any, pattern: Any, gap: float, auto_gap: bool, thickness: float,
                extrusion: str) -> tuple[dict[int, tuple], float]:
    """Build every polygon at joint gap ``gap``, raising the gap once when tilted panels need more.

    Over the thickness, tilted neighbours approach each other by up to the needed gap; when
    it exceeds ``gap`` an automatic gap (``auto_gap``) is raised and the polygons rebuilt,
    while an explicit gap is kept with a warning (attributed to :func:`thicken_pattern`'s caller).

    Parameters
    ----------
    th : _Thickener
        The pattern's thickener.
    pattern : checker_cad.mesh.Pattern
        The pattern being thickened.
    gap : float
        Joint width to start from.
    auto_gap : bool
        True when the caller passed ``gap=None``.
    thickness : float
        Panel thickness.
    extrusion : str
        ``"auto"`` or ``"vertex"``.

    Returns
    -------
    built : dict of int to tuple
        ``th.build_all(gap)`` at the final gap.
    gap : float
        The final joint gap.
    """
    built = th.build_all(gap)
    need = max(_needed_gap(built, th.neighbour_E, thickness, extrusion), _corner_gap(built, gap))
    if need > gap:
        if auto_gap:
            gap = _raised_gap(pattern, need, gap)
            built = th.build_all(gap)
        else:
            warnings.warn(
                f"joint gap {gap:.4g} may be too small: over the thickness, tilted panels "
                f"approach their neighbours by up to {need:.4g}; pass a larger gap or gap=None",
                stacklevel=3,
            )
    return built, gap


def _check_arguments(P: NDArray[np.float64], N: NDArray[np.float64], thickness: float,
                     gap: float, extrusion: str, align: str) -> None:
    """:class:`ValueError` for bad normals ``N`` (one finite, non-zero per vertex of ``P``),
    thickness, gap, extrusion or alignment."""
    if N.shape != P.shape:
        raise ValueError(f"normals has shape {N.shape}, expected {P.shape} (one per pattern vertex)")
    if not np.all(np.isfinite(N)) or np.any(np.linalg.norm(N, axis=1) < 1e-12):
        raise ValueError("normals must be finite and non-zero at every pattern vertex")
    if not (np.isfinite(thickness) and thickness > 0):
        raise ValueError(f"thickness must be > 0, got {thickness!r}")
    if not (np.isfinite(gap) and gap >= 0):
        raise ValueError(f"gap must be >= 0, got {gap!r}")
    if extrusion not in ("auto", "vertex") or align not in ("bottom", "center", "top"):
        raise ValueError(f"unknown extrusion={extrusion!r} or align={align!r}")


def _raised_gap(pattern: Any, need: float, gap: float) -> float:
    """The automatic joint gap raised so that tilted panels never touch (capped at
    :data:`MAX_AUTO_GAP_FRACTION` of the mean pattern edge, with a warning)."""
    cap = MAX_AUTO_GAP_FRACTION / DEFAULT_GAP_FRACTION * default_gap(pattern)
    wanted = 1.1 * need
    if wanted > cap:
        warnings.warn(
            f"tilted panels would need a joint gap of {wanted:.4g}; capped at {cap:.4g} "
            f"({MAX_AUTO_GAP_FRACTION:.0%} of the mean pattern edge), so some panel "
            "corners may touch: use thinner panels, a finer or smoother control mesh, "
            "or extrusion='vertex'",
            stacklevel=4,
        )
    log.info("joint gap raised from %.4g to %.4g so tilted panels never touch", gap,
             min(wanted, cap))
    return min(wanted, cap)


class _Thickener:
    """The faces of a pattern grouped by kind and size, built into panel solids.

    ``P (p, 3)`` pattern vertices, ``N (p, 3)`` unit normals; ``common`` the
    :func:`_group_build` options but the gap.
    """

    def __init__(self, pattern: Any, P: NDArray[np.float64], N: NDArray[np.float64],
                 common: dict[str, Any]) -> None:
        self.P, self.N, self.common = P, N, common
        self.black = black = np.asarray(pattern.black, dtype=np.int64).reshape(-1, 4)
        white = [np.asarray(w, dtype=np.int64) for w in pattern.white]
        self.control_face = np.asarray(pattern.control_face, dtype=np.int64)
        self.white_vertex = np.asarray(getattr(pattern, "white_vertex",
                                               np.full(len(white), -1)), np.int64)
        self.groups: list[tuple[bool, NDArray[np.int64], NDArray[np.int64]]] = []
        if len(black):
            self.groups.append((True, np.arange(len(black)), black))
        sizes = np.array([len(w) for w in white], dtype=np.int64)
        for k in np.unique(sizes):
            sel = np.flatnonzero(sizes == k)
            self.groups.append((False, sel, np.stack([white[i] for i in sel])))
        # extrusion direction of every black face (its oriented plane normal) for each edge
        n_p = len(P)
        if len(black):
            Qb = P[black]
            nb = _unit(np.cross(Qb, np.roll(Qb, -1, axis=1)).sum(axis=1))
            nb *= np.where(np.einsum("gi,gi->g", nb, N[black].sum(axis=1)) < 0, -1.0, 1.0)[:, None]
            a, b = black, np.roll(black, -1, axis=1)
            keys = (np.minimum(a, b) * n_p + np.maximum(a, b)).ravel()
            order = np.argsort(keys)
            self.black_keys, self.black_E = keys[order], np.repeat(nb, 4, axis=0)[order]
        else:
            self.black_keys, self.black_E = np.zeros(0, np.int64), np.zeros((0, 3))
        self.n_reduced = 0

    def neighbour_E(self, polys: NDArray[np.int64]) -> NDArray[np.float64]:
        """Per edge of ``polys (g, k)``: the black neighbour's extrusion direction, or the mean
        normal of its ends on a free edge, ``(g, k, 3)``."""
        n_p, N = len(self.P), self.N
        a, b = polys, np.roll(polys, -1, axis=1)
        keys = np.minimum(a, b) * n_p + np.maximum(a, b)
        bk = self.black_keys
        pos = np.clip(np.searchsorted(bk, keys), 0, max(len(bk) - 1, 0))
        found = (bk[pos] == keys) if len(bk) else np.zeros(keys.shape, bool)
        free = _unit(N[a] + N[b])
        return np.where(found[..., None], self.black_E[pos] if len(bk) else free, free)

    def build_all(self, gap_used: float) -> dict[int, tuple]:
        """Every panel's solid at joint gap ``gap_used``, by panel id: ``(is_black, i, poly, V,
        tris, area, planar, flip, gap)``."""
        P, N = self.P, self.N
        built: dict[int, tuple] = {}
        self.n_reduced = 0
        for is_black, sel, polys in self.groups:
            edge_E = None if is_black else self.neighbour_E(polys)
            out = _group_build(P[polys], N[polys], polys, edge_E=edge_E, black=is_black,
                               gap=gap_used, **self.common)
            self.n_reduced += int(np.count_nonzero(out["reduced"]))
            k = polys.shape[1]
            for r, i in enumerate(sel.tolist()):
                pid = i if is_black else len(self.black) + i
                one, row = out, r
                if out["inverted"][r]:
                    self.n_reduced += 1
                    one, row = self._rebuild_inverted(pid, polys[r : r + 1], None if edge_E is None
                                                      else edge_E[r : r + 1], is_black, gap_used), 0
                Vb, tris = one["V"][row], one["tris"][row]
                if one["folded"][row]:
                    Vb, tris = _ear_panel(Vb, k, one["n_f"][row], bool(one["flip"][row]))
                built[pid] = (is_black, i, polys[r], Vb, tris, float(one["area"][row]),
                              bool(one["planar"][row]), bool(one["flip"][row]),
                              float(one["gap"][row]))
        return built

    def _rebuild_inverted(self, pid: int, poly1: NDArray[np.int64], e1: Any, is_black: bool,
                          gap_used: float) -> dict[str, Any]:
        """A badly shaped panel whose inset turns around: its joint halved until it does not
        (down to 0), instead of failing the whole kit."""
        P, N = self.P, self.N
        for local in [gap_used * 0.5**j for j in range(1, 8)] + [0.0]:
            one = _group_build(P[poly1], N[poly1], poly1, edge_E=e1, black=is_black,
                               **{**self.common, "gap": local})
            if not one["inverted"][0]:
                return one
        raise ExportError(
            f"panel {pid} ({'black' if is_black else 'white'}) is degenerate: "
            "its edges turn around even without a joint gap"
        )

    def panels(self, built: dict[int, tuple], thickness: float, progress: Any,
               keep_inverted: bool = False) -> list[Panel]:
        """The :class:`Panel` records of ``built``, volumes checked by manifold3d (a panel
        of non-positive volume raises, or is kept with that volume with ``keep_inverted``)."""
        panels: list[Panel] = []
        total = len(built)
        curved = brep_faces_batch([(pid, b[3], b[4], len(b[2])) for pid, b in built.items()
                                   if not b[6]])  # the non-planar panels' faces, batched
        order = sorted(built)
        volumes, brep = [], []
        for pid in order:
            is_black, i, poly, Vb, tris, area, planar, flip, local_gap = built[pid]
            volumes.append(_manifold_volume(Vb, tris, pid, keep_inverted))
            brep.append(_prism_faces(len(poly), flip) if planar else curved[pid])
        # every panel's B-rep volume in one batch (the outward check of each, below)
        got = faces_volumes([built[pid][3] for pid in order], brep)
        for done, pid in enumerate(order):
            is_black, i, poly, Vb, tris, area, planar, flip, local_gap = built[pid]
            volume = volumes[done]
            faces_t = _outward_faces(Vb, brep[done], tris, volume, got=got[done])
            panels.append(Panel(
                id=pid, kind="black" if is_black else "white", area=area, thickness=thickness,
                volume=volume, V=np.ascontiguousarray(Vb, dtype=np.float64),
                F=np.ascontiguousarray(tris, dtype=np.int64), faces=faces_t, planar=planar,
                control_face=int(self.control_face[i]) if is_black else -1,
                control_vertex=-1 if is_black else int(self.white_vertex[i]),
                pattern_face=np.asarray(poly, dtype=np.int64),
                gap=local_gap,  # the joint this panel got (less than ``gap`` on slivers)
            ))
            if progress is not None and (done % 64 == 0 or done == total - 1):
                progress(done + 1, total)
        return panels


@functools.lru_cache(maxsize=64)
def _prism_faces(k: int, flip: bool) -> tuple[NDArray[np.int64], ...]:
    """B-rep faces of a ``k``-corner flat plate (bottom ring ``0..k-1``, top ``k..2k-1``):
    the two caps and ``k`` quad walls, reversed with ``flip``. One read-only tuple per
    ``(k, flip)``, shared by every such plate."""
    ring = np.arange(k)
    nxt = np.roll(ring, -1)
    faces = [ring[::-1], k + ring] + [np.array([a, b, k + b, k + a]) for a, b in zip(ring, nxt)]
    if flip:
        faces = [f[::-1] for f in faces]
    out = tuple(np.array(f, dtype=np.int64) for f in faces)
    for f in out:
        f.setflags(write=False)
    return out
