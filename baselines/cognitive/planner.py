"""Re-planning the reference around static obstacles with PSO (paper §3.2, eqs. 30–38).

Three pieces, all pure functions of their arguments (NOTES.md §6 is the reading followed):

1. :func:`find_crossing` — the start point is the sample just before the first reference sample
   inside an obstacle (C_o = 1, eqs. 26–29), the end point the first later sample outside; a
   segment between two outside samples that still cuts an obstacle counts too.
2. Particle swarm optimisation, eqs. 30–31: a :class:`Swarm` record and :func:`init_swarm`,
   :func:`pso_step`, :func:`minimize`, with a cost vectorised over particles,
   ``(n_particles, d) -> (n_particles,)``, and a seeded ``numpy.random.Generator`` passed in.
3. :func:`replan` — one detour per crossing: fitness eq. 36 = length (eq. 35) / collision-free
   flag (eqs. 32–34), speed check eqs. 37–38, spliced into the reference one sample for one.

Choices where the paper is silent or breaks down (NOTES.md §6):

* **Search along the chord normal.** The paper spaces the via-points evenly in x between start
  and end and searches their y only; that fails where the path is near-vertical. Here the
  via-points are evenly spaced along the straight start→end chord and PSO searches their offsets
  along the chord's left normal — for a chord pointing +x that is exactly the paper's y-search.
* **Both sides.** The "optimal side" is undefined: PSO runs once with offsets in [0, R] (left of
  the chord) and once in [-R, 0] (right), and the shorter collision-free detour is kept.
* **Window widening.** When no collision-free detour exists between the paper's start and end
  samples, or it breaks the speed limit (e.g. the start sample is a few millimetres from the
  inflated obstacle, so the first segment would have to be almost perpendicular to the path), the
  window grows by one sample on each side and PSO runs again, up to ``max_widen`` times. Windows
  that would overlap are merged into one detour.
* **Length, eq. 35,** is the whole detour polyline start → via-points → end (the paper's sum runs
  over the via-points only, which ignores the two connecting segments).
* **Speed, eqs. 37–38:** ``V = length / (phi Ts)`` with phi the number of replaced samples, as
  printed; the true time from start to end sample is (phi + 1) Ts, so the check is slightly
  conservative. The largest per-segment speed is reported as well.
* PSO update: the paper's eq. 30 has no inertia weight (w = 1) and no velocity clamp and, with
  c1 = c2 = 2, does not converge. The default keeps c1 = c2 = 2 and adds w = 0.42, inside the
  order-2 stability region ``c1 + c2 < 24 (1 - w²) / (7 - 5 w)`` (Poli 2009), and a velocity
  clamp; :meth:`PSOParams.paper` gives the literal update (with the clamp NOTES.md asks for).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from baselines.cognitive.obstacle_model import ObstacleNet, build_nets
from gym_cnc.geometry import FloatArray
from gym_cnc.trajectories import Reference

CostFn = Callable[[FloatArray], FloatArray]
"""A fitness vectorised over particles: (n_particles, d) positions -> (n_particles,) costs."""

# Footprint radius of the robot (RobotParams.footprint_radius, 0.06 m) plus a 0.02 m margin.
DEFAULT_INFLATE = 0.08


# --------------------------------------------------------------------------------------- PSO


@dataclasses.dataclass(frozen=True)
class PSOParams:
    """Settings of the particle swarm (eqs. 30–31); the paper gives only c1 = c2 = 2.

    Attributes:
        n_particles: pop, the swarm size.
        n_iterations: number of updates.
        c1: cognitive acceleration constant (paper: 2).
        c2: social acceleration constant (paper: 2).
        inertia: w multiplying V^k in eq. 30 (paper: none, i.e. 1; default 0.42 converges).
        velocity_clamp: largest |V| per dimension as a fraction of (upper - lower), > 0
            (``inf`` for none).
        init_velocity: initial velocities are uniform in ±init_velocity (upper - lower).
    """

    n_particles: int = 30
    n_iterations: int = 100
    c1: float = 2.0
    c2: float = 2.0
    inertia: float = 0.42
    velocity_clamp: float = 0.2
    init_velocity: float = 0.1

    def __post_init__(self) -> None:
        if self.n_particles < 1:
            raise ValueError(f"PSOParams.n_particles must be >= 1, got {self.n_particles}")
        if self.n_iterations < 0:
            raise ValueError(f"PSOParams.n_iterations must be >= 0, got {self.n_iterations}")
        for name in ("c1", "c2", "inertia", "init_velocity"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"PSOParams.{name} must be a finite number >= 0, got {value!r}")
        if not self.velocity_clamp > 0:
            raise ValueError(f"PSOParams.velocity_clamp must be > 0, got {self.velocity_clamp!r}")

    @classmethod
    def paper(cls) -> PSOParams:
        """Eq. 30 as printed: no inertia weight (w = 1), c1 = c2 = 2, plus the velocity clamp."""
        return cls(inertia=1.0)


@dataclasses.dataclass(frozen=True, eq=False)
class Swarm:
    """The state of a particle swarm (eqs. 30–31).

    Attributes:
        positions: (n, d) y_{i,d}^k.
        velocities: (n, d) V_{i,d}^k.
        best_positions: (n, d) pbest_i, each particle's best position so far.
        best_costs: (n,) the costs of ``best_positions`` (``inf`` while never feasible).
        global_best: (d,) gbest, the best position found by the swarm.
        global_best_cost: cost of ``global_best``.
        lower, upper: (d,) box bounds of the search space.
        iteration: k, the number of updates applied.
    """

    positions: FloatArray
    velocities: FloatArray
    best_positions: FloatArray
    best_costs: FloatArray
    global_best: FloatArray
    global_best_cost: float
    lower: FloatArray
    upper: FloatArray
    iteration: int = 0


def _evaluate(cost: CostFn, positions: FloatArray) -> FloatArray:
    values = np.asarray(cost(positions), dtype=np.float64)
    if values.shape != (len(positions),):
        raise ValueError(
            f"cost must map (n_particles, d) -> (n_particles,), got {values.shape} for "
            f"{positions.shape}"
        )
    return np.where(np.isnan(values), np.inf, values)


def init_swarm(
    cost: CostFn,
    lower: ArrayLike,
    upper: ArrayLike,
    n_particles: int,
    rng: np.random.Generator,
    init_velocity: float = 0.1,
    seeds: ArrayLike | None = None,
) -> Swarm:
    """A swarm with positions uniform in the box [lower, upper], evaluated once.

    Args:
        cost: vectorised fitness, (n, d) -> (n,); NaN counts as ``inf``.
        lower, upper: (d,) bounds, lower <= upper.
        n_particles: swarm size.
        rng: the random generator (the only source of randomness).
        init_velocity: velocities uniform in ±init_velocity (upper - lower).
        seeds: optional (s, d) positions that replace the first s random particles (s <= n),
            e.g. a known feasible guess when most of the box has infinite cost.
    """
    lo = np.atleast_1d(np.asarray(lower, dtype=np.float64))
    hi = np.atleast_1d(np.asarray(upper, dtype=np.float64))
    if lo.ndim != 1 or lo.shape != hi.shape or np.any(lo > hi) or not np.all(np.isfinite(lo + hi)):
        raise ValueError(f"bounds must be finite (d,) arrays with lower <= upper, got {lo}, {hi}")
    span = hi - lo
    positions = lo + rng.random((n_particles, len(lo))) * span
    if seeds is not None:
        s = np.atleast_2d(np.asarray(seeds, dtype=np.float64))
        if s.shape[1] != len(lo) or len(s) > n_particles:
            raise ValueError(f"seeds must be (s <= {n_particles}, {len(lo)}), got {s.shape}")
        positions[: len(s)] = np.clip(s, lo, hi)
    velocities = (2.0 * rng.random(positions.shape) - 1.0) * (init_velocity * span)
    costs = _evaluate(cost, positions)
    best = int(np.argmin(costs))
    return Swarm(
        positions=positions,
        velocities=velocities,
        best_positions=positions.copy(),
        best_costs=costs,
        global_best=positions[best].copy(),
        global_best_cost=float(costs[best]),
        lower=lo,
        upper=hi,
    )


def pso_step(swarm: Swarm, cost: CostFn, params: PSOParams, rng: np.random.Generator) -> Swarm:
    """One PSO update, eqs. 30–31, with inertia weight, velocity clamp and box bounds.

    ``V <- w V + c1 r1 (pbest - y) + c2 r2 (gbest - y)`` (eq. 30; r1, r2 uniform in [0, 1) per
    particle and dimension), clamped to ±velocity_clamp (upper - lower); ``y <- y + V`` (eq. 31),
    clipped to the box, where the clipped velocity component is zeroed (absorbing walls).
    """
    x, v = swarm.positions, swarm.velocities
    r1 = rng.random(x.shape)
    r2 = rng.random(x.shape)
    v = (
        params.inertia * v
        + params.c1 * r1 * (swarm.best_positions - x)
        + params.c2 * r2 * (swarm.global_best - x)
    )
    vmax = params.velocity_clamp * (swarm.upper - swarm.lower)
    v = np.clip(v, -vmax, vmax)
    moved = x + v
    x_new = np.clip(moved, swarm.lower, swarm.upper)
    v = np.where(x_new != moved, 0.0, v)
    costs = _evaluate(cost, x_new)
    improved = costs < swarm.best_costs
    best_positions = np.where(improved[:, None], x_new, swarm.best_positions)
    best_costs = np.where(improved, costs, swarm.best_costs)
    i = int(np.argmin(best_costs))
    if best_costs[i] < swarm.global_best_cost:
        global_best, global_best_cost = best_positions[i].copy(), float(best_costs[i])
    else:
        global_best, global_best_cost = swarm.global_best, swarm.global_best_cost
    return dataclasses.replace(
        swarm,
        positions=x_new,
        velocities=v,
        best_positions=best_positions,
        best_costs=best_costs,
        global_best=global_best,
        global_best_cost=global_best_cost,
        iteration=swarm.iteration + 1,
    )


def minimize(
    cost: CostFn,
    lower: ArrayLike,
    upper: ArrayLike,
    params: PSOParams,
    rng: np.random.Generator,
    seeds: ArrayLike | None = None,
) -> tuple[FloatArray, float, FloatArray]:
    """Minimise a vectorised cost over a box with ``params.n_iterations`` PSO updates.

    Returns:
        best_position: (d,) gbest; best_cost: its cost (``inf`` if nothing feasible was found);
        history: (n_iterations + 1,) gbest cost after initialisation and after each update.
    """
    swarm = init_swarm(cost, lower, upper, params.n_particles, rng, params.init_velocity, seeds)
    history = np.empty(params.n_iterations + 1)
    history[0] = swarm.global_best_cost
    for k in range(params.n_iterations):
        swarm = pso_step(swarm, cost, params, rng)
        history[k + 1] = swarm.global_best_cost
    return swarm.global_best.copy(), swarm.global_best_cost, history


# ----------------------------------------------------------------------------- crossings


class Crossing(NamedTuple):
    """Where the reference crosses obstacles: samples start < k < end are replaced.

    ``start = -1`` means sample 0 is inside an obstacle; ``end = K`` means the last one is.
    """

    start: int
    end: int

    @property
    def phi(self) -> int:
        """The number of samples between start and end (the paper's phi)."""
        return self.end - self.start - 1


def _path_hits(
    path: FloatArray, nets: Sequence[ObstacleNet]
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """(..., P) points inside any net and (..., P - 1) segments cutting any polygon."""
    inside = np.zeros(path.shape[:-1], dtype=bool)
    hit = np.zeros(inside[..., 1:].shape, dtype=bool)
    for net in nets:
        net_inside, net_hit = net.path_hits(path)
        inside |= net_inside
        hit |= net_hit
    return inside, hit


def find_crossing(reference_xy: ArrayLike, nets: Sequence[ObstacleNet]) -> list[Crossing]:
    """The start and end samples of every stretch of the reference that meets an obstacle.

    A segment between consecutive samples is blocked when either end is inside an obstacle
    (C_o > 0.5, eqs. 26–29) or it cuts the (exact, inflated) polygon; each maximal run of
    blocked segments a..b gives ``Crossing(a, b + 1)``: the sample just before the first inside
    sample and the first later sample outside (NOTES.md §6).

    Args:
        reference_xy: (K, 2) reference positions [m].
        nets: the obstacle models.

    Returns:
        The crossings in order; see :class:`Crossing` for the sentinels -1 and K.
    """
    xy = np.asarray(reference_xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) < 2:
        raise ValueError(f"reference_xy must be (K >= 2, 2), got shape {xy.shape}")
    inside, hit = _path_hits(xy, nets)
    blocked = inside[:-1] | inside[1:] | hit
    idx = np.flatnonzero(blocked)
    if len(idx) == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1)
    firsts = np.concatenate([idx[:1], idx[breaks + 1]])
    lasts = np.concatenate([idx[breaks], idx[-1:]])
    out = []
    for a, b in zip(firsts.tolist(), lasts.tolist(), strict=True):
        start = -1 if inside[a] else a
        end = len(xy) if inside[b + 1] else b + 1
        out.append(Crossing(start, end))
    return out


# ------------------------------------------------------------------------------- detours


@dataclasses.dataclass(frozen=True)
class PlannerParams:
    """Settings of the re-planner (the paper gives none of them).

    Attributes:
        inflate: margin the obstacles are grown by [m]: the robot's footprint radius (0.06 m)
            plus 0.02 m (NOTES.md §5).
        p: steepness of the obstacle model, eq. 29 [m].
        v_max: V_Imax of eq. 37 [m/s]; 0.3 m/s is a little above the lemniscate's fastest
            reference speed (0.268 m/s).
        max_widen: how many samples a window may grow by on each side when the paper's
            start/end samples leave no feasible detour.
        search_range: R, the largest offset from the chord [m]; ``None`` for 1.5 times the
            farthest obstacle vertex from the chord plus 0.05 m.
        check_segment_speed: also require every segment's |Δposition| / Ts < v_max, not only
            the mean of eq. 37 (off by default, as in the paper).
        pso: swarm settings.
    """

    inflate: float = DEFAULT_INFLATE
    p: float = 0.01
    v_max: float = 0.3
    max_widen: int = 10
    search_range: float | None = None
    check_segment_speed: bool = False
    pso: PSOParams = dataclasses.field(default_factory=PSOParams)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.v_max) and self.v_max > 0):
            raise ValueError(
                f"PlannerParams.v_max must be a finite speed > 0 [m/s], got {self.v_max!r}"
            )
        if self.max_widen < 0:
            raise ValueError(f"PlannerParams.max_widen must be >= 0, got {self.max_widen}")
        if self.search_range is not None and not self.search_range > 0:
            raise ValueError(
                f"PlannerParams.search_range must be None or > 0 [m], got {self.search_range!r}"
            )


