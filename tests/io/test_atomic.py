import pytest

from checker_cad.io.atomic import atomic_path, atomic_write_json, atomic_write_text


def test_interrupted_write_keeps_old_file(tmp_path):
    target = tmp_path / "out.txt"
    atomic_write_text(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half-writ")
            raise RuntimeError("killed")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_json_refuses_nan(tmp_path):
    with pytest.raises(ValueError):
        atomic_write_json(tmp_path / "a.json", {"x": float("nan")})
    assert not (tmp_path / "a.json").exists()
    assert list(tmp_path.iterdir()) == []


def test_temp_keeps_suffix(tmp_path):
    with atomic_path(tmp_path / "kit.stl") as tmp:
        assert tmp.suffix == ".stl" and tmp.parent == tmp_path
        tmp.write_bytes(b"solid")
    assert (tmp_path / "kit.stl").read_bytes() == b"solid"


def test_result_has_default_permissions(tmp_path):
    import os

    umask = os.umask(0)
    os.umask(umask)
    p = atomic_write_text(tmp_path / "perm.txt", "x")
    assert (p.stat().st_mode & 0o777) == (0o666 & ~umask)
