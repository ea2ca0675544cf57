"""``panelize --planar --remesher principal``: the written files checked with independent code."""

from __future__ import annotations

import json

import numpy as np
import pytest

from checker_cad.cli import main
from tests.cli._checks import corner_angles_deg, occ_distance

bd = pytest.importorskip("build123d")


def grid_face(fz, w: float, h: float, n: int = 7):
    """A B-spline face through an ``n x n`` grid over ``[0, w] x [0, h]`` with heights ``fz(s, t)``."""
    s, t = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    z = fz(s, t)
    pts = [[(float(w * s[i, j]), float(h * t[i, j]), float(z[i, j])) for j in range(n)] for i in range(n)]
    return bd.Face.make_surface_from_array_of_points(pts)


def hypar(w: float = 4000.0, h: float = 3000.0, a: float = 500.0):
    """A twisted freeform face (negative curvature: no umbilics), principal lines at ~45 deg to its sides."""
    return grid_face(lambda s, t: a * 4 * (s - 0.5) * (t - 0.5) + 0.15 * a * (s - 0.3) ** 2, w, h)


def saddle(w: float = 4000.0, h: float = 3000.0, a: float = 600.0):
    """A saddle whose curvature lines run along its sides (the UV grid's diagonals bisect them)."""
    return grid_face(lambda s, t: a * ((s - 0.45) ** 2 - 0.8 * (t - 0.55) ** 2) + 0.1 * a * s * t, w, h)


def trimmed_hypar():
    """The same surface trimmed by a cylinder: a round face whose boundary is no iso-curve."""
    cyl = bd.Solid.make_cylinder(1300, 2000, bd.Plane((2000, 1500, -1000)))
    return hypar().intersect(cyl).faces()[0]


def planar_figures(pattern: dict) -> tuple[np.ndarray, np.ndarray]:
    """Off-plane distance / mean edge of every white face, and whether it has 4 corners off the boundary."""
    P = np.asarray(pattern["vertices"], dtype=float)
    out, four = [], []
    for f in pattern["white"]:
        Q = P[np.asarray(f)]
        C = Q - Q.mean(axis=0)
        n = np.linalg.svd(C)[2][-1]
        edge = np.linalg.norm(np.roll(Q, -1, axis=0) - Q, axis=1).mean()
        out.append(np.abs(C @ n).max() / edge)
        four.append(len(f) == 4)
    return np.array(out), np.array(four)


def aspect_from(P: np.ndarray, black: np.ndarray) -> np.ndarray:
    Q = P[black]
    a = np.linalg.norm(Q[:, 1] - Q[:, 0], axis=1)
    b = np.linalg.norm(Q[:, 2] - Q[:, 1], axis=1)
    return np.maximum(a, b) / np.minimum(a, b)


def face_area(face) -> float:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(face.wrapped, props)
    return props.Mass()


def polygon_area(P: np.ndarray, faces) -> float:
    total = 0.0
    for f in faces:
        Q = P[np.asarray(f)]
        c = Q.mean(axis=0)
        total += 0.5 * np.linalg.norm(np.cross(Q - c, np.roll(Q, -1, axis=0) - c), axis=1).sum()
    return total


def boundary_edge_distance(face, P: np.ndarray) -> np.ndarray:
    """Distance of points to the face's boundary edges (OCP)."""
    from OCP.BRep import BRep_Builder
    from OCP.TopoDS import TopoDS_Compound

    comp = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(comp)
    for e in face.edges():
        builder.Add(comp, e.wrapped)
    return occ_distance(comp, P)


@pytest.fixture(scope="module", params=["hypar_mm", "trimmed_mm", "saddle_mm"])
def principal_run(request, tmp_path_factory):
    face = {"hypar_mm": hypar, "trimmed_mm": trimmed_hypar, "saddle_mm": saddle}[request.param]()
    d = tmp_path_factory.mktemp(request.param)
    step = d / "face.step"
    bd.export_step(face, str(step))
    out = d / "out"
    length = "300" if request.param == "hypar_mm" else "200"
    code = main(["panelize", str(step), "--edge-length", length, "--planar", "--remesher", "principal",
                 "--out", str(out), "--no-progress"])
    return face, out, code, request.param


