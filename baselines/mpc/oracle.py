"""The achievable limit (``make_policy("oracle", env)``): the best open-loop torques in hindsight.

At the start of each episode the oracle reads what no controller may know: the episode's true
robot and true disturbance (``env.unwrapped.scenario``, its phase and amplitude included) as
well as the task, and solves for the whole episode at once, with IPOPT through CasADi,

    min over u_0 … u_{K-1} in [-1, 1]²
        (1/(K+1)) Σ_{k=0..K} (x_k - x_r(k))² + (y_k - y_r(k))² + wrap(θ_r(k) - θ_k)²
      + ε Σ_k |u_k|²
    subject to  s_{k+1} = step(s_k, τ_limit · u_k, t_k)     (eqs. 2–3, true robot and w(t))
                the footprint + margin off every obstacle over each period k = 1 … K
                    (``baselines.mpc.model.swept_clearances``, c instants per period)
                p_k inside the arena                          for k = 1 … K

with K the episode's steps and s_0 the true initial state: the sum of eq. 41's three MSE
components, with the same wrap (``OracleOptions.weights`` can weigh them otherwise). ``step`` is
the environment's own integrator (``baselines.mpc.model.period_step``), so the torques replay
through the environment to rounding error, and ``predict`` returns them one step at a time,
open loop. ε (1e-6) only makes the optimum unique where the cost is flat.

Multiple shooting: the states s_1 … s_K are unknowns too, tied by the dynamics as equality
constraints, which keeps a 100-step horizon well conditioned. The problem is not convex (each
obstacle can be passed on either side), so IPOPT solves from up to three initial guesses
(``OracleOptions.starts``) and the best solve is kept: the reference itself (pose, v_r,
omega_r, and the nominal inverse-dynamics torques of its accelerations, clipped), and where the
reference comes near an obstacle also that guess with the near samples moved beside the
obstacle, on the left and on the right of the direction of travel.

One solver serves every episode of a scenario: the initial pose, the reference and the
disturbance's amplitude and phase (what an episode seed draws) are its parameters, and solvers
are kept per process (``baselines.mpc.model.SolverCache``); an episode is the same whatever ran
before it (tested).

It is not a controller: it needs the disturbance's future and the true robot. It is the floor
a tracking MSE table is read against (a controller's MSE minus the oracle's is what feedback and
estimation cost). If IPOPT fails from every start, ``OraclePolicy.status`` says so, a
``RuntimeWarning`` is raised (the comparison prints every distinct one) and the policy still
replays the best last iterate.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from typing import Any

import casadi as ca
import gymnasium as gym
import numpy as np

from baselines.cognitive.policy import _TaskPolicy
from baselines.mpc import model
from baselines.mpc.nmpc import SUCCESS, ipopt_options
from gym_cnc import dynamics
from gym_cnc.geometry import wrap_angle
from gym_cnc.scenario import Scenario

# Solvers by everything the expression graph fixes (see OraclePolicy._key); per process.
_SOLVERS = model.SolverCache()


DETOUR_GAP = 0.05  # [m] the side starts' gap to an obstacle beyond the footprint and margin
DETOUR_STEP = 0.005  # [m] how finely a side start searches for that gap
SIDES = ("reference", "left", "right")
INTERIOR_NODES = 3  # Gauss nodes of the positions at the contact instants inside a period


@dataclasses.dataclass(frozen=True)
class OracleOptions:
    """Settings of :class:`OraclePolicy`.

    Attributes:
        margin: gap kept between the footprint disc and every obstacle [m], >= 0.
        contact_checks: c, the instants per period the obstacle constraints hold at (Ts / c,
            …, Ts), >= 1; the environment counts a touch at any instant (``gym_cnc.contact``).
        sharpness: β of the smooth face distance [1/m] (``baselines.mpc.model``), > 0.
        regularisation: ε on the squared normalised torques, >= 0.
        max_iter: IPOPT's iteration limit, >= 1.
        weights: (w_x, w_y, w_θ), the weights of eq. 41's three MSE components in the
            objective, each >= 0 and not all 0. The default (1, 1, 1) is their sum, the floor
            the comparison shows; other weights give the floor of another trade-off, e.g.
            (1, 1, 0.01) nearly position alone (``python -m baselines.mpc.dominance``).
        starts: the initial guesses IPOPT solves from, a non-empty subset of :data:`SIDES`:
            ``"reference"`` (the reference itself), ``"left"`` and ``"right"`` (the reference
            with the samples near an obstacle moved beside it, on that side of its direction
            of travel; only on a scenario whose reference comes near one). The best solve is
            kept: one start stops in the local optimum of its side of each obstacle.
    """

    margin: float = 0.005
    contact_checks: int = 4
    starts: tuple[str, ...] = SIDES
    sharpness: float = 200.0
    regularisation: float = 1e-6
    max_iter: int = 1000
    weights: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        given = self.weights
        if not isinstance(given, (tuple, list)) or len(given) != 3:
            raise ValueError(
                f"OracleOptions.weights must be three numbers (w_x, w_y, w_θ), got {given!r}"
            )
        weights = tuple(
            model.option_number("OracleOptions", f"weights[{i}]", w) for i, w in enumerate(given)
        )
        if not any(weights):
            raise ValueError(f"OracleOptions.weights must not all be 0, got {self.weights!r}")
        object.__setattr__(self, "weights", weights)
        for name, strict in (("margin", False), ("sharpness", True), ("regularisation", False)):
            value = model.option_number("OracleOptions", name, getattr(self, name), strict=strict)
            object.__setattr__(self, name, value)
        starts = self.starts
        if (
            not isinstance(starts, (tuple, list))
            or not starts
            or any(start not in SIDES for start in starts)
            or len(set(starts)) != len(starts)
        ):
            raise ValueError(
                f"OracleOptions.starts must be distinct names out of {SIDES}, got {starts!r}"
            )
        object.__setattr__(self, "starts", tuple(starts))
        for name in ("contact_checks", "max_iter"):
            value = model.option_count("OracleOptions", name, getattr(self, name))
            object.__setattr__(self, name, value)


def _near(states: np.ndarray, scenario: Scenario, keep_out: float) -> np.ndarray:
    """(K,) bool: the samples of ``states`` within ``keep_out`` + :data:`DETOUR_GAP` of an
    obstacle (those the side starts move)."""
    wanted = keep_out + DETOUR_GAP
    return np.array([scenario.obstacles.signed_distance(x, y) < wanted for x, y in states[:, :2]])


def _side_guess(states: np.ndarray, scenario: Scenario, keep_out: float, side: float) -> np.ndarray:
    """``states`` with every sample that comes within ``keep_out`` + :data:`DETOUR_GAP` of an
    obstacle (:func:`_near`) moved along the reference's normal to that gap, to the left
    (``side`` = 1) or the right (-1) of its direction of travel."""
    obstacles = scenario.obstacles
    out = states.copy()
    wanted = keep_out + DETOUR_GAP
    for k in np.flatnonzero(_near(states, scenario, keep_out)):
        x, y, theta = states[k, :3]
        nx, ny = -math.sin(theta) * side, math.cos(theta) * side
        d = DETOUR_STEP
        while d < 2.0 and obstacles.signed_distance(x + d * nx, y + d * ny) < wanted:
            d += DETOUR_STEP
        out[k, 0], out[k, 1] = x + d * nx, y + d * ny
    return out


def _initial_guess(scenario: Scenario, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(states (steps, 5), actions (steps, 2)) along the reference, for IPOPT's start."""
    ref = scenario.reference
    rows = np.minimum(np.arange(1, steps + 1), ref.num_samples - 1)
    states = np.stack([ref.x[rows], ref.y[rows], ref.theta[rows], ref.v[rows], ref.omega[rows]], 1)
    dt = scenario.control_dt
    v = np.concatenate([[0.0], ref.v[rows]])
    w = np.concatenate([[0.0], ref.omega[rows]])
    tau_l, tau_r = dynamics.inverse_dynamics(
        np.diff(v) / dt, np.diff(w) / dt, scenario.nominal_robot
    )
    limit = scenario.robot.torque_limit
    actions = np.clip(np.stack([tau_l, tau_r], axis=1) / limit, -1.0, 1.0)
    return states, actions


