"""The paper's cognitive neural controller composed as SB3-style policies (eqs. 4–38).

:class:`CognitivePolicy` chains, at every control step k:

1. the measured pose q(k), rebuilt from the observation and the environment's reference sample
   k (``gym_cnc.env.TrackingEnv`` observation entries 0–3, 6–7);
2. one on-line adaptation step of the posture identifier (eqs. 4–6) on the measured q(k), for
   the inputs it was given at k-1 (``identifier_learning.adapt``), and its context advanced;
3. the first step-ahead action (the paper's "best control data action was the first
   step-ahead action"): the identifier's prediction q_m(k+1) of the pose at the next sample,
   given the measured state and the torque being chosen; the errors of eq. 10 between the
   (re-planned) reference sample q_r(k+1) and q_m(k+1); eq. 12 with v_r, omega_r of sample k+1;
   the acceleration of the chosen law; the torque by the inverse dynamics. The torque and the
   prediction depend on each other, so the loop is iterated (``iterations`` times, from the
   previous step's torque; it contracts: ∂a/∂a ≈ -k_x Ts / 2, of magnitude below 1);
4. the gains k* by pole placement (eqs. 19–21, ``feedback.pole_placement_gains`` with the
   design's ``placement``) at v_r(k+1), omega_r(k+1), plus Δk by gradient descent (eq. 22) on
   J = ½ |q_r(k+1) - q_m(k+1)|² through the predictor's torque Jacobian
   (``identifier.jacobian_torque``, or the nominal model's by central differences), every gain
   kept in its limits (eq. 18);
   eqs. 23–25 read k(k) = k*(k) + Δk(k); the torque is recomputed with the adapted gains
   (with eq. 22 off, with k*);
5. the law: ``"corrected"`` (default) is ``feedback.step_ahead_acceleration``,
   a = (v_c(k+1) - v(k)) / Ts, docs/paper-notes.md §4's correction in discrete time;
   ``"literal"`` is eq. 13 as printed, a = v_c' (``feedback.acceleration_command``), on the same
   step-ahead error;
6. the wheel torques by the inverse dynamics of the *nominal* robot, clipped to its torque
   limit and normalised by it.

Privileged knowledge (``docs/design.md``, Privileged knowledge): at each episode start the policy
reads ``env.unwrapped.task`` — the reference, the obstacle vertices, the nominal robot and the
initial pose — and re-plans the reference around the obstacles by PSO (eqs. 30–38,
``planner.replan``). A learning agent gets none of this.

**Fallback.** When the planner cannot get round an obstacle (for example one that covers the
end of the path, or the first sample), the policy warns (``RuntimeWarning``, with the planner's
reason) and follows ``planner.stop_short``: the re-planned reference up to the sample before
the first obstacle it could not avoid, then held still there (v_r = omega_r = 0) for the rest of
the episode; if the reference starts inside an obstacle, the robot holds its initial position.
It never drives into an obstacle it knows about.

:class:`BacksteppingPolicy` is the classical reference point: eq. 12 with fixed gains on the
true pose rebuilt from the observation, docs/paper-notes.md §4's corrected law in its
continuous-time form (``feedback.acceleration_command``), no identifier, no prediction and no
re-planning.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.cognitive import feedback
from baselines.cognitive import identifier as ident
from baselines.cognitive import identifier_io as weights
from baselines.cognitive import identifier_learning as learning
from baselines.cognitive.feedback import GainDesign, Law
from baselines.cognitive.planner import PlannerParams, replan_task, stop_short
from gym_cnc import dynamics
from gym_cnc.dynamics import RobotParams
from gym_cnc.geometry import wrap_angle
from gym_cnc.scenario import Task
from gym_cnc.trajectories import Reference

Pose = tuple[float, float, float]


def measured_pose(observation: np.ndarray, reference: Reference, k: int) -> Pose:
    """The pose (x, y, theta) rebuilt from the observation (inverse of eq. 10).

    theta = theta_r - atan2(sin e_theta, cos e_theta); (x, y) = (x_r, y_r) - R(theta) (e_x, e_y),
    with (x_r, y_r, theta_r) the environment's reference sample k.

    Args:
        observation: the ``TrackingEnv`` observation (entries 0–3 used).
        reference: the environment's (original) reference.
        k: the index of the sample the observation refers to.

    Returns:
        (x, y, theta) [m, m, rad].
    """
    k = min(k, reference.num_samples - 1)
    e_x, e_y = float(observation[0]), float(observation[1])
    e_theta = math.atan2(float(observation[2]), float(observation[3]))
    theta = float(reference.theta[k]) - e_theta
    c, s = math.cos(theta), math.sin(theta)
    return (
        float(reference.x[k]) - (c * e_x - s * e_y),
        float(reference.y[k]) - (s * e_x + c * e_y),
        theta,
    )


def _reference_sample(reference: Reference, k: int) -> tuple[Pose, float, float, float, float]:
    """(x_r, y_r, theta_r), v_r, omega_r and the forward-difference v_r', omega_r' at sample k."""
    last = reference.num_samples - 1
    k = min(k, last)
    kn = min(k + 1, last)
    dt = reference.dt
    pose = (float(reference.x[k]), float(reference.y[k]), float(reference.theta[k]))
    v, w = float(reference.v[k]), float(reference.omega[k])
    return pose, v, w, (float(reference.v[kn]) - v) / dt, (float(reference.omega[kn]) - w) / dt


def _to_action(torque: tuple[float, float], robot: RobotParams) -> np.ndarray:
    lim = robot.torque_limit
    return np.clip(np.array(torque, dtype=np.float64) / lim, -1.0, 1.0).astype(np.float32)


def _is_start(episode_start: Any) -> bool:
    if episode_start is None:
        return False
    return bool(np.any(np.asarray(episode_start)))


class _TaskPolicy:
    """Common bookkeeping: the privileged task, the step index and the SB3 interface."""

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        self.env = env
        self._started = False
        self.k = 0
        self.task: Task | None = None
        self.reference: Reference | None = None

    @property
    def _task(self) -> Task:
        """The episode's task; raises if no episode has started."""
        if self.task is None:
            raise RuntimeError(
                f"{type(self).__name__} has no task: call predict (or reset) at an episode start"
            )
        return self.task

    @property
    def _reference(self) -> Reference:
        """The reference followed this episode; raises if no episode has started."""
        if self.reference is None:
            raise RuntimeError(
                f"{type(self).__name__} has no reference: call predict (or reset) at an "
                "episode start"
            )
        return self.reference

    def _read_task(self) -> Task:
        task = self.env.unwrapped.task  # type: ignore[attr-defined]
        if not isinstance(task, Task):
            raise TypeError(f"env.unwrapped.task must be a gym_cnc Task, got {type(task)!r}")
        return task

    def reset(self) -> None:
        """Read the episode's task (privileged) and clear the per-episode state."""
        self.task = self._read_task()
        self.reference = self.task.reference
        self.k = 0

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Any]:
        """SB3's interface: one call per environment step.

        Args:
            observation: the ``TrackingEnv`` observation (a single one, not a batch).
            state: passed through unchanged (the controller keeps its own state).
            episode_start: true at the first step of an episode (the first call always is).
            deterministic: ignored (the controller is deterministic).

        Returns:
            (action, state): (2,) float32 normalised torques in [-1, 1], and ``state``.
        """
        if not self._started or _is_start(episode_start):
            self.reset()
            self._started = True
        obs = np.asarray(observation, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(obs)):
            bad = np.flatnonzero(~np.isfinite(obs)).tolist()
            raise ValueError(
                f"the observation must be finite, got non-finite entries at {bad}: "
                f"{obs[bad].tolist()}"
            )
        action = self._act(obs)
        self.k += 1
        return action, state

    def _act(self, obs: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class BacksteppingPolicy(_TaskPolicy):
    """Eq. 12 with fixed gains on the true pose, the corrected law, the nominal robot.

    Args:
        env: the environment (its ``unwrapped.task`` is read at each episode start).
        gains: (k_x, k_y, k_theta) > 0.
    """

    def __init__(
        self, env: gym.Env[Any, Any], gains: tuple[float, float, float] = (1.0, 8.0, 3.0)
    ) -> None:
        super().__init__(env)
        if len(gains) != 3 or not all(g > 0 for g in gains):
            raise ValueError(f"gains must be three numbers > 0, got {gains!r}")
        self.gains: tuple[float, float, float] = (float(gains[0]), float(gains[1]), float(gains[2]))

    def _act(self, obs: np.ndarray) -> np.ndarray:
        task = self._task
        pose = measured_pose(obs, task.reference, self.k)
        ref_pose, v_r, w_r, a_r, alpha_r = _reference_sample(self._reference, self.k)
        error = feedback.robot_frame_error(pose, ref_pose)
        a_v, a_w, _, _ = feedback.acceleration_command(
            error,
            (float(obs[6]), float(obs[7])),
            (v_r, w_r),
            (a_r, alpha_r),
            self.gains,
            task.control_dt,
            "corrected",
        )
        return _to_action(feedback.torque_command((a_v, a_w), task.robot), task.robot)


@dataclasses.dataclass
class _IdentifierState:
    params: ident.ElmanParams
    context: np.ndarray  # c(k), for the prediction made at k
    inputs: np.ndarray | None = None  # G(k-1), applied over the last period


class CognitivePolicy(_TaskPolicy):
    """The cognitive neural controller (see the module docstring for the chain of equations).

    Args:
        env: the environment; ``env.unwrapped.task`` is read at each episode start (privileged).
        law: ``"corrected"`` (default; the step-ahead form of docs/paper-notes.md §4's
            correction) or ``"literal"`` (eq. 13 as printed).
        use_identifier: predict q(k+1) with the posture identifier (eqs. 4–6, adapted on line);
            otherwise with the nominal robot model (``gym_cnc.dynamics.step``, no disturbance),
            whose torque Jacobian eq. 22 then uses.
        adapt_gains: add the gradient-descent Δk of eq. 22; otherwise Δk = 0.
        replan: re-plan the reference around obstacles by PSO (eqs. 30–38); otherwise follow
            the environment's reference.
        seed: seeds the PSO generator (one fresh ``numpy.random.Generator`` per episode).
        design: pole-placement settings (eqs. 19–21); default the shipped design,
            ``GainDesign(dt=Ts)`` of the episode's control period (``feedback.GainDesign``).
        iterations: passes of the torque ↔ prediction loop per step (>= 1).
        eta: gradient step of eq. 22.
        identifier_lr: on-line adaptation step of the identifier (normalised LMS fraction);
            0 disables adaptation.
        identifier_path: weights file; the shipped one if None.
        planner: re-planner settings (default ``planner.PlannerParams()``).

    Attributes:
        reference: the reference followed this episode (re-planned, or the fallback).
        replan_result: the planner's ``ReplanResult`` (None without obstacles or re-planning).
        fallback_sample: the sample the robot is held at by the fallback, else None.
        gains: (k_x, k_y, k_theta) used at the last step.
        delta_k: the accumulated Δk of eq. 22.
    """

    def __init__(
        self,
        env: gym.Env[Any, Any],
        law: Law = "corrected",
        use_identifier: bool = True,
        adapt_gains: bool = True,
        replan: bool = True,
        seed: int = 0,
        design: GainDesign | None = None,
        iterations: int = 2,
        eta: float = 0.5,
        identifier_lr: float = 0.05,
        identifier_path: str | None = None,
        planner: PlannerParams | None = None,
    ) -> None:
        super().__init__(env)
        if law not in ("corrected", "literal"):
            raise ValueError(f"law must be 'corrected' or 'literal', got {law!r}")
        if iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {iterations}")
        self.law: Law = law
        self.use_identifier = bool(use_identifier)
        self.adapt_gains = bool(adapt_gains)
        self.replan = bool(replan)
        self.seed = int(seed)
        self.iterations = int(iterations)
        self.eta = float(eta)
        self.identifier_lr = float(identifier_lr)
        self.planner = planner
        self._base_params = (
            weights.load_identifier(identifier_path) if self.use_identifier else None
        )
        self._design = design
        self.design = design or GainDesign()
        self.replan_result: Any = None
        self.fallback_sample: int | None = None
        self.delta_k = np.zeros(3)
        self.gains: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._ident: _IdentifierState | None = None
        self._torque: tuple[float, float] = (0.0, 0.0)
        self._quadrature: dynamics.Quadrature | None = None

    def reset(self) -> None:
        """Read the task, re-plan around its obstacles and reset the identifier and Δk."""
        super().reset()
        task = self._task
        if self._design is None:
            self.design = GainDesign(dt=task.control_dt)
        self.replan_result = None
        self.fallback_sample = None
        if self.replan and len(task.obstacles.polygons):
            result = replan_task(task, self.planner, self.seed)
            self.replan_result = result
            self.reference = result.reference
            if not result.ok:
                self.reference, sample = stop_short(result, task.initial_pose)
                self.fallback_sample = sample
                where = (
                    f"at sample {sample} ({self.reference.x[sample]:.3f}, "
                    f"{self.reference.y[sample]:.3f}) m"
                    if sample > 0
                    else "at its initial position"
                )
                warnings.warn(
                    f"re-planning failed ({result.reason}); fallback: the robot follows the "
                    f"re-planned reference and stops {where}, short of the obstacle",
                    RuntimeWarning,
                    stacklevel=2,
                )
        self.delta_k = np.zeros(3)
        self._torque = (0.0, 0.0)
        self._quadrature = dynamics.Quadrature.make(task.control_dt)
        if self._base_params is not None:
            self._ident = _IdentifierState(
                self._base_params, ident.initial_context(self._base_params)
            )

    def _advance_identifier(self, pose: Pose) -> None:
        """Adapt the identifier to the measured q(k) (eq. 6, on-line) and advance its context."""
        st = self._ident
        if st is None or st.inputs is None:
            return
        if self.identifier_lr > 0:
            st.params = learning.adapt(
                st.params, st.context, st.inputs, np.array(pose), self.identifier_lr
            )
        _, st.context = ident.forward(st.params, st.context, st.inputs)

    def _predict(
        self, pose: Pose, velocity: tuple[float, float], torque: tuple[float, float]
    ) -> Pose:
        """q_m(k+1) for ``torque`` held over the coming period [m, m, rad]."""
        st = self._ident
        if st is not None:
            q, _ = ident.forward(st.params, st.context, ident.make_inputs(torque, pose, velocity))
            return float(q[0]), float(q[1]), float(q[2])
        return self.nominal_prediction(pose, velocity, torque)

    def nominal_prediction(
        self, pose: Pose, velocity: tuple[float, float], torque: tuple[float, float]
    ) -> Pose:
        """q(k+1) of the nominal robot (no disturbance) for ``torque`` held over the period."""
        if self._quadrature is None:
            self._quadrature = dynamics.Quadrature.make(self._task.control_dt)
        state = (*pose, *velocity)
        x, y, theta, _, _ = dynamics.step(
            state, torque, 0.0, self._task.robot, dynamics.Disturbance.off(), self._quadrature
        )
        return float(x), float(y), float(theta)

    def _torque_jacobian(
        self, pose: Pose, velocity: tuple[float, float], torque: tuple[float, float]
    ) -> np.ndarray:
        """(3, 2) ∂q_m(k+1)/∂(tau_L, tau_R) of the predictor, for eq. 22.

        The identifier's is exact (``identifier.jacobian_torque``); the nominal model's is a
        central difference with a step of 1e-6 N·m (the map is smooth in the torque).
        """
        st = self._ident
        if st is not None:
            inputs = ident.make_inputs(torque, pose, velocity)
            return ident.jacobian_torque(st.params, st.context, inputs)
        h = 1e-6
        columns = []
        for i in range(2):
            step = np.eye(2)[i] * h
            plus = self.nominal_prediction(pose, velocity, tuple(np.add(torque, step)))
            minus = self.nominal_prediction(pose, velocity, tuple(np.subtract(torque, step)))
            d = np.subtract(plus, minus)
            d[2] = wrap_angle(float(d[2]))
            columns.append(d / (2.0 * h))
        return np.stack(columns, axis=1)

    def _accel(
        self,
        error: Pose,
        velocity: tuple[float, float],
        ref: tuple[float, float, float, float],
        gains: tuple[float, float, float],
    ) -> tuple[float, float]:
        """The chosen law's acceleration command for an error predicted at k+1."""
        v_r, w_r, a_r, alpha_r = ref
        dt = self._task.control_dt
        if self.law == "corrected":
            command = feedback.backstepping_command(error, v_r, w_r, gains)
            return feedback.step_ahead_acceleration(command, velocity, dt)
        a_v, a_w, _, _ = feedback.acceleration_command(
            error, velocity, (v_r, w_r), (a_r, alpha_r), gains, dt, "literal"
        )
        return a_v, a_w

    def _step_ahead(
        self,
        pose: Pose,
        velocity: tuple[float, float],
        target: Pose,
        ref: tuple[float, float, float, float],
        gains: tuple[float, float, float],
        torque: tuple[float, float],
    ) -> tuple[tuple[float, float], Pose, Pose]:
        """Iterate torque → q_m(k+1) → error (eq. 10) → command → torque.

        Returns:
            (torque [N·m], the last predicted pose, its error against ``target``).
        """
        robot = self._task.robot
        predicted = error = pose
        for _ in range(self.iterations):
            predicted = self._predict(pose, velocity, torque)
            error = feedback.robot_frame_error(predicted, target)
            torque = feedback.torque_command(self._accel(error, velocity, ref, gains), robot)
        return torque, predicted, error

    def _act(self, obs: np.ndarray) -> np.ndarray:
        task = self._task
        robot = task.robot
        dt = task.control_dt
        pose = measured_pose(obs, task.reference, self.k)
        if not all(math.isfinite(q) for q in pose):
            raise ValueError(f"the pose rebuilt from the observation is not finite: {pose}")
        velocity = (float(obs[6]), float(obs[7]))
        self._advance_identifier(pose)

        # The step-ahead target: the (re-planned) reference at the next sample.
        target, v_r, w_r, a_r, alpha_r = _reference_sample(self._reference, self.k + 1)
        ref = (v_r, w_r, a_r, alpha_r)
        k_star = np.array(feedback.pole_placement_gains(v_r, w_r, self.design))
        lo = self.design.gain_min
        hi = np.array(self.design.gain_max)
        gains_arr = np.clip(k_star + self.delta_k, lo, hi)
        gains = (float(gains_arr[0]), float(gains_arr[1]), float(gains_arr[2]))
        torque, predicted, error = self._step_ahead(
            pose, velocity, target, ref, gains, self._torque
        )

        st = self._ident
        if self.adapt_gains:
            pe = np.array(target) - np.array(predicted)
            pe[2] = wrap_angle(float(pe[2]))
            jac = self._torque_jacobian(pose, velocity, torque)
            e_dot = feedback.error_rate(error, velocity[0], velocity[1], v_r, w_r)
            law: feedback.GradientLaw = "step-ahead" if self.law == "corrected" else "literal"
            grad = feedback.gain_gradient(error, e_dot, v_r, pe, jac, robot, dt, law)
            # Δk(k) accumulates (eq. 22) but k*(k) + Δk(k) stays within the gain limits.
            self.delta_k = np.clip(self.delta_k - self.eta * grad, lo - k_star, hi - k_star)
            gains_arr = k_star + self.delta_k
            gains = (float(gains_arr[0]), float(gains_arr[1]), float(gains_arr[2]))
        # The second pass runs with eq. 22 off too, so that switching it off changes only Δk
        # (adapt_gains=False acts as eta=0).
        torque, _, _ = self._step_ahead(pose, velocity, target, ref, gains, torque)
        if st is not None:
            st.inputs = ident.make_inputs(torque, pose, velocity)
        self._torque = torque
        self.gains = gains
        return _to_action(torque, robot)
