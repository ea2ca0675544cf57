import numpy as np

from checker_cad.mesh import checkerboard_pattern, pattern_metrics, white_planarity
from checker_cad.mesh.metrics import black_angle_deviation, black_aspect_ratio, diagonal_angle_error_deg
from checker_cad.mesh.primitives import grid


def test_angle_deviation_of_a_known_parallelogram():
    # parallelogram with a 60 degree corner
    P = np.array([[0, 0, 0], [2, 0, 0], [2.5, np.sqrt(3) / 2, 0], [0.5, np.sqrt(3) / 2, 0]])
    dev = black_angle_deviation(P, np.array([[0, 1, 2, 3]]))
    assert np.isclose(dev[0], 30.0)
    assert np.isclose(black_aspect_ratio(P, np.array([[0, 1, 2, 3]]))[0], 2.0)


def test_planarity_of_a_twisted_quad():
    h = 0.1
    P = np.array([[0, 0, 0], [1, 0, h], [1, 1, 0], [0, 1, h]], dtype=float)
    d = white_planarity(P, [np.arange(4)])
    # best-fit plane z = h/2: every corner is h/2 away; mean edge length = sqrt(1 + h^2)
    assert np.isclose(d[0], (h / 2) / np.sqrt(1 + h * h))
    assert np.isclose(white_planarity(P, [np.arange(4)], scale=2.0)[0], h / 4)
    assert white_planarity(P, [np.arange(3)])[0] == 0.0


def test_diagonal_error_and_summary():
    m = grid(2, 2)
    V = m.V.copy()
    V[4, 0] += 0.2  # the centre vertex: breaks orthogonality of all four quads
    m = m.copy(V)
    err = diagonal_angle_error_deg(m.V, m.F)
    assert np.all(err > 1.0)
    met = pattern_metrics(checkerboard_pattern(m), m)
    assert np.isclose(met.max_diagonal_angle_error_deg, err.max())
    assert met.max_angle_dev_deg > 1.0
    d = met.to_dict()
    assert d["n_black"] == 4 and isinstance(d["max_abs_cos"], float)
