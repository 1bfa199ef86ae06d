"""Tests for gym_cnc.geometry: angles, frames, convex polygons and the padded batch queries."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gym_cnc.geometry import (
    as_convex_polygon,
    edge_normals,
    padded_ray_distance,
    padded_signed_distance,
    rectangle,
    robot_frame,
    signed_distance_batch,
    wrap_angle,
)
from gym_cnc.obstacles import ObstacleMap

UNIT_SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


# ---------------------------------------------------------------------------------------------
# Angles and frames


@pytest.mark.parametrize(
    ("angle", "expected"),
    [
        (0.0, 0.0),
        (1.0, 1.0),
        (-1.0, -1.0),
        (math.pi, -math.pi),
        (-math.pi, -math.pi),
        (3 * math.pi / 2, -math.pi / 2),
        (-3 * math.pi / 2, math.pi / 2),
        (2 * math.pi, 0.0),
        (7.0, 7.0 - 2 * math.pi),
        (-20.0, -20.0 + 6 * math.pi),
    ],
)
def test_wrap_angle_known_values(angle: float, expected: float) -> None:
    assert wrap_angle(angle) == pytest.approx(expected, abs=1e-12)
    assert float(wrap_angle(np.array(angle))) == pytest.approx(expected, abs=1e-12)


def test_wrap_angle_range_direction_and_float_array_agreement() -> None:
    rng = np.random.default_rng(0)
    angles = np.concatenate(
        [
            rng.uniform(-100, 100, 2000),
            [math.pi, -math.pi, np.nextafter(-math.pi, -np.inf), np.nextafter(math.pi, np.inf)],
            [np.nextafter(math.pi, 0.0), 3 * math.pi, -3 * math.pi, 1e-300, -1e-300],
        ]
    )
    batch = wrap_angle(angles)
    assert batch.shape == angles.shape
    for a, b in zip(angles, batch, strict=True):
        w = wrap_angle(float(a))
        assert type(w) is float
        assert -math.pi <= w < math.pi, a
        assert -math.pi <= b < math.pi, a
        assert w == b  # the same bits for a float and an array element
        assert wrap_angle(a) == w  # a numpy scalar too
        assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-12)
        assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-12)
        assert wrap_angle(w) == pytest.approx(w, abs=1e-15)


def test_wrap_angle_of_an_array_keeps_shape_and_nan() -> None:
    out = wrap_angle(np.array([[4.0, math.nan], [-4.0, 0.5]]))
    assert out.shape == (2, 2)
    assert math.isnan(out[0, 1])
    assert out[1, 1] == 0.5
    assert math.isnan(wrap_angle(math.nan))


def frame(dx: float, dy: float, theta: float) -> tuple[float, float]:
    return robot_frame(dx, dy, math.cos(theta), math.sin(theta))


def test_robot_frame() -> None:
    assert frame(1.0, 0.0, 0.0) == (1.0, 0.0)
    # Heading +y: a point ahead in the world's +y is straight forward; +x is to the right.
    assert frame(0.0, 2.0, math.pi / 2) == pytest.approx((2.0, 0.0), abs=1e-15)
    assert frame(1.0, 0.0, math.pi / 2) == pytest.approx((0.0, -1.0), abs=1e-15)
    assert frame(-1.0, 1.0, math.pi) == pytest.approx((1.0, -1.0), abs=1e-15)
    assert frame(1.0, 1.0, -math.pi / 4) == pytest.approx((0.0, math.sqrt(2.0)), abs=1e-15)
    fwd, left = frame(0.3, -0.4, 1.234)
    assert math.hypot(fwd, left) == pytest.approx(0.5)
    # Rotating back by +theta gives the world-frame vector.
    c, s = math.cos(1.234), math.sin(1.234)
    assert (c * fwd - s * left, s * fwd + c * left) == pytest.approx((0.3, -0.4), abs=1e-15)


def test_robot_frame_broadcasts_with_the_bits_of_floats() -> None:
    # The vector env rotates (points, rows) arrays by (rows,) headings; each element must be
    # the single env's float result.
    rng = np.random.default_rng(3)
    dx, dy = rng.uniform(-2, 2, (2, 4, 5))
    theta = rng.uniform(-4, 4, 5)
    fwd, left = robot_frame(dx, dy, np.cos(theta), np.sin(theta))
    assert fwd.shape == left.shape == (4, 5)
    for i, j in np.ndindex(4, 5):
        c, s = float(np.cos(theta[j])), float(np.sin(theta[j]))
        assert (fwd[i, j], left[i, j]) == robot_frame(float(dx[i, j]), float(dy[i, j]), c, s)


# ---------------------------------------------------------------------------------------------
# as_convex_polygon


def test_as_convex_polygon_keeps_ccw_and_returns_a_new_float_array() -> None:
    src = [[0, 0], [1, 0], [1, 1], [0, 1]]
    poly = as_convex_polygon(src)
    assert poly.dtype == np.float64
    np.testing.assert_array_equal(poly, UNIT_SQUARE)
    arr = UNIT_SQUARE.copy()
    out = as_convex_polygon(arr)
    out[0, 0] = 5.0
    assert arr[0, 0] == 0.0


def test_as_convex_polygon_turns_clockwise_input_counter_clockwise() -> None:
    cw = UNIT_SQUARE[::-1].copy()
    assert signed_area(cw) < 0
    poly = as_convex_polygon(cw)
    assert signed_area(poly) == pytest.approx(1.0)
    assert {tuple(p) for p in poly.tolist()} == {tuple(p) for p in UNIT_SQUARE.tolist()}
    triangle = as_convex_polygon([[0, 0], [0, 1], [1, 0]])
    assert signed_area(triangle) == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("vertices", "match"),
    [
        ([[0, 0], [2, 0], [1, 0.2], [2, 2], [0, 2]], "convex"),  # a dent
        ([[0, 0], [1, 0], [2, 0], [2, 2]], "collinear"),
        ([[0, 0], [1, 0], [1, 0], [1, 1]], "repeated"),
        ([[0, 0], [1, 0], [1, 1], [0, 0]], "repeated"),  # closing vertex repeated
        ([[0, 0], [1, 0]], "N >= 3"),
        ([], "N >= 3"),
        ([[0, 0], [1, 0], [math.nan, 1]], "finite"),
        ([[0, 0], [1, 0], [math.inf, 1]], "finite"),
        ([[0, 0, 0], [1, 0, 0], [1, 1, 0]], r"\(N, 2\)"),
        ([0.0, 1.0, 2.0], r"\(N, 2\)"),
        ([[[0, 0], [1, 0], [1, 1]]], r"\(N, 2\)"),
    ],
)
def test_as_convex_polygon_rejects_bad_polygons(vertices: list, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        as_convex_polygon(vertices)


def test_as_convex_polygon_rejects_a_self_intersecting_star() -> None:
    # A pentagram: every turn has the same sign but the boundary winds twice.
    star = [[math.cos(a), math.sin(a)] for a in np.arange(5) * 4 * math.pi / 5]
    with pytest.raises(ValueError, match="self-intersecting"):
        as_convex_polygon(star)
    with pytest.raises(ValueError, match="self-intersecting"):
        as_convex_polygon(star[::-1])
    # A square traversed twice.
    with pytest.raises(ValueError, match="self-intersecting"):
        as_convex_polygon(np.concatenate([UNIT_SQUARE, UNIT_SQUARE]))


def test_as_convex_polygon_names_the_argument() -> None:
    with pytest.raises(ValueError, match=r"obstacles\[3\]"):
        as_convex_polygon([[0, 0], [1, 0]], name="obstacles[3]")


@pytest.mark.parametrize(
    "vertices", [[["a", "b"], ["c", "d"], ["e", "f"]], [[0, 0], [1, 0], [1j, 1]], "square"]
)
def test_as_convex_polygon_rejects_non_numbers_with_type_error(vertices: object) -> None:
    with pytest.raises(TypeError, match="numbers"):
        as_convex_polygon(vertices)  # type: ignore[arg-type]


def test_as_convex_polygon_accepts_a_regular_polygon_of_many_vertices() -> None:
    angles = np.linspace(0, 2 * math.pi, 40, endpoint=False)
    poly = as_convex_polygon(np.column_stack([np.cos(angles), np.sin(angles)]))
    assert poly.shape == (40, 2)


# ---------------------------------------------------------------------------------------------
# rectangle and edge_normals


def test_rectangle_vertices_and_rotation() -> None:
    r = rectangle((1.0, 2.0), (0.4, 0.2))
    np.testing.assert_allclose(r, [[0.8, 1.9], [1.2, 1.9], [1.2, 2.1], [0.8, 2.1]])
    assert signed_area(r) == pytest.approx(0.08)
    rot = rectangle((0.0, 0.0), (2.0, 1.0), angle=math.pi / 2)
    expected = [[0.5, -1.0], [0.5, 1.0], [-0.5, 1.0], [-0.5, -1.0]]
    np.testing.assert_allclose(rot, expected, atol=1e-15)
    assert signed_area(rot) == pytest.approx(2.0)
    # Already a valid convex CCW polygon.
    np.testing.assert_array_equal(as_convex_polygon(rot), rot)


@pytest.mark.parametrize("size", [(0.0, 1.0), (1.0, -1.0), (math.nan, 1.0)])
def test_rectangle_rejects_non_positive_sizes(size: tuple[float, float]) -> None:
    with pytest.raises(ValueError, match="size"):
        rectangle((0.0, 0.0), size)


def test_edge_normals_are_outward_unit_vectors() -> None:
    normals, offsets = edge_normals(UNIT_SQUARE)
    np.testing.assert_allclose(normals, [[0, -1], [1, 0], [0, 1], [-1, 0]], atol=1e-15)
    np.testing.assert_allclose(offsets, [0, 1, 1, 0], atol=1e-15)
    tri = as_convex_polygon([[0, 0], [3, 0], [0, 4]])
    normals, _ = edge_normals(tri)
    np.testing.assert_allclose(np.hypot(normals[:, 0], normals[:, 1]), 1.0)
    centroid = tri.mean(axis=0)
    for n, a in zip(normals, tri, strict=True):
        assert float(n @ (a - centroid)) > 0


# ---------------------------------------------------------------------------------------------
# Signed distance


@pytest.mark.parametrize(
    ("point", "expected"),
    [
        ((0.5, 0.5), -0.5),
        ((0.5, 0.1), -0.1),
        ((0.9, 0.5), -0.1),
        ((2.0, 0.5), 1.0),
        ((0.5, -0.25), 0.25),
        ((2.0, 2.0), math.sqrt(2.0)),
        ((-3.0, -4.0), 5.0),
        ((1.0, 0.5), 0.0),
        ((0.0, 0.0), 0.0),
    ],
)
def test_signed_distance_known_values(point: tuple[float, float], expected: float) -> None:
    # The three implementations: ObstacleMap.contains's, the single env's and the vector env's.
    assert float(signed_distance_batch(point, UNIT_SQUARE)) == pytest.approx(expected, abs=1e-15)
    assert ObstacleMap([UNIT_SQUARE]).signed_distance(*point) == pytest.approx(expected, abs=1e-15)
    polys, mask = ObstacleMap([UNIT_SQUARE]).padded()
    padded = padded_signed_distance(np.array([point]), polys[None], mask[None])
    assert padded[0, 0] == pytest.approx(expected, abs=1e-15)


def test_signed_distance_batch_shapes_and_agreement() -> None:
    rng = np.random.default_rng(1)
    pts = rng.uniform(-1, 2, size=(3, 4, 2))
    d = signed_distance_batch(pts, UNIT_SQUARE)
    assert d.shape == (3, 4)
    square = ObstacleMap([UNIT_SQUARE])
    for idx in np.ndindex(3, 4):
        assert d[idx] == pytest.approx(square.signed_distance(*pts[idx]), abs=1e-15)
        assert d[idx] == signed_distance_batch(pts[idx], UNIT_SQUARE)  # alone as in a batch
    inside = np.all((pts > 0) & (pts < 1), axis=-1)
    np.testing.assert_array_equal(d < 0, inside)
    np.testing.assert_array_equal(square.contains(pts), inside)


def test_signed_distance_to_a_triangle_outside_a_vertex_and_an_edge() -> None:
    tri = as_convex_polygon([[0, 0], [4, 0], [0, 3]])
    # Beyond the hypotenuse, whose outward normal is (3, 4) / 5 through (4, 0); beyond the
    # vertex (4, 0); inside, 1 m from the two legs.
    points = [(4.0 + 0.6, 0.8), (5.0, -1.0), (1.0, 1.0)]
    expected = [1.0, math.sqrt(2), -1.0]
    np.testing.assert_allclose(signed_distance_batch(points, tri), expected)
    triangle = ObstacleMap([tri])
    assert [triangle.signed_distance(*p) for p in points] == pytest.approx(expected)


# ---------------------------------------------------------------------------------------------
# Padded batch queries against the scalar versions in obstacles.py


def random_convex_polygon(rng: np.random.Generator) -> np.ndarray:
    """3–7 vertices on an ellipse at sorted random angles (convex, counter-clockwise)."""
    n = int(rng.integers(3, 8))
    while True:
        angles = np.sort(rng.uniform(0, 2 * math.pi, n))
        gaps = np.diff(np.append(angles, angles[0] + 2 * math.pi))
        if gaps.min() > 0.2 and gaps.max() < math.pi - 0.1:
            break
    centre = rng.uniform(-1.0, 1.0, 2)
    radii = rng.uniform(0.1, 0.5, 2)
    rotation = rng.uniform(0, math.pi)
    pts = np.column_stack([radii[0] * np.cos(angles), radii[1] * np.sin(angles)])
    c, s = math.cos(rotation), math.sin(rotation)
    return pts @ np.array([[c, s], [-s, c]]) + centre


def random_maps(rng: np.random.Generator, count: int) -> list[ObstacleMap]:
    # Map sizes 0..4, so that after stacking some polygon slots are absent.
    return [
        ObstacleMap([random_convex_polygon(rng) for _ in range(int(rng.integers(0, 5)))])
        for _ in range(count)
    ]


def stack(maps: list[ObstacleMap], max_vertices: int = 0) -> tuple[np.ndarray, np.ndarray]:
    p = max(len(m) for m in maps)
    v = max([max_vertices] + [len(q) for m in maps for q in m.polygons])
    padded = [m.padded(max_polygons=p, max_vertices=v) for m in maps]
    return np.stack([a for a, _ in padded]), np.stack([b for _, b in padded])


def test_padded_signed_distance_matches_scalar_version() -> None:
    rng = np.random.default_rng(42)
    maps = random_maps(rng, 60)
    polys, mask = stack(maps, max_vertices=9)
    # Points: random ones, plus polygon centroids (inside) where a map has polygons.
    points = rng.uniform(-1.5, 1.5, size=(len(maps), 2))
    for b, m in enumerate(maps):
        if len(m) and b % 2:
            points[b] = m.polygons[0].mean(axis=0)
    d = padded_signed_distance(points, polys, mask)
    assert d.shape == mask.shape[:2]
    inside_count = 0
    for b, m in enumerate(maps):
        for p in range(polys.shape[1]):
            if p < len(m):
                expected = ObstacleMap([m.polygons[p]]).signed_distance(*points[b])
                assert d[b, p] == pytest.approx(expected, abs=1e-12)
                inside_count += expected < 0
            else:
                assert d[b, p] == math.inf
        assert d[b].min() == pytest.approx(m.signed_distance(*points[b]), abs=1e-12)
    assert inside_count >= 20


def test_padded_ray_distance_matches_scalar_version() -> None:
    rng = np.random.default_rng(7)
    maps = [*random_maps(rng, 60), ObstacleMap()]
    polys, mask = stack(maps, max_vertices=8)
    origins = rng.uniform(-1.5, 1.5, size=(len(maps), 2))
    for b, m in enumerate(maps):
        if len(m) and b % 3 == 0:
            origins[b] = m.polygons[-1].mean(axis=0)
    angles = np.linspace(-math.pi, math.pi, 36, endpoint=False)
    directions = np.broadcast_to(
        np.column_stack([np.cos(angles), np.sin(angles)]), (len(maps), len(angles), 2)
    )
    max_range = 1.5
    got = padded_ray_distance(origins, directions, polys, mask, max_range)
    assert got.shape == (len(maps), len(angles))
    for b, m in enumerate(maps):
        expected = m.ranges(origins[b, 0], origins[b, 1], 0.0, angles.tolist(), max_range)
        np.testing.assert_allclose(got[b], expected, rtol=0, atol=1e-12)
    hits = (got > 0) & (got < max_range)
    assert hits.sum() > 100
    assert (got == 0).sum() >= 36 * 10
    assert (got == max_range).sum() > 100


def test_padded_queries_with_no_polygon_slots() -> None:
    polys = np.zeros((3, 0, 3, 2))
    mask = np.zeros((3, 0, 3), dtype=bool)
    points = np.zeros((3, 2))
    assert padded_signed_distance(points, polys, mask).shape == (3, 0)
    dirs = np.tile([[1.0, 0.0], [0.0, 1.0]], (3, 1, 1))
    np.testing.assert_array_equal(padded_ray_distance(points, dirs, polys, mask, 2.5), 2.5)


def test_padded_queries_on_a_known_square() -> None:
    polys, mask = ObstacleMap([UNIT_SQUARE]).padded(max_polygons=2, max_vertices=6)
    polys, mask = polys[None], mask[None]
    d = padded_signed_distance(np.array([[2.0, 0.5]]), polys, mask)
    np.testing.assert_array_equal(d, [[1.0, math.inf]])
    dirs = np.array([[[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]]])
    r = padded_ray_distance(np.array([[-0.5, 0.5]]), dirs, polys, mask, 3.0)
    np.testing.assert_allclose(r, [[0.5, 3.0, 3.0]])
    r_inside = padded_ray_distance(np.array([[0.5, 0.5]]), dirs, polys, mask, 3.0)
    np.testing.assert_array_equal(r_inside, 0.0)
    # A ray along the line of the top edge grazes it; one a hair above misses.
    square = ObstacleMap([UNIT_SQUARE])
    for y, expected in ((1.0, 0.5), (1.0 + 1e-9, 3.0)):
        r = padded_ray_distance(np.array([[-0.5, y]]), dirs[:, :1], polys, mask, 3.0)
        assert r[0, 0] == pytest.approx(expected)
        assert square.ranges(-0.5, y, 0.0, [0.0], 3.0)[0] == pytest.approx(expected)