@dataclasses.dataclass(frozen=True, eq=False)
class Detour:
    """One planned detour (empty ``via_points`` when none could be planned).

    Attributes:
        crossing: the crossing as :func:`find_crossing` found it (after merging).
        start, end: the samples kept at either end; samples start < k < end are replaced.
        via_points: (phi, 2) the new positions of those samples [m].
        offsets: (phi,) their offsets along the chord's left normal [m] (the PSO variables).
        side: +1 left of the start→end chord, -1 right, 0 when not planned.
        length: MD_Fit of eq. 35 over start, via-points, end [m] (``inf`` when not planned).
        speed: V of eq. 37, length / (phi Ts) [m/s].
        max_segment_speed: the largest |Δposition| / Ts along the detour [m/s].
        history: (n_iterations + 1,) PSO gbest cost per iteration for the chosen side.
        ok: whether the detour is collision-free and below v_max.
        reason: why not, empty when ok.
    """

    crossing: Crossing
    start: int
    end: int
    via_points: FloatArray
    offsets: FloatArray
    side: int
    length: float
    speed: float
    max_segment_speed: float
    history: FloatArray
    ok: bool
    reason: str = ""

    @property
    def phi(self) -> int:
        """The number of replaced samples."""
        return self.end - self.start - 1


def _failed(
    crossing: Crossing,
    reason: str,
    start: int | None = None,
    end: int | None = None,
    history: FloatArray | None = None,
) -> Detour:
    start = crossing.start if start is None else start
    end = crossing.end if end is None else end
    return Detour(
        crossing=crossing,
        start=start,
        end=end,
        via_points=np.zeros((0, 2)),
        offsets=np.zeros(0),
        side=0,
        length=math.inf,
        speed=math.inf,
        max_segment_speed=math.inf,
        history=np.zeros(0) if history is None else history,
        ok=False,
        reason=reason,
    )


