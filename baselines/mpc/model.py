"""The robot and the obstacles as CasADi expressions, for :mod:`baselines.mpc.nmpc` and
:mod:`baselines.mpc.oracle`.

**One physics.** :func:`period_step` is ``gym_cnc.dynamics.step`` itself, called with
``xp=casadi``: the torque held over one control period, v, omega and theta in closed form, x and
y by the same Gauss–Legendre quadrature (eqs. 2–3). A plan made on the true robot and the true
disturbance therefore replays through the environment to rounding error.

**Obstacles.** A convex polygon is the set {p : n_i · p <= c_i for every edge i} with outward
unit normals n_i. The largest of the face distances, max_i (n_i · p - c_i), is at most the
Euclidean distance from p to the polygon (equal beside an edge, smaller beside a corner), so
keeping it above r keeps the footprint disc of radius r off the polygon. The max is not smooth;
:func:`face_clearance` takes the log-sum-exp lower bound

    LSE_β(d) - log(m) / β  <=  max_i d_i,     LSE_β(d) = log Σ_i exp(β d_i) / β,

with m edges and sharpness β [1/m], so the smooth constraint is conservative by at most
log(m) / β (0.023 m for a rectangle at β = 60 / m) on top of the max's own conservatism near
corners.
"""

from __future__ import annotations

import dataclasses
import math
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

import casadi as ca
import numpy as np

from gym_cnc import dynamics
from gym_cnc.dynamics import Disturbance, Quadrature, RobotParams
from gym_cnc.geometry import FloatArray

State = tuple[Any, Any, Any, Any, Any]


@dataclasses.dataclass(frozen=True, eq=False)
class SymbolicDisturbance:
    """A disturbance whose amplitude and phase are CasADi symbols (parameters of one solver).

    What ``gym_cnc.dynamics.step`` reads of a ``Disturbance``: the mode and frequency stay
    numbers, fixed when the solver is built; amplitude and phase are set at each solve, so one
    solver serves every episode of a scenario (their seeds draw only these two).
    """

    mode: str
    amplitude: tuple[Any, Any]
    frequency: float
    phase: Any

    @property
    def active(self) -> bool:
        return self.mode != "none"


class SolverCache:
    """The last few CasADi solvers, by a key of everything their expression graph fixes.

    Building a solver (the expression graph and IPOPT's set-up) costs more than a few solves,
    and the comparison builds a policy per episode: the solvers are kept per process.
    """

    def __init__(self, size: int = 8) -> None:
        self.size = size
        self._items: OrderedDict[Hashable, Any] = OrderedDict()

    def get(self, key: Hashable, build: Callable[[], Any]) -> Any:
        """The solver for ``key``, built by ``build()`` if it is not kept."""
        if key in self._items:
            self._items.move_to_end(key)
            return self._items[key]
        solver = build()
        self._items[key] = solver
        if len(self._items) > self.size:
            self._items.popitem(last=False)
        return solver


def period_step(
    state: State,
    torque: tuple[Any, Any],
    t0: float,
    robot: RobotParams,
    disturbance: Disturbance | SymbolicDisturbance,
    quadrature: Quadrature,
    duration: float | None = None,
) -> State:
    """One control period of eqs. 2–3 on CasADi expressions (``gym_cnc.dynamics.step``).

    Args:
        state: (x, y, theta, v, omega), CasADi expressions or floats.
        torque: (tau_L, tau_R) [N·m], held over the period.
        t0: time at the start of the period [s] (the disturbance's argument).
        robot: the robot's parameters (nominal for a controller, true for the oracle).
        disturbance: ``Disturbance.off()`` for a controller; for the oracle the true one, as
            a :class:`SymbolicDisturbance`.
        quadrature: the period's nodes; its ``dt`` is the control period.
        duration: None for the whole period, else the state after its first ``duration`` [s].
    """
    return dynamics.step(
        state,
        torque,
        t0,
        robot,
        disturbance,  # type: ignore[arg-type]
        quadrature,
        xp=ca,
        duration=duration,
    )


def period_points(
    state: State,
    torque: tuple[Any, Any],
    t0: float,
    robot: RobotParams,
    disturbance: Disturbance | SymbolicDisturbance,
    quadrature: Quadrature,
    checks: int,
) -> list[tuple[Any, Any, Any]]:
    """(x, y, v) at i Ts / checks, i = 1 … checks - 1, within the period from ``state``.

    With the period's two samples they are where :func:`swept_clearances` holds an obstacle
    constraint. ``checks`` = 1 gives none.
    """
    points = []
    for i in range(1, checks):
        x, y, _, v, _ = period_step(
            state, torque, t0, robot, disturbance, quadrature, quadrature.dt * i / checks
        )
        points.append((x, y, v))
    return points


