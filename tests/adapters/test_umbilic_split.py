"""The principal remesher on faces with umbilics (cut through them, one lattice per patch):
the umbilics located exactly, the cuts, and a ``panelize --planar`` run checked from its files."""

from __future__ import annotations


import numpy as np
import pytest

from tests.cli._checks import corner_angles_deg, occ_distance
from tests.cli.test_panelize_principal import boundary_edge_distance, face_area, planar_figures, polygon_area

bd = pytest.importorskip("build123d")


def loft3(w: float = 3000.0, d: float = 2000.0):
    """A freeform face lofted through three splines (mm), with one umbilic."""
    from OCP.BRepOffsetAPI import BRepOffsetAPI_ThruSections

    ts = BRepOffsetAPI_ThruSections(False, False)
    for j, y in enumerate((0.0, d / 2, d)):
        amp, ph = (300.0, -250.0, 350.0)[j], (0.0, 0.9, 1.7)[j]
        pts = [bd.Vector(x, y, amp * np.sin(np.pi * x / w * 1.3 + ph) + 150 * np.cos(2 * np.pi * y / d))
               for x in np.linspace(0, w, 6)]
        ts.AddWire(bd.Wire([bd.Edge.make_spline(pts)]).wrapped)
    ts.Build()
    return bd.Shell(ts.Shape()).faces()[0]


def bump(w: float = 3000.0, h: float = 2000.0, a: float = 400.0):
    """An off-centre elliptic bump on a B-spline grid face: an umbilic near its top."""
    s, t = np.meshgrid(np.linspace(0, 1, 9), np.linspace(0, 1, 9), indexing="ij")
    z = a * np.exp(-((s - 0.45) ** 2 / 0.08 + (t - 0.5) ** 2 / 0.12)) + 80 * s * t
    pts = [[(float(w * s[i, j]), float(h * t[i, j]), float(z[i, j])) for j in range(9)] for i in range(9)]
    return bd.Face.make_surface_from_array_of_points(pts)


def curvature_gap(face, P: np.ndarray) -> np.ndarray:
    """``|k1 - k2|`` (OCP) at the surface points closest to ``P``, times the bbox diagonal."""
    from OCP.BRep import BRep_Tool
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.GeomLProp import GeomLProp_SLProps
    from OCP.gp import gp_Pnt

    surf = BRep_Tool.Surface_s(face.wrapped)
    props = GeomLProp_SLProps(surf, 2, 1e-9)
    out = []
    for p in P:
        u, v = GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, p)), surf).LowerDistanceParameters()
        props.SetParameters(u, v)
        out.append(abs(props.MaxCurvature() - props.MinCurvature()))
    bb = face.bounding_box()
    return np.array(out) * float(np.linalg.norm([bb.size.X, bb.size.Y, bb.size.Z]))


def cut_distance(face, seams: dict, P: np.ndarray) -> np.ndarray:
    """Distance (OCP) of points to the iso-curves the face was cut along."""
    from OCP.BRep import BRep_Builder, BRep_Tool
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge
    from OCP.TopoDS import TopoDS_Compound

    surf = BRep_Tool.Surface_s(face.wrapped)
    u0, u1, v0, v1 = surf.Bounds()
    comp = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(comp)
    for c in seams["parameters"]:
        curve, a, b = (surf.UIso(c), v0, v1) if seams["axis"] == "u" else (surf.VIso(c), u0, u1)
        builder.Add(comp, BRepBuilderAPI_MakeEdge(curve, a, b).Edge())
    return occ_distance(comp, P)


