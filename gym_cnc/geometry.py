"""Planar geometry: angle wrapping, frame rotation and convex-polygon queries.

Pure functions with no state. :func:`wrap_angle` and :func:`robot_frame` take plain Python
floats (the single environment's hot path, see ``docs/performance.md``) or numpy arrays (the
vector environment) alike; the polygon queries work on numpy arrays (the vector environment,
the obstacle map's batch queries and the planners).

Polygons are ``(N, 2)`` arrays of vertices in metres, convex and counter-clockwise after
:func:`as_convex_polygon`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gym_cnc.validation import real_array

FloatArray = NDArray[np.float64]
_TWO_PI = 2.0 * math.pi


@overload
def wrap_angle(angle: float) -> float: ...


@overload
def wrap_angle(angle: FloatArray) -> FloatArray: ...


def wrap_angle(angle: Any) -> Any:
    """Wrap an angle to [-pi, pi): a float, or elementwise a float64 array (or numpy scalar).

    The one wrap of the package: ``(a + pi) mod 2 pi - pi``, the same bits for a float and for
    an array element (Python's ``%`` and ``np.mod`` round alike).

    Args:
        angle: angle [rad], a float or an array.

    Returns:
        The same direction as an angle in [-pi, pi) [rad], of ``angle``'s type and shape; NaN
        stays NaN.

    >>> round(wrap_angle(3 * math.pi / 2), 6)
    -1.570796
    >>> wrap_angle(np.array([math.pi, -3 * math.pi / 2])).round(6).tolist()
    [-3.141593, 1.570796]
    """
    wrapped = (angle + math.pi) % _TWO_PI - math.pi
    # For an angle a hair below -pi (e.g. nextafter(-pi, -inf)) the modulo rounds up to 2 pi
    # and the result is +pi, outside [-pi, pi): it is the same direction as -pi, and
    # pi - 2 pi is exactly -pi. Arithmetic rather than a branch, so that floats and arrays
    # share it (NaN stays NaN: the comparison is false).
    return wrapped - _TWO_PI * (wrapped >= math.pi)


def robot_frame(dx: Any, dy: Any, cos_theta: Any, sin_theta: Any) -> tuple[Any, Any]:
    """Rotate a world-frame vector into the robot frame: by -theta (the rotation of eq. 10).

    Floats, or numpy arrays that broadcast (the vector env rotates every row's reference points
    at once); the caller gives cos(theta) and sin(theta), computed once per pose.

    Args:
        dx, dy: world-frame components [m].
        cos_theta, sin_theta: of the robot heading theta.

    Returns:
        (forward, left) components in the robot frame [m].

    >>> robot_frame(0.0, 2.0, 0.0, 1.0)  # heading +y: world +y is straight ahead
    (2.0, 0.0)
    """
    return cos_theta * dx + sin_theta * dy, cos_theta * dy - sin_theta * dx


def as_convex_polygon(vertices: ArrayLike, name: str = "vertices") -> FloatArray:
    """Validate a convex polygon and return its vertices counter-clockwise.

    Args:
        vertices: (N, 2) vertices [m], N >= 3, in either winding order.
        name: what to call the argument in error messages.

    Returns:
        A new (N, 2) float64 array, counter-clockwise.

    Raises:
        ValueError: if the array is not (N, 2) with N >= 3, holds non-finite values, has
            repeated or collinear vertices, or is not convex.
        TypeError: if the vertices are not numbers.
    """
    poly = real_array(name, vertices, "an (N, 2) array of numbers")
    if poly.ndim != 2 or poly.shape[1] != 2 or poly.shape[0] < 3:
        raise ValueError(
            f"{name} must be an (N, 2) array with N >= 3 vertices, got shape {poly.shape}"
        )
    if not np.all(np.isfinite(poly)):
        raise ValueError(f"{name} must be finite, got {poly.tolist()}")
    edges = np.roll(poly, -1, axis=0) - poly
    if np.any(np.hypot(edges[:, 0], edges[:, 1]) < 1e-12):
        raise ValueError(f"{name} has repeated consecutive vertices: {poly.tolist()}")
    nxt = np.roll(edges, -1, axis=0)
    cross = edges[:, 0] * nxt[:, 1] - edges[:, 1] * nxt[:, 0]
    scale = np.max(np.abs(edges)) ** 2
    if np.any(np.abs(cross) < 1e-12 * scale):
        raise ValueError(f"{name} has three collinear consecutive vertices: {poly.tolist()}")
    if not (np.all(cross > 0) or np.all(cross < 0)):
        raise ValueError(f"{name} must describe a convex polygon, got {poly.tolist()}")
    if cross[0] < 0:
        poly = poly[::-1].copy()
    # A star polygon winds more than once with every turn the same sign.
    turn = np.sum(np.arctan2(cross, np.sum(edges * nxt, axis=1)))
    if abs(turn) > 2.0 * math.pi + 1e-6:
        raise ValueError(f"{name} is self-intersecting, got {poly.tolist()}")
    return poly


def rectangle(center: Sequence[float], size: Sequence[float], angle: float = 0.0) -> FloatArray:
    """Vertices of a rectangle, counter-clockwise.

    Args:
        center: (x, y) of the centre [m].
        size: (length along x, width along y) before rotation [m], both > 0.
        angle: rotation about the centre [rad].

    Returns:
        (4, 2) vertices [m].

    >>> rectangle((0.0, 0.0), (2.0, 1.0)).tolist()
    [[-1.0, -0.5], [1.0, -0.5], [1.0, 0.5], [-1.0, 0.5]]
    """
    length, width = (float(s) for s in size)
    if not (length > 0 and width > 0):
        raise ValueError(f"rectangle size must be two positive lengths [m], got {tuple(size)}")
    half = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64) * (
        0.5 * np.array([length, width])
    )
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    return half @ rot.T + np.asarray(center, dtype=np.float64)


def edge_normals(poly: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Outward unit normals and offsets of a counter-clockwise convex polygon's edges.

    A point p is inside the polygon when ``normals @ p <= offsets`` for every edge.

    Returns:
        normals: (N, 2) outward unit normals; offsets: (N,) [m].
    """
    edges = np.roll(poly, -1, axis=0) - poly
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.hypot(normals[:, 0], normals[:, 1])[:, None]
    offsets = np.sum(normals * poly, axis=1)
    return normals, offsets


def signed_distance_batch(points: ArrayLike, poly: FloatArray) -> FloatArray:
    """Signed distance from many points to one convex polygon [m]: negative inside.

    Args:
        points: (..., 2) points [m].
        poly: (N, 2) counter-clockwise convex polygon [m].

    Returns:
        (...) distances [m].
    """
    p = np.asarray(points, dtype=np.float64)
    a = poly
    ab = np.roll(poly, -1, axis=0) - poly  # (N, 2)
    ap = p[..., None, :] - a  # (..., N, 2)
    t = np.clip(np.sum(ap * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0.0, 1.0)
    closest = ap - t[..., None] * ab
    dist = np.min(np.hypot(closest[..., 0], closest[..., 1]), axis=-1)
    normals, offsets = edge_normals(poly)
    inside = np.all(p @ normals.T <= offsets, axis=-1)
    return np.where(inside, -dist, dist)


# Elements per temporary array of the padded queries: larger batches are cut into chunks of
# rows, whose temporaries stay in cache (results are per row, so the same either way).
_CHUNK_ELEMENTS = 32768
_SKIP = np.array([0.0, np.inf])


def _in_chunks(
    query: Callable[..., FloatArray],
    per_row: int,
    edges: PaddedEdges,
    row_arrays: tuple[FloatArray, ...],
    *options: Any,
) -> FloatArray:
    """``query(edges, *row_arrays, *options)`` on chunks of rows, concatenated: (B, ...)."""
    rows = row_arrays[0].shape[0]
    chunk = max(1, _CHUNK_ELEMENTS // per_row)
    if rows <= chunk:
        return query(edges, *row_arrays, *options)
    shared = edges.length2.shape[-1] == 1
    parts = []
    for start in range(0, rows, chunk):
        part = slice(start, start + chunk)
        part_edges = edges if shared else edges.rows(part)
        parts.append(query(part_edges, *(a[part] for a in row_arrays), *options))
    return np.concatenate(parts)


class PaddedEdges(NamedTuple):
    """The edges of padded convex polygons (:func:`padded_edges`), vertex-major.

    Edge k of polygon p of batch row b is at ``[..., k, p, b]``: the queries reduce over the
    vertex axis, and over the leading (x, y) axis of the stacked arrays. Edge k runs from
    vertex k to vertex k + 1 (mod V); a padded edge has zero length.

    Attributes:
        start: (2, V, P, B) edge start points (x, y) [m].
        edge: (2, V, P, B) edge vectors, end - start [m].
        normal: (2, V, P, B) outward (unnormalised) normals (end_y - start_y, start_x - end_x)
            [m].
        length2: (V, P, B) squared edge lengths, 1 for padded (zero-length) edges [m²].
        present: (P, B) whether the polygon exists (some vertex of it is real).
    """

    start: FloatArray
    edge: FloatArray
    normal: FloatArray
    length2: FloatArray
    present: NDArray[np.bool_]

    def rows(self, index: NDArray[np.int64] | slice) -> PaddedEdges:
        """The edges of the batch rows ``index``."""
        return PaddedEdges._make(a[..., index] for a in self)


def padded_edges(polys: FloatArray, mask: NDArray[np.bool_]) -> PaddedEdges:
    """Edge data of padded polygons, computed once for many queries.

    Args:
        polys: (B, P, V, 2) counter-clockwise polygons, each padded to V vertices by repeating
            its first vertex (see ``ObstacleMap.padded``).
        mask: (B, P, V) true for real vertices; a row of false is an absent polygon.

    Returns:
        The :class:`PaddedEdges`.
    """
    start = np.ascontiguousarray(np.transpose(polys, (3, 2, 1, 0)))  # (2, V, P, B)
    end = np.roll(start, -1, axis=1)
    edge = end - start
    length2 = edge[0] * edge[0] + edge[1] * edge[1]
    length2 = np.where(length2 > 0.0, length2, 1.0)
    normal = np.stack((edge[1], start[0] - end[0]))
    present = np.ascontiguousarray(np.any(mask, axis=-1).T)
    return PaddedEdges(start, edge, normal, length2, present)


def padded_signed_distance(
    points: FloatArray, polys: FloatArray, mask: NDArray[np.bool_]
) -> FloatArray:
    """Signed distance from points to padded convex polygons [m]: negative inside.

    Args:
        points: (B, 2) points [m].
        polys: (B, P, V, 2) counter-clockwise polygons, each padded to V vertices by repeating
            its first vertex (see ``ObstacleMap.padded``).
        mask: (B, P, V) true for real vertices; a row of false is an absent polygon.

    Returns:
        (B, P) distances; ``inf`` for absent polygons.
    """
    return edges_signed_distance(points, padded_edges(polys, mask))


def edges_signed_distance(points: FloatArray, edges: PaddedEdges) -> FloatArray:
    """:func:`padded_signed_distance` on precomputed :func:`padded_edges`.

    Args:
        points: (B, 2) points [m].
        edges: the polygons' edges, of B batch rows or of one row shared by every point.

    Returns:
        (B, P) distances; ``inf`` for absent polygons.
    """
    n_vert, n_poly = edges.length2.shape[:2]
    if n_poly == 0:
        return np.zeros((points.shape[0], 0))
    return _in_chunks(_signed_distance_chunk, n_vert * n_poly, edges, (points,))


def _sum_xy(products: FloatArray) -> FloatArray:
    """x + y of stacked (2, ...) components (np.add.reduce would turn -0.0 + -0.0 into 0.0)."""
    return products[0] + products[1]


def _signed_distance_chunk(edges: PaddedEdges, points: FloatArray) -> FloatArray:
    # (2, V, P, B) arrays, summed over x and y and reduced over the vertices; padded edges
    # have zero length.
    ap = points.T[:, None, None, :] - edges.start
    t = _sum_xy(ap * edges.edge)
    t /= edges.length2
    np.maximum(t, 0.0, out=t)
    np.minimum(t, 1.0, out=t)
    closest = ap - t * edges.edge
    closest *= closest
    dist = np.sqrt(np.minimum.reduce(_sum_xy(closest), axis=0))
    # > 0 outside that edge, 0 for padded edges; inside when no edge has the point outside
    # (NaN compares false either way).
    side = _sum_xy(edges.normal * ap)
    inside = np.maximum.reduce(side, axis=0) <= 0.0
    signed = np.where(inside, -dist, dist)
    return np.where(edges.present, signed, np.inf).T


def padded_ray_distance(
    origins: FloatArray,
    directions: FloatArray,
    polys: FloatArray,
    mask: NDArray[np.bool_],
    max_range: float,
) -> FloatArray:
    """Distances along rays to the nearest padded convex polygon (Cyrus–Beck clipping).

    Args:
        origins: (B, 2) ray origins [m]; an origin inside a polygon reads 0.
        directions: (B, R, 2) unit directions.
        polys: (B, P, V, 2) polygons padded as in :func:`padded_signed_distance`.
        mask: (B, P, V) real-vertex mask.
        max_range: longest distance reported [m].

    Returns:
        (B, R) distance to the first hit, ``max_range`` where nothing is hit within range.
    """
    return edges_ray_distance(origins, directions, padded_edges(polys, mask), max_range)


def edges_ray_distance(
    origins: FloatArray, directions: FloatArray, edges: PaddedEdges, max_range: float
) -> FloatArray:
    """:func:`padded_ray_distance` on precomputed :func:`padded_edges`.

    Args:
        origins: (B, 2) ray origins [m].
        directions: (B, R, 2) unit directions.
        edges: the polygons' edges, of B batch rows or of one row shared by every ray.
        max_range: longest distance reported [m].

    Returns:
        (B, R) distance to the first hit, ``max_range`` where nothing is hit within range.
    """
    n_vert, n_poly = edges.length2.shape[:2]
    if n_poly == 0:
        return np.full(directions.shape[:2], float(max_range))
    per_row = n_vert * n_poly * directions.shape[1]
    # t = num / den divides by zero on parallel edges; t * False is NaN where t is infinite.
    with np.errstate(divide="ignore", invalid="ignore"):
        return _in_chunks(_ray_distance_chunk, per_row, edges, (origins, directions), max_range)


def _ray_distance_chunk(
    edges: PaddedEdges, origins: FloatArray, directions: FloatArray, max_range: float
) -> FloatArray:
    # (V, P, R, B) arrays. Padded (zero-length) edges have zero normals, so den == num == 0
    # there and t is NaN, which fmax/fmin skip. Adding 0.0 turns a -0.0 den into +0.0, so a
    # parallel edge with the origin outside it (num < 0) gives t = -inf: an empty exit
    # interval, i.e. blocked.
    num = _sum_xy(edges.normal * (edges.start - origins.T[:, None, None, :]))
    rays = directions.transpose(2, 1, 0)[:, None, None]  # (2, 1, 1, R, B)
    den = _sum_xy(rays * edges.normal[:, :, :, None])
    den += 0.0
    entering = den < 0.0
    # Branch-free selects (np.where is slow on random masks): t * False is 0 or NaN and
    # fmax skips NaN; adding inf to entering edges' (finite) t takes them out of fmin.
    t = num[:, :, None] / den
    t_entering = t * entering
    t += _SKIP[entering.view(np.uint8)]
    # Over the vertices in their order, from 0 and inf (the hits' signed zeros depend on it).
    t_enter = np.fmax.reduce(t_entering, axis=0, initial=0.0)
    t_exit = np.fmin.reduce(t, axis=0, initial=np.inf)
    hit = (t_enter <= t_exit) & edges.present[:, None]
    dist = np.where(hit, t_enter, np.inf)
    return np.minimum(np.minimum.reduce(dist, axis=0), max_range).T
