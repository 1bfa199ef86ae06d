"""Planar geometry: angle wrapping, frame rotation and convex-polygon queries.

Pure functions with no state. Scalar versions work on plain Python floats (the single
environment's hot path, see ``docs/paper-notes.md`` §8); the ``*_batch`` versions work on numpy
arrays (the vector environment and the planners).

Polygons are ``(N, 2)`` arrays of vertices in metres, convex and counter-clockwise after
:func:`as_convex_polygon`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def wrap_angle(angle: float) -> float:
    """Wrap an angle to [-pi, pi).

    Args:
        angle: angle [rad].

    Returns:
        The same direction as an angle in [-pi, pi) [rad].

    >>> round(wrap_angle(3 * math.pi / 2), 6)
    -1.570796
    """
    wrapped = (angle + math.pi) % (2.0 * math.pi) - math.pi
    # For an angle a hair below -pi (e.g. nextafter(-pi, -inf)) the modulo rounds up to 2 pi
    # and the result would be +pi, outside [-pi, pi); it is the same direction as -pi.
    return -math.pi if wrapped >= math.pi else wrapped


def wrap_angle_batch(angle: ArrayLike) -> FloatArray:
    """Array version of :func:`wrap_angle`."""
    wrapped = np.mod(np.asarray(angle, dtype=np.float64) + np.pi, 2.0 * np.pi) - np.pi
    # Same rounding guard as in wrap_angle (NaN stays NaN: the comparison is false).
    return np.where(wrapped >= np.pi, -np.pi, wrapped)


def to_robot_frame(dx: float, dy: float, theta: float) -> tuple[float, float]:
    """Rotate a world-frame vector into the robot frame (the rotation of eq. 10).

    Args:
        dx, dy: world-frame components [m].
        theta: robot heading [rad].

    Returns:
        (forward, left) components in the robot frame [m].
    """
    c = math.cos(theta)
    s = math.sin(theta)
    return c * dx + s * dy, -s * dx + c * dy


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
    try:
        poly = np.array(vertices, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise TypeError(f"{name} must be an (N, 2) array of numbers, got {vertices!r}") from error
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


def signed_distance(px: float, py: float, poly: FloatArray) -> float:
    """Signed distance from a point to a convex polygon [m]: negative inside.

    Args:
        px, py: the point [m].
        poly: (N, 2) counter-clockwise convex polygon [m].
    """
    return float(signed_distance_batch(np.array([[px, py]]), poly)[0])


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


def segment_intersects_polygon(
    start: ArrayLike, end: ArrayLike, poly: FloatArray, margin: float = 0.0
) -> NDArray[np.bool_]:
    """Whether segments come within ``margin`` of a convex polygon.

    Exact for ``margin = 0`` (separating-axis test on the polygon's edge normals and the
    segment's normal); for ``margin > 0`` the polygon is grown by ``margin`` along its edge
    normals, which over-covers its corners slightly (conservative).

    Args:
        start, end: (..., 2) segment end points [m].
        poly: (N, 2) counter-clockwise convex polygon [m].
        margin: clearance to keep [m], >= 0.

    Returns:
        (...) booleans.
    """
    s = np.asarray(start, dtype=np.float64)
    e = np.asarray(end, dtype=np.float64)
    normals, offsets = edge_normals(poly)
    offsets = offsets + margin
    ps = s @ normals.T  # (..., N)
    pe = e @ normals.T
    separated_by_edge = np.any(np.minimum(ps, pe) > offsets, axis=-1)
    d = e - s
    seg_normal = np.stack([-d[..., 1], d[..., 0]], axis=-1)  # (..., 2)
    proj = np.einsum("...k,nk->...n", seg_normal, poly)  # (..., N)
    base = np.sum(seg_normal * s, axis=-1)
    reach = margin * np.hypot(seg_normal[..., 0], seg_normal[..., 1])
    separated_by_segment = (np.min(proj, axis=-1) - reach > base) | (
        np.max(proj, axis=-1) + reach < base
    )
    return ~(separated_by_edge | separated_by_segment)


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
    n_poly, n_vert = polys.shape[1], polys.shape[2]
    if n_poly == 0:
        return np.zeros((points.shape[0], 0))
    # Loop over the (small) vertex axis on (B, P) slices; padded edges have zero length.
    px = points[:, 0, None]
    py = points[:, 1, None]
    best = np.full(np.broadcast_shapes(px.shape, polys.shape[:2]), np.inf)
    inside = np.ones(best.shape, dtype=bool)
    for k in range(n_vert):
        ax, ay = polys[:, :, k, 0], polys[:, :, k, 1]
        nxt = polys[:, :, (k + 1) % n_vert]
        abx = nxt[..., 0] - ax
        aby = nxt[..., 1] - ay
        apx = px - ax
        apy = py - ay
        len2 = abx * abx + aby * aby
        safe = np.where(len2 > 0.0, len2, 1.0)
        t = (apx * abx + apy * aby) / safe
        np.maximum(t, 0.0, out=t)
        np.minimum(t, 1.0, out=t)
        cx = apx - t * abx
        cy = apy - t * aby
        cx *= cx
        cy *= cy
        cx += cy
        np.minimum(best, cx, out=best)
        side = aby * apx - abx * apy  # > 0 outside that edge; 0 for padded edges
        inside &= side <= 0.0
    dist = np.sqrt(best)
    present = np.zeros(mask.shape[:-1], dtype=bool)  # np.any over a short axis is slow
    for k in range(mask.shape[-1]):
        present |= mask[..., k]
    return np.where(present, np.where(inside, -dist, dist), np.inf)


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
    n_poly, n_vert = polys.shape[1], polys.shape[2]
    if n_poly == 0:
        return np.full(directions.shape[:2], float(max_range))
    # Loop over the (small) vertex axis on (B, R, P) slices. Padded (zero-length) edges have
    # zero normals, so den == num == 0 there and t is NaN, which fmax/fmin skip. Adding 0.0
    # turns a -0.0 den into +0.0, so a parallel edge with the origin outside it (num < 0) gives
    # t = -inf: an empty exit interval, i.e. blocked.
    ox = origins[:, None, 0, None]  # (B, 1, 1)
    oy = origins[:, None, 1, None]
    dx = np.ascontiguousarray(directions[..., 0])[..., None]  # (B, R, 1)
    dy = np.ascontiguousarray(directions[..., 1])[..., None]
    shape = np.broadcast_shapes(dx.shape, (polys.shape[0], 1, n_poly))
    t_enter = np.zeros(shape)
    t_exit = np.full(shape, np.inf)
    t = np.empty(shape)
    den = np.empty(shape)
    entering = np.empty(shape, dtype=bool)
    skip = np.array([0.0, np.inf])
    for k in range(n_vert):
        ax, ay = polys[:, None, :, k, 0], polys[:, None, :, k, 1]  # (B, 1, P)
        nxt = polys[:, None, :, (k + 1) % n_vert]
        nx = nxt[..., 1] - ay  # outward (unnormalised) normal
        ny = ax - nxt[..., 0]
        num = nx * (ax - ox) + ny * (ay - oy)  # (B, 1, P)
        np.multiply(dx, nx, out=den)
        den += dy * ny
        den += 0.0
        np.less(den, 0.0, out=entering)
        # Branch-free selects (np.where is slow on random masks): t * False is 0 or NaN and
        # fmax skips NaN; adding inf to entering edges' (finite) t takes them out of fmin.
        with np.errstate(divide="ignore", invalid="ignore"):
            np.divide(num, den, out=t)
            np.fmax(t_enter, t * entering, out=t_enter)
        t += skip.take(entering.view(np.uint8))
        np.fmin(t_exit, t, out=t_exit)
    present = np.zeros(mask.shape[:-1], dtype=bool)  # np.any over a short axis is slow
    for k in range(mask.shape[-1]):
        present |= mask[..., k]
    present = present[:, None]  # (B, 1, P)
    hit = (t_enter <= t_exit) & present
    dist = np.where(hit, t_enter, np.inf)
    return np.minimum(np.min(dist, axis=-1), max_range)
