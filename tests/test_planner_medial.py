"""θ-medial-axis pruning used to give single-object bays a V′ (planner/medial.py)."""

from __future__ import annotations

import numpy as np

from planner.medial import closest_on_sites, opposite_sites


def test_facing_walls_are_a_gap() -> None:
    m = np.array([[0.0, 0.0]])
    wall_a = np.array([[[-5.0, -1.0], [5.0, -1.0]]])
    wall_b = np.array([[[5.0, 1.0], [-5.0, 1.0]]])
    seg = np.array([-1])
    assert opposite_sites(m, wall_a, seg, wall_b, seg).tolist() == [True]


def test_convex_corner_spoke_is_not_a_gap() -> None:
    # Voronoi edge between a segment and its own end point: closest points coincide.
    m = np.array([[6.0, -2.0]])
    wall = np.array([[[-5.0, -1.0], [5.0, -1.0]]])
    assert opposite_sites(m, wall, np.array([-1]), wall, np.array([1])).tolist() == [False]


def test_angle_threshold() -> None:
    m = np.array([[1.0, 1.0]])  # bisector of the walls x = 0 and y = 0: they subtend 90°
    wall_x = np.array([[[0.0, 0.0], [0.0, 10.0]]])
    wall_y = np.array([[[0.0, 0.0], [10.0, 0.0]]])
    seg = np.array([-1])
    assert opposite_sites(m, wall_x, seg, wall_y, seg, min_angle_deg=120).tolist() == [False]
    assert opposite_sites(m, wall_x, seg, wall_y, seg, min_angle_deg=80).tolist() == [True]


def test_bay_mouth_axis_reaches_out_of_b() -> None:
    # two wall tips 3.2 m apart; a point 5 m out on the axis still sees them at > 20°
    m = np.array([[0.0, 5.0], [0.0, 12.0]])
    tip_a = np.repeat(np.array([[[-1.6, 0.0], [-1.6, -6.0]]]), 2, axis=0)
    tip_b = np.repeat(np.array([[[1.6, 0.0], [1.6, -6.0]]]), 2, axis=0)
    start = np.array([0, 0])
    assert opposite_sites(m, tip_a, start, tip_b, start).tolist() == [True, False]


def test_closest_points() -> None:
    m = np.array([[2.0, 3.0], [20.0, 0.0], [2.0, 3.0]])
    seg = np.repeat(np.array([[[0.0, 0.0], [10.0, 0.0]]]), 3, axis=0)
    got = closest_on_sites(m, seg, np.array([-1, -1, 1]))
    assert np.allclose(got, [[2.0, 0.0], [10.0, 0.0], [10.0, 0.0]])
