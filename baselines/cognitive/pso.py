"""A generic particle swarm optimiser over a box (paper §3.2, eqs. 30–31).

Nothing here knows about robots or obstacles: :func:`minimize` minimises any cost vectorised
over particles, ``(n_particles, d) -> (n_particles,)``, inside box bounds, with a seeded
``numpy.random.Generator`` passed in (the only source of randomness). The pieces are a
:class:`PSOParams` record of settings, a :class:`Swarm` state, :func:`init_swarm` and
:func:`pso_step`; :mod:`baselines.cognitive.planner` uses them to search detours around
obstacles.

The update: the paper's eq. 30 has no inertia weight (w = 1) and no velocity clamp and, with
c1 = c2 = 2, does not converge. The default keeps c1 = c2 = 2 and adds w = 0.42, inside the
order-2 stability region ``c1 + c2 < 24 (1 - w²) / (7 - 5 w)`` (Poli 2009), and a velocity
clamp; :meth:`PSOParams.paper` gives the literal update (with the clamp that
docs/paper-notes.md §6 adds).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from gym_cnc.geometry import FloatArray

CostFn = Callable[[FloatArray], FloatArray]
"""A fitness vectorised over particles: (n_particles, d) positions -> (n_particles,) costs."""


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
