"""Degenerate pattern faces are cleaned before thickening, and kit.step is re-read (issue 15)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from checker_cad.fabrication.degenerate import clean_faces
from checker_cad.mesh.pattern import checkerboard_pattern
from checker_cad.mesh.primitives import grid


def _flat_pattern(nu: int = 4, nv: int = 3):
    pattern = checkerboard_pattern(grid(nu, nv, size=(4.0, 3.0)))
    N = np.tile([0.0, 0.0, 1.0], (len(pattern.vertices), 1))
    return pattern, N


def test_collinear_boundary_corners_are_removed_and_named():
    pattern, N = _flat_pattern()
    got = clean_faces(pattern, N)
    P = pattern.vertices
    # a flat grid: every boundary vertex but the corners lies between its two edge points
    expect = [pattern.n_black + i for i, f in enumerate(pattern.white)
              if len(f) > 3 and len(got.pattern.white[i]) == len(f) - 1]
    assert got.simplified == expect and len(expect) == 2 * (4 - 1) + 2 * (3 - 1)
    assert not got.dropped
    for f_old, f_new in zip(pattern.white, got.pattern.white):
        a_old = 0.5 * np.cross(P[f_old], P[np.roll(f_old, -1)]).sum(axis=0)[2]
        a_new = 0.5 * np.cross(P[f_new], P[np.roll(f_new, -1)]).sum(axis=0)[2]
        assert a_new == pytest.approx(a_old, rel=1e-12)  # the same polygon, fewer corners


def test_zero_area_and_folded_faces_are_dropped_with_ids():
    pattern, N = _flat_pattern()
    P = pattern.vertices.copy()
    corner = next(i for i, f in enumerate(pattern.white) if len(f) == 3)
    tri = np.asarray(pattern.white[corner])
    # the corner vertex onto the segment of its two edge points: a zero-area triangle
    P[tri[0]] = 0.5 * (P[tri[1]] + P[tri[2]])
    folded = dataclasses.replace(pattern, vertices=P)
    got = clean_faces(folded, N)
    ids = [d["id"] for d in got.dropped]
    assert ids == [pattern.n_black + corner]
    assert got.dropped[0]["reason"] in ("collinear corners", "no area")
    assert len(got.pattern.white) == len(pattern.white) - 1
    assert got.panel_id(False, corner) == pattern.n_black + corner + 1
    # beyond the segment: the triangle turns against the normals (folded)
    P2 = pattern.vertices.copy()
    P2[tri[0]] = P[tri[0]] + 0.5 * (P[tri[0]] - pattern.vertices[tri[0]])
    got2 = clean_faces(dataclasses.replace(pattern, vertices=P2), N)
    assert [(d["id"], d["reason"]) for d in got2.dropped] == [(pattern.n_black + corner, "folded")]
    assert got2.dropped[0]["area"] < 0


def test_kit_leaves_out_the_dropped_face_and_keeps_the_ids(tmp_path):
    import trimesh

    from checker_cad.fabrication.kit import write_kit

    pattern, N = _flat_pattern()
    P = pattern.vertices.copy()
    corner = next(i for i, f in enumerate(pattern.white) if len(f) == 3)
    tri = np.asarray(pattern.white[corner])
    P[tri[0]] = P[tri[0]] + 1.5 * (0.5 * (P[tri[1]] + P[tri[2]]) - P[tri[0]])  # folded over
    kit = write_kit(tmp_path / "kit", dataclasses.replace(pattern, vertices=P), N, 0.05,
                    units="mm")
    ids = [p.id for p in kit.panels]
    assert pattern.n_black + corner not in ids
    assert len(ids) == pattern.n_black + pattern.n_white - 1 and ids == sorted(ids)
    assert kit.manifest["degenerate"]["dropped"][0]["id"] == pattern.n_black + corner
    mesh = trimesh.load(tmp_path / "kit" / "kit.stl")
    assert mesh.is_watertight and mesh.volume > 0
    assert kit.manifest["step"]["reread"]["n_solids"] == len(ids)


def test_step_reread_catches_an_inside_out_solid(tmp_path):
    from checker_cad.errors import ExportError
    from checker_cad.fabrication.kit_exporters import check_step_solids
    from checker_cad.fabrication.panels import thicken_pattern
    from checker_cad.fabrication.step_writer import write_step_direct
    from checker_cad.io.step_text import faceted_solid_volumes

    pattern, N = _flat_pattern()
    panels = thicken_pattern(pattern, N, 0.05)
    path = tmp_path / "kit.step"
    write_step_direct(path, panels)
    info = check_step_solids(path, panels)
    assert info["n_solids"] == len(panels) and info["max_volume_error"] < 1e-9
    inside_out = dataclasses.replace(panels[3], faces=tuple(f[::-1] for f in panels[3].faces))
    write_step_direct(path, [*panels[:3], inside_out, *panels[4:]])
    names, volumes, _, _ = faceted_solid_volumes(path.read_text())
    assert volumes[3] == pytest.approx(-panels[3].volume, rel=1e-9)
    with pytest.raises(ExportError, match=r"inside out \(black_3\)"):
        check_step_solids(path, panels)


def test_step_reread_block_by_block_matches_the_whole_text_and_refuses_foreign_refs(tmp_path):
    """The kit's STEP check reads the file in blocks (bounded memory at 100k panels) with a
    numpy parser of the bytes: the same names and volumes as the regular-expression parser of
    the whole text, whatever the chunk size; a record pointing into another block is an
    error, not a wrong volume."""
    import re

    from checker_cad.fabrication.panels import thicken_pattern
    from checker_cad.fabrication.step_writer import write_step_direct
    from checker_cad.io.step_text import faceted_solid_volumes, faceted_solid_volumes_file

    pattern, N = _flat_pattern()
    panels = thicken_pattern(pattern, N, 0.05)
    path = tmp_path / "kit.step"
    write_step_direct(path, panels, chunk=3)  # many blocks
    whole = faceted_solid_volumes(path.read_text())
    assert whole[0] == [f"{p.kind}_{p.id}" for p in panels] and whole[2] == 0
    assert np.allclose(whole[1], [p.volume for p in panels], rtol=1e-9)
    for size in (64, 5000, 1 << 24):
        assert faceted_solid_volumes_file(path, chunk_bytes=size) == whole
    text = path.read_text()
    # the last block's first vertex point refers to the first block's first point
    first_cp = re.search(r"^#(\d+)=CARTESIAN_POINT", text, re.M).group(1)
    last = list(re.finditer(r"^(#\d+=VERTEX_POINT\('',)#\d+\);$", text, re.M))[-1]
    broken = text[:last.start()] + f"{last.group(1)}#{first_cp});" + text[last.end():]
    path.write_text(broken)
    with pytest.raises(ValueError, match="outside its block"):
        faceted_solid_volumes_file(path, chunk_bytes=64)


def test_panel_faces_are_wound_outwards():
    from checker_cad.fabrication.panel_geometry import _faces_volume, _outward_faces
    from checker_cad.fabrication.panels import thicken_pattern

    pattern, N = _flat_pattern()
    p = thicken_pattern(pattern, N, 0.05)[0]
    assert _faces_volume(p.V, p.faces) == pytest.approx(p.volume, rel=1e-9)
    turned = tuple(f[::-1] for f in p.faces)
    fixed = _outward_faces(p.V, turned, p.F, p.volume)
    assert _faces_volume(p.V, fixed) == pytest.approx(p.volume, rel=1e-9)


def test_step_reread_memory_grows_with_the_block_not_the_file(tmp_path):
    """The block-wise re-read of a many-block kit.step holds a few blocks, not the file: its
    peak traced allocation stays below the file size and a fraction of the whole-text
    parser's (which holds the text and a tuple per record)."""
    import tracemalloc

    from checker_cad.fabrication.panels import thicken_pattern
    from checker_cad.fabrication.step_writer import write_step_direct
    from checker_cad.io.step_text import faceted_solid_volumes, faceted_solid_volumes_file
    from tests.fabrication.test_panels import grid_mesh, grid_normals

    pattern = checkerboard_pattern(grid_mesh(12, 10, bend=3e-4))
    panels = thicken_pattern(pattern, grid_normals(pattern.vertices, 3e-4), 8.0)
    path = tmp_path / "kit.step"
    write_step_direct(path, panels, chunk=10)
    size = path.stat().st_size

    def peak(fn):
        tracemalloc.start()
        try:
            out = fn()
            return out, tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    blocks, blockwise = peak(lambda: faceted_solid_volumes_file(path, chunk_bytes=1 << 16))
    whole, textwise = peak(lambda: faceted_solid_volumes(path.read_text()))
    assert blocks == whole and len(blocks[0]) == len(panels) > 200
    assert blockwise < size and blockwise < 0.25 * textwise


