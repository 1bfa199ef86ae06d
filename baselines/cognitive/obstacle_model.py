"""The obstacle neural network model of the cognitive layer (paper §3.2.1, eqs. 26–29).

One network per convex obstacle, with one hidden neuron per polygon edge (docs/paper-notes.md §5):

* eq. 26, ``IH_m = xw_m x + yw_m y + phi_m``, is positive on the inner side of edge m;
* eq. 27, ``OH_m = f(IH_m)``;
* eq. 28, ``C_o = f(sum_m OH_m - phi_o)`` with ``phi_o = M - 0.5`` (M edges), so C_o ≈ 1 only
  where every OH_m ≈ 1, i.e. inside the polygon, and ≈ 0 outside;
* eq. 29, ``f(s) = 1 / (1 + exp(-s / p))``.

**Normalised weights (a deviation from the paper's construction).** Building the weights
straight from the vertices, ``xw_m = -(b_{m+1} - b_m)``, ``yw_m = a_{m+1} - a_m``, makes IH_m the
signed distance to edge m *times the edge's length*, so the sigmoid's effective width is
``p / length`` and differs from edge to edge. We divide by the length: (xw_m, yw_m) is the inward
unit normal and IH_m is the signed distance to edge m in metres, so ``p`` is a length [m] — the
distance over which OH_m rises from 0.27 to 0.73 is 2 p. With p = 0.01 m the answer is a clean
0/1 more than ≈ 3 p from the boundary. Near a vertex two hidden neurons are below 1 at once, so the
0.5 level set is rounded inward there by about ``p ln 3`` along each edge: the model is a slightly
cornerless polygon. The planner therefore also tests segments against the exact polygon.

**Inflation.** The robot is a disc, so an obstacle is grown outward by a margin (the robot's
half-width plus a safety margin, docs/paper-notes.md §5) before the network is built: every edge
moves out by ``inflate`` along its normal (a mitred offset, which covers the true rounded Minkowski
sum and over-covers its corners by at most ``inflate (1/cos(a/2) - 1)`` for a turn angle a).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gym_cnc.geometry import FloatArray, as_convex_polygon, edge_normals


def stable_sigmoid(s: ArrayLike, p: float) -> FloatArray:
    """The activation of eq. 29, f(s) = 1 / (1 + exp(-s / p)), without overflow.

    Args:
        s: (...) inputs.
        p: steepness parameter, > 0 (same units as ``s``).

    Returns:
        (...) values in [0, 1].

    >>> stable_sigmoid([-1e6, 0.0, 1e6], 0.01).tolist()
    [0.0, 0.5, 1.0]
    """
    z = np.asarray(s, dtype=np.float64) / p
    e = np.exp(-np.abs(z))  # in (0, 1]: never overflows
    return np.where(z >= 0.0, 1.0 / (1.0 + e), e / (1.0 + e))


def inflate_polygon(poly: FloatArray, margin: float) -> FloatArray:
    """Grow a counter-clockwise convex polygon by moving every edge out by ``margin``.

    Each new vertex is where the two offset edges meeting at the old vertex intersect (mitred
    corners): ``v + margin (n_prev + n_next) / (1 + n_prev · n_next)`` for unit outward normals.

    Args:
        poly: (M, 2) counter-clockwise convex polygon [m].
        margin: outward offset [m], >= 0.

    Returns:
        (M, 2) counter-clockwise vertices [m].
    """
    if margin == 0.0:
        return poly.copy()
    normals, _ = edge_normals(poly)  # normals[m] belongs to edge (v_m, v_{m+1})
    prev = np.roll(normals, 1, axis=0)  # edge (v_{m-1}, v_m)
    denom = 1.0 + np.sum(prev * normals, axis=1)
    return poly + margin * (prev + normals) / denom[:, None]


@dataclasses.dataclass(frozen=True, eq=False)
class ObstacleNet:
    """The obstacle neural model of one convex polygon (eqs. 26–29).

    Attributes:
        vertices: (M, 2) counter-clockwise vertices of the (inflated) polygon the net models [m].
        weights: (M, 2) columns (xw_m, yw_m) of eq. 26: inward unit edge normals.
        biases: (M,) phi_m of eq. 26 [m]: IH_m is the signed distance inside edge m.
        phi_o: output bias of eq. 28, M - 0.5.
        p: steepness of eq. 29 [m].
        inflate: the margin the source polygon was grown by [m].
    """

    vertices: FloatArray
    weights: FloatArray
    biases: FloatArray
    phi_o: float
    p: float
    inflate: float

    def __post_init__(self) -> None:
        for name in ("vertices", "weights", "biases"):
            arr = np.array(getattr(self, name), dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def from_vertices(
        cls, vertices: ArrayLike, p: float = 0.01, inflate: float = 0.0
    ) -> ObstacleNet:
        """Build the network of a convex polygon (docs/paper-notes.md §5).

        Args:
            vertices: (M, 2) convex polygon [m], either winding order.
            p: sigmoid steepness of eq. 29 [m], > 0; much smaller than the obstacle.
            inflate: grow the polygon outward by this margin first [m], >= 0 (the robot's
                half-width plus a safety margin).

        Raises:
            ValueError: a degenerate or non-convex polygon, p <= 0 or inflate < 0.
        """
        if not (np.isfinite(p) and p > 0):
            raise ValueError(f"ObstacleNet: p must be a finite length > 0 [m], got {p!r}")
        if not (np.isfinite(inflate) and inflate >= 0):
            raise ValueError(
                f"ObstacleNet: inflate must be a finite length >= 0 [m], got {inflate!r}"
            )
        poly = inflate_polygon(as_convex_polygon(vertices), float(inflate))
        normals, offsets = edge_normals(poly)
        # Inside edge m when n_m · q <= offset_m, so IH_m = -n_m · q + offset_m (eq. 26).
        return cls(
            vertices=poly,
            weights=-normals,
            biases=offsets,
            phi_o=len(poly) - 0.5,
            p=float(p),
            inflate=float(inflate),
        )

    @property
    def num_edges(self) -> int:
        """M, the number of hidden neurons (= edges = vertices)."""
        return len(self.biases)

    def hidden(self, points: ArrayLike) -> FloatArray:
        """OH_m of eqs. 26–27 for (..., 2) points: (..., M) values in [0, 1]."""
        q = np.asarray(points, dtype=np.float64)
        return stable_sigmoid(q @ self.weights.T + self.biases, self.p)

    def output(self, points: ArrayLike) -> FloatArray:
        """C_o of eq. 28 for (..., 2) points [m]: (...) values in [0, 1], ≈ 1 inside."""
        return stable_sigmoid(np.sum(self.hidden(points), axis=-1) - self.phi_o, self.p)

    def inside(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Whether C_o > 0.5 (the paper's "C_o = 1") for (..., 2) points: (...) booleans."""
        # f is monotone with f(0) = 0.5, so this is sum OH_m > phi_o: the output sigmoid is skipped.
        return np.sum(self.hidden(points), axis=-1) > self.phi_o

    def path_hits(self, path: ArrayLike) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """Which polyline points are inside (eq. 32) and which segments cut the polygon (eq. 33).

        Points use the network (C_o > 0.5). Segments use the exact polygon, with the
        separating-axis test on the edge normals (both ends outside one edge, read off the same
        IH_m of eq. 26) and on the segment's own normal (every vertex on one side); touching
        counts as cutting.

        Args:
            path: (..., P, 2) polylines [m], P >= 2.

        Returns:
            inside: (..., P) booleans; hit: (..., P - 1) booleans.
        """
        q = np.asarray(path, dtype=np.float64)
        ih = q @ self.weights.T + self.biases  # (..., P, M), > 0 inside edge m
        inside = np.sum(stable_sigmoid(ih, self.p), axis=-1) > self.phi_o
        outside_edge = np.any(np.maximum(ih[..., :-1, :], ih[..., 1:, :]) < 0.0, axis=-1)
        a = q[..., :-1, :]
        d = q[..., 1:, :] - a
        # cross(d, v - a) for every vertex v: d_x v_y - d_y v_x - (d_x a_y - d_y a_x).
        cross = d[..., :1] * self.vertices[:, 1] - d[..., 1:] * self.vertices[:, 0]
        cross -= (d[..., 0] * a[..., 1] - d[..., 1] * a[..., 0])[..., None]
        one_side = np.all(cross > 0.0, axis=-1) | np.all(cross < 0.0, axis=-1)
        return inside, ~(outside_edge | one_side)


def build_nets(
    obstacles: Iterable[ArrayLike], p: float = 0.01, inflate: float = 0.0
) -> tuple[ObstacleNet, ...]:
    """One :class:`ObstacleNet` per convex polygon in ``obstacles`` (same ``p`` and margin)."""
    return tuple(ObstacleNet.from_vertices(v, p=p, inflate=inflate) for v in obstacles)


def inside_any(nets: Sequence[ObstacleNet], points: ArrayLike) -> NDArray[np.bool_]:
    """Whether (..., 2) points are inside any of the nets' polygons: (...) booleans."""
    q = np.asarray(points, dtype=np.float64)
    out = np.zeros(q.shape[:-1], dtype=bool)
    for net in nets:
        out |= net.inside(q)
    return out
