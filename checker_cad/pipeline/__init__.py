"""One call from a CAD surface (or a mesh file) to a checkerboard pattern and panels.

>>> res = checkerboard(face, edge_length=400.0, planar=True, thickness=20.0)  # doctest: +SKIP
>>> res.metrics.max_angle_dev_deg, res.max_distance_rel                      # doctest: +SKIP

Every stage is callable alone:

* :func:`remesh` -- a quad control mesh and a projector onto the input surface
  (UV grid on an untrimmed face, gmsh for multi-face/trimmed/closed shapes, Instant Meshes
  for triangle meshes, a quad mesh file as it is);
* :func:`optimise` -- the optimizer (E_orth, optional E_plan / E_ratio) kept on the surface
  through its closeness term with our projector;
* :func:`make_pattern` -- the checkerboard pattern, its metrics and its surface normals;
* :func:`make_panels` -- thickened panels (the kit engineer's ``thicken_pattern``).

CAD libraries are imported lazily inside the functions.

The package has one module per stage (:mod:`~checker_cad.pipeline.remeshing`,
:mod:`~checker_cad.pipeline.optimising`, :mod:`~checker_cad.pipeline.pattern`,
:mod:`~checker_cad.pipeline.panels`) and :mod:`~checker_cad.pipeline.one_call` for
:func:`checkerboard`, :func:`remesh_and_optimise` and :func:`save`; every name is
re-exported here. To monkeypatch a helper, patch it in the submodule that looks it up.
"""

# the stages' names, re-exported; those outside __all__ (constants, the logger, private helpers
# that tests and adapters import) with redundant aliases, so that they stay importable from here
from checker_cad.pipeline.one_call import (
    CheckerboardResult,
    checkerboard,
    remesh_and_optimise,
    save,
)
from checker_cad.pipeline.one_call import _json_safe as _json_safe
from checker_cad.pipeline.one_call import _jsonable as _jsonable
from checker_cad.pipeline.optimising import POLISH_COS as POLISH_COS
from checker_cad.pipeline.optimising import SNAP_MAX_ITER as SNAP_MAX_ITER
from checker_cad.pipeline.optimising import OptimiseStage, optimise
from checker_cad.pipeline.optimising import _polish as _polish
from checker_cad.pipeline.panels import make_panels
from checker_cad.pipeline.pattern import _pattern_vertex_normals as _pattern_vertex_normals
from checker_cad.pipeline.pattern import make_pattern
from checker_cad.pipeline.remeshing import DEFAULT_MAX_FACES as DEFAULT_MAX_FACES
from checker_cad.pipeline.remeshing import ControlMesh, remesh
from checker_cad.pipeline.remeshing import Method as Method
from checker_cad.pipeline.remeshing import _check_density as _check_density
from checker_cad.pipeline.remeshing import _mesh_area as _mesh_area
from checker_cad.pipeline.remeshing import _orient_like as _orient_like
from checker_cad.pipeline.remeshing import _require_closed_mesh as _require_closed_mesh
from checker_cad.pipeline.remeshing import log as log

__all__ = [
    "ControlMesh",
    "OptimiseStage",
    "CheckerboardResult",
    "remesh",
    "optimise",
    "remesh_and_optimise",
    "make_pattern",
    "make_panels",
    "checkerboard",
    "save",
]
