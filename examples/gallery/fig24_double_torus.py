"""Fig. 24: a double torus's change of shape when its black parallelograms are made squares.

The control mesh is :func:`checker_cad.mesh.primitives.double_torus`: the boundary of a slab
with two holes, smoothed by Catmull-Clark (genus 2, irregular vertices of valence 3 and 5).
(a) its pattern as it is: black parallelograms; (b) optimised for black squares with only a
pull to the input positions: the squares are exact, and the shape has to change (the mesh's
combinatorics fixes its conformal class, paper Sec. 3.2); (c) for contrast, the same slab
without holes (genus 0) under the same options, which changes shape much less.

    python examples/gallery/fig24_double_torus.py [PNG]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _gallery import DOCS, input_preview, panels

PNG = DOCS / "fig24_double_torus.png"


def _meshes(subdivisions: int) -> dict:
    """The genus-2 and genus-0 control meshes of the figure."""
    from checker_cad.mesh import QuadMesh
    from checker_cad.mesh.primitives import double_torus, slab_with_holes
    from checker_cad.mesh.subdivision import catmull_clark

    slab = slab_with_holes(8, 4, [], thickness=1.5)
    V, F = catmull_clark(slab.V - slab.V.mean(axis=0), slab.F, subdivisions)
    return {"genus2": double_torus(subdivisions), "genus0": QuadMesh(V, F)}


def run(png: str | Path = PNG, *, subdivisions: int = 1, max_iter: int = 100) -> dict:
    """Write the figure; return each run's drift (max distance to the input surface, as a
    fraction of its bbox diagonal), max |cos| and ratio error."""
    from checker_cad.io import write_obj
    from checker_cad.pipeline.optimize_mesh import optimize_mesh

    work = Path(tempfile.mkdtemp(prefix="gallery_fig24_"))
    figures, pics = {}, []
    for name, mesh in _meshes(subdivisions).items():
        write_obj(work / f"{name}.obj", mesh)
        if name == "genus2":
            a = input_preview(work / "genus2.obj", work / "input.png", "double torus, input")
            pics.append((work / "input.png",
                         f"(a) genus 2, {len(mesh.F)} quads: parallelograms, max |cos| {a['max_abs_cos']:.2f}"))
        r = optimize_mesh(work / f"{name}.obj", work / name, ratios="1", reference="positions",
                          max_iter=max_iter, preview=True)
        d = r.to_json()
        figures[name] = {"success": r.success, "max_abs_cos": d["max_abs_cos"],
                         "ratio_error": d["max_ratio_error"],
                         "drift_rel": d["max_surface_distance_rel_bbox"],
                         "n_quads": len(mesh.F)}
        tag = "(b) genus 2" if name == "genus2" else "(c) genus 0, for contrast"
        pics.append((work / name / "preview.png",
                     f"{tag}: squares (max |cos| {d['max_abs_cos']:.0e}), shape change "
                     f"{100 * d['max_surface_distance_rel_bbox']:.2f} % of the bbox diagonal"))
    panels(png, pics, "Fig. 24: black squares change the shape of a double torus")
    return {"png": Path(png), "landed": True, "runs": figures}


if __name__ == "__main__":
    print(run(sys.argv[1] if len(sys.argv) > 1 else PNG))