def speed_slack(
    disturbance: Disturbance | SymbolicDisturbance, robot: RobotParams, interval: float
) -> Any:
    """How much faster than the larger of its two end speeds the robot may move within an
    ``interval`` [s] of a period, because of the disturbance (``gym_cnc.contact.reach``): |A_1|
    for ``"velocity"`` (the state's v leaves it out), |A_1 + A_2| M⁻¹ r⁻¹ · interval for
    ``"torque"`` (its deviation from the chord), 0 for none. Smooth in symbolic amplitudes."""
    if not disturbance.active:
        return 0.0
    a1, a2 = disturbance.amplitude
    if disturbance.mode == "velocity":
        return ca.sqrt(a1**2 + 1e-12)
    return ca.sqrt(((a1 + a2) * robot.linear_gain) ** 2 + 1e-12) * interval


def swept_clearances(
    points: list[tuple[Any, Any, Any]],
    halfplanes: tuple[FloatArray, FloatArray],
    sharpness: float,
    radius: float,
    margin: float,
    interval: float,
    slack: Any,
) -> list[Any]:
    """Constraints (each >= 0) that keep the footprint off one polygon over a whole period.

    The environment counts a touch at any instant of the period (``gym_cnc.contact``). With
    g_i = :func:`face_clearance` (p_i) - r at the instants t_0 < … < t_c of ``points`` (the
    period's start, interior instants and end, ``interval`` apart): g is 1-Lipschitz in the
    position, so a touch between t_i and t_{i+1} needs g_i + g_{i+1} <= V · interval, V the
    largest speed in between, which is at most max(|v_i|, |v_{i+1}|) + ``slack`` (v is linear
    in time within a period but for the disturbance, :func:`speed_slack`). The constraints are

        g_i - margin >= 0                                             i = 1 … c
        g_i + g_{i+1} - interval · (sqrt(v_i² + v_{i+1}²) + slack) - margin >= 0   i = 0 … c-1

    (sqrt(a² + b²) >= max(|a|, |b|), smooth). Checking the samples alone, a plan can pass
    through an obstacle between two of them; with these it cannot, on the model it plans with.
    """
    gaps = [face_clearance(x, y, halfplanes, sharpness) - radius for x, y, _ in points]
    out = [g - margin for g in gaps[1:]]
    for i in range(len(points) - 1):
        v0, v1 = points[i][2], points[i + 1][2]
        speed = ca.sqrt(v0**2 + v1**2 + 1e-12) + slack
        out.append(gaps[i] + gaps[i + 1] - interval * speed - margin)
    return out


def option_number(owner: str, name: str, value: Any, *, strict: bool = False) -> float:
    """``value`` as a float if it is a finite number >= 0 (> 0 with ``strict``), else an error
    naming ``owner.name`` (bools and strings are not numbers)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{owner}.{name} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number) or number < 0.0 or (strict and number == 0.0):
        bound = ">" if strict else ">="
        raise ValueError(f"{owner}.{name} must be a finite number {bound} 0, got {value!r}")
    return number


def option_count(owner: str, name: str, value: Any) -> int:
    """``value`` as an int if it is an integer >= 1, else a ``ValueError`` naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{owner}.{name} must be an integer >= 1, got {value!r}")
    return int(value)


def polygons_key(polygons: Any) -> tuple[bytes, ...]:
    """A hashable key of obstacle polygons (their float64 vertices' bytes)."""
    return tuple(np.asarray(p, dtype=np.float64).tobytes() for p in polygons)


def edge_halfplanes(polygon: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Outward unit normals (m, 2) and offsets (m,) of a convex polygon's edges.

    A point p lies inside the polygon when ``normals @ p <= offsets`` row by row. The vertices
    may go either way round.
    """
    poly = np.asarray(polygon, dtype=np.float64)
    nxt = np.roll(poly, -1, axis=0)
    edge = nxt - poly
    twice_area = float(np.sum(poly[:, 0] * nxt[:, 1] - nxt[:, 0] * poly[:, 1]))
    # Counter-clockwise vertices: the outward normal of edge e is (e_y, -e_x).
    normals = (
        np.stack([edge[:, 1], -edge[:, 0]], axis=1) / np.hypot(edge[:, 0], edge[:, 1])[:, None]
    )
    if twice_area < 0.0:
        normals = -normals
    return normals, np.einsum("ij,ij->i", normals, poly)


def face_clearance(
    x: Any, y: Any, halfplanes: tuple[FloatArray, FloatArray], sharpness: float
) -> Any:
    """Smooth lower bound of the distance from (x, y) to one convex polygon [m] (see above).

    Args:
        x, y: the point, CasADi expressions.
        halfplanes: from :func:`edge_halfplanes`.
        sharpness: β of the log-sum-exp [1/m].
    """
    normals, offsets = halfplanes
    faces = [
        float(n[0]) * x + float(n[1]) * y - float(c) for n, c in zip(normals, offsets, strict=True)
    ]
    # Shift by the largest face so that exp() cannot overflow for far-away points.
    top = faces[0]
    for face in faces[1:]:
        top = ca.fmax(top, face)
    total = sum(ca.exp(sharpness * (face - top)) for face in faces)
    return top + ca.log(total) / sharpness - math.log(len(faces)) / sharpness


def heading_error(theta: Any, theta_ref: Any) -> Any:
    """theta_ref - theta wrapped to (-π, π] (smooth except at ±π, as eq. 41's wrapped error)."""
    diff = theta_ref - theta
    return ca.atan2(ca.sin(diff), ca.cos(diff))
