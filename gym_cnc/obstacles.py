"""Static convex obstacles: collision, clearance and a range sensor.

The robot's footprint is a disc of radius ``RobotParams.footprint_radius`` about its axle centre.
It collides with an obstacle when its centre is closer to the polygon than that radius (or
inside it). Clearance is the distance between the footprint's rim and the nearest obstacle:
``signed distance(centre, polygon) - radius`` [m], negative when overlapping, ``inf`` without
obstacles.

The range sensor stands in for the paper's IR sensors: a few rays from the robot's centre at fixed
angles to its heading, each returning the distance to the first obstacle along it, capped at
``max_range``.

:class:`ObstacleMap` keeps the edges as plain floats for the single environment's hot path and as
padded arrays (:meth:`ObstacleMap.padded`) for the vector environment.

A map holds at most :data:`MAX_OBSTACLES` polygons of :data:`MAX_OBSTACLE_VERTICES` vertices in
all: every step of the single env loops over every edge in Python.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gym_cnc.geometry import FloatArray, as_convex_polygon, signed_distance_batch

MAX_OBSTACLES = 1000
MAX_OBSTACLE_VERTICES = 10_000  # summed over the polygons of a map

# One edge: start (ax, ay), direction (ex, ey), 1/|e|², outward unit normal (nx, ny), offset.
_Edge = tuple[float, float, float, float, float, float, float, float]


def _edges(poly: FloatArray) -> list[_Edge]:
    out = []
    n = len(poly)
    for i in range(n):
        ax, ay = float(poly[i, 0]), float(poly[i, 1])
        bx, by = float(poly[(i + 1) % n, 0]), float(poly[(i + 1) % n, 1])
        ex, ey = bx - ax, by - ay
        length = math.hypot(ex, ey)
        nx, ny = ey / length, -ex / length
        out.append((ax, ay, ex, ey, 1.0 / (ex * ex + ey * ey), nx, ny, nx * ax + ny * ay))
    return out


def _signed_distance(px: float, py: float, edges: list[_Edge]) -> float:
    inside_depth = -math.inf
    best2 = math.inf
    for ax, ay, ex, ey, inv_len2, nx, ny, off in edges:
        inside_depth = max(inside_depth, nx * px + ny * py - off)
        dx, dy = px - ax, py - ay
        t = (dx * ex + dy * ey) * inv_len2
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        qx, qy = dx - t * ex, dy - t * ey
        best2 = min(best2, qx * qx + qy * qy)
    dist = math.sqrt(best2)
    return -dist if inside_depth <= 0.0 else dist


def _ray_distance(
    ox: float, oy: float, dx: float, dy: float, edges: list[_Edge], max_range: float
) -> float:
    t_enter, t_exit = 0.0, max_range
    for _ax, _ay, _ex, _ey, _inv, nx, ny, off in edges:
        num = off - (nx * ox + ny * oy)
        den = nx * dx + ny * dy
        if den == 0.0:
            if num < 0.0:
                return max_range
        elif den < 0.0:
            t_enter = max(t_enter, num / den)
        else:
            t_exit = min(t_exit, num / den)
        if t_enter > t_exit:
            return max_range
    return t_enter


class ObstacleMap:
    """A set of static convex polygons.

    Args:
        polygons: each an (N, 2) array of vertices [m], convex, either winding order.

    Raises:
        ValueError: a polygon that is empty, degenerate or not convex (the message names which),
            or more than :data:`MAX_OBSTACLES` polygons or :data:`MAX_OBSTACLE_VERTICES`
            vertices.
    """

    def __init__(self, polygons: Iterable[ArrayLike] = ()) -> None:
        given = list(polygons)
        if len(given) > MAX_OBSTACLES:
            raise ValueError(
                f"obstacles: {len(given)} polygons, more than MAX_OBSTACLES = {MAX_OBSTACLES}"
            )
        self.polygons: tuple[FloatArray, ...] = tuple(
            as_convex_polygon(p, name=f"obstacles[{i}]") for i, p in enumerate(given)
        )
        vertices = sum(len(p) for p in self.polygons)
        if vertices > MAX_OBSTACLE_VERTICES:
            raise ValueError(
                f"obstacles: {vertices} vertices in all, more than MAX_OBSTACLE_VERTICES = "
                f"{MAX_OBSTACLE_VERTICES}"
            )
        for poly in self.polygons:
            poly.setflags(write=False)
        self._edges = [_edges(p) for p in self.polygons]
        # Bounding circles (vertex mean, farthest vertex): a ray from farther away than a
        # reading already found cannot meet the polygon sooner, so ranges() skips it.
        self._circles = [
            (float(c[0]), float(c[1]), float(np.max(np.hypot(*(p - c).T))))
            for p in self.polygons
            for c in [p.mean(axis=0)]
        ]

    def __len__(self) -> int:
        return len(self.polygons)

    def __repr__(self) -> str:
        return f"ObstacleMap({[p.tolist() for p in self.polygons]})"

    def __reduce__(self) -> tuple[type, tuple[list[FloatArray]]]:
        return ObstacleMap, (list(self.polygons),)

    def signed_distance(self, x: float, y: float) -> float:
        """Signed distance from a point to the nearest obstacle [m] (``inf`` if none)."""
        best = math.inf
        for edges in self._edges:
            best = min(best, _signed_distance(x, y, edges))
        return best

    def clearance(self, x: float, y: float, radius: float) -> float:
        """Gap between a disc of ``radius`` at (x, y) and the nearest obstacle [m]."""
        return self.signed_distance(x, y) - radius

    def ranges(
        self, x: float, y: float, theta: float, angles: Sequence[float], max_range: float
    ) -> list[float]:
        """Range-sensor readings [m], one per ray, ``max_range`` where nothing is seen.

        Args:
            x, y, theta: sensor pose [m, m, rad].
            angles: ray directions relative to the heading [rad].
            max_range: cap [m].
        """
        near = [
            edges
            for edges, (cx, cy, r) in zip(self._edges, self._circles, strict=True)
            if math.hypot(cx - x, cy - y) - r < max_range
        ]
        if not near:
            return [max_range] * len(angles)
        out = []
        for a in angles:
            dx, dy = math.cos(theta + a), math.sin(theta + a)
            best = max_range
            for edges in near:
                best = min(best, _ray_distance(x, y, dx, dy, edges, best))
            out.append(best)
        return out

    def contains(self, points: ArrayLike, margin: float = 0.0) -> NDArray[np.bool_]:
        """Whether points lie within ``margin`` of any obstacle. ``points``: (..., 2) [m]."""
        p = np.asarray(points, dtype=np.float64)
        inside = np.zeros(p.shape[:-1], dtype=bool)
        for poly in self.polygons:
            inside |= signed_distance_batch(p, poly) < margin
        return inside

    def padded(
        self, max_polygons: int | None = None, max_vertices: int | None = None
    ) -> tuple[FloatArray, NDArray[np.bool_]]:
        """The polygons as (P, V, 2) vertices padded by repeating vertex 0, and a (P, V) mask.

        Args:
            max_polygons, max_vertices: pad to at least these sizes (for stacking maps of
                different sizes); an all-false mask row is an absent polygon.
        """
        p = max(len(self.polygons), max_polygons or 0)
        v = max([len(q) for q in self.polygons] + [max_vertices or 0, 3])
        verts = np.zeros((p, v, 2))
        mask = np.zeros((p, v), dtype=bool)
        for i, poly in enumerate(self.polygons):
            verts[i, : len(poly)] = poly
            verts[i, len(poly) :] = poly[0]
            mask[i, : len(poly)] = True
        return verts, mask
