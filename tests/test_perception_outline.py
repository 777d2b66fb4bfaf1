"""perception.outline.outward_simplify over a catalogue of awkward outlines: it must stay valid,
cover its input (or the input shrunk by inward_m), stay within the tolerance of it, and meet a
vertex budget by growing the tolerance only when it has to."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from perception import PerceptionParams
from perception.outline import outward_simplify
from perception.segment import outward_distance, planning_polygon, simplify


def _noisy_disc(r: float, n: int, noise: float, seed: int = 0) -> Polygon:
    rng = np.random.default_rng(seed)
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rr = r + rng.uniform(-noise, noise, n)
    return Polygon(np.column_stack([rr * np.cos(a), rr * np.sin(a)]))


def _staircase_h_dock(seed: int = 0) -> Polygon:
    """An H-shaped dock (two 3.2 m bays) outlined by 0.2 m cells with jittered edges."""
    h = shapely.union_all([shapely.box(0, 0, 2, 16), shapely.box(2, 7, 5.2 + 0.8, 9),
                           shapely.box(6, 0, 8, 16)])
    pts = shapely.get_coordinates(shapely.segmentize(h.exterior, 0.1))[:-1]
    rng = np.random.default_rng(seed)
    return Polygon(pts + rng.uniform(-0.03, 0.03, pts.shape)).buffer(0)


def _comb() -> Polygon:
    """Teeth 0.3 m apart: removals must never bridge a slot into a self-touching ring."""
    parts = [shapely.box(0, 0, 10, 1)] + [shapely.box(x, 1, x + 0.2, 3) for x in np.arange(0, 10, 0.5)]
    return Polygon(shapely.union_all(parts).exterior)


CATALOGUE = {
    "square": shapely.box(0, 0, 1, 1),
    "triangle": Polygon([(0, 0), (1, 0), (0, 1)]),
    "collinear points": Polygon([(0, 0), (0.5, 0), (1, 0), (1, 1), (0.5, 1), (0, 1)]),
    "noisy buoy": _noisy_disc(0.5, 120, 0.02),
    "noisy dock": _staircase_h_dock(),
    "comb": _comb(),
    "L with a notch": Polygon([(0, 0), (4, 0), (4, 1), (1.05, 1), (1.05, 1.1), (1, 1.1), (1, 4), (0, 4)]),
}


@pytest.mark.parametrize("name", list(CATALOGUE))
@pytest.mark.parametrize("tol", [0.05, 0.1, 0.2])
def test_valid_covering_and_within_tolerance(name: str, tol: float) -> None:
    poly = CATALOGUE[name]
    out, used = outward_simplify(poly, tol, free_fraction=1.0)
    assert out.is_valid and out.geom_type == "Polygon"
    assert used <= tol + 1e-12
    assert out.buffer(1e-9).covers(poly)
    assert outward_distance(out, poly) <= tol + 1e-9
    assert len(out.exterior.coords) <= len(poly.exterior.coords)


def test_reduces_a_noisy_outline_and_adds_little_area() -> None:
    poly = CATALOGUE["noisy buoy"]
    out, _ = outward_simplify(poly, 0.1, free_fraction=1.0)
    assert len(out.exterior.coords) - 1 <= 16  # from 120
    assert 0 < out.area - poly.area <= 0.2 * poly.area  # circumscribed, within 0.1 m of r 0.5


def test_a_bay_narrows_by_at_most_the_tolerance() -> None:
    dock = CATALOGUE["noisy dock"]
    for tol in (0.05, 0.1, 0.15):
        out, _ = outward_simplify(dock, tol, free_fraction=1.0)
        for y in np.arange(0.5, 6.6, 0.5):
            probe = shapely.Point(4.0, y)  # the bay's centre line (walls at x = 2 and 6)
            loss = dock.distance(probe) - out.distance(probe)
            assert -1e-9 <= loss <= tol + 1e-9
        if tol >= 0.1:  # jitter ±0.03 m: at 0.05 m most of it is above the free tolerance
            assert len(out.exterior.coords) - 1 < len(dock.exterior.coords) / 4


def test_budget_grows_the_tolerance_only_when_needed() -> None:
    dock = CATALOGUE["noisy dock"]
    free, free_tol = outward_simplify(dock, 0.1)
    assert free_tol == pytest.approx(0.05)  # no budget: only the free half is spent
    out, used = outward_simplify(dock, 0.1, max_vertices=12)
    assert len(out.exterior.coords) - 1 <= 12 and out.is_valid
    assert used >= 0.1 and out.buffer(1e-9).covers(dock)
    assert outward_distance(out, dock) <= used + 1e-9
    loose, _ = outward_simplify(dock, 0.1, max_vertices=10_000)
    assert len(loose.exterior.coords) == len(free.exterior.coords)


def test_inward_cuts_are_bounded() -> None:
    poly = CATALOGUE["noisy buoy"]
    out, _ = outward_simplify(poly, 0.05, free_fraction=1.0, inward_m=0.02)
    assert out.is_valid
    assert out.buffer(0.02 + 1e-6).covers(poly)
    strict, _ = outward_simplify(poly, 0.05, free_fraction=1.0)
    assert out.area < strict.area  # cutting noise off instead of bridging over it


def test_planning_polygon_budgets_and_self_touching_input() -> None:
    p = PerceptionParams()
    # Two squares touching at a corner: an invalid ring (self-touching), as cells can give.
    bow = Polygon([(0, 0), (1, 0), (1, 1), (2, 1), (2, 2), (1, 2), (1, 1), (0, 1)])
    assert not bow.is_valid
    out, _ = planning_polygon(bow, p, large=True)
    assert out.is_valid and out.buffer(1e-6).covers(shapely.make_valid(bow))
    buoy, _ = planning_polygon(_noisy_disc(0.5, 300, 0.05), p, large=False)
    assert buoy.is_valid and len(buoy.exterior.coords) - 1 <= p.max_vertices_small
    dock, used = planning_polygon(CATALOGUE["comb"], p, large=True)
    assert dock.is_valid and len(dock.exterior.coords) - 1 <= p.max_vertices_large


def test_simplify_outward_false_is_plain_dp() -> None:
    poly = CATALOGUE["noisy buoy"]
    dp = simplify(poly, 0.1, outward=False)
    assert dp.is_valid and shapely.hausdorff_distance(dp, poly, densify=0.05) <= 0.1 + 1e-9
    assert not dp.buffer(1e-9).covers(poly)  # DP cuts in
