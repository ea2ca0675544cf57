import json

import numpy as np
import pytest

from checker_cad.errors import MeshFormatError
from checker_cad.io import read_pattern_json, write_pattern_json
from checker_cad.mesh import checkerboard_pattern
from checker_cad.mesh.primitives import grid


def test_schema_and_round_trip(tmp_path):
    m = grid(3, 2)
    p = checkerboard_pattern(m)
    path = write_pattern_json(tmp_path / "pattern.json", p, extra={"units": "mm"})
    data = json.loads(path.read_text())
    for key in ("vertices", "black", "white", "control_face"):
        assert key in data
    assert data["units"] == "mm"
    assert len(data["black"]) == len(data["control_face"]) == m.n_faces
    assert all(len(v) == 3 for v in data["vertices"])
    q = read_pattern_json(path)
    assert np.array_equal(q.black, p.black)
    with pytest.raises(ValueError, match="overwrite"):
        write_pattern_json(tmp_path / "x.json", p, extra={"black": []})


def test_bad_pattern_files(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(MeshFormatError):
        read_pattern_json(bad)
    bad.write_text(json.dumps({"vertices": [[0, 0, 0]], "black": [[0, 1, 2, 3]], "white": [], "control_face": [0]}))
    with pytest.raises(MeshFormatError, match="does not exist"):
        read_pattern_json(bad)
