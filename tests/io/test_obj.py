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


# ---------------------------------------------------------------- bulk reader and writer
def _lines_reader(path):
    """An independent reference parser (plain Python, one line at a time)."""
    verts, faces = [], []
    for raw in open(path, encoding="utf-8").read().splitlines():
        toks = raw.split("#", 1)[0].split()
        if toks and toks[0] == "v":
            verts.append([float(x) for x in toks[1:4]])
        elif toks and toks[0] == "f":
            ids = [int(t.split("/")[0]) for t in toks[1:]]
            faces.append([k - 1 if k > 0 else len(verts) + k for k in ids])
    return np.array(verts).reshape(-1, 3), faces


def test_bulk_round_trip_of_a_jittered_grid_is_exact(tmp_path):
    from checker_cad.mesh.primitives import jittered_grid

    V, F = jittered_grid(40, 0.2, 3)
    V = V * np.pi * 1e3  # 17-digit coordinates
    p = write_obj(tmp_path / "g.obj", V, F)
    m = read_obj(p)
    assert np.array_equal(m.V, V) and np.array_equal(m.F, F)
    V2, F2 = _lines_reader(p)
    assert np.array_equal(V2, V) and F2 == F.tolist()


def test_vt_vn_syntax_comments_crlf_tabs_and_extra_columns(tmp_path):
    p = tmp_path / "mixed.obj"
    text = ("# exported by something\r\nmtllib a.mtl\r\nv 0 0 0 # origin\r\nv\t1 0 0\r\n"
            "  v 1 1 0 1.0\r\nv 0 1 0 0.5 0.5 0.5\r\nvt 0 0\r\nvn 0 0 1\r\ng part\r\n"
            "usemtl m\r\nf 1/1/1 2/1/1 3/1/1 4/1/1 # quad\r\nv 0 2 0\r\nv 1 2 0\r\n"
            "f -3//1 -4//1 -1//1 -2//1\r\nf 3/1 2/1 -1/1 -2/1\r\n")
    p.write_bytes(text.encode())
    m = read_obj(p, validate=False)  # the third face only exercises the syntax
    assert m.F.tolist() == [[0, 1, 2, 3], [3, 2, 5, 4], [2, 1, 5, 4]]
    assert m.V.tolist() == [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 2, 0], [1, 2, 0]]
    V2, F2 = _lines_reader(p)
    assert np.array_equal(V2, m.V) and F2 == m.F.tolist()


def test_negative_indices_count_back_from_the_face_line(tmp_path):
    p = tmp_path / "neg.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4 -3 -2 -1\nv 0 2 0\nv 1 2 0\n"
                 "f -3 -4 -1 -2\n")
    assert read_obj(p).F.tolist() == [[0, 1, 2, 3], [3, 2, 5, 4]]
    p.write_text("v 0 0 0\nv 1 0 0\nf -3 1 2 1\nv 1 1 0\n")
    with pytest.raises(MeshFormatError, match=r"neg.obj:3: face 0 refers to vertex -3 but only 2"):
        read_obj(p)


@pytest.mark.parametrize("body,message,line", [
    ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\n", "face 0 is a triangle", 5),
    ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf 1 2 3 4 1\n", "face 1 is a pentagon", 6),
    ("v 0 0 0\nv 1 x 0\n", "bad vertex coordinate", 2),
    ("v 0 0 0\nv 1 0\n", "vertex needs 3 coordinates, got 2", 2),
    ("v 0 0 0\nv\nf 1 1 1 1\n", "vertex needs 3 coordinates, got 0", 2),
    ("v 0 0 0\nf 1 a 1 1\n", "bad face index 'a'", 2),
    ("v 0 0 0\nf 1 1.5 1 1\n", "bad face index '1.5'", 2),
    ("v 0 0 0\nf 1 1 1 0\n", "vertex index 0", 2),
])
def test_bulk_reader_keeps_the_line_by_line_errors(tmp_path, body, message, line):
    p = tmp_path / "e.obj"
    p.write_text("# c\n" + body)
    with pytest.raises((MeshFormatError, NonQuadFaceError), match=message) as ei:
        read_obj(p)
    assert f"e.obj:{line + 1}:" in str(ei.value)


def test_mixed_faces_through_read_obj_arrays(tmp_path):
    from checker_cad.io.obj import read_obj_arrays

    p = tmp_path / "m.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nf 1 2 3 4\nf 2 5 3\n"
                 "f 1/2 2/2 5/2 3/2 4/2\n")
    V, faces, lines = read_obj_arrays(p)
    assert V.shape == (5, 3)
    assert faces == [[0, 1, 2, 3], [1, 4, 2], [0, 1, 4, 2, 3]] and lines == [6, 7, 8]


def test_writer_output_parses_independently(tmp_path):
    V = np.array([[0.1, 1e-300, -2.5e17], [np.pi, -0.0, 1 / 3], [1, 2, 3], [4, 5, 6.5]])
    p = write_obj(tmp_path / "w.obj", V, np.array([[0, 1, 2, 3]]), header="hello")
    lines = p.read_text().splitlines()
    assert lines[0] == "# hello" and lines[-1] == "f 1 2 3 4"
    back = np.array([[float(x) for x in ln.split()[1:]] for ln in lines[1:5]])
    assert np.array_equal(back, V)
    p2 = write_obj(tmp_path / "w2.obj", V, [[0, 1, 2], [0, 2, 3, 1]])
    assert p2.read_text().splitlines()[-2:] == ["f 1 2 3", "f 1 3 4 2"]
