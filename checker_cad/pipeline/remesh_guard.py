"""The sanity check of a remeshed control mesh before it is optimised (policy of stage 1).

A route of the principal remesher (cones, the split through the umbilics, the plain lattice)
can return a mesh that is not a mesh of the face: quads far off it, a coverage of several
times its area, folded or flipped quads. :func:`check_control_mesh` measures that (pure
numpy, on distances and normals given by the caller); :func:`guard_mesh` does it on a CAD
face with its projector. :mod:`checker_cad.pipeline.remeshing` rejects a route that fails and
takes the next one.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from checker_cad.mesh.geometry import mesh_area, quad_flips

__all__ = ["COVERAGE_BAND", "FOLD_COVERAGE_BAND", "MAX_DISTANCE_REL", "MeshCheck", "check_control_mesh", "guard_mesh"]

#: accepted range of mesh area / face area
COVERAGE_BAND = (0.9, 1.1)
#: ... for the cone and split routes, whose boundary layers can fold back over the face keeping
#: every cell's orientation (a cone mesh at 108.8 %, a Gaussian bump's at 126.7 %): a mesh
#: of chords on the face covers at most about 100 % of it (measured 99.0-100.1 % on the cone
#: route's sound meshes). The plain lattice keeps the wide band: on a closed cylinder it
#: overlaps its seam (104.1 %), a defect of its own
FOLD_COVERAGE_BAND = (0.9, 1.02)

#: accepted largest vertex distance to the face, as a fraction of its bbox diagonal
MAX_DISTANCE_REL = 0.02


@dataclass(frozen=True)
class MeshCheck:
    """Figures of :func:`check_control_mesh`; ``ok`` False names why in ``reason``."""

    ok: bool
    reason: str
    coverage: float
    max_distance: float
    max_distance_rel: float
    n_flipped: int
    n_folded: int
    n_nonmanifold_edges: int
    gross: bool = False  #: failed on more than flipped/folded quads (coverage, distance, topology)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def _nonmanifold_edges(F: NDArray[np.int64], n: int) -> int:
    """Number of edges with more than two quads, or traversed twice the same way."""
    tail, head = F.reshape(-1), np.roll(F, -1, axis=1).reshape(-1)
    key = np.minimum(tail, head) * np.int64(n) + np.maximum(tail, head)
    _, counts = np.unique(key, return_counts=True)
    _, dcounts = np.unique(tail * np.int64(n) + head, return_counts=True)
    return int((counts > 2).sum() + (dcounts > 1).sum())


def check_control_mesh(V: NDArray[np.float64], F: NDArray[np.int64], *, face_area: float,
                       distances: NDArray[np.float64], normals: NDArray[np.float64],
                       bbox_diagonal: float, band: tuple[float, float] = COVERAGE_BAND,
                       max_distance_rel: float = MAX_DISTANCE_REL) -> MeshCheck:
    """Whether a quad mesh ``(V (n, 3), F (m, 4))`` is a sane mesh of a face.

    Parameters
    ----------
    face_area : float
        Area of the face (coverage = mesh area / face area, quads split along 0-2).
    distances : (n,) array
        Distance of every vertex to the face.
    normals : (m, 3) array
        Surface normal at (the foot of) every quad's centroid, any consistent side.
    bbox_diagonal : float
    band, max_distance_rel :
        Accepted coverage range and largest distance / ``bbox_diagonal``.

    Returns
    -------
    MeshCheck
        Non-finite figures fail too.
    """
    V, F = np.asarray(V, dtype=float), np.asarray(F, dtype=np.int64)
    area = mesh_area(V, F)
    cov = area / face_area if face_area > 0 else float("nan")
    d = np.asarray(distances, dtype=float)
    dmax = float(d.max(initial=0.0)) if np.isfinite(d).all() else float("inf")
    rel = dmax / bbox_diagonal if bbox_diagonal > 0 else float("inf")
    n_flip, n_fold = quad_flips(V, F, np.asarray(normals, dtype=float))
    n_nm = _nonmanifold_edges(F, len(V))
    why = []
    if not np.isfinite(V).all():
        why.append("non-finite vertices")
    if not (np.isfinite(cov) and band[0] <= cov <= band[1]):
        why.append(f"coverage {cov:.1%} of the face area (outside {band[0]:.0%}-{band[1]:.0%})")
    if not rel <= max_distance_rel:
        why.append(f"a vertex {dmax:.4g} off the face ({rel:.1%} of the bbox diagonal, more than "
                   f"{max_distance_rel:.0%})")
    if n_nm:
        why.append(f"{n_nm} non-manifold or mis-oriented edge(s)")
    gross = bool(why)
    if n_flip or n_fold:
        why.append(f"{n_flip} flipped and {n_fold} folded quad(s)")
    return MeshCheck(not why, "; ".join(why), cov, dmax, rel, n_flip, n_fold, n_nm, gross)


def guard_mesh(face: Any, V: NDArray[np.float64], F: NDArray[np.int64],
               projector: Any = None, band: tuple[float, float] = COVERAGE_BAND) -> MeshCheck:
    """:func:`check_control_mesh` of ``(V, F)`` on a CAD face (distances by its projector),
    coverage within ``band``."""
    from checker_cad.adapters.inputs import shape_area, shape_bbox, to_occ_shape
    from checker_cad.adapters.projector import BrepProjector

    face = to_occ_shape(face)
    V, F = np.asarray(V, dtype=float), np.asarray(F, dtype=np.int64)
    proj = projector if projector is not None else BrepProjector(face)
    lo, hi = shape_bbox(face)
    diag = float(np.linalg.norm(hi - lo))
    if not np.isfinite(V).all():
        d, nrm = np.full(len(V), np.inf), np.zeros((len(F), 3))
    else:
        d = proj.distance(V)
        nrm = proj(V[F].mean(axis=1))[1]
    return check_control_mesh(V, F, face_area=shape_area(face),
                              distances=d, normals=nrm, bbox_diagonal=diag, band=band)
