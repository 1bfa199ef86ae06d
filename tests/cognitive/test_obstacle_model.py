"""The obstacle neural model (eqs. 26–29): ≈ 1 inside, ≈ 0 outside, normalised, stable."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import ArrayLike

from baselines.cognitive.obstacle_model import (
    ObstacleNet,
    build_nets,
    inflate_polygon,
    inside_any,
    stable_sigmoid,
)
from gym_cnc.geometry import as_convex_polygon, rectangle, signed_distance_batch
from gym_cnc.obstacles import ObstacleMap

POLYGONS = {
    "rectangle": rectangle((1.28, 1.0), (0.2, 0.1)),
    "square_side": rectangle((0.5, 0.0), (0.2, 0.1)),
    "triangle": np.array([[0.0, 0.0], [0.3, 0.0], [0.1, 0.25]]),
    "rotated": rectangle((-0.2, 0.4), (0.3, 0.12), angle=0.6),
}


def _edge_probes(poly: np.ndarray, distance: float) -> np.ndarray:
    """Points ``distance`` outside (> 0) or inside (< 0) the midpoint of every edge."""
    poly = as_convex_polygon(poly)
    nxt = np.roll(poly, -1, axis=0)
    mid = 0.5 * (poly + nxt)
    edge = nxt - poly
    normal = np.stack([edge[:, 1], -edge[:, 0]], axis=1) / np.hypot(*edge.T)[:, None]
    return mid + distance * normal


@pytest.mark.parametrize("name", sorted(POLYGONS))
def test_one_inside_zero_outside(name: str) -> None:
    poly = POLYGONS[name]
    net = ObstacleNet.from_vertices(poly, p=0.01)
    assert net.output(poly.mean(axis=0)) > 0.99
    assert np.all(net.output(_edge_probes(poly, 0.04)) < 0.01)
    assert np.all(net.output(poly.mean(axis=0) + np.array([[5.0, 0.0], [0.0, -5.0]])) < 1e-6)
    assert net.inside(poly.mean(axis=0))
    assert not np.any(net.inside(_edge_probes(poly, 0.01)))
    assert np.all(net.inside(_edge_probes(poly, -0.02)))
    assert net.num_edges == len(poly)
    assert net.phi_o == len(poly) - 0.5


@pytest.mark.parametrize("name", sorted(POLYGONS))
@pytest.mark.parametrize("inflate", [0.0, 0.08])
def test_matches_obstacle_map_away_from_edges(name: str, inflate: float) -> None:
    rng = np.random.default_rng(3)
    net = ObstacleNet.from_vertices(POLYGONS[name], p=0.01, inflate=inflate)
    lo, hi = net.vertices.min(axis=0) - 0.2, net.vertices.max(axis=0) + 0.2
    points = rng.uniform(lo, hi, size=(4000, 2))
    exact = ObstacleMap([net.vertices])
    depth = np.array([exact.signed_distance(*q) for q in points])
    clear = np.abs(depth) > 0.03
    assert clear.sum() > 2000
    np.testing.assert_array_equal(net.inside(points)[clear], exact.contains(points)[clear])
    np.testing.assert_array_equal(net.output(points)[clear] > 0.5, exact.contains(points)[clear])


def test_inflated_net_covers_the_robot_disc() -> None:
    """Every point within ``inflate`` of the polygon (the rounded margin) is inside the net."""
    rng = np.random.default_rng(4)
    poly = POLYGONS["rotated"]
    net = ObstacleNet.from_vertices(poly, inflate=0.08)
    points = poly.mean(axis=0) + rng.uniform(-0.35, 0.35, size=(5000, 2))
    near = ObstacleMap([poly]).contains(points, margin=0.08 - 0.03)
    assert near.sum() > 300
    assert np.all(net.inside(points[near]))


def test_weights_are_unit_normals_so_p_is_a_length() -> None:
    """OH_m at d metres outside an edge is f(-d) whatever the edge's length."""
    long_thin = rectangle((0.0, 0.0), (2.0, 0.1))
    net = ObstacleNet.from_vertices(long_thin, p=0.01)
    np.testing.assert_allclose(np.hypot(*net.weights.T), 1.0)
    probes = _edge_probes(long_thin, 0.01)  # 0.01 m = p outside each edge
    hidden = net.hidden(probes)
    np.testing.assert_allclose(np.diag(hidden), 1.0 / (1.0 + math.e), rtol=1e-9)


