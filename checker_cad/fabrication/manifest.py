"""manifest.json of a panel kit: one entry per panel, the pattern metrics, units and files."""

from __future__ import annotations

import os
from typing import Any, Mapping, Sequence

from checker_cad.io.jsonsafe import json_safe

__all__ = ["SCHEMA", "RUN_SCHEMA", "build_manifest", "write_manifest", "write_run_manifest"]

SCHEMA = "checker_cad.kit/1"


#: the package's one JSON-safe conversion (its old private name here)
_jsonable = json_safe


def build_manifest(
    panels: Sequence[Any],
    metrics: Any = None,
    *,
    files: Mapping[str, str] | None = None,
    units: str = "mm",
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The manifest as a JSON-ready dict.

    Keys: ``schema``, ``units``, ``n_panels``, ``n_black``, ``n_white``, ``thickness``,
    ``total_area``, ``total_volume``, ``panels`` (``id, kind, area, thickness, volume, planar,
    prism, bevelled, cut_area, control_face, control_vertex, n_corners, corners, centroid`` each; ``planar``:
    the cut outline is flat, as every triangle's), ``metrics`` (``metrics.to_dict()`` or a
    mapping), ``files`` and everything in ``extra``.  Non-finite floats become ``null``.
    """
    from checker_cad.fabrication.cutsheets import cut_flatness

    flat, bevelled = cut_flatness(panels) if panels else ([], [])
    entries = [p.to_dict(f, b) for p, f, b in zip(panels, flat, bevelled)]
    out: dict[str, Any] = {
        "schema": SCHEMA,
        "units": units,
        "n_panels": len(entries),
        "n_black": sum(e["kind"] == "black" for e in entries),
        "n_white": sum(e["kind"] == "white" for e in entries),
        "thickness": float(panels[0].thickness) if panels else None,
        "total_area": float(sum(e["area"] for e in entries)),
        "total_volume": float(sum(e["volume"] for e in entries)),
        "panels": entries,
        "metrics": metrics if metrics is not None else {},
        "files": dict(files or {}),
    }
    if extra:
        out.update(extra)
    return _jsonable(out)


def write_manifest(path: str | os.PathLike[str], manifest: Mapping[str, Any]) -> None:
    """Write ``manifest`` as JSON, atomically."""
    from checker_cad.io.atomic import atomic_write_json

    atomic_write_json(path, _jsonable(manifest))


RUN_SCHEMA = "checker_cad.run/1"


def write_run_manifest(folder: str | os.PathLike[str], files: Mapping[str, str], *,
                       run_id: str, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """``manifest.json`` of a run without a kit (``checker-cad optimize``, ``save(kit=False)``):
    ``schema``, ``run_id``, ``files`` and the ``sha256`` of each, written into ``folder``.

    Returns
    -------
    dict
        The manifest as written.
    """
    from pathlib import Path

    from checker_cad.io.checksums import folder_checksums

    manifest = {"schema": RUN_SCHEMA, "run_id": run_id, **dict(extra or {}),
                "files": dict(files), "sha256": folder_checksums(folder, files.values())}
    write_manifest(Path(folder) / "manifest.json", manifest)
    return _jsonable(manifest)