def detour_cost(
    start: FloatArray, end: FloatArray, phi: int, nets: Sequence[ObstacleNet]
) -> tuple[CostFn, FloatArray, FloatArray]:
    """The fitness of eq. 36 for offsets of phi via-points evenly spaced on the chord.

    Via-point i (1..phi) is ``start + i/(phi+1) (end - start) + offset_i n`` with n the chord's
    left unit normal. Cost = length (eq. 35) if no via-point is inside an obstacle (eq. 32,
    C_o > 0.5) and no segment cuts an inflated polygon (eq. 33), else ``inf`` (eqs. 34, 36).

    Returns:
        cost: (n, phi) offsets -> (n,) costs; base: (phi, 2) chord points; normal: (2,).
    """
    chord = end - start
    normal = np.array([-chord[1], chord[0]]) / math.hypot(chord[0], chord[1])
    base = start + np.arange(1, phi + 1)[:, None] / (phi + 1) * chord

    def cost(offsets: FloatArray) -> FloatArray:
        via = base + offsets[..., None] * normal  # (n, phi, 2)
        n = len(offsets)
        path = np.concatenate(
            [np.broadcast_to(start, (n, 1, 2)), via, np.broadcast_to(end, (n, 1, 2))], axis=1
        )
        step = np.diff(path, axis=1)
        length = np.sum(np.hypot(step[..., 0], step[..., 1]), axis=1)
        # eq. 32 on the via-points, eq. 33 on every segment, eq. 34: both must hold.
        inside, hit = _path_hits(path, nets)
        collides = np.any(inside[:, 1:-1], axis=1) | np.any(hit, axis=1)
        return np.where(collides, np.inf, length)

    return cost, base, normal


