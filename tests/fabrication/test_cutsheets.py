"""cutsheets.dxf, panels/ and kit_preview.png, re-read with ezdxf, trimesh and matplotlib."""

from __future__ import annotations

import numpy as np
import pytest

ezdxf = pytest.importorskip("ezdxf")
trimesh = pytest.importorskip("trimesh")

from checker_cad.errors import ExportError  # noqa: E402
from checker_cad.fabrication import thicken_pattern  # noqa: E402
from checker_cad.fabrication.congruence import congruence_classes  # noqa: E402
from checker_cad.fabrication.cutsheets import write_cutsheets  # noqa: E402
from checker_cad.fabrication.nesting import nest_rectangles  # noqa: E402
from checker_cad.fabrication.panel_stls import write_panel_stls  # noqa: E402

from tests.fabrication.kitfab_cases import flat_normals, tiler_pattern  # noqa: E402


@pytest.fixture(scope="module")
def kit(tmp_path_factory):
    pattern = tiler_pattern(tmp_path_factory.mktemp("tile"), "12gon:1")
    panels = thicken_pattern(pattern, flat_normals(pattern), 0.2)
    return panels, congruence_classes(panels)


def _area_3d(P):
    c = P.mean(axis=0)
    return 0.5 * np.linalg.norm(np.cross(P - c, np.roll(P, -1, axis=0) - c).sum(axis=0))