def test_winding_order_does_not_matter() -> None:
    poly = POLYGONS["triangle"]
    points = np.random.default_rng(0).uniform(-0.1, 0.4, size=(500, 2))
    a = ObstacleNet.from_vertices(poly).output(points)
    b = ObstacleNet.from_vertices(poly[::-1]).output(points)
    np.testing.assert_allclose(a, b)


def test_no_overflow_far_away() -> None:
    net = ObstacleNet.from_vertices(POLYGONS["rectangle"], p=1e-4)
    with np.errstate(over="raise", divide="raise", invalid="raise"):
        out = net.output(np.array([[1e8, -1e8], [-1e9, 3.0], [1.28, 1.0]]))
        assert stable_sigmoid(np.array([-1e300, 1e300]), 1e-3).tolist() == [0.0, 1.0]
    np.testing.assert_allclose(out, [0.0, 0.0, 1.0], atol=1e-12)


def test_output_shape_is_vectorised() -> None:
    net = ObstacleNet.from_vertices(POLYGONS["square_side"])
    points = np.zeros((3, 4, 2))
    assert net.output(points).shape == (3, 4)
    assert net.inside(points).shape == (3, 4)
    assert net.hidden(points).shape == (3, 4, 4)


def test_inflate_polygon_moves_every_edge_out() -> None:
    unit = rectangle((0.5, 0.5), (1.0, 1.0))
    grown = inflate_polygon(unit, 0.1)
    np.testing.assert_allclose(grown, rectangle((0.5, 0.5), (1.2, 1.2)), atol=1e-12)
    tri = as_convex_polygon(POLYGONS["triangle"])
    grown_tri = inflate_polygon(tri, 0.05)
    # Each grown edge lies 0.05 m outside the original one.
    depth = ObstacleMap([tri]).signed_distance
    mids = 0.5 * (grown_tri + np.roll(grown_tri, -1, axis=0))
    np.testing.assert_allclose([depth(*m) for m in mids], 0.05, atol=1e-12)


UNIT_SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def _segment_hits(net: ObstacleNet, start: ArrayLike, end: ArrayLike) -> np.ndarray:
    """``net.path_hits`` of the segments start -> end, each a two-point path: (...) booleans."""
    path = np.stack(np.broadcast_arrays(np.asarray(start, float), np.asarray(end, float)), -2)
    hit = net.path_hits(path)[1]
    assert hit.shape == (*path.shape[:-2], 1)
    return hit[..., 0]


@pytest.mark.parametrize(
    ("start", "end", "expected"),
    [
        ((-1.0, 0.5), (2.0, 0.5), True),  # crosses, both ends outside
        ((-0.5, -0.5), (0.5, 1.5), True),  # crosses the left edge diagonally
        ((-1.0, 1.0), (2.0, 1.0), True),  # runs along the top edge
        ((0.5, 0.5), (3.0, 3.0), True),  # starts inside
        ((0.2, 0.3), (0.7, 0.6), True),  # wholly inside
        ((1.0, 1.0), (2.0, 2.0), True),  # touches a vertex
        ((-1.0, 0.0), (1.0, 2.0), True),  # touches the corner (0, 1) and no more
        ((-1.0, 1.5), (2.0, 1.5), False),  # passes above
        ((1.5, -1.0), (1.5, 2.0), False),  # passes to the right
        ((-1.0, 1.1), (1.1, -1.0), True),  # clips the corner (0, 0)
        ((-1.0, 0.9), (0.9, -1.0), False),  # just misses the corner (0, 0)
        ((1.2, 2.0), (2.0, 1.2), False),  # near the corner (1, 1): outside no single edge
        ((2.0, 0.5), (3.0, 0.5), False),  # on a line through the square, beyond it
        ((-0.5, 0.5), (-0.1, 0.5), False),  # on that line, short of it
        ((0.5, 0.5), (0.5, 0.5), True),  # a point inside
        ((1.5, 0.5), (1.5, 0.5), False),  # a point outside
    ],
)
def test_path_hits_segment_cases(
    start: tuple[float, float], end: tuple[float, float], expected: bool
) -> None:
    net = ObstacleNet.from_vertices(UNIT_SQUARE)
    assert bool(_segment_hits(net, start, end)) is expected
    assert bool(_segment_hits(net, end, start)) is expected


