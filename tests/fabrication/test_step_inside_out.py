"""Issue 15 item 2: a thin twisted sliver panel that OCP's STEP reader would read inside out
(negative volume, although every face is wound outward) is found before the STEP write."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("OCP")

from checker_cad.fabrication.step import read_inside_out  # noqa: E402

#: white panel 1237 of a filleted bracket's kit (issue 15 corpus, bracket.step at edge 6.14):
#: 0.143 mm^3 in a 3 x 3.5 x 0.73 box; OCP re-read it from kit.step with volume -0.143
SLIVER_V = np.array([
    [87.128291862, 65.118779685, 10.004703342], [88.054239965, 65.616585138, 10.196954005],
    [90.122368619, 62.119999907, 9.999711102], [89.244250613, 64.244250613, 10.003417862],
    [90.122368619, 62.119999907, 10.528977588], [88.054239965, 65.616585138, 10.726220491],
    [87.128291862, 65.118779685, 10.533969828], [89.244250613, 64.244250613, 10.532684348]])
SLIVER_FACES = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [7, 4, 6], [2, 4, 7, 3], [1, 5, 4, 2],
                [0, 6, 5, 1], [3, 7, 6, 0]]
CUBE_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                   [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=float)
CUBE_FACES = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]


def _panel(pid: int, V: np.ndarray, faces: list[list[int]], volume: float | None = None):
    tris = np.array([[f[0], f[k], f[k + 1]] for f in faces for k in range(1, len(f) - 1)])
    a, b, c = V[tris[:, 0]], V[tris[:, 1]], V[tris[:, 2]]
    signed = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6)
    assert signed > 0  # the faces are wound outward
    return SimpleNamespace(id=pid, kind="white", V=V, faces=[np.asarray(f) for f in faces],
                           F=tris, volume=signed if volume is None else volume)


def _ocp_volume_after_step_round_trip(panel, tmp_path) -> float:
    """Independent check: OCP's own writer and reader, then its volume."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Reader, STEPControl_Writer

    from checker_cad.fabrication.step import panel_solid

    path = str(tmp_path / "one.step")
    writer = STEPControl_Writer()
    writer.Transfer(panel_solid(panel), STEPControl_AsIs)
    writer.Write(path)
    reader = STEPControl_Reader()
    reader.ReadFile(path)
    reader.TransferRoots()
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(reader.OneShape(), props)
    return float(props.Mass())


def test_the_sliver_is_found_and_a_small_cube_is_not(tmp_path):
    sliver = _panel(1237, SLIVER_V, SLIVER_FACES)
    assert sliver.volume == pytest.approx(0.14298, rel=1e-3)
    small_cube = _panel(5, CUBE_V * 0.5, CUBE_FACES)  # thin by volume, but a plain solid
    big = [_panel(10 + k, CUBE_V * 3 + [4 * k, 0, 0], CUBE_FACES) for k in range(4)]
    assert read_inside_out([sliver, small_cube, *big]) == [0]
    assert read_inside_out(big) == []
    # OCP itself: the cube survives a STEP round trip; whether the sliver does depends on
    # OCP's healing of what it reads (the kit's file flipped it), so only the cube is asserted
    assert _ocp_volume_after_step_round_trip(small_cube, tmp_path) == pytest.approx(0.125)