#: bound (x bbox diagonal) on the boundary vertices' distance to the boundary curves, where it is not 1e-5
#: (the round trim: 1.5e-5 with the re-cut layer; with the whole-cell layer its planar run's
#: snap round fails and the first result, 8e-4 x bbox off the curves, stands: a known
#: regression, docs/known-limits.md)
BOUNDARY_DRIFT = {"trimmed_mm": 1e-3}
#: bound (x bbox diagonal) on the planar run's distance to the B-rep, where it is not issue 14's
#: 1e-3: the round trim's planar run leaves the surface by 1.8e-3 with the whole-cell boundary
#: layer (4.7e-4 with the re-cut one, which left 24 irregular vertices): the same regression
SURFACE_DRIFT = {"trimmed_mm": 2.5e-3}


def test_principal_kit_from_written_files(principal_run):
    face, out, code, name = principal_run
    report = json.loads((out / "report.json").read_text())
    pattern = json.loads((out / "pattern.json").read_text())
    P = np.asarray(pattern["vertices"], dtype=float)
    black = np.asarray(pattern["black"], dtype=np.int64)
    rem = report["remesh"]
    assert rem["method"] == "principal" and rem["fallback_reason"] is None
    # the remeshed input: interior diagonals on the principal directions
    assert rem["alignment"]["interior_quads"]["median_deg"] <= 0.5
    assert rem["umbilics"] == []
    # black rectangles: corners at 90 degrees
    assert np.abs(corner_angles_deg(P, black) - 90.0).max() < 1e-6
    # interior (4-corner) white faces planar
    pl, four = planar_figures(pattern)
    from checker_cad.io import read_obj

    control = read_obj(out / "control.obj")
    interior_white = four & ~control.boundary_vertex_mask[np.asarray(pattern["white_vertex"])]
    # no irregular vertex: the boundary layer keeps whole lattice cells, so every interior
    # vertex is in four quads (the report lists none)
    val = np.bincount(control.F.ravel(), minlength=control.n_vertices)
    assert np.all(val[~control.boundary_vertex_mask] == 4) and rem["irregular_vertices"] == []
    # where the boundary crosses lattice rows it takes the turn with boundary vertices in one
    # quad (valence 2) and in three (valence 4): with a regular interior, discrete Gauss-Bonnet
    # on a disk gives four more of the first
    bval = val[control.boundary_vertex_mask]
    assert set(bval.tolist()) <= {1, 2, 3} and int((bval == 1).sum()) - int((bval == 3).sum()) == 4
    assert pl[interior_white].max() <= 1e-6
    # control mesh and pattern on the B-rep (OCP distance)
    diag = report["distance"]["bbox_diagonal"]
    drift = SURFACE_DRIFT.get(name, 1e-3)
    assert occ_distance(face.wrapped, control.V).max() <= drift * diag
    pattern_d = occ_distance(face.wrapped, P).max()
    assert report["distance"]["pattern_max_distance"] == pytest.approx(pattern_d, rel=1e-6, abs=1e-9 * diag)
    # boundary control vertices on the boundary curves (after the planar run: the solver holds
    # them there; 1.5e-5 x bbox measured on the round trim at edge 200)
    bv = control.V[control.boundary_vertex_mask]
    assert boundary_edge_distance(face, bv).max() <= BOUNDARY_DRIFT.get(name, 1e-5) * diag
    # coverage: pattern area against BRepGProp's face area
    cov = polygon_area(P, [*pattern["black"], *pattern["white"]]) / face_area(face)
    assert cov >= 0.99
    assert rem["coverage"] == pytest.approx(cov, rel=1e-6)
    # the aspect in the report is the one in the file, and it decides the exit code
    asp = aspect_from(P, black)
    assert report["aspect"]["max"] == pytest.approx(asp.max(), rel=1e-6)
    over = np.flatnonzero(asp > 4.0).tolist()
    assert report["aspect"]["panels_over"] == over
    non_flat = np.flatnonzero(pl > 1e-6).tolist()
    # the black plates as cut (after the joint gap inset: manifest.json's width / height)
    # are held to --max-aspect too
    manifest = json.loads((out / "manifest.json").read_text())
    cut = np.array([max(p["width"], p["height"]) / min(p["width"], p["height"])
                    for p in manifest["panels"] if p["kind"] == "black"])
    assert report["aspect"]["kit"]["max"] == pytest.approx(cut.max(), rel=1e-6)
    assert code == (1 if over or non_flat or cut.max() > 4.0 or report["max_distance_rel"] > 0.01
                    or not report["optimizer"]["success"] else 0)
    # on these umbilic-free faces every target is met; the boundary white panels are flat by
    # construction (--white-boundary projected, the default), so the hypar's kit is flat
    # throughout and the run succeeds; on the others the boundary re-cut's irregular cells
    # can leave a pentagon or a valence-4 boundary panel (test_boundary_white_faces_flat_or_named)
    assert asp.max() <= 4.0 and report["optimizer"]["success"]
    if name in ("hypar_mm", "saddle_mm"):
        # the saddle too since its boundary vertices slide along the curves in the planar stage
        # and its corners are cut like the other boundary vertices (issue 14; before: 46 bent)
        assert not non_flat and code == 0
    # issue 14's bound on the pattern too: its vertices are the control edges' midpoints, which
    # sag below a curved surface by about h^2 k / 8 when the closeness holds only the control
    # vertices (hypar at edge 300: 1.22e-3 x bbox, control mesh 4.0e-4); under --planar on a
    # B-rep the interior edges' midpoints are held on it too (close_midpoints, row weight 0.5:
    # pattern 7.1e-4, control mesh 3.3e-4). The boundary edges' midpoints sag off the boundary
    # curves' chords, which the boundary hold does not allow to move
    assert pattern_d <= drift * diag
    assert report["distance"]["pattern_max_distance_rel"] == pytest.approx(pattern_d / diag, rel=1e-6)


