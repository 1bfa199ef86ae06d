"""Contact between two samples: did the footprint touch an obstacle during a control period?

The environments report ``collided`` for the whole period that ended at a sample, not only at
the sample. Checking the samples alone lets a controller pass *through* an obstacle between
them: at the speeds the torque limit allows a robot covers 0.3–0.4 m in one 0.5 s period,
more than the 0.1 m of the paper's obstacles plus the 0.12 m footprint, and an optimiser that
constrains the samples only (an early ``nmpc`` did) finds such paths.

**Conservative advancement.** The gap g(t) between the footprint disc and the nearest obstacle
(a signed distance, so 1-Lipschitz in the position) shrinks no faster than the robot moves.
With the torque held over the period, v(t) is linear in t without the disturbance, so the
speed of the axle centre is at most

    V = max(|v(t0)|, |v(t0) + v' Ts|) + (the disturbance's bound on the speed)

(``"velocity"`` adds at most |A_1|; ``"torque"`` at most |A_1 + A_2| M⁻¹ r⁻¹ Ts). From an instant
where the gap is g > 0 nothing can be touched for g / V seconds. The check steps by a
tighter interval of the same kind: from an instant t the speed is at most
|v_nominal(t)| + |v'| (s - t) + (the disturbance's bound), so it steps by the Δ at which that
bound's distance reaches max(g, tolerance), or by max(g, tolerance) / V where that is longer
(the poses from ``gym_cnc.dynamics.step`` with a ``duration``), and reports contact at the
first instant with g <= 0. A touch shallower than ``tolerance`` (:data:`CONTACT_TOLERANCE`,
1 mm) can be missed, none deeper. A period whose end gap exceeds V Ts is not checked at all
(the robot was never closer than that gap minus V Ts > 0), so the check costs nothing away
from obstacles.

:func:`touched` works on numpy arrays of rows (the vector environment); :func:`touched_one` is
the same advancement in plain floats for the single environment, with the same instants and
arithmetic, so that the two decide alike (one-element arrays made it ten times slower).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gym_cnc import dynamics

CONTACT_TOLERANCE = 1e-3  # [m] the deepest touch the check may miss

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]
State = tuple[Any, Any, Any, Any, Any]
# gap(x, y, rows): footprint-to-nearest-obstacle gap [m] of the listed rows at (x, y), (m,) each.
GapFunction = Callable[[FloatArray, FloatArray, IntArray], FloatArray]


def _larger(a: Any, b: Any) -> Any:
    return np.maximum(a, b) if isinstance(a, np.ndarray) else max(a, b)


def reach(
    velocity: Any,
    torque: tuple[Any, Any],
    params: dynamics.RobotParams,
    disturbance: dynamics.Disturbance | dynamics.DisturbanceRows,
    dt: float,
) -> Any:
    """V Ts: how far the axle centre can move within one period at most [m].

    Args:
        velocity: v at the start of the period [m/s], a float or an (N,) array.
        torque: (tau_L, tau_R) held over the period [N·m], floats or (N,) arrays.
        params: the robot's true parameters.
        disturbance: the additive disturbance (see :func:`gym_cnc.dynamics.step`).
        dt: the control period Ts [s].
    """
    a_v, _ = dynamics.accelerations(torque[0], torque[1], params)
    bound = _larger(abs(velocity), abs(velocity + a_v * dt))
    if disturbance.active:
        amplitude: Any = disturbance.amplitude  # floats, or (N,) arrays of rows
        a1, a2 = amplitude
        if disturbance.mode == "velocity":
            bound = bound + abs(a1)
        else:  # "torque": |∫ sin| <= s <= Ts
            bound = bound + abs((a1 + a2) * params.linear_gain) * dt
    return bound * dt


def _speed_slack(
    disturbance: dynamics.Disturbance | dynamics.DisturbanceRows,
    params: dynamics.RobotParams,
    dt: float,
) -> Any:
    """W: what the disturbance may add to |v| at any instant of the period [m/s] (:func:`reach`);
    a float, or an (N,) array for a :class:`~gym_cnc.dynamics.DisturbanceRows`."""
    if not disturbance.active:
        return 0.0
    amplitude: Any = disturbance.amplitude
    a1, a2 = amplitude
    if disturbance.mode == "velocity":
        return abs(a1)
    return abs((a1 + a2) * params.linear_gain) * dt  # "torque": |∫ sin| <= s <= Ts


def _safe_interval(gap: Any, v0: Any, a_v: Any, slack: Any, t: Any, xp: ModuleType = np) -> Any:
    """The longest Δ in which a robot at time t with clearance ``gap`` cannot close it.

    Over [t, t + Δ] the speed is at most b + |v'| (s - t), with b = |v0 + v' t| + W (v is
    linear in time under a held torque; W is the disturbance's share, :func:`_speed_slack`),
    so the axle centre moves at most b Δ + |v'| Δ² / 2, which equals the gap at
    Δ = 2 gap / (b + sqrt(b² + 2 |v'| gap)). Early in a period that ends fast that is far
    longer than gap / V with V :func:`reach`'s bound over the whole period; :func:`touched`
    steps by the longer of the two, both being safe. A robot that cannot move (b = v' = 0)
    gets an infinite interval. Floats with ``xp=math``, arrays with ``xp=numpy``: the same
    operations in the same order, so the two agree to the bit.
    """
    b = abs(v0 + a_v * t) + slack
    if xp is math:
        denominator = b + math.sqrt(b * b + 2.0 * abs(a_v) * gap)
        return 2.0 * gap / denominator if denominator > 0.0 else math.inf
    # Rows already decided carry an infinite gap: inf / inf is NaN there, and unused.
    with np.errstate(divide="ignore", invalid="ignore"):
        return 2.0 * gap / (b + np.sqrt(b * b + 2.0 * np.abs(a_v) * gap))


def _rows_of(
    disturbance: dynamics.Disturbance | dynamics.DisturbanceRows, rows: IntArray
) -> dynamics.Disturbance | dynamics.DisturbanceRows:
    if isinstance(disturbance, dynamics.DisturbanceRows):
        a1, a2 = disturbance.amplitude
        return dataclasses.replace(
            disturbance, amplitude=(a1[rows], a2[rows]), phase=disturbance.phase[rows]
        )
    return disturbance


def touched(
    start: State,
    torque: tuple[FloatArray, FloatArray],
    t0: Any,
    params: dynamics.RobotParams,
    disturbance: dynamics.Disturbance | dynamics.DisturbanceRows,
    quadrature: dynamics.Quadrature,
    end_gap: FloatArray,
    gap: GapFunction,
    tolerance: float = CONTACT_TOLERANCE,
) -> BoolArray:
    """Whether each row's footprint touched an obstacle at some instant of the period.

    Args:
        start: (x, y, theta, v, omega) at the start of the period, (N,) arrays.
        torque: (tau_L, tau_R) held over the period, (N,) arrays [N·m].
        t0: the period's start time [s], a float or an (N,) array.
        params: the robot's true parameters.
        disturbance: the additive disturbance (a :class:`~gym_cnc.dynamics.DisturbanceRows`
            has one row per row here).
        quadrature: the period's nodes (its ``dt`` is Ts).
        end_gap: (N,) gap at the end of the period [m] (inf without obstacles).
        gap: the gap of some rows at given positions (see :data:`GapFunction`).
        tolerance: the deepest touch that may be missed [m], > 0.

    Returns:
        (N,) bool: True where the end gap is <= 0 or the footprint touched an obstacle at an
        instant of [t0, t0 + Ts].
    """
    hit = end_gap <= 0.0
    dt = quadrature.dt
    bound = reach(start[3], torque, params, disturbance, dt)
    rows = np.flatnonzero(~hit & (end_gap <= bound))
    if len(rows) == 0:
        return hit
    state: State = tuple(np.asarray(column)[rows] for column in start)  # type: ignore[assignment]
    tau = (torque[0][rows], torque[1][rows])
    begin = t0[rows] if isinstance(t0, np.ndarray) else t0
    w = _rows_of(disturbance, rows)
    speed = bound[rows] / dt
    a_v, _ = dynamics.accelerations(tau[0], tau[1], params)
    slack = _speed_slack(w, params, dt)
    t = np.zeros(len(rows))
    g = gap(state[0], state[1], rows)
    found = g <= 0.0
    active = ~found
    while True:
        clear = np.maximum(g, tolerance)
        step = np.maximum(clear / speed, _safe_interval(clear, state[3], a_v, slack, t))
        t = np.where(active, t + step, t)
        active &= t < dt
        if not active.any():
            break
        x, y, _, _, _ = dynamics.step(
            state, tau, begin, params, w, quadrature, xp=np, duration=np.minimum(t, dt)
        )
        g = np.where(active, gap(x, y, rows), np.inf)
        new = g <= 0.0
        found |= new
        active &= ~new
    hit[rows] = found
    return hit


def touched_one(
    start: tuple[float, float, float, float, float],
    torque: tuple[float, float],
    t0: float,
    params: dynamics.RobotParams,
    disturbance: dynamics.Disturbance,
    quadrature: dynamics.Quadrature,
    end_gap: float,
    gap: Callable[[float, float], float],
    tolerance: float = CONTACT_TOLERANCE,
) -> bool:
    """:func:`touched` for one robot in plain floats: the single environment's hot path.

    The same instants and the same arithmetic as a row of :func:`touched` (one array
    implementation on a single row cost ten times a step of the single env), so the two agree
    to the bit wherever ``math`` and numpy round alike (``tests/test_contact.py``,
    ``tests/test_vector.py``). It does its own early outs: a touch at the end sample, and an
    end gap beyond the period's reach.

    Args:
        start, torque, t0, params, disturbance, quadrature, tolerance: as for :func:`touched`,
            as floats.
        end_gap: the gap at the end of the period [m].
        gap: gap(x, y), the footprint-to-nearest-obstacle gap at (x, y) [m].
    """
    if end_gap <= 0.0:
        return True
    dt = quadrature.dt
    bound = reach(start[3], torque, params, disturbance, dt)
    if not end_gap <= bound:
        return False
    speed = bound / dt
    a_v, _ = dynamics.accelerations(torque[0], torque[1], params)
    slack = _speed_slack(disturbance, params, dt)
    t = 0.0
    g = gap(start[0], start[1])
    while not g <= 0.0:  # a NaN gap runs out of the period, as a row of touched() does
        clear = max(g, tolerance)
        t = t + max(clear / speed, _safe_interval(clear, start[3], a_v, slack, t, xp=math))
        if not t < dt:
            return False
        x, y, _, _, _ = dynamics.step(
            start, torque, t0, params, disturbance, quadrature, duration=t
        )
        g = gap(x, y)
    return True
