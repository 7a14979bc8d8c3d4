"""Exact obstacle geometry: signed distances against closed forms, containment consistency."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hpfviz.field.geometry import Circle, Polygon, Rect, signed_clearance
from hpfviz.field.grid import Grid, disk_cells, rasterize


def test_rect_signed_distance_closed_form():
    r = Rect(1.0, 2.0, 2.0, 1.0)
    pts = np.array([[2.0, 2.5], [0.0, 2.5], [4.0, 4.0], [1.5, 2.1]])
    np.testing.assert_allclose(r.signed_distance(pts), [-0.5, 1.0, np.hypot(1.0, 1.0), -0.1], atol=1e-12)


def test_circle_and_polygon_agree_with_rect():
    # a square as polygon must give the same signed distance as the rect
    r = Rect(0.0, 0.0, 1.0, 1.0)
    p = Polygon(((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)))
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 2, size=(500, 2))
    np.testing.assert_allclose(p.signed_distance(pts), r.signed_distance(pts), atol=1e-12)
    c = Circle(0.5, 0.5, 0.5)
    d = c.signed_distance(pts)
    np.testing.assert_allclose(d, np.hypot(pts[:, 0] - 0.5, pts[:, 1] - 0.5) - 0.5)


def test_concave_polygon_containment():
    # U shape: the notch is outside
    u = Polygon(((0, 0), (3, 0), (3, 3), (2, 3), (2, 1), (1, 1), (1, 3), (0, 3)))
    assert u.contains(np.array(0.5), np.array(2.0))
    assert not u.contains(np.array(1.5), np.array(2.0))
    assert u.signed_distance(np.array([[1.5, 2.0]]))[0] > 0


@settings(max_examples=40, deadline=None)
@given(st.floats(0.2, 9.8), st.floats(0.2, 9.8))
def test_clearance_sign_matches_containment(x, y):
    shapes = [Rect(3.0, 3.0, 2.0, 2.0), Circle(7.0, 7.0, 1.0)]
    d = signed_clearance(np.array([[x, y]]), shapes, 10.0, 10.0)[0]
    inside = any(bool(s.contains(np.array(x), np.array(y))) for s in shapes)
    assert (d <= 0) == inside or abs(d) < 1e-12


def test_clearance_includes_outer_walls():
    d = signed_clearance(np.array([[0.1, 5.0], [-0.1, 5.0]]), [], 10.0, 10.0)
    np.testing.assert_allclose(d, [0.1, -0.1])


def test_rasterise_area_converges():
    # blocked area -> exact area as the grid is refined
    c = Circle(5.0, 5.0, 2.0)
    errs = []
    for h in (0.2, 0.1, 0.05):
        g = Grid.for_world(10, 10, h)
        errs.append(abs(rasterize([c], g).sum() * h * h - np.pi * 4.0))
    assert errs[2] < errs[0]
    assert errs[2] / (np.pi * 4) < 0.01


def test_disk_cells_always_contains_point_cell():
    g = Grid.for_world(10, 10, 0.5)
    m = disk_cells(g, (3.3, 4.4), 0.0)
    assert m.sum() == 1 and m[8, 6]