def test_path_hits_with_inflate() -> None:
    def hits(start: tuple[float, float], end: tuple[float, float], inflate: float) -> bool:
        return bool(
            _segment_hits(ObstacleNet.from_vertices(UNIT_SQUARE, inflate=inflate), start, end)
        )

    start, end = (-1.0, 1.05), (2.0, 1.05)  # 5 cm above the top edge
    assert not hits(start, end, 0.0)
    assert not hits(start, end, 0.04)
    assert hits(start, end, 0.06)
    # A vertical segment 10 cm to the right of the square.
    assert not hits((1.1, -1.0), (1.1, 2.0), 0.09)
    assert hits((1.1, -1.0), (1.1, 2.0), 0.11)
    # A diagonal segment 0.1 m from the corner (1, 1) along the diagonal: the mitred corner of
    # a 0.11 m margin reaches 0.11 sqrt(2) m out, so it is cut; a 0.07 m margin is not.
    d = 0.1 / math.sqrt(2)
    a, b = (1.0 + d + 0.5, 1.0 + d - 0.5), (1.0 + d - 0.5, 1.0 + d + 0.5)
    assert not hits(a, b, 0.0)
    assert not hits(a, b, 0.07)
    assert hits(a, b, 0.11)


def test_path_hits_polylines_broadcast() -> None:
    net = ObstacleNet.from_vertices(UNIT_SQUARE)
    # One polyline: above the square, down through it, out to the right.
    inside, hit = net.path_hits([[-1.0, 1.5], [2.0, 1.5], [0.5, 0.5], [3.0, 0.5]])
    assert inside.tolist() == [False, False, True, False]
    assert hit.tolist() == [False, True, True]
    starts = np.array([[-1.0, 0.5], [-1.0, 1.5], [0.5, 0.5]])
    ends = np.array([[2.0, 0.5], [2.0, 1.5], [0.6, 0.6]])
    assert _segment_hits(net, starts, ends).tolist() == [True, False, True]
    grid = _segment_hits(net, starts[None].repeat(2, 0), ends[None].repeat(2, 0))
    assert grid.tolist() == [[True, False, True]] * 2


def test_path_hits_matches_dense_signed_distance() -> None:
    """A segment cuts the (inflated) polygon iff its least signed distance is <= 0.

    The distance, sampled at S points along the segment, is 1-Lipschitz: the true least one is
    at most the sampled least and at least that minus half a sample spacing. Segments whose
    sampled least distance falls in that band are left out; they are few.
    """
    rng = np.random.default_rng(5)
    samples = np.linspace(0.0, 1.0, 801)[:, None, None]
    for poly in POLYGONS.values():
        net = ObstacleNet.from_vertices(poly, inflate=0.03)
        centre = poly.mean(axis=0)
        a = centre + rng.normal(0.0, 0.3, size=(3000, 2))
        b = a + rng.normal(0.0, 0.2, size=(3000, 2))
        inside, hit = net.path_hits(np.stack([a, b], axis=1))
        least = signed_distance_batch(a + samples * (b - a), net.vertices).min(axis=0)
        band = 0.5 * np.hypot(*(b - a).T) / (len(samples) - 1)
        cut, clear = least <= 0.0, least > band
        np.testing.assert_array_equal(hit[cut, 0], True)
        np.testing.assert_array_equal(hit[clear, 0], False)
        assert np.count_nonzero(~(cut | clear)) < 10
        # Segments that cut with both ends outside: only the segment's own test finds them.
        ends_out = (signed_distance_batch(a, net.vertices) > 0) & (
            signed_distance_batch(b, net.vertices) > 0
        )
        assert np.count_nonzero(cut & ends_out) > 20
        np.testing.assert_array_equal(inside[:, 0], net.inside(a))
        assert 0.02 < hit.mean() < 0.9


def test_inside_any_and_build_nets() -> None:
    nets = build_nets([POLYGONS["rectangle"], POLYGONS["square_side"]], inflate=0.02)
    points = np.array([[1.28, 1.0], [0.5, 0.0], [3.0, 3.0]])
    assert inside_any(nets, points).tolist() == [True, True, False]
    assert inside_any((), points).tolist() == [False, False, False]


@pytest.mark.parametrize("kwargs", [{"p": 0.0}, {"p": -1.0}, {"inflate": -0.1}])
def test_bad_arguments(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        ObstacleNet.from_vertices(POLYGONS["rectangle"], **kwargs)
    with pytest.raises(ValueError):
        ObstacleNet.from_vertices([[0.0, 0.0], [1.0, 0.0]])
