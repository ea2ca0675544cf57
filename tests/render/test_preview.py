"""The matplotlib preview renderer (checker_cad.render)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from checker_cad.mesh import checkerboard_pattern  # noqa: E402
from checker_cad.render import render_preview  # noqa: E402
from checker_cad.render.preview import polygon_normals, shade  # noqa: E402

from tests.fabrication.test_panels import grid_mesh  # noqa: E402


def test_preview_png_shows_dark_rectangles_and_light_faces(tmp_path):
    import matplotlib.image

    mesh = grid_mesh(6, 4, bend=5e-4)
    pattern = checkerboard_pattern(mesh)
    path = render_preview(tmp_path / "preview.png", pattern, control=mesh, title="test", dpi=60)
    assert sorted(f.name for f in tmp_path.iterdir()) == ["preview.png"]
    image = matplotlib.image.imread(path)[..., :3]
    assert image.shape[0] > 100 and image.shape[1] > 100
    luminance = image.mean(axis=2)
    dark = (luminance < 0.3).mean()
    light = ((luminance > 0.6) & (luminance < 0.99)).mean()
    assert dark > 0.05 and light > 0.05  # both colours are visible


def test_shading_is_lambertian_and_two_sided():
    P = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    n = polygon_normals(P, [np.array([0, 1, 2, 3]), np.array([3, 2, 1, 0])])
    np.testing.assert_allclose(n, [[0, 0, 1], [0, 0, -1]])
    light = np.array([0.0, 0.6, 0.8])
    c = shade(np.array([1.0, 0.5, 0.0]), n, light, ambient=0.2, diffuse=0.8)
    np.testing.assert_allclose(c[0], c[1])
    np.testing.assert_allclose(c[0], np.array([1.0, 0.5, 0.0]) * (0.2 + 0.8 * 0.8))


def test_long_titles_widen_a_narrow_scene(tmp_path):
    import matplotlib.image

    mesh = grid_mesh(2, 12, bend=5e-4)  # tall and narrow
    pattern = checkerboard_pattern(mesh)
    short = matplotlib.image.imread(render_preview(tmp_path / "s.png", pattern, title="t",
                                                   subtitle="s", dpi=60))
    title = "a title much wider than the scene itself, " * 2
    wide = matplotlib.image.imread(render_preview(tmp_path / "w.png", pattern, title=title,
                                                  subtitle="s", dpi=60))
    # 17 pt at ~0.55 em per character, at the renderer's 2 x 60 dpi
    assert wide.shape[1] >= 0.55 * 17 / 72 * len(title) * 120 > short.shape[1]
    assert wide.shape[0] == short.shape[0]


def test_a_non_finite_vertex_does_not_make_the_limits_nan(tmp_path):
    # matplotlib refuses NaN axis limits ("Axis limits cannot be NaN or Inf"): the scene's
    # limits come from the finite vertices, and the picture is still drawn
    import dataclasses

    import matplotlib.image

    mesh = grid_mesh(6, 4, bend=5e-4)
    pattern = checkerboard_pattern(mesh)
    P = np.array(pattern.vertices, dtype=np.float64)
    P[0] = [np.nan, 0.0, np.inf]
    path = render_preview(tmp_path / "p.png", dataclasses.replace(pattern, vertices=P), dpi=60)
    image = matplotlib.image.imread(path)[..., :3]
    assert (image.mean(axis=2) < 0.3).mean() > 0.05  # the black rectangles are there


def test_quick_preview_draws_the_pattern_without_matplotlib_figures(tmp_path):
    """The time-limited run's preview (PIL): the same dark and light faces, a NaN vertex's
    faces left out, the file written alone and atomically."""
    import dataclasses

    from PIL import Image

    from checker_cad.render.preview import render_quick_preview

    mesh = grid_mesh(6, 4, bend=5e-4)
    pattern = checkerboard_pattern(mesh)
    P = pattern.vertices.copy()
    P[0] = np.nan
    path = render_quick_preview(tmp_path / "q.png", dataclasses.replace(pattern, vertices=P),
                                title="time limit", subtitle="not finished", width=600, height=400)
    assert sorted(f.name for f in tmp_path.iterdir()) == ["q.png"]
    image = np.asarray(Image.open(path).convert("RGB"), dtype=float) / 255.0
    assert image.shape == (400, 600, 3)
    luminance = image.mean(axis=2)
    dark = (luminance < 0.3).mean()
    light = ((luminance > 0.6) & (luminance < 0.99)).mean()
    assert dark > 0.05 and light > 0.05
