import numpy as np
import pytest

from checker_cad.errors import MeshFormatError, NonFiniteError, NonQuadFaceError
from checker_cad.io import read_obj, write_obj
from checker_cad.mesh.primitives import torus

from tests.conftest import shared_meshes


def test_round_trip_is_exact(tmp_path):
    m = torus(6, 4)
    path = write_obj(tmp_path / "t.obj", m)
    m2 = read_obj(path)
    assert np.array_equal(m2.F, m.F)
    assert np.array_equal(m2.V, m.V)
    assert not list(tmp_path.glob(".*tmp*"))


def test_slash_and_negative_indices(tmp_path):
    p = tmp_path / "q.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nf 1/1/1 2/1 -2 -1\n")
    m = read_obj(p)
    assert m.F.tolist() == [[0, 1, 2, 3]]


@pytest.mark.parametrize("face,kind", [("f 1 2 3", "triangle"), ("f 1 2 3 4 5", "pentagon")])
def test_non_quad_is_named(tmp_path, face, kind):
    p = tmp_path / "bad.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 2 0\nf 1 2 3 4\n" + face + "\n")
    with pytest.raises(NonQuadFaceError, match=f"face 1 is a {kind}") as ei:
        read_obj(p)
    assert ei.value.faces == (1,)
    assert "bad.obj:7" in str(ei.value)


def test_nan_coordinate(tmp_path):
    p = tmp_path / "nan.obj"
    p.write_text("v 0 0 0\nv 1 nan 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    with pytest.raises(NonFiniteError, match="vertex 1"):
        read_obj(p)


def test_missing_file_and_bad_index(tmp_path):
    with pytest.raises(MeshFormatError, match="cannot open"):
        read_obj(tmp_path / "nope.obj")
    p = tmp_path / "idx.obj"
    p.write_text("v 0 0 0\nf 1 2 3 4\n")
    with pytest.raises(MeshFormatError, match="refers to vertex 2"):
        read_obj(p)



def test_index_zero_is_called_invalid_not_out_of_range(tmp_path):
    # regression (QA): "f 1 2 3 0" was reported as "refers to vertex 0 but only 4 vertices are
    # defined", as if more vertices would help; OBJ indices start at 1
    p = tmp_path / "zero.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 0\n")
    with pytest.raises(MeshFormatError, match="vertex index 0; OBJ indices start at 1") as ei:
        read_obj(p)
    assert "zero.obj:5" in str(ei.value)


@pytest.mark.parametrize("path", shared_meshes(), ids=lambda p: p.name)
def test_shared_meshes_load(path):
    m = read_obj(path)
    assert m.n_faces > 0 and np.all(np.isfinite(m.V))
    assert m.edges.shape[0] > m.n_faces