def _shoelace(Q):
    x, y = Q[:, 0], Q[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def test_cutsheets_reread_closed_outlines_matching_the_panels(kit, tmp_path):
    panels, classes = kit
    path = tmp_path / "cutsheets.dxf"
    sheet = (6.0, 3.0)
    info = write_cutsheets(path, panels, classes, sheet=sheet, spacing=0.05)
    assert info["n_outlines"] == len(panels) and info["n_skipped"] == 0  # a flat facade
    doc = ezdxf.readfile(path)
    msp = doc.modelspace()
    layers = {c.name for c in classes.classes}
    assert layers <= {layer.dxf.name for layer in doc.layers}
    outlines = [e for e in msp.query("LWPOLYLINE") if e.dxf.layer in layers]
    sheets = [e for e in msp.query("LWPOLYLINE") if e.dxf.layer == "SHEETS"]
    assert len(outlines) == len(panels) and len(sheets) == info["n_sheets"] >= 2
    labels = {e.dxf.text.split()[0]: np.array(e.dxf.align_point)[:2]
              for e in msp.query("TEXT") if e.dxf.layer == "LABELS"}
    assert set(labels) == {str(p.id) for p in panels}
    names = dict(zip((p.id for p in panels), classes.names()))
    boxes = [np.array([(x, y) for x, y, *_ in s.get_points()]) for s in sheets]
    seen = {}
    for e in outlines:
        assert e.closed
        Q = np.array([(x, y) for x, y, *_ in e.get_points()])
        # the label inside the outline's box names the panel; its layer is the panel's class
        lab = [t for t, at in labels.items()
               if np.all(Q.min(0) - 1e-9 <= at) and np.all(at <= Q.max(0) + 1e-9)]
        pid = int(next(t for t in lab if names[int(t)] == e.dxf.layer))
        seen[pid] = Q
        p = panels[pid]
        k = len(p.pattern_face)
        assert len(Q) == k
        assert _shoelace(Q) == pytest.approx(_area_3d(p.V[:k]), rel=1e-9)  # unfolded, not flipped
        edges2 = np.linalg.norm(np.roll(Q, -1, 0) - Q, axis=1)
        edges3 = np.linalg.norm(np.roll(p.V[:k], -1, 0) - p.V[:k], axis=1)
        assert np.allclose(np.sort(edges2), np.sort(edges3), atol=1e-9)
        c = classes.classes[classes.panel_class[pid]]
        if c.kind == "black":
            assert sorted(edges2[:2]) == pytest.approx([c.height, c.width], abs=1e-9)
        # inside one sheet, at least the spacing from its border
        inside = [b for b in boxes if np.all(Q.min(0) >= b.min(0) + 0.05 - 1e-9)
                  and np.all(Q.max(0) <= b.max(0) - 0.05 + 1e-9)]
        assert len(inside) == 1
    assert len(seen) == len(panels)


def test_cutsheets_are_byte_reproducible_and_refuse_a_small_sheet(kit, tmp_path):
    panels, classes = kit
    a, b = tmp_path / "a.dxf", tmp_path / "b.dxf"
    write_cutsheets(a, panels, classes, sheet=(6.0, 3.0))
    write_cutsheets(b, panels, classes, sheet=(6.0, 3.0))
    assert a.read_bytes() == b.read_bytes()
    with pytest.raises(ExportError, match="do not fit"):
        write_cutsheets(tmp_path / "c.dxf", panels, classes, sheet=(1.0, 1.0))
    assert not (tmp_path / "c.dxf").exists()


@pytest.mark.parametrize("method", ["rectpack", "shelf"])
def test_nesting_places_every_rectangle_apart_on_its_sheet(method):
    if method == "rectpack":
        pytest.importorskip("rectpack")
    rng = np.random.default_rng(1)
    sizes = rng.uniform(0.5, 4.0, (300, 2))
    sizes[:5] = [9.5, 0.3]  # only fits lying along x
    nest = nest_rectangles(sizes, (10.0, 6.0), spacing=0.1, method=method)
    wh = np.where(nest.turned[:, None], sizes[:, ::-1], sizes)
    lo, hi = nest.origin, nest.origin + wh
    assert np.all(lo >= 0.1 - 1e-9) and np.all(hi <= np.array([10.0, 6.0]) - 0.1 + 1e-9)
    for s in range(nest.n_sheets):
        i = np.flatnonzero(nest.sheet == s)
        a, b = lo[i], hi[i]
        apart = ((a[:, None, 0] >= b[None, :, 0] + 0.1 - 1e-9) | (b[:, None, 0] + 0.1 - 1e-9 <= a[None, :, 0])
                 | (a[:, None, 1] >= b[None, :, 1] + 0.1 - 1e-9) | (b[:, None, 1] + 0.1 - 1e-9 <= a[None, :, 1]))
        np.fill_diagonal(apart, True)
        assert apart.all()
    assert nest.n_sheets >= np.ceil(np.prod(sizes, 1).sum() / 60.0)
    assert 0.3 < nest.utilisation(sizes) <= 1.0
    with pytest.raises(ValueError, match="do not fit"):
        nest_rectangles(np.array([[11.0, 7.0]]), (10.0, 6.0), method=method)


@pytest.mark.parametrize("per", ["class", "panel"])
def test_panel_stls_are_watertight_copies_of_the_panels(kit, tmp_path, per):
    panels, classes = kit
    info = write_panel_stls(tmp_path / "panels", panels, classes, per=per)
    files = sorted((tmp_path / "panels").glob("*.stl"))
    assert len(files) == info["n_files"] == (classes.n_classes if per == "class" else len(panels))
    for c in classes.classes[:6]:
        pid = int(c.members[0])
        name = f"{c.name}.stl" if per == "class" else f"{c.name}_{pid}.stl"
        mesh = trimesh.load(tmp_path / "panels" / name)
        assert mesh.is_watertight
        assert mesh.volume == pytest.approx(panels[pid].volume, rel=1e-5)  # float32 STL
        assert mesh.bounds[0] == pytest.approx([0, 0, 0], abs=1e-5)
        assert mesh.extents[2] == pytest.approx(0.2, rel=1e-5)  # lying flat on z = 0


def test_kit_preview_is_coloured_by_class(kit, tmp_path):
    import matplotlib.image as mpimg

    from checker_cad.fabrication.preview_kit import render_kit_preview

    panels, classes = kit
    info = render_kit_preview(tmp_path / "kit_preview.png", panels, classes, units="mm")
    img = mpimg.imread(tmp_path / "kit_preview.png")
    assert img.shape[0] > 300 and img.shape[1] > 300
    colours = np.unique((img[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 3 * classes.n_kind("black")
    assert info["scale_bar"] in (1.0, 2.0, 5.0) and info["n_faces"] >= len(panels)


def test_write_kit_adds_classes_cutsheets_panels_and_preview(tmp_path):
    import csv
    import json

    from checker_cad.fabrication import write_kit
    from checker_cad.io.checksums import sha256_file

    pattern = tiler_pattern(tmp_path / "tile", "12gon:1")
    out = tmp_path / "kit"
    write_kit(out, pattern, flat_normals(pattern), 0.1, units="model", step=False,
              options={"sheet": (6.0, 3.0)})
    m = json.loads((out / "manifest.json").read_text())
    assert m["classes"]["n_black_classes"] == 3
    counts = {c["name"]: c["count"] for c in m["classes"]["classes"]}
    assert sum(counts.values()) == m["n_panels"]
    named = [e["class"] for e in m["panels"]]
    assert {n: named.count(n) for n in counts} == counts
    assert m["cutsheets"]["n_sheets"] >= 1 and m["cutsheets"]["n_outlines"] == m["n_panels"]
    assert m["panel_stls"]["n_files"] == len(counts)
    stls = sorted(p.name for p in (out / "panels").iterdir())
    assert stls == sorted(f"{n}.stl" for n in counts)
    for name in ["cutsheets.dxf", "kit_preview.png", *(f"panels/{s}" for s in stls)]:
        assert m["sha256"][name] == sha256_file(out / name)
    rows = list(csv.reader((out / "manifest.csv").open()))
    assert [r[3] for r in rows[1:-1]] == named  # the BOM's class column


def test_curved_panels_are_left_off_the_cut_sheets(tmp_path):
    from checker_cad.mesh import checkerboard_pattern

    from tests.fabrication.test_panels import grid_mesh, grid_normals

    bend = 3e-4
    pattern = checkerboard_pattern(grid_mesh(4, 3, bend=bend))
    panels = thicken_pattern(pattern, grid_normals(pattern.vertices, bend), 8.0)
    info = write_cutsheets(tmp_path / "c.dxf", panels, congruence_classes(panels),
                           sheet=(2500.0, 1250.0))
    skipped = set(info["skipped"])
    assert skipped and info["n_outlines"] + len(skipped) == len(panels)
    bevelled = 0
    for p in panels:  # independent: skipped = not a prism and a curved bottom (a flat bottom
        # with bevelled walls is cut from sheet: on the sheets, counted in n_bevelled)
        k = len(p.pattern_face)
        B = p.V[:k] - p.V[:k].mean(axis=0)
        n = np.linalg.svd(B)[2][-1]
        size = np.ptp(B, axis=0).max()
        rise = p.V[k:2 * k] - p.V[:k]
        bevel = np.abs(rise - np.outer(rise @ n, n)).max()
        off = np.abs(B @ n).max()
        assert (p.id in skipped) == (not p.planar and off > 1e-6 * size)
        bevelled += (not p.planar and off <= 1e-6 * size and bevel > 1e-6 * size)
    assert info["n_bevelled"] == bevelled and info["n_panels"] == len(panels)
    assert set(info["skip_reason"]) == {str(i) for i in skipped}
    doc = ezdxf.readfile(tmp_path / "c.dxf")
    layers = {c.name for c in congruence_classes(panels).classes}
    assert len([e for e in doc.modelspace().query("LWPOLYLINE") if e.dxf.layer in layers]) == info["n_outlines"]


def test_kit_preview_colours_only_repeated_classes():
    """A class of one panel gets its kind's tone, not a colour of its own; the legend counts
    the rest by kind (a freeform kit of unique panels reads 'N black panels, each unique')."""
    from types import SimpleNamespace as NS

    from checker_cad.fabrication.preview_kit import KIND_TONES, _class_colours, _legend

    cls = [NS(name="B1", kind="black", count=5), NS(name="B2", kind="black", count=1),
           NS(name="B3", kind="black", count=1), NS(name="W1", kind="white", count=3),
           NS(name="W2", kind="white", count=1)]
    classes = NS(classes=cls, n_classes=len(cls))
    colours = _class_colours(classes)
    assert tuple(colours[1]) == tuple(colours[2]) == KIND_TONES["black"]
    assert tuple(colours[4]) == KIND_TONES["white"]
    assert tuple(colours[0]) != KIND_TONES["black"] and tuple(colours[3]) != KIND_TONES["white"]
    labels = [h.get_label() for h in _legend(classes, colours)]
    assert labels == ["B1 x5", "W1 x3", "2 black panels, each unique", "1 white panel"]
    many = NS(classes=[NS(name="B1", kind="black", count=2), NS(name="B2", kind="black", count=2)],
              n_classes=2)
    assert _legend(many, _class_colours(many))[-1].get_label() == "B2 x2"


def test_a_bevelled_triangle_is_flat_and_a_warped_quad_is_not():
    """flat_rings: every triangle's cut outline is flat (walls fitted to the neighbours' are
    bevelled, not square); a quad warped by 1e-3 x its size is not flat; NaN is never flat."""
    from checker_cad.fabrication.panel_geometry import flat_rings

    rng = np.random.default_rng(3)
    B = rng.normal(size=(5, 3, 3)) * 100.0
    T = B + 8.0 * np.array([0.0, 0.0, 1.0]) + rng.normal(size=(5, 3, 3))  # slanted walls
    flat, square = flat_rings(np.concatenate([B, T], axis=1))
    n = np.cross(B[:, 1] - B[:, 0], B[:, 2] - B[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    prism = np.concatenate([B, B + 8.0 * n[:, None]], axis=1)
    assert flat.all() and not square.any() and flat_rings(prism)[1].all()
    Q = np.array([[0, 0, 0], [100, 0, 0], [100, 100, 0.1], [0, 100, 0]], dtype=float)
    quads = np.stack([np.concatenate([Q, Q + [0, 0, 8]]), np.full((8, 3), np.nan)])
    assert not flat_rings(quads)[0].any()


def test_the_default_sheet_holds_every_outline_with_its_clearance():
    # a wide joint gap on small panels (spacing larger than the outlines) once made the
    # default sheet too small for its own outlines, and the whole kit failed
    import numpy as np

    from checker_cad.fabrication.cutsheets import default_sheet
    from checker_cad.fabrication.nesting import nest_rectangles

    sizes = np.array([[0.1252, 0.1108], [0.16, 0.09], [0.05, 0.05]])
    for spacing in (0.0, 0.01, 0.33):
        for units in ("m", "model"):
            W, H = default_sheet(sizes, units, spacing)
            nest = nest_rectangles(sizes, (W, H), spacing=spacing)
            assert nest.n_sheets >= 1 and len(nest.sheet) == len(sizes)