def _plan_window(
    xy: FloatArray,
    crossing: Crossing,
    start: int,
    end: int,
    nets: Sequence[ObstacleNet],
    dt: float,
    params: PlannerParams,
    rng: np.random.Generator,
) -> Detour:
    """PSO on both sides of the chord between samples ``start`` and ``end``."""
    phi = end - start - 1
    p0, p1 = xy[start], xy[end]
    if phi < 1:
        return _failed(crossing, "no sample between start and end to move", start, end)
    if math.hypot(*(p1 - p0)) < 1e-9:
        return _failed(crossing, "start and end samples coincide: no chord normal", start, end)
    cost, base, normal = detour_cost(p0, p1, phi, nets)
    if params.search_range is not None:
        reach = params.search_range
    else:
        window = xy[start : end + 1]
        hit = [net for net in nets if np.any(_path_hits(window, [net])[1])]
        verts = np.concatenate([net.vertices for net in (hit or nets)])
        reach = 1.5 * float(np.max(np.abs((verts - p0) @ normal))) + 0.05
    best: tuple[float, int, FloatArray, FloatArray] | None = None
    for side in (1, -1):
        bound = np.full(phi, side * reach)
        lower, upper = np.minimum(0.0, bound), np.maximum(0.0, bound)
        # Plateaus at the far bound: usually feasible, so the swarm has a gbest to follow.
        seeds = np.stack([bound, 0.5 * bound])
        position, value, history = minimize(cost, lower, upper, params.pso, rng, seeds)
        if best is None or value < best[0]:
            best = (value, side, position, history)
    assert best is not None
    value, side, offsets, history = best
    if not math.isfinite(value):
        reason = f"no collision-free detour between samples {start} and {end}"
        return _failed(crossing, reason, start, end, history)
    via = base + offsets[:, None] * normal
    path = np.concatenate([p0[None], via, p1[None]])
    seg = np.hypot(*np.diff(path, axis=0).T)
    speed = value / (phi * dt)  # eqs. 37–38
    max_segment_speed = float(np.max(seg) / dt)
    reason = ""
    if not speed < params.v_max:
        reason = (
            f"detour of {value:.3f} m over {phi} samples needs {speed:.3f} m/s >= "
            f"v_max = {params.v_max} m/s (eqs. 37-38)"
        )
    elif params.check_segment_speed and not max_segment_speed < params.v_max:
        reason = f"a detour segment needs {max_segment_speed:.3f} m/s >= v_max = {params.v_max} m/s"
    return Detour(
        crossing=crossing,
        start=start,
        end=end,
        via_points=via,
        offsets=offsets,
        side=side,
        length=value,
        speed=speed,
        max_segment_speed=max_segment_speed,
        history=history,
        ok=not reason,
        reason=reason,
    )