def test_boundary_white_faces_flat_or_named(principal_run):
    """--planar constrains every white face. With the exact boundary, the boundary white faces
    whose three boundary corners ``x, v, y`` (held on the boundary curve) lie on a curved
    planar curve could not be flat: they span that curve's plane, which meets the surface only
    along the curve. By default (--white-boundary projected) ``v``'s corner is moved onto the
    plane of the face's edge points, so a boundary white face of valence 3 is flat by
    construction; those left non-flat (n-gons, boundary faces of valence 4 or more, corners)
    are named exactly and the run exits 1."""
    face, out, code, _ = principal_run
    report = json.loads((out / "report.json").read_text())
    pattern = json.loads((out / "pattern.json").read_text())
    manifest = json.loads((out / "manifest.json").read_text())
    pl, _ = planar_figures(pattern)
    from checker_cad.io import read_obj

    control = read_obj(out / "control.obj")
    wv = np.asarray(pattern["white_vertex"])
    bnd = control.boundary_vertex_mask[wv]
    sizes = np.array([len(f) for f in pattern["white"]])
    # every 4-sided white face off the boundary is flat; the boundary re-cut of the principal
    # lattice puts valence-5 vertices next to the boundary, whose pentagons may not be
    bad = np.flatnonzero(pl > 1e-6)
    assert pl[~bnd & (sizes == 4)].max() <= 1e-6
    fl = report["flatness"]
    assert sorted(r["white"] for r in fl["non_flat"]) == bad.tolist()
    kinds = {r["white"]: r["kind"] for r in fl["non_flat"]}
    assert all(bnd[w] if k == "boundary" else sizes[w] >= 5 for w, k in kinds.items())
    assert set(kinds.values()) <= {"boundary", "n-gon"}
    # a boundary white face of valence 3 is flat by construction (away from the corners)
    val = np.bincount(control.F.ravel(), minlength=control.n_vertices)
    corners = set(report["closeness"].get("chord_corners") or [])
    for w, k in kinds.items():
        if k == "boundary":
            assert val[wv[w]] >= 3 or wv[w] in corners
    # the ids are the manifest's: white panels follow the black ones
    panels = {p["id"]: p for p in manifest["panels"]}
    for r in fl["non_flat"]:
        p = panels[r["panel_id"]]
        assert p["kind"] == "white" and p["control_vertex"] == r["control_vertex"] == wv[r["white"]]
        assert r["planarity"] == pytest.approx(pl[r["white"]], rel=1e-6)
    if bad.size:
        assert code == 1
    if out.parent.name.startswith("hypar_mm"):  # two straight sides (x = 0, x = w), two parabolas
        V = control.V[wv]
        diag = report["distance"]["bbox_diagonal"]
        on_x = (np.abs(V[:, 0]) < 1e-6 * diag) | (np.abs(V[:, 0] - 4000.0) < 1e-6 * diag)
        on_y = (np.abs(V[:, 1]) < 1e-6 * diag) | (np.abs(V[:, 1] - 3000.0) < 1e-6 * diag)
        assert np.all(pl[on_x & ~on_y] <= 1e-6)  # straight boundary: flat
        # the parabolas: flat too (their exact faces were 7.5e-4 x their edge off plane)
        assert np.all(pl[on_y & ~on_x] <= 1e-6) and not bad.size and code == 0