@pytest.mark.parametrize("make", [loft3, bump], ids=["loft", "bump"])
def test_umbilics_are_located_exactly(make):
    from checker_cad.adapters.principal_remesh import UmbilicError, principal_quad_mesh
    from checker_cad.adapters.umbilic_split import UMBILIC_GAP, refine_umbilics

    face = make()
    with pytest.raises(UmbilicError) as err:
        principal_quad_mesh(face, edge_length=150.0)
    rough = err.value.umbilics
    uv, X, gap = refine_umbilics(face.wrapped, rough, max_iter=400)
    assert X.shape == rough.shape and uv.shape == (len(X), 2)
    assert occ_distance(face.wrapped, X).max() < 1e-6 * 3000.0  # on the face
    # the refined gap is the one OCP gives there (independent evaluation)
    np.testing.assert_allclose(curvature_gap(face, X), gap, rtol=1e-2, atol=1e-9)
    true = gap < UMBILIC_GAP
    assert true.sum() >= 1
    # the sampled estimate is off by up to an edge length; the refined point is an umbilic
    assert (curvature_gap(face, rough[true]) > 1e3 * gap[true]).all()
    assert np.linalg.norm(X[true] - rough[true], axis=1).max() < 2 * 150.0
    # estimates that refine to no umbilic are boundary noise: next to the face's boundary
    if (~true).any():
        assert boundary_edge_distance(face, X[~true]).max() < 150.0


def test_cuts_pick_the_wider_axis_and_refuse_narrow_patches():
    from checker_cad.adapters.principal_remesh import UmbilicError
    from checker_cad.adapters.umbilic_split import cut_parameters

    bounds, scale = (0.0, 1.0, 0.0, 1.0), (4000.0, 2000.0)
    axis, vals = cut_parameters(np.array([[0.3, 0.5], [0.6, 0.52]]), bounds, scale, 200.0)
    # u cuts leave patches 1200 / 1200 / 1600 wide; v cuts would leave a 40 wide one
    assert axis == 0 and np.allclose(vals, [0.3, 0.6])
    axis, vals = cut_parameters(np.array([[0.5, 0.5], [0.5, 0.5 + 1e-12]]), bounds, scale, 200.0)
    assert axis == 0 and len(vals) == 1  # one iso-curve through both
    with pytest.raises(UmbilicError, match="cannot be cut apart"):
        cut_parameters(np.array([[0.05, 0.04]]), bounds, scale, 200.0)


@pytest.fixture
def split_route(monkeypatch):
    """``method="principal"`` takes the cut (split) route: the cone route is switched off."""
    from checker_cad.pipeline import remeshing

    monkeypatch.setattr(remeshing, "_cones_or_reason", lambda *a: "the cone route is off in this test")


def test_split_patches_cover_the_face_and_meet_on_the_cuts(split_route):
    from checker_cad.adapters.build123d_surface import facade_surface
    from checker_cad.pipeline import remesh

    face = facade_surface(4000.0, 2000.0, 400.0, nu=6, nv=5)  # two umbilics
    c = remesh(face, edge_length=200.0, method="principal")
    assert c.method == "principal" and c.info["route"] == "split" and c.info["n_patches"] == 3
    assert c.info["seams"]["axis"] == "u" and len(c.info["seams"]["parameters"]) == 2
    U = np.asarray(c.info["umbilics"])
    assert U.shape == (2, 3) and curvature_gap(face, U).max() < 1e-4
    # one edge-connected component per patch, every vertex on the face
    from checker_cad.mesh.topology import surface_topology

    assert surface_topology(c.mesh.F, c.mesh.n_vertices).n_components == 3
    assert occ_distance(face.wrapped, c.mesh.V).max() < 1e-6 * 4500.0
    # the umbilics lie on patch boundaries: a boundary vertex of the control mesh within an
    # edge length of each, and the cut lattice follows the principal directions inside
    bv = c.mesh.V[c.mesh.boundary_vertex_mask]
    assert np.min(np.linalg.norm(bv[:, None] - U[None], axis=2), axis=0).max() < 200.0
    from checker_cad.adapters.principal import diagonal_alignment

    ang = diagonal_alignment(c.mesh.V, c.mesh.F, c.projector).angle_deg
    inner = ~c.mesh.boundary_vertex_mask[c.mesh.F].any(axis=1) & np.isfinite(ang)
    # (the field is smoothed where |k1 - k2| is under half its maximum: 0.65 deg measured;
    # 0.3 deg with less smoothing, but then planar runs on the loft stall at 4e-3)
    assert np.median(ang[inner]) < 1.0
    assert 0.98 <= c.info["coverage"] <= 1.01


