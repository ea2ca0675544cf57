"""Loading CAD objects, CAD files and mesh files (checker_cad.adapters.inputs)."""

from __future__ import annotations

import numpy as np
import pytest

from checker_cad.adapters.inputs import (
    MeshInput,
    free_edge_count,
    load_input,
    read_mesh_file,
    require_closed,
    shape_area,
    shape_faces,
    to_occ_shape,
    write_brep,
)
from checker_cad.errors import CadInputError, MeshKindError, NoFacesError, OpenSurfaceError

bd = pytest.importorskip("build123d")
cq = pytest.importorskip("cadquery")


@pytest.mark.parametrize(
    "make, n_faces",
    [
        (lambda: bd.Face.make_rect(2, 1), 1),
        (lambda: bd.Box(1, 2, 3), 6),
        (lambda: bd.Box(1, 1, 1).solids()[0], 6),
        (lambda: bd.Shell(bd.Box(1, 1, 1).faces()), 6),
        (lambda: bd.Compound([bd.Box(1, 1, 1), bd.Pos(3, 0, 0) * bd.Sphere(1)]), 7),
        (lambda: cq.Workplane().box(1, 2, 3), 6),
        (lambda: cq.Workplane().box(1, 2, 3).val(), 6),
        (lambda: bd.Box(1, 2, 3).wrapped, 6),
        (lambda: [bd.Face.make_rect(1, 1), bd.Pos(2, 0, 0) * bd.Face.make_rect(1, 1)], 2),
    ],
)
def test_cad_objects_become_occ_shapes(make, n_faces):
    from OCP.TopoDS import TopoDS_Shape

    shape = to_occ_shape(make())
    assert isinstance(shape, TopoDS_Shape)
    assert len(shape_faces(shape)) == n_faces


def test_builder_mode_part():
    with bd.BuildPart() as bp:
        bd.Box(2, 2, 2)
    shape = load_input(bp)
    assert len(shape_faces(shape)) == 6
    assert shape_area(shape) == pytest.approx(24.0, rel=1e-9)


@pytest.mark.parametrize("suffix", [".step", ".brep", ".iges"])
def test_cad_files_round_trip(tmp_path, suffix):
    torus = bd.Torus(2.0, 0.5)
    path = tmp_path / f"torus{suffix}"
    if suffix == ".step":
        bd.export_step(torus, str(path))
    elif suffix == ".brep":
        write_brep(torus.wrapped, path)
    else:
        from OCP.IGESControl import IGESControl_Writer

        w = IGESControl_Writer("MM", 1)
        w.AddShape(torus.wrapped)
        w.ComputeModel()
        assert w.Write(str(path))
    shape = load_input(path)
    # a torus of radii 2 and 0.5 has area 4 pi^2 R r
    assert shape_area(shape) == pytest.approx(4 * np.pi**2 * 2.0 * 0.5, rel=1e-3)
    assert free_edge_count(shape) == 0


def test_no_faces_is_a_specific_error(tmp_path):
    with pytest.raises(NoFacesError, match="no faces"):
        load_input(bd.Edge.make_line((0, 0, 0), (1, 0, 0)))
    with pytest.raises(NoFacesError):
        load_input(cq.Workplane())
    with pytest.raises(NoFacesError):
        load_input([])


def test_open_edge_where_closed_expected():
    with pytest.raises(OpenSurfaceError) as info:
        require_closed(bd.Face.make_rect(1, 1))
    assert info.value.n_open_edges == 4
    assert "closed" in str(info.value)
    require_closed(bd.Sphere(1))  # a closed sphere passes (its seam and poles are not open)


def test_unknown_inputs(tmp_path):
    with pytest.raises(CadInputError, match="cannot use an object"):
        load_input(42)
    (tmp_path / "x.dxf").write_text("0\nEOF\n")
    with pytest.raises(CadInputError, match="suffix"):
        load_input(tmp_path / "x.dxf")
    with pytest.raises(CadInputError, match="not found"):
        load_input(tmp_path / "missing.step")