def _plan_crossing(
    xy: FloatArray,
    crossing: Crossing,
    lo: int,
    hi: int,
    nets: Sequence[ObstacleNet],
    dt: float,
    params: PlannerParams,
    rng: np.random.Generator,
) -> tuple[Detour, int]:
    """Plan one crossing, widening its window within [lo, hi] until a detour works.

    Returns:
        The detour (the last attempt when none works) and -1 / +1 when widening was stopped
        by the previous / next window (the caller merges and retries), else 0.
    """
    k = len(xy)
    if crossing.start < 0:
        return _failed(crossing, "the first reference sample is inside an obstacle"), 0
    if crossing.end >= k:
        return _failed(crossing, "the last reference sample is inside an obstacle"), 0
    detour = _failed(crossing, "not planned")
    for widen in range(params.max_widen + 1):
        start, end = max(crossing.start - widen, lo), min(crossing.end + widen, hi)
        if widen > 0 and (start, end) == (detour.start, detour.end):
            break  # boxed in on both sides
        detour = _plan_window(xy, crossing, start, end, nets, dt, params, rng)
        if detour.ok:
            return detour, 0
    if detour.start == lo and lo > 0 and crossing.start - params.max_widen < lo:
        return detour, -1
    if detour.end == hi and hi < k - 1 and crossing.end + params.max_widen > hi:
        return detour, 1
    return detour, 0


