"""Nonlinear model-predictive control (``make_policy("nmpc", env)``), the standard strong
reference for tracking with a known model.

At every control step k the policy measures the state (x, y, theta, v, omega) (the pose rebuilt
from the observation as for ``cognitive``, ``baselines.cognitive.policy.measured_pose``) and
solves, with IPOPT through CasADi,

    min over u_0 … u_{N-1} in [-1, 1]², σ_1 … σ_N in [0, inflation]
        Σ_{j=1..N} w_p |p_j - p_r(k+j)|² + w_θ · 2 (1 - cos(θ_j - θ_r(k+j)))
                 + w_v |(v_j, ω_j) - (v_r, ω_r)(k+j)|² + ρ σ_j
      + Σ_{j=0..N-1} w_u |u_j|² + w_Δ |u_j - u_{j-1}|²
    subject to  s_{j+1} = step(s_j, τ_limit · u_j)          (eqs. 2–3, nominal robot)
                the footprint + inflation off every obstacle over each period j = 1 … N,
                    short by at most σ_j [m] (``baselines.mpc.model.swept_clearances``, c
                    instants per period)

where u are the normalised wheel torques (the torque action), s_0 the measured state, p = (x,
y) and u_{-1} the action applied at the previous step. ``step`` is the environment's own
integrator (``baselines.mpc.model.period_step``) on the *nominal* robot of
``env.unwrapped.task``, its torques scaled by the on-line gain ratios below and with the
disturbance estimated below (both by default): the policy knows what ``cognitive`` knows (the
task: reference, obstacle polygons, nominal robot) and nothing more, and assumes the paper's
disturbance frequency. Samples past the end of the reference repeat its last. The heading
cost 2 (1 - cos e) equals e² to fourth order and has no wrap.

**The reference tracked** (``NMPCOptions.reference``). ``"task"`` tracks the environment's
reference and lets the obstacle constraints make the detour: the position cost then pulls the
plan towards the obstacle all the way round it. ``"replanned"`` tracks the reference re-planned
around the obstacles at the episode start by the same PSO planner, settings and seed as
``cognitive`` (``baselines.cognitive.planner.replan``, eqs. 30–38; the seed
``NMPCOptions.replan_seed``, the episode seed in the comparison), so that the two controllers
follow the same path on equal information; the obstacle constraints stay. Where the planner
fails (``ReplanResult.ok`` false) the policy tracks the environment's reference instead and
``NMPCPolicy.replan_result`` says why. Either way the environment scores the episode against
its own reference (eq. 41).

**Soft obstacle constraints** (``NMPCOptions.violation_weight`` ρ; None makes them hard, σ =
0). The slack σ_j is the largest shortfall of any obstacle constraint of period j, at most the
inflation (the margin is soft, the footprint itself stays a hard constraint: with unbounded
slacks a detour start could converge to a plan through the obstacle), and costs ρ per metre:
an exact penalty, so that with ρ above the sum of those constraints' multipliers
the solution is the hard problem's wherever that one is feasible (the default 10³ is 40 times
the largest sum measured on the dev split, docs/references.md). Where it is not, the robot is
already inside the inflation margin (a model error, the disturbance, the smooth distance's
slack), and the plan minimises how far into the margin it goes, which backs the robot out;
with hard constraints IPOPT reports ``Infeasible_Problem_Detected`` there and the fallback
below drives on. ``NMPCPolicy.softened`` counts the steps whose plan used a slack over 0.1 mm.

Single shooting (the torques are the only unknowns) with exact Hessians; each solve starts from
the previous solution shifted by one period (and its multipliers). The first action of the
solution is applied. The solver depends only on the options, the nominal robot, Ts and the
obstacles, and is kept per process (``baselines.mpc.model.SolverCache``).

**Gain adaptation** (``NMPCOptions.gain_adaptation``, on by default, the dev split's
choice; off in the policy ``nmpc-nominal``). :class:`GainEstimate` learns, from each period's
measured change of (v, omega), the ratio of the real robot's acceleration per torque to the
nominal one on each axis, and the prediction applies the torques scaled by it
(:func:`scaled_torques`); the bounds stay on the real torques. Only then do the ratios enter
the solver's expression graph.

**Disturbance estimate** (``NMPCOptions.disturbance_estimate``, on by default, the dev split's
choice; off in the policies ``nmpc-no-observer`` and ``nmpc-nominal``). The paper's disturbance
is a sinusoid of known frequency (§4: w̄ = 0.01 sin 2t). :class:`DisturbanceEstimate` fits,
from the same measured changes of (v, omega), an additive acceleration a(t) = α sin(f t) + β
cos(f t) on each axis at the frequency ``disturbance_frequency`` (an internal model of the
disturbance: its amplitude and phase are learnt, its frequency is the model's), and the
prediction adds it to the wheel torques over the horizon (the ``"torque"`` disturbance of
``gym_cnc.dynamics``). A disturbance on the pose alone (the ``"velocity"`` mode) does not show
in (v, omega) and is not estimated. With ``gain_adaptation`` also on, one least-squares fit
estimates the gain ratio and the sinusoid of each axis together.

**Fallback.** When IPOPT does not report success (``Solve_Succeeded`` or
``Solved_To_Acceptable_Level``) from the warm start (nor from the detour starts near an
obstacle), it solves once more from a braking start (the braking torques below for the first
period, zero after); if that fails too, the policy applies the next action of the last
successful plan (shifted one period per failure) and, once that plan is used up or if there was
none, brakes: the torques that bring (v, omega) to zero within one period on the nominal robot,
clipped to the limit. ``NMPCPolicy.fallbacks`` counts the steps that used it in the current
episode, and the first of an episode raises a ``RuntimeWarning`` (the comparison prints every
distinct one).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Any

import casadi as ca
import gymnasium as gym
import numpy as np

from baselines.cognitive.planner import ReplanResult, replan_task
from baselines.cognitive.policy import _TaskPolicy, measured_pose
from baselines.mpc import model
from gym_cnc import dynamics
from gym_cnc.actions import ActionMode
from gym_cnc.scenario import Task

SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
# A plan whose slack exceeds this [m] somewhere counts in NMPCPolicy.softened.
SOFTENED = 1e-4
# The slacks' unit [m]: IPOPT starts every variable at least 0.01 inside its bounds, which in
# metres would relax every obstacle constraint by 1 cm at the first iterate and lead IPOPT to
# other local minima than the hard problem's; in millimetres the start relaxes them by 10 µm.
SLACK_UNIT = 1e-3
# What NMPCOptions.reference takes.
REFERENCES = ("task", "replanned")
# Solvers by (options, nominal robot, Ts, obstacles): the same for every episode of a scenario.
_SOLVERS = model.SolverCache()


@dataclasses.dataclass(frozen=True)
class NMPCOptions:
    """Settings of :class:`NMPCPolicy` (defaults chosen on the dev split; docs/references.md).

    Attributes:
        horizon: N, control periods predicted (each ``control_dt`` long), >= 1.
        position_weight: w_p [1/m²].
        heading_weight: w_θ (on 2 (1 - cos e_θ) ≈ e_θ² [rad²]).
        velocity_weight: w_v on (v - v_r)² [(m/s)²] + (omega - omega_r)² [(rad/s)²]: without
            it the plan may swing the speed within a period to place the next sample, and a
            model error (a robot 10 % lighter than the nominal) turns that into a growing
            oscillation.
        effort_weight: w_u on the normalised torques.
        smoothness_weight: w_Δ on the change of the normalised torques per step.
        inflation: margin kept between the footprint disc and every obstacle [m], >= 0.
        contact_checks: c, the instants per period the obstacle constraints hold at: Ts / c,
            2 Ts / c, …, Ts, >= 1 (1: the samples only, which lets a plan pass through an
            obstacle between two samples; ``gym_cnc.contact``).
        sharpness: β of the smooth face distance [1/m] (``baselines.mpc.model``), > 0.
        max_iter: IPOPT's iteration limit per solve, >= 1.
        detour_range: within this clearance of an obstacle [m], each step also solves from two
            detour starts (turn left first, turn right first) and keeps the cheapest solution;
            0 turns them off.
        detour_turn: the differential normalised torque of the detour starts.
        gain_adaptation: estimate, from the measured (v, omega) of each period, how much of the
            nominal robot's acceleration per torque the real robot shows (one ratio per axis,
            :class:`GainEstimate`), and predict with it; False predicts with the nominal robot.
        adaptation_prior: weight of the nominal ratio 1 in that estimate, in periods of full
            torque on the axis (see :class:`GainEstimate`), > 0. The default 1e-3 weighs as
            much as one period at 3 % of the torque limit: tracking at the paper's speeds
            asks ~1.5 % on the linear axis (0.18 m/s from rest in one period), far more on
            the turning one.
        adaptation_forgetting: the estimate's forgetting factor per period, in (0, 1]; the
            default 1 forgets nothing (a robot's mass does not change within an episode).
        disturbance_estimate: estimate, from the measured (v, omega) of each period, a
            sinusoidal acceleration at ``disturbance_frequency`` on each axis
            (:class:`DisturbanceEstimate`), and predict with it; False predicts none.
        disturbance_frequency: f of that sinusoid [rad/s], > 0; the paper's 2 rad/s.
        disturbance_prior: weight of the prior "no disturbance" in that estimate, in periods
            of full torque on the axis (as ``adaptation_prior``, which weighs the ratio's prior
            in the joint fit of both estimates), > 0.
        disturbance_forgetting: its forgetting factor per period, in (0, 1].
        violation_weight: ρ, the exact (L1) penalty per metre on how far the plan's worst
            obstacle constraint of each period falls short [1/m], > 0, the shortfall at most
            ``inflation``; None keeps the obstacle constraints hard. Soft constraints keep the
            problem feasible once the robot is inside the inflation margin (by a model error or
            the disturbance), so that the plan backs out instead of IPOPT reporting an
            infeasible problem and the fallback creeping on; with ρ above the constraints'
            multipliers the solution is the hard one wherever that is feasible
            (docs/references.md).
        reference: the reference tracked, ``"task"`` (the environment's) or ``"replanned"``
            (re-planned around the obstacles by PSO, as ``cognitive`` does); see the module
            docstring.
        replan_seed: the seed of the PSO generator with ``reference="replanned"`` (one fresh
            ``numpy.random.Generator`` per episode), >= 0.
    """

    horizon: int = 6
    position_weight: float = 1.0
    heading_weight: float = 0.03
    velocity_weight: float = 0.003
    effort_weight: float = 1e-3
    smoothness_weight: float = 1e-3
    inflation: float = 0.01
    contact_checks: int = 4
    sharpness: float = 60.0
    max_iter: int = 100
    detour_range: float = 0.3
    detour_turn: float = 0.2
    gain_adaptation: bool = True
    adaptation_prior: float = 1e-3
    adaptation_forgetting: float = 1.0
    disturbance_estimate: bool = True
    disturbance_frequency: float = 2.0
    disturbance_prior: float = 1e-3
    disturbance_forgetting: float = 1.0
    violation_weight: float | None = 1e3
    reference: str = "replanned"
    replan_seed: int = 0

    def __post_init__(self) -> None:
        if self.reference not in REFERENCES:
            raise ValueError(
                f"NMPCOptions.reference must be one of {', '.join(map(repr, REFERENCES))}, "
                f"got {self.reference!r}"
            )
        seed = self.replan_seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"NMPCOptions.replan_seed must be an integer >= 0, got {seed!r}")
        object.__setattr__(self, "replan_seed", int(seed))
        for name in ("horizon", "contact_checks", "max_iter"):
            object.__setattr__(
                self, name, model.option_count("NMPCOptions", name, getattr(self, name))
            )
        for name in (
            "position_weight",
            "heading_weight",
            "velocity_weight",
            "effort_weight",
            "smoothness_weight",
            "inflation",
            "detour_range",
            "detour_turn",
        ):
            value = model.option_number("NMPCOptions", name, getattr(self, name))
            object.__setattr__(self, name, value)
        for name in (
            "sharpness",
            "adaptation_prior",
            "adaptation_forgetting",
            "disturbance_frequency",
            "disturbance_prior",
            "disturbance_forgetting",
        ):
            value = model.option_number("NMPCOptions", name, getattr(self, name), strict=True)
            object.__setattr__(self, name, value)
        if self.violation_weight is not None:
            value = model.option_number(
                "NMPCOptions", "violation_weight", self.violation_weight, strict=True
            )
            object.__setattr__(self, "violation_weight", value)
        for name in ("adaptation_forgetting", "disturbance_forgetting"):
            if getattr(self, name) > 1.0:
                raise ValueError(
                    f"NMPCOptions.{name} must be in (0, 1], got {getattr(self, name)!r}"
                )
        for name in ("gain_adaptation", "disturbance_estimate"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"NMPCOptions.{name} must be a bool, got {getattr(self, name)!r}")


def ipopt_options(max_iter: int) -> dict[str, Any]:
    """IPOPT settings shared by the nmpc and the oracle: silent, warm-startable."""
    return {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": max_iter,
        "ipopt.warm_start_init_point": "yes",
    }


def _soft(options: NMPCOptions, polygons: int) -> bool:
    """Whether the solver has slacks: soft constraints, a margin to soften and obstacles."""
    return options.violation_weight is not None and options.inflation > 0.0 and polygons > 0


def brake_action(velocity: tuple[float, float], task: Task) -> np.ndarray:
    """The normalised torques that stop (v, omega) within one period, clipped (the fallback)."""
    mode = ActionMode("velocity")
    _, effort = mode.torques((0.0, 0.0), velocity, task.robot, task.robot, task.control_dt)
    return np.asarray(effort, dtype=np.float32)


class _PeriodFit:
    """What :class:`GainEstimate` and :class:`DisturbanceEstimate` share: the measured and the
    nominal change of (v, omega) over each period, in units of s, the change at full torque on
    both wheels (the same way for v, opposite ways for omega) over one period on the nominal
    robot; and the prior's weight w_0 and the forgetting factor λ of their fits."""

    def __init__(self, task: Task, prior: float, forgetting: float) -> None:
        self.robot, self.dt = task.robot, task.control_dt
        limit = self.robot.torque_limit
        linear = dynamics.accelerations(limit, limit, self.robot)[0]
        angular = dynamics.accelerations(-limit, limit, self.robot)[1]
        self.scales = (linear * self.dt, angular * self.dt)
        self.prior = prior
        self.forgetting = forgetting

    def changes(
        self,
        torque: tuple[float, float],
        before: tuple[float, float],
        after: tuple[float, float],
    ) -> list[tuple[float, float]]:
        """Per axis (v, omega), (x, y): the nominal change for ``torque`` [N·m] and the measured
        one from ``before`` to ``after``, both divided by s."""
        nominal = [a * self.dt for a in dynamics.accelerations(torque[0], torque[1], self.robot)]
        return [
            (nominal[axis] / self.scales[axis], (after[axis] - before[axis]) / self.scales[axis])
            for axis in range(2)
        ]


class GainEstimate(_PeriodFit):
    """How much of the nominal robot's acceleration per torque the real robot shows, per axis.

    With the torque held over a period, eq. 3 (``gym_cnc.dynamics.accelerations``) changes v
    by ``linear_gain (tau_L + tau_R) dt`` and omega by ``angular_gain (tau_R - tau_L) dt``. For
    period k let x_k be that change on the nominal robot and y_k the measured one. The estimate
    of the ratio on each axis is the least-squares one with forgetting λ and a prior at 1 (the
    nominal robot),

        rho = (w_0 + Σ_k λ^(K-k) x_k y_k / s²) / (w_0 + Σ_k λ^(K-k) x_k² / s²),

    where s is the change at full torque on both wheels over one period on that axis, so that
    w_0 counts periods of full torque. It is clipped to [0.5, 2]. A robot 20 % lighter than
    the nominal (mass and inertia × 0.8) has rho = 1.25 on both axes; an unmodelled
    acceleration that does not scale with the torque (the ``"torque"`` disturbance) biases it.
    """

    LOW, HIGH = 0.5, 2.0

    def __init__(self, task: Task, prior: float, forgetting: float) -> None:
        super().__init__(task, prior, forgetting)
        self.sums = np.zeros((2, 2))  # per axis: Σ x y / s², Σ x² / s²

    def update(
        self,
        torque: tuple[float, float],
        before: tuple[float, float],
        after: tuple[float, float],
    ) -> None:
        """Add one period: the torque applied [N·m] and (v, omega) at its start and end."""
        for axis, (x, y) in enumerate(self.changes(torque, before, after)):
            self.sums[axis] = self.forgetting * self.sums[axis] + (x * y, x * x)

    @property
    def ratios(self) -> tuple[float, float]:
        """(rho_v, rho_omega), clipped to [0.5, 2]."""
        rho = (self.prior + self.sums[:, 0]) / (self.prior + self.sums[:, 1])
        rho = np.clip(rho, self.LOW, self.HIGH)
        return float(rho[0]), float(rho[1])


def scaled_torques(torque: tuple[Any, Any], ratios: tuple[Any, Any]) -> tuple[Any, Any]:
    """Wheel torques whose common part is scaled by ``ratios[0]`` and differential part by
    ``ratios[1]``: on the nominal robot they give the accelerations that ``torque`` gives on a
    robot with those ratios (:class:`GainEstimate`)."""
    common = 0.5 * (torque[0] + torque[1]) * ratios[0]
    differential = 0.5 * (torque[1] - torque[0]) * ratios[1]
    return common - differential, common + differential


class DisturbanceEstimate(_PeriodFit):
    """A sinusoidal acceleration of known frequency on each axis, learnt from (v, omega).

    For period k, from t_k to t_k + dt with the torque held, let x_k be the change of v (of
    omega) that eq. 3 gives on the nominal robot and y_k the measured one, both divided by s,
    the change at full torque on both wheels over one period (as :class:`GainEstimate`). An
    additive acceleration a(t) = a_full (α sin f t + β cos f t) on the axis, with a_full = s / dt,
    adds α S_k + β C_k to y_k, where

        S_k = ∫ sin(f t) dt / dt,   C_k = ∫ cos(f t) dt / dt   over the period (|S_k|, |C_k| <= 1).

    Per axis, the estimate is the least-squares fit with forgetting λ and a ridge prior at the
    nominal robot,

        y_k - x_k = α S_k + β C_k                      (gains=False: the nominal gain), or
        y_k = ρ x_k + α S_k + β C_k                    (gains=True: ρ as :class:`GainEstimate`),

    the prior being α = β = 0 with weight w_0 (``prior``) and ρ = 1 with weight ``gain_prior``
    (w_0 if None), both in periods of full torque. ρ is clipped to [0.5, 2]. With one
    measurement per axis and period, the first periods cannot tell a gain error from the
    sinusoid: the two weights decide how the fit splits what it sees.

    **For the prediction.** ``gym_cnc.dynamics`` adds a torque disturbance (w_1, w_2) sin(f t
    + φ) with one phase for both wheels. The two axes' (α, β) are therefore reduced to their
    best rank-one form (the leading singular pair of the 2 × 2 matrix they make): one phase φ and
    one amplitude per axis, turned into the wheel torques that give them (:meth:`torques`).
    The paper's disturbance, equal on both wheels, moves only the linear axis, and that form
    is exact for it.
    """

    def __init__(
        self,
        task: Task,
        frequency: float,
        prior: float,
        forgetting: float,
        gains: bool,
        gain_prior: float | None = None,
    ) -> None:
        super().__init__(task, prior, forgetting)
        self.frequency = frequency
        self.gains = gains
        n = 3 if gains else 2
        self.mean = np.array([1.0, 0.0, 0.0] if gains else [0.0, 0.0])  # the prior
        rho = prior if gain_prior is None else gain_prior
        self.weights = np.array([rho, prior, prior] if gains else [prior, prior])
        self.information = np.zeros((2, n, n))  # per axis: Σ λ^(K-k) φ_k φ_kᵀ
        self.moments = np.zeros((2, n))  # per axis: Σ λ^(K-k) φ_k y_k

    def regressors(self, t0: float) -> tuple[float, float]:
        """(S_k, C_k) of the period that starts at ``t0`` [s]."""
        f, dt = self.frequency, self.dt
        sine = (math.cos(f * t0) - math.cos(f * (t0 + dt))) / (f * dt)
        cosine = (math.sin(f * (t0 + dt)) - math.sin(f * t0)) / (f * dt)
        return sine, cosine

    def update(
        self,
        torque: tuple[float, float],
        before: tuple[float, float],
        after: tuple[float, float],
        t0: float,
    ) -> None:
        """Add one period: the torque applied [N·m], (v, omega) at its start and end, and the
        time of its start [s]."""
        sine, cosine = self.regressors(t0)
        for axis, (x, y) in enumerate(self.changes(torque, before, after)):
            phi = np.array([x, sine, cosine] if self.gains else [sine, cosine])
            target = y if self.gains else y - x
            self.information[axis] = self.forgetting * self.information[axis] + np.outer(phi, phi)
            self.moments[axis] = self.forgetting * self.moments[axis] + phi * target

    def coefficients(self) -> np.ndarray:
        """Per axis (rows: v, omega), ([ρ,] α, β) of the fit."""
        rows = []
        for axis in range(2):
            lhs = np.diag(self.weights) + self.information[axis]
            rows.append(np.linalg.solve(lhs, self.weights * self.mean + self.moments[axis]))
        return np.array(rows)

    @property
    def ratios(self) -> tuple[float, float]:
        """(rho_v, rho_omega), clipped to [0.5, 2]; (1, 1) with ``gains=False``."""
        if not self.gains:
            return 1.0, 1.0
        rho = np.clip(self.coefficients()[:, 0], GainEstimate.LOW, GainEstimate.HIGH)
        return float(rho[0]), float(rho[1])

    def torques(self, t: float) -> tuple[float, float, float]:
        """The estimate as a ``"torque"`` disturbance seen from time ``t`` [s]: (w_1, w_2)
        [N·m] and the phase [rad] such that the wheel torques (w_1, w_2) sin(f (t + s) + φ)
        give the fitted accelerations at time t + s (in the rank-one form above)."""
        ab = self.coefficients()[:, -2:]  # rows (α, β): a = a_full (α sin f t + β cos f t)
        left, singular, right = np.linalg.svd(ab)
        amplitude = singular[0] * left[:, 0]  # per axis, in units of a_full
        phase = math.atan2(right[0, 1], right[0, 0])  # α sin + β cos = c sin(f t + φ)
        # a_full is the acceleration of the full torque on both wheels (common, resp.
        # differential): w_1 + w_2 = 2 limit c_v and w_2 - w_1 = 2 limit c_omega.
        limit = self.robot.torque_limit
        w_1 = limit * (amplitude[0] - amplitude[1])
        w_2 = limit * (amplitude[0] + amplitude[1])
        return float(w_1), float(w_2), phase + self.frequency * t


class NMPCPolicy(_TaskPolicy):
    """Nonlinear MPC on the nominal robot with obstacle constraints (see the module docstring).

    Args:
        env: a ``TrackingEnv`` in the torque action mode (its ``unwrapped.task`` is read at each
            episode start).
        options: :class:`NMPCOptions`, or a mapping of its fields.
    """

    def __init__(
        self, env: gym.Env[Any, Any], options: NMPCOptions | dict[str, Any] | None = None
    ) -> None:
        super().__init__(env)
        if options is None:
            options = NMPCOptions()
        elif isinstance(options, dict):
            options = NMPCOptions(**options)
        elif not isinstance(options, NMPCOptions):
            raise TypeError(f"options must be NMPCOptions or a dict, got {type(options)!r}")
        self.options = options
        self.fallbacks = 0
        self.softened = 0
        self.solve_status: list[str] = []
        self.replan_result: ReplanResult | None = None
        self._solver: Any = None

    # -- building ------------------------------------------------------------------------

    def _build(self, task: Task) -> Any:
        opt = self.options
        n = opt.horizon
        robot = task.robot
        limit = robot.torque_limit
        quadrature = dynamics.Quadrature.make(task.control_dt)
        u = ca.SX.sym("u", 2 * n)
        # Parameters: the measured state (5), the reference (x, y, theta, v, omega) of samples
        # k+1 … k+N (5 N), u_{-1} (2), with gain_adaptation the gain ratios (2) and with
        # disturbance_estimate the estimated torque disturbance (w_1, w_2, phase at t_k) (3).
        size = 7 + 5 * n
        ratios = None
        if opt.gain_adaptation:
            ratios, size = (size, size + 1), size + 2
        disturbance: dynamics.Disturbance | model.SymbolicDisturbance = dynamics.Disturbance.off()
        if opt.disturbance_estimate:
            first, size = size, size + 3
        p = ca.SX.sym("p", size)
        if opt.disturbance_estimate:
            disturbance = model.SymbolicDisturbance(
                "torque", (p[first], p[first + 1]), opt.disturbance_frequency, p[first + 2]
            )
        state: model.State = (p[0], p[1], p[2], p[3], p[4])
        previous = p[5 + 5 * n : 7 + 5 * n]
        halfplanes = [model.edge_halfplanes(poly) for poly in task.obstacles.polygons]
        h = task.control_dt / opt.contact_checks
        slack = model.speed_slack(disturbance, robot, h)
        cost: Any = 0.0
        clearances = []
        # With soft constraints, one slack per period: every obstacle constraint of period j
        # holds with sigma_j added, and the cost pays rho sigma_j (an exact penalty on the
        # period's worst shortfall).
        soft = _soft(opt, len(halfplanes))
        penalty = SLACK_UNIT * (opt.violation_weight or 0.0)
        sigma = ca.SX.sym("sigma", n if soft else 0)
        for j in range(n):
            uj = u[2 * j : 2 * j + 2]
            torque = (limit * uj[0], limit * uj[1])
            if ratios is not None:
                torque = scaled_torques(torque, (p[ratios[0]], p[ratios[1]]))
            # The disturbance's phase parameter is its phase at t_k: period j starts at j Ts.
            t0 = j * task.control_dt if opt.disturbance_estimate else 0.0
            points = [(state[0], state[1], state[3])]
            points += model.period_points(
                state, torque, t0, robot, disturbance, quadrature, opt.contact_checks
            )
            state = model.period_step(state, torque, t0, robot, disturbance, quadrature)
            points.append((state[0], state[1], state[3]))
            xr, yr, thr, vr, wr = (p[5 + 5 * j + i] for i in range(5))
            cost += opt.position_weight * ((state[0] - xr) ** 2 + (state[1] - yr) ** 2)
            cost += opt.heading_weight * 2.0 * (1.0 - ca.cos(state[2] - thr))
            cost += opt.velocity_weight * ((state[3] - vr) ** 2 + (state[4] - wr) ** 2)
            before = previous if j == 0 else u[2 * j - 2 : 2 * j]
            cost += opt.effort_weight * ca.sumsqr(uj) + opt.smoothness_weight * ca.sumsqr(
                uj - before
            )
            for planes in halfplanes:
                period = model.swept_clearances(
                    points, planes, opt.sharpness, robot.footprint_radius, opt.inflation, h, slack
                )
                clearances += [g + SLACK_UNIT * sigma[j] for g in period] if soft else period
            if soft:
                cost += penalty * sigma[j]
        nlp = {"x": ca.vertcat(u, sigma), "p": p, "f": cost, "g": ca.vertcat(*clearances)}
        return ca.nlpsol("nmpc", "ipopt", nlp, ipopt_options(opt.max_iter))

    def reset(self) -> None:
        """Read the task, re-plan its reference (``reference="replanned"``), build the solver
        for its obstacles, clear the warm start."""
        super().reset()
        assert self.task is not None
        task = self.task
        self.replan_result = None
        if self.options.reference == "replanned" and len(task.obstacles.polygons):
            self.replan_result = replan_task(task, None, self.options.replan_seed)
            if self.replan_result.ok:
                self.reference = self.replan_result.reference
            else:
                warnings.warn(
                    f"nmpc: re-planning failed ({self.replan_result.reason}); tracking the "
                    "environment's reference",
                    RuntimeWarning,
                    stacklevel=2,
                )
        # The solver does not depend on the reference tracked.
        key = (
            dataclasses.replace(self.options, reference="task", replan_seed=0),
            task.robot,
            task.control_dt,
            model.polygons_key(task.obstacles.polygons),
        )
        self._solver = _SOLVERS.get(key, lambda: self._build(task))
        n = self.options.horizon
        polygons = len(task.obstacles.polygons)
        n_g = polygons * n * 2 * self.options.contact_checks
        n_sigma = n if _soft(self.options, polygons) else 0
        # Bounds of every solve of the episode. The slack never exceeds the inflation: the
        # margin is soft, the footprint hard.
        most = self.options.inflation / SLACK_UNIT
        self._bounds = {
            "lbx": np.concatenate([np.full(2 * n, -1.0), np.zeros(n_sigma)]),
            "ubx": np.concatenate([np.full(2 * n, 1.0), np.full(n_sigma, most)]),
            "lbg": np.zeros(n_g),
            "ubg": np.full(n_g, np.inf),
        }
        self._no_slack = np.zeros(n_sigma)
        self._guess = np.zeros(2 * n)
        self._multipliers: dict[str, Any] = {}
        self._plan: np.ndarray | None = None  # the last successful plan, shifted per step
        self._previous = np.zeros(2)
        self._velocity: tuple[float, float] | None = None  # (v, omega) at the last step
        opt = self.options
        self.gains = GainEstimate(task, opt.adaptation_prior, opt.adaptation_forgetting)
        self.disturbance = DisturbanceEstimate(
            task,
            opt.disturbance_frequency,
            opt.disturbance_prior,
            opt.disturbance_forgetting,
            gains=opt.gain_adaptation,
            gain_prior=opt.adaptation_prior,
        )
        self.fallbacks = 0
        self.softened = 0
        self.solve_status = []

    @property
    def ratios(self) -> tuple[float, float]:
        """The gain ratios (rho_v, rho_omega) the prediction uses: the joint fit's with the
        disturbance estimate on, :class:`GainEstimate`'s without; (1, 1) with
        ``gain_adaptation`` off."""
        if not self.options.gain_adaptation:
            return 1.0, 1.0
        return (self.disturbance if self.options.disturbance_estimate else self.gains).ratios

    # -- acting --------------------------------------------------------------------------

    def _solve(
        self, params: np.ndarray, guess: np.ndarray, multipliers: dict[str, Any]
    ) -> tuple[Any, str]:
        solution = self._solver(
            x0=np.concatenate([guess, self._no_slack]),
            p=params,
            **self._bounds,
            **multipliers,
        )
        return solution, str(self._solver.stats()["return_status"])

    def _near_obstacle(self, pose: tuple[float, float, float]) -> bool:
        """Whether the footprint is within ``detour_range`` of an obstacle."""
        assert self.task is not None
        if not len(self.task.obstacles.polygons) or self.options.detour_range == 0.0:
            return False
        clearance = self.task.obstacles.clearance(
            pose[0], pose[1], self.task.robot.footprint_radius
        )
        return bool(clearance < self.options.detour_range)

    def _turn_guess(self, side: float) -> np.ndarray:
        """Normalised torques that turn to ``side`` (+1 left) for a third of the horizon, then
        back for a third, at ``detour_turn``, with a little forward torque."""
        n = self.options.horizon
        third = max(1, n // 3)
        turn = np.zeros(n)
        turn[:third] = side * self.options.detour_turn
        turn[third : 2 * third] = -side * self.options.detour_turn
        forward = 0.01
        return np.stack([forward - turn, forward + turn], axis=1).ravel()

    def _act(self, obs: np.ndarray) -> np.ndarray:
        assert self.task is not None and self.reference is not None
        ref = self.reference
        n = self.options.horizon
        # The observation is relative to the environment's reference, whichever is tracked.
        pose = measured_pose(obs, self.task.reference, self.k)
        velocity = (float(obs[6]), float(obs[7]))
        rows = np.minimum(np.arange(self.k + 1, self.k + 1 + n), ref.num_samples - 1)
        targets = np.stack(
            [ref.x[rows], ref.y[rows], ref.theta[rows], ref.v[rows], ref.omega[rows]], axis=1
        ).ravel()
        params = np.concatenate([pose, velocity, targets, self._previous])
        opt = self.options
        if self._velocity is not None and (opt.gain_adaptation or opt.disturbance_estimate):
            limit = self.task.robot.torque_limit
            torque = (limit * self._previous[0], limit * self._previous[1])
            if opt.disturbance_estimate:
                t0 = (self.k - 1) * self.task.control_dt
                self.disturbance.update(torque, self._velocity, velocity, t0)
            else:
                self.gains.update(torque, self._velocity, velocity)
        if opt.gain_adaptation:
            params = np.concatenate([params, self.ratios])
        if opt.disturbance_estimate:
            params = np.concatenate(
                [params, self.disturbance.torques(self.k * self.task.control_dt)]
            )
        self._velocity = velocity
        solution, status = self._solve(params, self._guess, self._multipliers)
        if self._near_obstacle(pose):
            # Detour starts: the warm start alone stays in the local minimum of waiting in
            # front of an obstacle the reference runs through; a plan that first turns left,
            # and one that first turns right, let IPOPT find the way round either side.
            for side in (1.0, -1.0):
                other, other_status = self._solve(params, self._turn_guess(side), {})
                if other_status in SUCCESS and (
                    status not in SUCCESS or float(other["f"]) < float(solution["f"])
                ):
                    solution, status = other, other_status
        if status not in SUCCESS:
            # Rescue start: a warm start that leads into an obstacle can leave IPOPT without a
            # feasible point (Infeasible_Problem_Detected) where braking first is feasible.
            brake = brake_action(velocity, self.task).astype(np.float64)
            guess = np.concatenate([brake, np.zeros(2 * n - 2)])
            solution, status = self._solve(params, guess, {})
        self.solve_status.append(status)
        if status in SUCCESS:
            decision = np.asarray(solution["x"], dtype=np.float64).ravel()
            plan = np.clip(decision[: 2 * n], -1.0, 1.0)
            if decision.size > 2 * n and SLACK_UNIT * float(decision[2 * n :].max()) > SOFTENED:
                self.softened += 1
            self._plan = plan
            self._multipliers = {"lam_x0": solution["lam_x"], "lam_g0": solution["lam_g"]}
            action = plan[:2]
        else:
            if self.fallbacks == 0:
                warnings.warn(
                    f"nmpc: IPOPT returned {status} (first at step {self.k} of this episode); "
                    "applying the fallback: the last plan's next action, else braking",
                    RuntimeWarning,
                    stacklevel=2,
                )
            self.fallbacks += 1
            self._multipliers = {}
            if self._plan is not None and len(self._plan) > 2:
                self._plan = self._plan[2:]
                action = self._plan[:2]
            else:
                self._plan = None
                action = brake_action(velocity, self.task).astype(np.float64)
        # Warm start: the plan shifted by one period, its last action repeated.
        if self._plan is not None:
            rest = self._plan[2:]
            last = self._plan[-2:]
            self._guess = np.concatenate([rest, np.tile(last, n - len(rest) // 2)])
        else:
            self._guess = np.zeros(2 * n)
        self._previous = np.asarray(action, dtype=np.float64)
        return self._previous.astype(np.float32)
