"""``panels/``: one binary STL per congruence class (its template) or per panel.

Each body is moved rigidly into its own frame (bottom face on ``z = 0`` where it is flat,
first edge along x, bounding box from the origin), ready to print or to mill.  Files are
``panels/<class>.stl`` (``per="class"``) or ``panels/<class>_<id>.stl`` (``per="panel"``); the
STL header names the class and the panel.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Literal, Sequence

import numpy as np
from numpy.typing import NDArray

from checker_cad.errors import ExportError
from checker_cad.fabrication.kit_context import KitContext, KitExporter

__all__ = ["panel_frame", "stl_bytes", "write_panel_stls", "PanelStlsExporter"]

_STL_DTYPE = np.dtype([("normal", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def panel_frame(panel: Any) -> NDArray[np.float64]:
    """The panel's vertices ``(n, 3)`` in its own frame: origin at the bounding box corner,
    z along the bottom ring's Newell normal, x along its first edge (a rigid motion)."""
    V = np.asarray(panel.V, dtype=np.float64)
    k = len(panel.pattern_face)
    B = V[:k]
    c = B.mean(axis=0)
    n = np.cross(B - c, np.roll(B, -1, axis=0) - c).sum(axis=0)
    n /= max(float(np.linalg.norm(n)), 1e-300)
    x = B[1] - B[0]
    x -= (x @ n) * n
    x /= max(float(np.linalg.norm(x)), 1e-300)
    R = np.stack([x, np.cross(n, x), n])
    local = (V - c) @ R.T
    return local - local.min(axis=0)


def stl_bytes(V: NDArray[np.float64], F: NDArray[np.int64], header: str) -> bytes:
    """A binary STL of triangles ``F (t, 3)`` over ``V (n, 3)``, with face normals."""
    T = V[F]
    nrm = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    rec = np.zeros(len(F), dtype=_STL_DTYPE)
    rec["normal"], rec["v"] = nrm, T
    head = header.encode("ascii", "replace")[:80].ljust(80, b" ")
    return head + np.uint32(len(F)).tobytes() + rec.tobytes()


def write_panel_stls(
    folder: str | os.PathLike[str],
    panels: Sequence[Any],
    classes: Any,
    *,
    per: Literal["class", "panel"] = "class",
) -> dict[str, Any]:
    """Write ``folder/<class>.stl`` per class (its first member) or one STL per panel.

    Parameters
    ----------
    folder : path-like
        Created if missing. Files are written in place: inside a kit's staging folder the
        whole folder is swapped in at the end.
    panels : sequence of Panel
    classes : CongruenceResult
        Classes of ``panels`` (same order).
    per : {"class", "panel"}

    Returns
    -------
    dict
        ``{"per": per, "n_files": int, "files": [names]}``.
    """
    if per not in ("class", "panel"):
        raise ValueError(f"per must be 'class' or 'panel', got {per!r}")
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    by_id = {p.id: p for p in panels}
    jobs: list[tuple[str, Any, str]] = []
    for c in classes.classes:
        members = c.members[:1] if per == "class" else c.members
        for pid in members.tolist():
            name = f"{c.name}.stl" if per == "class" else f"{c.name}_{pid}.stl"
            jobs.append((name, by_id[pid], f"checker_cad class {c.name} panel {pid} x{c.count}"))
    try:  # plain writes: the kit's staging folder is swapped in as a whole
        for name, panel, header in jobs:
            (out / name).write_bytes(stl_bytes(panel_frame(panel),
                                               np.asarray(panel.F, np.int64), header))
    except OSError as err:
        raise ExportError(f"cannot write panel STLs into {out}: {err}") from err
    return {"per": per, "n_files": len(jobs), "files": [j[0] for j in jobs]}


class PanelStlsExporter(KitExporter):
    """``panels/``. Options: ``stl_per`` (``"class"``, default, or ``"panel"``),
    ``panel_stls`` (False: not written)."""

    def enabled(self, ctx: KitContext) -> bool:
        return bool(ctx.option("panel_stls", True))

    def prepare(self, ctx: KitContext) -> None:
        from checker_cad.fabrication.congruence import kit_classes

        kit_classes(ctx)

    def write(self, path: Path, ctx: KitContext) -> dict[str, Any]:
        from checker_cad.fabrication.congruence import kit_classes

        info = write_panel_stls(path, ctx.panels, kit_classes(ctx),
                                per=ctx.option("stl_per", "class"))
        return {"per": info["per"], "n_files": info["n_files"]}