def _write_obj(path, V, faces):
    lines = [f"v {x} {y} {z}" for x, y, z in V]
    lines += ["f " + " ".join(f"{i + 1}/{i + 1}" for i in f) for f in faces]
    path.write_text("\n".join(lines) + "\n")


def test_quad_obj_keeps_quads(tmp_path):
    V = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0]]
    _write_obj(tmp_path / "q.obj", V, [[0, 1, 2, 3], [1, 4, 5, 2]])
    m = load_input(tmp_path / "q.obj")
    assert isinstance(m, MeshInput) and m.kind == "quad"
    np.testing.assert_array_equal(m.F, [[0, 1, 2, 3], [1, 4, 5, 2]])


def test_pentagon_is_neither_triangles_nor_quads(tmp_path):
    V = [[0, 0, 0], [1, 0, 0], [1.5, 1, 0], [0.5, 1.5, 0], [-0.5, 1, 0], [2, 0, 0]]
    _write_obj(tmp_path / "p.obj", V, [[0, 1, 5], [0, 1, 2, 3, 4]])
    with pytest.raises(MeshKindError) as info:
        read_mesh_file(tmp_path / "p.obj")
    assert info.value.face == 1 and info.value.n_sides == 5
    assert "expected 3" in str(info.value)
    off = tmp_path / "p.off"
    off.write_text("OFF\n5 1 0\n0 0 0\n1 0 0\n1.5 1 0\n0.5 1.5 0\n-0.5 1 0\n5 0 1 2 3 4\n")
    with pytest.raises(MeshKindError):
        read_mesh_file(off)


@pytest.mark.parametrize("suffix", [".stl", ".ply", ".off", ".obj"])
def test_triangle_files_via_trimesh(tmp_path, suffix):
    trimesh = pytest.importorskip("trimesh")
    tm = trimesh.creation.icosphere(2, radius=3.0)
    path = tmp_path / f"ico{suffix}"
    tm.export(str(path))
    m = load_input(path)
    assert m.kind == "tri" and m.F.shape[1] == 3
    assert len(m.F) == len(tm.faces)
    # the area is kept whatever the format (STL duplicates vertices, others do not)
    a = 0.5 * np.linalg.norm(np.cross(m.V[m.F[:, 1]] - m.V[m.F[:, 0]], m.V[m.F[:, 2]] - m.V[m.F[:, 0]]), axis=1).sum()
    assert a == pytest.approx(tm.area, rel=1e-5)


def test_step_keeps_its_length_unit(tmp_path):
    from checker_cad.adapters.inputs import shape_bbox, step_length_unit

    mm = tmp_path / "box_mm.step"
    bd.export_step(bd.Box(10, 20, 30), str(mm))
    text = mm.read_text(encoding="latin-1")
    assert "SI_UNIT(.MILLI.,.METRE.)" in text
    metres = tmp_path / "box_m.step"
    metres.write_text(text.replace("SI_UNIT(.MILLI.,.METRE.)", "SI_UNIT($,.METRE.)"), encoding="latin-1")
    assert step_length_unit(mm) == ("mm", 1.0) and step_length_unit(metres) == ("m", 1000.0)
    # the numbers in the file are kept (not converted to mm): same box extents either way
    for path in (mm, metres):
        lo, hi = shape_bbox(load_input(path))
        np.testing.assert_allclose(hi - lo, [10, 20, 30], atol=1e-5)


def test_a_cad_file_is_read_once_until_it_changes(tmp_path):
    """A run reads its input to split it into regions and again to mesh it: the second read
    is the first's shape, unless the file changed in between."""
    import os

    from checker_cad.adapters.inputs import read_cad_file, shape_area

    path = tmp_path / "box.step"
    bd.export_step(bd.Box(10, 20, 30), str(path))
    first = read_cad_file(path)
    assert read_cad_file(str(path)) is first
    bd.export_step(bd.Box(10, 20, 40), str(path))
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # a later time, surely
    again = read_cad_file(path)
    assert again is not first
    assert shape_area(again) == pytest.approx(2 * (200 + 400 + 800), rel=1e-9)