def test_auto_takes_the_cone_route_and_reports_the_exact_umbilics():
    from checker_cad.adapters.build123d_surface import facade_surface
    from checker_cad.pipeline import remesh

    face = facade_surface(4000.0, 2000.0, 400.0, nu=6, nv=5)
    c = remesh(face, edge_length=200.0, method="auto", planar=True)
    assert c.method == "principal" and c.info["route"] == "cones"
    U = np.asarray(c.info["umbilics"])
    assert U.shape == (2, 3) and curvature_gap(face, U).max() < 1e-4


def read_obj_plain(path) -> tuple[np.ndarray, np.ndarray]:
    """``V, F`` of an OBJ file, parsed here (not with the package's reader)."""
    V, F = [], []
    for line in open(path):
        parts = line.split()
        if parts and parts[0] == "v":
            V.append([float(x) for x in parts[1:4]])
        elif parts and parts[0] == "f":
            F.append([int(x.split("/")[0]) - 1 for x in parts[1:]])
    return np.array(V), np.array(F, dtype=np.int64)


def test_loft_with_an_umbilic_from_written_files(tmp_path, split_route):
    """``--remesher principal`` on a loft with one umbilic: the cut lattices and a bounded planar
    run, written to files and checked with independent code. Measured at edge 150 (200 LM
    steps): interior white faces 3.6e-6 of their edge off plane (the UV grid of the same face:
    3.2e-2), black aspect up to 33 (UV grid: 147); the run does not converge (a quad far from
    the umbilic presses against the orientation limit)."""
    import json as _json

    from checker_cad.io import write_obj
    from checker_cad.io.pattern_json import write_pattern_json
    from checker_cad.pipeline import make_pattern, optimise, remesh

    face = loft3()
    c = remesh(face, edge_length=150.0, method="principal", planar=True)
    assert c.method == "principal" and c.info["route"] == "split" and c.info["n_patches"] == 2
    U = np.asarray(c.info["umbilics"])
    assert U.shape == (1, 3) and curvature_gap(face, U).max() < 1e-4
    write_obj(tmp_path / "control.obj", c.mesh)
    V, F = read_obj_plain(tmp_path / "control.obj")
    bb = face.bounding_box()
    diag = float(np.linalg.norm([bb.size.X, bb.size.Y, bb.size.Z]))
    # every vertex on the B-rep; boundary vertices on the boundary curves or on the cut
    assert occ_distance(face.wrapped, V).max() <= 1e-6 * diag
    e = np.sort(np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    uniq, cnt = np.unique(e, axis=0, return_counts=True)
    bvi = np.unique(uniq[cnt == 1])
    d_edge = boundary_edge_distance(face, V[bvi])
    d_cut = cut_distance(face, c.info["seams"], V[bvi])
    assert np.minimum(d_edge, d_cut).max() <= 1e-5 * diag
    assert (d_cut <= 1e-5 * diag).sum() >= 10  # both sides of the cut have vertices on it
    # an umbilic on the cut: a boundary vertex of each side within an edge length of it
    assert np.linalg.norm(V[bvi][d_cut <= 1e-5 * diag] - U[0], axis=1).min() < 150.0
    # coverage of the control mesh against BRepGProp (quads split into triangles)
    cov = polygon_area(V, F) / face_area(face)
    assert 0.97 <= cov <= 1.01
    # irregular vertices (interior, valence != 4) are the ones reported
    val = np.bincount(F.ravel(), minlength=len(V))
    interior = np.setdiff1d(np.arange(len(V)), bvi)
    assert len(c.info["irregular_vertices"]) == int((val[interior] != 4).sum())
    # a bounded planar run, its pattern written and re-read
    opt = optimise(c, planar=True, max_iter=200)
    pattern, _, _ = make_pattern(opt.mesh, projector=c.projector)
    write_pattern_json(tmp_path / "pattern.json", pattern)
    pj = _json.loads((tmp_path / "pattern.json").read_text())
    P = np.asarray(pj["vertices"], dtype=float)
    black = np.asarray(pj["black"], dtype=np.int64)
    assert np.abs(corner_angles_deg(P, black) - 90.0).max() < 1e-3
    pl, four = planar_figures(pj)
    on_b = np.isin(np.asarray(pj["white_vertex"]), bvi)
    assert np.median(pl[four & ~on_b]) < 1e-5
    assert occ_distance(face.wrapped, P).max() <= 1e-2 * diag