def test_an_edge_on_boundary_face_is_dropped_a_tilted_one_kept():
    """A boundary white triangle turned to stand 87 deg off the surface (its corner vertex
    lifted above the segment of its edge points) is dropped as edge-on; turned 30 deg it is
    kept, with its corners."""
    from checker_cad.fabrication.degenerate import EDGE_ON_DEG

    pattern, N = _flat_pattern()
    corner = next(i for i, f in enumerate(pattern.white) if len(f) == 3)
    tri = np.asarray(pattern.white[corner])
    P0 = pattern.vertices
    a, b = P0[tri[1]], P0[tri[2]]
    mid = 0.5 * (a + b)
    out = P0[tri[0]] - mid
    h = float(np.linalg.norm(out))
    got = {}
    for deg in (87.0, 30.0):
        t = np.radians(deg)  # the triangle's plane turned by ``deg`` about the edge-point line
        P = P0.copy()
        P[tri[0]] = mid + h * (np.cos(t) * out / h + np.sin(t) * np.array([0.0, 0.0, 1.0]))
        got[deg] = clean_faces(dataclasses.replace(pattern, vertices=P), N)
    assert EDGE_ON_DEG < 87.0
    assert [d["id"] for d in got[87.0].dropped] == [pattern.n_black + corner]
    assert got[87.0].dropped[0]["reason"].startswith("edge-on")
    assert not got[30.0].dropped
    assert len(got[30.0].pattern.white) == len(pattern.white)
