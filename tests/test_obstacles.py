"""Tests for gym_cnc.obstacles: clearance, the range sensor, containment and padding."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from gym_cnc.geometry import rectangle
from gym_cnc.obstacles import ObstacleMap

SQUARE = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]


@pytest.fixture
def one_square() -> ObstacleMap:
    return ObstacleMap([SQUARE])


def test_empty_map() -> None:
    m = ObstacleMap()
    assert len(m) == 0
    assert m.signed_distance(0.3, 0.4) == math.inf
    assert m.clearance(0.3, 0.4, 0.06) == math.inf
    assert m.ranges(0.0, 0.0, 0.0, [0.0, 1.0, -2.0], 1.5) == [1.5, 1.5, 1.5]
    assert m.contains(np.zeros((4, 3, 2))).shape == (4, 3)
    assert not m.contains(np.zeros((4, 2))).any()
    verts, mask = m.padded()
    assert verts.shape == (0, 3, 2)
    assert mask.shape == (0, 3)
    verts, mask = m.padded(max_polygons=2, max_vertices=5)
    assert verts.shape == (2, 5, 2)
    assert not mask.any()


@pytest.mark.parametrize(
    ("point", "expected"),
    [((2.0, 0.5), 1.0), ((0.5, 0.5), -0.5), ((0.5, 0.9), -0.1), ((2.0, 2.0), math.sqrt(2))],
)
def test_signed_distance_and_clearance(
    one_square: ObstacleMap, point: tuple[float, float], expected: float
) -> None:
    assert one_square.signed_distance(*point) == pytest.approx(expected, abs=1e-15)
    assert one_square.clearance(*point, 0.06) == pytest.approx(expected - 0.06, abs=1e-15)


def test_clearance_sign_and_nearest_obstacle() -> None:
    m = ObstacleMap([SQUARE, rectangle((2.5, 0.5), (1.0, 1.0))])  # x from 2 to 3
    assert m.clearance(1.8, 0.5, 0.1) == pytest.approx(0.2 - 0.1)  # nearer to the second
    assert m.clearance(1.3, 0.5, 0.1) == pytest.approx(0.3 - 0.1)  # nearer to the first
    assert m.clearance(1.05, 0.5, 0.1) < 0  # the disc overlaps the square
    assert m.clearance(0.5, 0.5, 0.1) == pytest.approx(-0.6)
    assert m.clearance(1.1, 0.5, 0.1) == pytest.approx(0.0, abs=1e-15)  # just touching


def test_signed_distance_agrees_with_geometry_batch_on_random_points() -> None:
    from gym_cnc.geometry import signed_distance_batch

    rng = np.random.default_rng(2)
    polys = [rectangle((0.0, 0.0), (0.4, 0.2), 0.3), [[1, 1], [2, 1], [1.5, 2]]]
    m = ObstacleMap(polys)
    pts = rng.uniform(-1, 3, size=(300, 2))
    expected = np.min([signed_distance_batch(pts, p) for p in m.polygons], axis=0)
    got = [m.signed_distance(float(x), float(y)) for x, y in pts]
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


def test_ranges_hit_a_square_at_a_known_distance(one_square: ObstacleMap) -> None:
    # From (-0.5, 0.5) heading +x: the left face is 0.5 m ahead.
    r = one_square.ranges(-0.5, 0.5, 0.0, [0.0, math.pi, math.pi / 2, -math.pi / 2], 2.0)
    assert r == pytest.approx([0.5, 2.0, 2.0, 2.0])
    # Heading +y, the ray at -90° relative to the heading looks along +x.
    r = one_square.ranges(-0.5, 0.5, math.pi / 2, [-math.pi / 2], 2.0)
    assert r == pytest.approx([0.5])
    # Diagonally at the corner (0, 0) from (-1, -1).
    r = one_square.ranges(-1.0, -1.0, math.pi / 4, [0.0], 2.0)
    assert r == pytest.approx([math.sqrt(2)])
    # A slanted ray onto the left face: 0.5 / cos(30°).
    r = one_square.ranges(-0.5, 0.5, math.radians(30), [0.0], 2.0)
    assert r == pytest.approx([0.5 / math.cos(math.radians(30))])


def test_ranges_are_capped_at_max_range(one_square: ObstacleMap) -> None:
    assert one_square.ranges(-0.5, 0.5, 0.0, [0.0], 0.3) == [0.3]
    assert one_square.ranges(-0.5, 0.5, 0.0, [0.0], 0.5) == pytest.approx([0.5])
    # A ray that passes the square misses it entirely.
    assert one_square.ranges(-0.5, 1.5, 0.0, [0.0], 10.0) == [10.0]
    # A square behind the sensor is not seen.
    assert one_square.ranges(2.0, 0.5, 0.0, [0.0], 10.0) == [10.0]


def test_ranges_from_inside_read_zero(one_square: ObstacleMap) -> None:
    assert one_square.ranges(0.5, 0.5, 0.3, [0.0, 1.0, 2.0], 2.0) == [0.0, 0.0, 0.0]


def test_ranges_see_the_nearest_of_several_obstacles() -> None:
    m = ObstacleMap([rectangle((3.0, 0.0), (1.0, 1.0)), rectangle((1.5, 0.0), (1.0, 1.0))])
    assert m.ranges(0.0, 0.0, 0.0, [0.0], 5.0) == pytest.approx([1.0])
    assert m.ranges(0.0, 0.0, math.pi, [0.0], 5.0) == [5.0]


def test_contains_with_margin(one_square: ObstacleMap) -> None:
    pts = np.array([[0.5, 0.5], [1.05, 0.5], [1.2, 0.5], [-0.5, -0.5]])
    assert one_square.contains(pts).tolist() == [True, False, False, False]
    assert one_square.contains(pts, margin=0.1).tolist() == [True, True, False, False]
    assert one_square.contains(pts, margin=1.0).tolist() == [True, True, True, True]
    grid = one_square.contains(pts.reshape(2, 2, 2))
    assert grid.shape == (2, 2)
    assert bool(one_square.contains((0.2, 0.3))) is True


def test_polygons_are_stored_counter_clockwise_and_read_only() -> None:
    m = ObstacleMap([SQUARE[::-1]])
    poly = m.polygons[0]
    x, y = poly[:, 0], poly[:, 1]
    assert np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0
    with pytest.raises(ValueError):
        poly[0, 0] = 9.0


def test_bad_polygons_are_named_by_index() -> None:
    with pytest.raises(ValueError, match=r"obstacles\[1\]"):
        ObstacleMap([SQUARE, [[0, 0], [1, 1]]])
    with pytest.raises(ValueError, match=r"obstacles\[0\].*convex"):
        ObstacleMap([[[0, 0], [2, 0], [1, 0.5], [2, 2], [0, 2]]])


def test_pickle_round_trip() -> None:
    m = ObstacleMap([SQUARE, rectangle((3.0, 0.5), (0.4, 0.6), 0.4)])
    clone = pickle.loads(pickle.dumps(m))
    assert isinstance(clone, ObstacleMap)
    assert len(clone) == 2
    for a, b in zip(m.polygons, clone.polygons, strict=True):
        np.testing.assert_array_equal(a, b)
    assert repr(clone) == repr(m)
    rng = np.random.default_rng(4)
    for x, y, th in rng.uniform(-1, 4, size=(20, 3)):
        assert clone.signed_distance(x, y) == m.signed_distance(x, y)
        assert clone.ranges(x, y, th, [0.0, 1.0], 3.0) == m.ranges(x, y, th, [0.0, 1.0], 3.0)


def test_repr_lists_the_vertices(one_square: ObstacleMap) -> None:
    assert repr(one_square) == f"ObstacleMap([{SQUARE}])"


def test_padded_repeats_vertex_zero_and_masks_real_vertices() -> None:
    tri = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    m = ObstacleMap([SQUARE, tri])
    verts, mask = m.padded()
    assert verts.shape == (2, 4, 2)
    assert mask.tolist() == [[True] * 4, [True, True, True, False]]
    np.testing.assert_array_equal(verts[0], m.polygons[0])
    np.testing.assert_array_equal(verts[1, :3], m.polygons[1])
    np.testing.assert_array_equal(verts[1, 3], m.polygons[1][0])
    verts, mask = m.padded(max_polygons=4, max_vertices=6)
    assert verts.shape == (4, 6, 2)
    assert mask.sum(axis=1).tolist() == [4, 3, 0, 0]
    np.testing.assert_array_equal(verts[0, 4:], [m.polygons[0][0]] * 2)
    # Asking for less than needed never truncates.
    verts, mask = m.padded(max_polygons=1, max_vertices=2)
    assert verts.shape == (2, 4, 2)


def test_ranges_match_marching_along_the_ray() -> None:
    """Far and near, one polygon or two: each reading is where a fine march first enters one."""
    m = ObstacleMap(
        [
            [[0.0, 0.0], [0.4, 0.0], [0.4, 0.2], [0.0, 0.2]],
            [[1.5, 1.0], [1.8, 1.2], [1.4, 1.5]],
        ]
    )
    rng = np.random.default_rng(3)
    steps = np.linspace(0.0, 1.0, 2001)
    for x, y, theta in rng.uniform([-1.5, -1.5, -math.pi], [3.0, 3.0, math.pi], (200, 3)):
        if m.signed_distance(x, y) < 0.0:
            continue
        angles = [-math.pi / 2, 0.0, math.pi / 4]
        for a, got in zip(angles, m.ranges(x, y, theta, angles, 1.0), strict=True):
            points = np.stack(
                [x + steps * math.cos(theta + a), y + steps * math.sin(theta + a)], axis=1
            )
            hit = np.flatnonzero(m.contains(points))
            expected = steps[hit[0]] if len(hit) else 1.0
            assert abs(got - expected) <= 1e-3, (x, y, theta, a, got, expected)