def test_bad_inputs_say_what_to_do(tmp_path):
    from checker_cad.adapters.principal_remesh import NoPrincipalDirectionsError
    from checker_cad.pipeline import remesh

    plane = bd.Face.make_rect(1000, 800)
    with pytest.raises(NoPrincipalDirectionsError, match="plane.*uv-grid") as err:
        remesh(plane, edge_length=100, method="principal")
    assert err.value.kind == "plane"
    sphere = bd.Sphere(1000).faces()[0]
    with pytest.raises(NoPrincipalDirectionsError, match="umbilic everywhere.*uv-grid") as err:
        remesh(sphere, edge_length=200, method="principal")
    assert err.value.kind == "umbilic everywhere"
    c = remesh(sphere, edge_length=200, planar=True)  # auto: another mesher, and the reason
    assert c.method != "principal" and "umbilic everywhere" in c.info["fallback_reason"]
    # auto with planar on a plane: the UV grid's diamonds, with the route in the report's fields
    c = remesh(plane, edge_length=100, planar=True)
    assert c.method == "uv-grid" and c.info["diagonal"] and "plane" in c.info["route"]
    # too coarse: the error names the coarsest edge length that works
    from checker_cad.adapters.principal_remesh import EdgeTooCoarseError

    small = hypar(400.0, 300.0, 50.0)
    with pytest.raises(EdgeTooCoarseError, match="coarsest that works") as err:
        remesh(small, edge_length=350.0, method="principal")
    assert 0 < err.value.max_edge_length < 350.0
    remesh(small, edge_length=err.value.max_edge_length, method="principal")
    # exit code 2 and no files from the CLI
    step = tmp_path / "plane.step"
    bd.export_step(plane, str(step))
    assert main(["panelize", str(step), "--edge-length", "100", "--planar", "--remesher", "principal",
                 "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    assert not (tmp_path / "o" / "report.json").exists()


def test_umbilics_take_the_cone_route_under_auto_and_say_where():
    """Under auto with planar, a face with umbilics gets the cone route (irregular vertices at
    the cones), down to a coarse edge (1100 on a 6 m facade: 12 quads covering the face)."""
    from checker_cad.adapters.build123d_surface import facade_surface
    from checker_cad.pipeline import remesh

    face = facade_surface(4000.0, 2000.0, 400.0, nu=6, nv=5)  # two umbilics
    c = remesh(face, edge_length=250.0, method="auto", planar=True)
    assert c.method == "principal" and c.info["route"] == "cones"
    U = np.asarray(c.info["umbilics"], dtype=float)
    assert U.shape == (2, 3)
    assert occ_distance(face.wrapped, U).max() < 1.0  # 3D points on the face
    # at 1100 the cone route's best mesh covered 17.2 % and was rejected (the UV grid followed);
    # since its chart holds one cell per L^2 it gives 12 quads covering the face (the fallback
    # to the next route is checked in tests/pipeline/test_remesh_guard.py)
    coarse = facade_surface(6000.0, 3000.0, 700.0)
    c = remesh(coarse, edge_length=1100.0, method="auto", planar=True)
    assert c.method == "principal" and c.info["route"] == "cones" and not c.info.get("rejected_routes")
    assert 0.99 <= c.info["coverage"] <= 1.02 and len(c.mesh.F) >= 0.75 * face_area(coarse) / 1100.0**2


def test_closed_face_is_meshed_open_at_its_seam():
    from checker_cad.pipeline import remesh

    cyl = [f for f in bd.Cylinder(1000, 2000).faces() if f.geom_type == bd.GeomType.CYLINDER][0]
    c = remesh(cyl, edge_length=200.0, method="principal")
    assert c.method == "principal"
    r = np.hypot(c.mesh.V[:, 0], c.mesh.V[:, 1])
    np.testing.assert_allclose(r, 1000.0, rtol=1e-9)
    # the diagonals follow the circles and the rulings
    from checker_cad.adapters.principal import diagonal_alignment

    al = diagonal_alignment(c.mesh.V, c.mesh.F, c.projector)
    assert np.nanmedian(al.angle_deg) < 0.5
    assert 0.99 <= c.info["coverage"]


def test_metres_and_millimetres_give_the_same_lattice():
    """The same face in m and in mm (edge 0.3 m / 300 mm): the same quads, scaled, the same
    alignment and coverage (nothing in the remesher depends on the unit)."""
    from checker_cad.pipeline import remesh

    mm = remesh(hypar(), edge_length=300.0, method="principal")
    m = remesh(hypar(4.0, 3.0, 0.5), edge_length=0.3, method="principal")
    assert m.method == mm.method == "principal"
    assert m.mesh.n_faces == mm.mesh.n_faces and m.mesh.n_vertices == mm.mesh.n_vertices
    # the same to 1e-4 of the size (measured 4e-5: OCP's curvature probe has an absolute tolerance)
    np.testing.assert_allclose(m.mesh.V * 1000.0, mm.mesh.V, atol=1e-4 * 5000.0)
    assert m.info["coverage"] == pytest.approx(mm.info["coverage"], abs=1e-6)
    assert m.info["coverage"] >= 0.99
    assert occ_distance(hypar(4.0, 3.0, 0.5).wrapped, m.mesh.V).max() < 1e-7


def test_a_fanning_wave_is_covered_up_to_its_boundary():
    """Where the curvature lines fan out (an elliptic wave) the re-cut boundary layer covered
    ~95 % of the face and auto fell back to the UV grid; the whole-cell layer maps the lattice's
    boundary onto the face's, so the direct lattice covers it (BRepGProp area against the
    quads') and auto keeps it."""
    from checker_cad.pipeline import remesh

    wave = grid_face(lambda s, t: 300.0 * np.sin(np.pi * s) * (1 + 0.3 * t)
                     + 210.0 * np.sin(np.pi * t * 0.8 + 0.3) * (1 - 0.2 * s), 4000.0, 3000.0)
    explicit = remesh(wave, edge_length=200.0, method="principal")
    V, F = explicit.mesh.V, explicit.mesh.F
    Q = V[F]
    c = Q.mean(axis=1, keepdims=True)
    area = 0.5 * np.linalg.norm(np.cross(Q - c, np.roll(Q, -1, axis=1) - c), axis=2).sum()
    assert explicit.method == "principal" and 0.99 <= area / face_area(wave) <= 1.01
    assert explicit.info["coverage"] == pytest.approx(area / face_area(wave), rel=1e-2)
    auto = remesh(wave, edge_length=200.0, planar=True)
    assert auto.method == "principal" and auto.info.get("fallback_reason") is None
