"""The kit exporters of the registry (``source == "kit"``): one :class:`KitExporter` per file.

Each is fed the :class:`~checker_cad.fabrication.exporters.KitContext` of one kit and writes
its file into the kit's staging folder. ``ManifestExporter`` is the registry's last kit row:
it records the sha256 of every file written before it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from checker_cad.fabrication.kit_context import KitContext, KitExporter

__all__ = ["StepExporter", "StlExporter", "ThreeMfExporter", "BomExporter", "PreviewExporter",
           "ManifestExporter", "panel_sizes", "BOM_COLUMNS"]


class StepExporter(KitExporter):
    """``kit.step``: one named solid per panel, by the direct text writer
    (:func:`~checker_cad.fabrication.step_writer.write_step_direct`) or, with option
    ``step_writer="ocp"``, ``step_names=False`` or inch/foot units, OCP's translator
    (:func:`~checker_cad.fabrication.step.write_step`)."""

    def enabled(self, ctx: KitContext) -> bool:
        return bool(ctx.option("step", True))

    def write(self, path: Path, ctx: KitContext) -> Mapping[str, Any] | None:
        from checker_cad.fabrication.step import OCCT_UNITS, write_step
        from checker_cad.fabrication.step_writer import STEP_LENGTH_UNITS

        unit = str(ctx.units).lower()
        # inch/foot kits need a conversion-based unit: OCP's translator writes it
        direct_unit = unit in STEP_LENGTH_UNITS or unit not in OCCT_UNITS
        if (ctx.option("step_writer", "direct") == "direct" and ctx.option("step_names", True)
                and direct_unit):
            # faceted planar B-rep as text, ~30x OCP's translator (fabrication.step_writer)
            from checker_cad.fabrication.congruence import kit_classes
            from checker_cad.fabrication.step_writer import write_step_direct

            info = write_step_direct(path, ctx.panels, classes=kit_classes(ctx),
                                     progress=ctx.stage("step"), units=ctx.units)
            return {**info, "reread": check_step_solids(path, ctx.panels)}
        return write_step(path, ctx.panels, names=bool(ctx.option("step_names", True)),
                          progress=ctx.stage("step"), units=ctx.units)


def check_step_solids(path: Path, panels: Any) -> dict[str, Any]:
    """Re-read a direct-written STEP file (its text block by block, :func:`~checker_cad.io.
    step_text.faceted_solid_volumes_file`): one solid per panel, each named as its panel and enclosing a
    positive volume with every face wound as its plane's normal and no face crossing itself
    (issue 15: no inside-out solid in a kit; OCP's reader splits a bow-tie face and reads its
    solid inside out although its signed volume is positive).

    Returns
    -------
    dict
        ``{"n_solids", "min_volume", "max_volume_error"}`` (the largest relative difference
        from the panels' manifold volumes).

    Raises
    ------
    ExportError
        Naming the solids that are missing, inside out or wound against their planes.
    """
    import numpy as np

    from checker_cad.errors import ExportError
    from checker_cad.io.step_text import faceted_solid_volumes_file

    try:  # block by block: the whole text of a 100k-panel kit would hold gigabytes
        names, volumes, against, crossed = faceted_solid_volumes_file(path)
    except (ValueError, KeyError, IndexError) as err:
        raise ExportError(f"{path}: cannot re-read its solids ({err})") from err
    want = [f"{p.kind}_{p.id}" for p in panels]
    if names != want:
        raise ExportError(f"{path}: re-read {len(names)} solids, expected the {len(want)} "
                          "panels in order")
    vol = np.asarray(volumes, dtype=np.float64)
    bad = [names[i] for i in np.flatnonzero(vol <= 0)]
    # a face crossing itself: OCP's reader splits its loop and may read the solid inside out
    folded = [names[i] for i in crossed if vol[i] > 0]
    if bad or folded or against:
        raise ExportError(f"{path}: {len(bad)} STEP solid(s) inside out ({', '.join(bad[:10])}), "
                          f"{len(folded)} with a face crossing itself ({', '.join(folded[:10])}) "
                          f"and {against} face(s) wound against their plane")
    ref = np.array([float(p.volume) for p in panels])
    err = np.abs(vol - ref) / np.maximum(ref, 1e-300)
    return {"n_solids": len(names), "min_volume": float(vol.min(initial=np.inf)),
            "max_volume_error": float(err.max(initial=0.0))}


class StlExporter(KitExporter):
    """``kit.stl``: every panel in one binary STL, watertight."""

    def enabled(self, ctx: KitContext) -> bool:
        return bool(ctx.option("stl", True))

    def write(self, path: Path, ctx: KitContext) -> Mapping[str, Any] | None:
        from checker_cad.fabrication.stl import write_stl

        return write_stl(path, ctx.panels)


class ThreeMfExporter(KitExporter):
    """``kit.3mf``: one named mesh object per panel (:func:`~checker_cad.fabrication.threemf.write_3mf`)."""

    def enabled(self, ctx: KitContext) -> bool:
        return bool(ctx.option("3mf", True))

    def write(self, path: Path, ctx: KitContext) -> Mapping[str, Any] | None:
        from checker_cad.fabrication.threemf import write_3mf

        return write_3mf(path, ctx.panels, units=ctx.units)


#: the columns of manifest.csv
BOM_COLUMNS = ("id", "name", "kind", "class", "width", "height", "area", "thickness", "volume",
               "mass")


def panel_sizes(panel: Any) -> tuple[float | None, float | None]:
    """Width x height (longer side first) of a black panel's bottom rectangle (after the joint
    gap: the plate as cut); ``(None, None)`` for white panels."""
    if panel.kind != "black":
        return None, None
    B = np.asarray(panel.V[: len(panel.pattern_face)], dtype=np.float64)
    a = float(np.linalg.norm(B[1] - B[0]))
    b = float(np.linalg.norm(B[2] - B[1]))
    return max(a, b), min(a, b)


class BomExporter(KitExporter):
    """``manifest.csv``: the bill of materials, one row per panel and a ``total`` row.

    Width and height (black plates, as cut) also go into the manifest's panel entries (in
    ``prepare``); ``class`` is the panel entry's ``class`` when a congruence step set it.
    ``mass`` = volume x ``density`` (option; mass per cubed length unit), blank without it.
    """

    def prepare(self, ctx: KitContext) -> None:
        for entry, panel in zip(ctx.manifest.get("panels", []), ctx.panels):
            if "width" not in entry:
                entry["width"], entry["height"] = panel_sizes(panel)

    def write(self, path: Path, ctx: KitContext) -> Mapping[str, Any] | None:
        import csv
        import io

        density = ctx.option("density")
        buf = io.StringIO()
        out = csv.writer(buf, lineterminator="\n")
        out.writerow([*BOM_COLUMNS, f"units: {ctx.units}"])
        total_area = total_volume = 0.0
        for entry in ctx.manifest.get("panels", []):
            volume = float(entry["volume"])
            total_area += float(entry["area"])
            total_volume += volume
            out.writerow([entry["id"], f"{entry['kind']}_{entry['id']}", entry["kind"],
                          _cell(entry.get("class")), _num(entry.get("width")),
                          _num(entry.get("height")), _num(entry["area"]),
                          _num(entry["thickness"]), _num(volume),
                          "" if density is None else _num(volume * float(density))])
        total_mass = None if density is None else total_volume * float(density)
        n = len(ctx.manifest.get("panels", []))
        out.writerow(["total", f"{n} panels", "", "", "", "", _num(total_area), "",
                      _num(total_volume), "" if total_mass is None else _num(total_mass)])
        path.write_text(buf.getvalue(), encoding="utf-8")
        return {"rows": n, "density": density, "total_mass": total_mass}


def _num(x: Any) -> str:
    return "" if x is None else repr(float(x))


def _cell(x: Any) -> str:
    return "" if x is None else str(x)


class PreviewExporter(KitExporter):
    """``preview.png``: the pattern on its surface (with ``options["preview"]``)."""

    side_lane = True  # a renderer: may run in a forked child (kit_lanes)

    def enabled(self, ctx: KitContext) -> bool:
        return bool(ctx.option("preview", False))

    def write(self, path: Path, ctx: KitContext) -> Mapping[str, Any] | None:
        from checker_cad.render import render_preview

        render_preview(path, ctx.pattern, control=ctx.option("control"),
                       title=ctx.option("title"), subtitle=ctx.option("subtitle"))
        return None


class ManifestExporter(KitExporter):
    """``manifest.json``: the manifest dict, with ``files`` and the ``sha256`` of each file."""

    def write(self, path: Path, ctx: KitContext) -> Mapping[str, Any] | None:
        from checker_cad.fabrication.manifest import write_manifest
        from checker_cad.io.checksums import folder_checksums

        ctx.manifest["files"] = dict(ctx.files)
        ctx.manifest["sha256"] = folder_checksums(ctx.folder, ctx.files.values())
        write_manifest(path, ctx.manifest)
        return None