@dataclasses.dataclass(frozen=True, eq=False)
class ReplanResult:
    """The outcome of :func:`replan`.

    Attributes:
        ok: every crossing got a detour and the new reference is collision-free.
        reason: why not, empty when ok (the policy warns and falls back).
        reference: the re-planned reference, same K and dt as the original; detours that
            failed leave their samples unchanged.
        original: the reference given.
        crossings: what :func:`find_crossing` found on the original.
        detours: one per (merged) crossing, in order.
        nets: the obstacle models used (inflated).
    """

    ok: bool
    reason: str
    reference: Reference
    original: Reference
    crossings: tuple[Crossing, ...]
    detours: tuple[Detour, ...]
    nets: tuple[ObstacleNet, ...]


def replan(
    reference: Reference,
    obstacles_vertices: Sequence[ArrayLike],
    params: PlannerParams | None = None,
    rng: np.random.Generator | None = None,
    name: str | None = None,
) -> ReplanResult:
    """Find every crossing of the reference with an obstacle and splice a PSO detour into it.

    The via-points replace the samples between start and end one for one, so the number of
    samples, dt and the clock are unchanged; theta_r, v_r and omega_r are recomputed by
    :meth:`Reference.from_positions` (NOTES.md §6). Never raises for an unavoidable obstacle:
    it returns ``ok=False`` with a reason.

    Args:
        reference: the reference to re-plan.
        obstacles_vertices: convex polygons, each (M, 2) [m] (not yet inflated).
        params: planner settings (default :class:`PlannerParams`).
        rng: random generator for PSO (default ``numpy.random.default_rng(0)``).
        name: name of the new reference (default ``"<name>_replanned"``).
    """
    params = params or PlannerParams()
    rng = rng if rng is not None else np.random.default_rng(0)
    nets = build_nets(obstacles_vertices, p=params.p, inflate=params.inflate)
    xy = np.stack([reference.x, reference.y], axis=1)
    crossings = tuple(find_crossing(xy, nets)) if nets else ()
    pending = list(crossings)
    detours: list[Detour] = []
    k = len(xy)
    i = 0
    while i < len(pending):
        lo = detours[-1].end if detours else 0
        hi = pending[i + 1].start if i + 1 < len(pending) else k - 1
        detour, blocked = _plan_crossing(xy, pending[i], lo, hi, nets, reference.dt, params, rng)
        if blocked == 1:
            pending[i : i + 2] = [Crossing(pending[i].start, pending[i + 1].end)]
            continue
        if blocked == -1:
            previous = detours.pop()
            i -= 1
            pending[i : i + 2] = [Crossing(previous.crossing.start, pending[i + 1].end)]
            continue
        detours.append(detour)
        i += 1
    new_xy = xy.copy()
    for d in detours:
        if d.ok:
            new_xy[d.start + 1 : d.end] = d.via_points
    new_ref = Reference.from_positions(
        new_xy[:, 0], new_xy[:, 1], reference.dt, name=name or f"{reference.name}_replanned"
    )
    reasons = [f"samples {d.start}..{d.end}: {d.reason}" for d in detours if not d.ok]
    if not reasons and nets:
        left = find_crossing(new_xy, nets)
        if left:
            reasons.append(f"the re-planned reference still crosses an obstacle at {left}")
    return ReplanResult(
        ok=not reasons,
        reason="; ".join(reasons),
        reference=new_ref,
        original=reference,
        crossings=crossings,
        detours=tuple(detours),
        nets=nets,
    )