class OraclePolicy(_TaskPolicy):
    """Open-loop torques optimal in hindsight for the episode (see the module docstring).

    Args:
        env: a ``TrackingEnv`` in the torque action mode; the oracle reads its
            ``unwrapped.scenario`` (the true robot and disturbance) and ``unwrapped.task``.
        options: :class:`OracleOptions`, or a mapping of its fields.

    Attributes:
        status: IPOPT's return status for the current episode.
        objective: the optimised sum of the three MSE components, weighted by
            ``options.weights`` (ε's term left out).
        solve_time_s: wall time of the episode's optimisation [s].
    """

    def __init__(
        self, env: gym.Env[Any, Any], options: OracleOptions | dict[str, Any] | None = None
    ) -> None:
        super().__init__(env)
        if options is None:
            options = OracleOptions()
        elif isinstance(options, dict):
            options = OracleOptions(**options)
        elif not isinstance(options, OracleOptions):
            raise TypeError(f"options must be OracleOptions or a dict, got {type(options)!r}")
        self.options = options
        self.status = ""
        self.objective = float("nan")
        self.solve_time_s = 0.0
        self._actions = np.zeros((0, 2))

    def reset(self) -> None:
        """Read the episode's scenario and solve for its torques."""
        super().reset()
        scenario = self.env.unwrapped.scenario  # type: ignore[attr-defined]
        if not isinstance(scenario, Scenario):
            raise TypeError(f"env.unwrapped.scenario must be a gym_cnc Scenario, got {scenario!r}")
        panels = int(getattr(self.env.unwrapped, "quadrature_panels", 1))
        start = time.perf_counter()
        self._actions = self._solve(scenario, panels)
        self.solve_time_s = time.perf_counter() - start
        if not self.solved:
            warnings.warn(
                f"oracle: IPOPT returned {self.status}; replaying its last iterate, which is not "
                "the optimum (its MSE is not the floor)",
                RuntimeWarning,
                stacklevel=2,
            )

    def _build(self, scenario: Scenario, panels: int) -> Any:
        """The solver for every episode with this scenario's structure (see :func:`_key`).

        Parameters: the initial pose (3), the reference poses of samples 1 … K (3 K), the
        disturbance's amplitude (2) and phase (1), and the weighted squared error of sample 0
        (1).
        """
        opt = self.options
        steps = scenario.reference.num_samples - 1
        robot = scenario.robot
        limit = robot.torque_limit
        dt = scenario.control_dt
        quadrature = dynamics.Quadrature.make(dt, panels)
        # The contact instants inside a period only need positions to well under the margin:
        # a 3-node rule is within 2e-5 m of the 6-node one up to full torque, at a third of the
        # cost of the largest part of the expression graph.
        interior = dynamics.Quadrature.make(dt, 1, INTERIOR_NODES)
        u = ca.SX.sym("u", steps, 2)
        s = ca.SX.sym("s", steps, 5)
        p = ca.SX.sym("p", 3 + 3 * steps + 4)
        disturbance = model.SymbolicDisturbance(
            scenario.disturbance.mode if scenario.disturbance.active else "none",
            (p[3 + 3 * steps], p[4 + 3 * steps]),
            scenario.disturbance.frequency,
            p[5 + 3 * steps],
        )
        state: model.State = (p[0], p[1], p[2], 0.0, 0.0)
        halfplanes = [model.edge_halfplanes(poly) for poly in scenario.obstacles.polygons]
        h = dt / opt.contact_checks
        slack = model.speed_slack(disturbance, robot, h)
        cost: Any = p[6 + 3 * steps]
        w_x, w_y, w_theta = opt.weights
        defects, clearances = [], []
        for k in range(steps):
            torque = (limit * u[k, 0], limit * u[k, 1])
            points = [(state[0], state[1], state[3])]
            points += model.period_points(
                state, torque, k * dt, robot, disturbance, interior, opt.contact_checks
            )
            nxt = model.period_step(state, torque, k * dt, robot, disturbance, quadrature)
            defects.append(ca.vertcat(*nxt) - s[k, :].T)
            state = (s[k, 0], s[k, 1], s[k, 2], s[k, 3], s[k, 4])
            points.append((state[0], state[1], state[3]))
            xr, yr, thr = p[3 + 3 * k], p[4 + 3 * k], p[5 + 3 * k]
            cost += w_x * (state[0] - xr) ** 2 + w_y * (state[1] - yr) ** 2
            cost += w_theta * model.heading_error(state[2], thr) ** 2
            for planes in halfplanes:
                clearances += model.swept_clearances(
                    points, planes, opt.sharpness, robot.footprint_radius, opt.margin, h, slack
                )
        cost = cost / (steps + 1) + opt.regularisation * ca.sumsqr(u)
        nlp = {
            "x": ca.vertcat(ca.vec(u), ca.vec(s)),
            "p": p,
            "f": cost,
            "g": ca.vertcat(*defects, *clearances),
        }
        return ca.nlpsol("oracle", "ipopt", nlp, ipopt_options(opt.max_iter))

    def _key(self, scenario: Scenario, panels: int) -> tuple[Any, ...]:
        d = scenario.disturbance
        return (
            self.options,
            scenario.reference.num_samples,
            scenario.robot,
            scenario.control_dt,
            panels,
            d.mode if d.active else "none",
            d.frequency,
            model.polygons_key(scenario.obstacles.polygons),
        )

    def _solve(self, scenario: Scenario, panels: int) -> np.ndarray:
        assert self.task is not None
        solver = _SOLVERS.get(self._key(scenario, panels), lambda: self._build(scenario, panels))
        ref = scenario.reference
        steps = ref.num_samples - 1
        d = scenario.disturbance
        err0 = np.array(ref.pose(0)) - np.array(scenario.initial_pose)
        err0[2] = wrap_angle(err0[2])  # only its square is used: -pi or +pi alike
        poses = np.stack([ref.x[1:], ref.y[1:], ref.theta[1:]], axis=1).ravel()
        params = np.concatenate(
            [
                scenario.initial_pose,
                poses,
                d.amplitude,
                [d.phase, float(np.dot(self.options.weights, err0**2))],
            ]
        )
        # Bounds: actions in [-1, 1]; positions in the arena; heading and velocities free.
        ax0, ax1, ay0, ay1 = self.task.arena
        inf = np.inf
        n_clear = steps * len(scenario.obstacles.polygons) * 2 * self.options.contact_checks
        bounds = {
            "lbx": np.concatenate(
                [
                    -np.ones(2 * steps),
                    np.full(steps, ax0),
                    np.full(steps, ay0),
                    np.full(3 * steps, -inf),
                ]
            ),
            "ubx": np.concatenate(
                [
                    np.ones(2 * steps),
                    np.full(steps, ax1),
                    np.full(steps, ay1),
                    np.full(3 * steps, inf),
                ]
            ),
            "lbg": np.zeros(5 * steps + n_clear),
            "ubg": np.concatenate([np.zeros(5 * steps), np.full(n_clear, inf)]),
        }
        states, actions = _initial_guess(scenario, steps)
        keep_out = scenario.robot.footprint_radius + self.options.margin
        best: tuple[bool, float, Any, str] | None = None
        for side in self._sides(scenario, states, keep_out):
            guess = states if side == 0.0 else _side_guess(states, scenario, keep_out, side)
            solution = self._solve_from(solver, guess, actions, params, bounds)
            status = str(solver.stats()["return_status"])
            # Successful solves first, then the lowest objective; ties to the earlier start.
            rank = (status not in SUCCESS, float(solution["f"]))
            if best is None or rank < best[:2]:
                best = (*rank, solution, status)
        assert best is not None
        _, _, solution, self.status = best
        flat = np.asarray(solution["x"], dtype=np.float64).ravel()[: 2 * steps]
        self.objective = float(solution["f"]) - self.options.regularisation * float(np.sum(flat**2))
        return np.clip(flat.reshape((steps, 2), order="F"), -1.0, 1.0)

    def _sides(self, scenario: Scenario, states: np.ndarray, keep_out: float) -> list[float]:
        """The starts to solve from: the reference (0), and where it comes within reach of an
        obstacle also the detours left (1) and right (-1) of it (``OracleOptions.starts``)."""
        near = bool(_near(states, scenario, keep_out).any())
        signs = {"reference": 0.0, "left": 1.0, "right": -1.0}
        return [signs[s] for s in self.options.starts if near or s == "reference"] or [0.0]

    @staticmethod
    def _solve_from(
        solver: Any,
        states: np.ndarray,
        actions: np.ndarray,
        params: np.ndarray,
        bounds: dict[str, np.ndarray],
    ) -> Any:
        return solver(
            x0=np.concatenate([actions.ravel(order="F"), states.ravel(order="F")]),
            p=params,
            **bounds,
        )

    @property
    def solved(self) -> bool:
        """Whether IPOPT reported success for the current episode."""
        return self.status in SUCCESS

    def _act(self, obs: np.ndarray) -> np.ndarray:
        k = min(self.k, len(self._actions) - 1)
        return self._actions[k].astype(np.float32)
