"""The paper's cognitive neural controller composed as SB3-style policies (eqs. 4–38).

:class:`CognitivePolicy` chains, at every control step k:

1. the measured pose q(k), rebuilt from the observation and the environment's reference sample
   k (``gym_cnc.env.TrackingEnv`` observation entries 0–3, 6–7);
2. the posture identifier (eqs. 4–6): its modelled pose q_m(k), the one-step prediction from
   q(k-1) and the torques applied over the last period, after one on-line adaptation step on
   the measured q(k) (``identifier.adapt``);
3. the errors of eq. 10 between the (re-planned) reference and q_m(k);
4. the gains k* by pole placement (eqs. 19–21) from v_r, omega_r, plus Δk by gradient descent
   (eq. 22, ``feedback.gain_gradient`` through ``identifier.jacobian_torque``), every gain kept
   positive (eq. 18); eqs. 23–25 read k(k) = k*(k) + Δk(k);
5. the back-stepping velocity command (eq. 12) and the acceleration command of the chosen law
   (eq. 13 as printed, ``"literal"``, or with the feed-forward and velocity-error terms of
   NOTES.md §4, ``"corrected"``);
6. the wheel torques by the inverse dynamics of the *nominal* robot, normalised by its torque
   limit.

Privileged knowledge (CONVENTIONS.md, Controllers): at each episode start the policy reads
``env.unwrapped.task`` — the reference, the obstacle vertices and the nominal robot — and
re-plans the reference around the obstacles by PSO (eqs. 30–38, ``planner.replan``). A learning
agent gets none of this.

:class:`BacksteppingPolicy` is the classical reference point: eq. 12 with fixed gains on the
true pose rebuilt from the observation, the corrected acceleration law, no identifier and no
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
from baselines.cognitive.feedback import GainDesign, Law
from baselines.cognitive.planner import PlannerParams, replan
from gym_cnc.dynamics import RobotParams
from gym_cnc.scenario import Task
from gym_cnc.trajectories import Reference

Pose = tuple[float, float, float]


def default_design(dt: float) -> GainDesign:
    """The tuned pole placement: xi = 0.7, omega_n = 0.8 rad/s, k_y <= 15.

    Measured on the four paper scenarios (seed 0): omega_n = 1.0 or more destabilises the
    square at its corners, and k_y* of eq. 21 (∝ 1 / v_r²) saturates any looser cap at
    v_r = 0.125 m/s; a cap of 12 or less makes the detour of the square's obstacle too slow.
    """
    return GainDesign(damping=0.7, natural_frequency=0.8, dt=dt, gain_max=(4.0, 15.0, 4.0))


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
        lookahead: the error is taken to reference sample k + lookahead (0 or 1).
    """

    def __init__(
        self,
        env: gym.Env[Any, Any],
        gains: tuple[float, float, float] = (1.0, 8.0, 3.0),
        lookahead: int = 0,
    ) -> None:
        super().__init__(env)
        if len(gains) != 3 or not all(g > 0 for g in gains):
            raise ValueError(f"gains must be three numbers > 0, got {gains!r}")
        self.gains: tuple[float, float, float] = (float(gains[0]), float(gains[1]), float(gains[2]))
        self.lookahead = int(lookahead)

    def _act(self, obs: np.ndarray) -> np.ndarray:
        assert self.task is not None and self.reference is not None
        pose = measured_pose(obs, self.task.reference, self.k)
        ref_pose, v_r, w_r, a_r, alpha_r = _reference_sample(
            self.reference, self.k + self.lookahead
        )
        error = feedback.robot_frame_error(pose, ref_pose)
        a_v, a_w, _, _ = feedback.acceleration_command(
            error,
            (float(obs[6]), float(obs[7])),
            (v_r, w_r),
            (a_r, alpha_r),
            self.gains,
            self.task.control_dt,
            "corrected",
        )
        return _to_action(feedback.torque_command((a_v, a_w), self.task.robot), self.task.robot)


@dataclasses.dataclass
class _IdentifierState:
    params: ident.ElmanParams
    context: np.ndarray
    inputs: np.ndarray | None = None  # G(k-1), applied over the last period
    modelled: Pose | None = None  # q_m(k) predicted at k-1


class CognitivePolicy(_TaskPolicy):
    """The cognitive neural controller (see the module docstring for the chain of equations).

    Args:
        env: the environment; ``env.unwrapped.task`` is read at each episode start (privileged).
        law: ``"corrected"`` (default) or ``"literal"`` (eq. 13 as printed).
        use_identifier: use the identifier's modelled pose q_m for the errors (eq. 10);
            otherwise the measured pose.
        adapt_gains: add the gradient-descent Δk of eq. 22 (needs the identifier).
        replan: re-plan the reference around obstacles by PSO (eqs. 30–38).
        seed: seeds the PSO generator (one fresh ``numpy.random.Generator`` per episode).
        design: pole-placement settings (eqs. 19–21); default :func:`default_design`.
        lookahead: the error is taken to reference sample k + lookahead; 0 (the sample the
            observation refers to) tracks far better than 1 with these gains (measured).
        eta: gradient step of eq. 22.
        identifier_lr: on-line adaptation step of the identifier (normalised LMS fraction);
            0 disables adaptation.
        identifier_path: weights file; the shipped one if None.
        planner: re-planner settings.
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
        lookahead: int = 0,
        eta: float = 0.5,
        identifier_lr: float = 0.05,
        identifier_path: str | None = None,
        planner: PlannerParams | None = None,
    ) -> None:
        super().__init__(env)
        if law not in ("corrected", "literal"):
            raise ValueError(f"law must be 'corrected' or 'literal', got {law!r}")
        self.law: Law = law
        self.use_identifier = bool(use_identifier)
        self.adapt_gains = bool(adapt_gains) and self.use_identifier
        self.replan = bool(replan)
        self.seed = int(seed)
        self.lookahead = int(lookahead)
        self.eta = float(eta)
        self.identifier_lr = float(identifier_lr)
        self.planner = planner
        self._base_params = ident.load_identifier(identifier_path) if self.use_identifier else None
        self._design = design
        self.design = design or default_design(0.5)
        self.replan_result: Any = None
        self.delta_k = np.zeros(3)
        self.gains: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._ident: _IdentifierState | None = None

    def reset(self) -> None:
        """Read the task, re-plan around its obstacles and reset the identifier and Δk."""
        super().reset()
        assert self.task is not None
        if self._design is None:
            self.design = default_design(self.task.control_dt)
        self.replan_result = None
        polygons = [np.asarray(p) for p in self.task.obstacles.polygons]
        if self.replan and polygons:
            result = replan(
                self.task.reference, polygons, self.planner, np.random.default_rng(self.seed)
            )
            self.replan_result = result
            if result.ok:
                self.reference = result.reference
            else:
                warnings.warn(
                    f"re-planning failed ({result.reason}); following the original reference",
                    RuntimeWarning,
                    stacklevel=2,
                )
        self.delta_k = np.zeros(3)
        if self._base_params is not None:
            self._ident = _IdentifierState(
                self._base_params, ident.initial_context(self._base_params)
            )

    def _modelled_pose(self, pose: Pose) -> Pose:
        """q_m(k): the identifier's prediction made at k-1, after adapting to the measured q(k)."""
        st = self._ident
        if st is None or st.inputs is None or st.modelled is None:
            return pose
        modelled = st.modelled
        if self.identifier_lr > 0:
            st.params = ident.adapt(
                st.params, st.context, st.inputs, np.array(pose), self.identifier_lr
            )
        # Continue the context from the prediction made at k-1.
        _, st.context = ident.forward(st.params, st.context, st.inputs)
        return modelled

    def _torque(
        self,
        error: Pose,
        velocity: tuple[float, float],
        ref: tuple[float, float, float, float],
        gains: tuple[float, float, float],
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        assert self.task is not None
        v_r, w_r, a_r, alpha_r = ref
        a_v, a_w, _, _ = feedback.acceleration_command(
            error, velocity, (v_r, w_r), (a_r, alpha_r), gains, self.task.control_dt, self.law
        )
        return feedback.torque_command((a_v, a_w), self.task.robot), (a_v, a_w)

    def _act(self, obs: np.ndarray) -> np.ndarray:
        assert self.task is not None and self.reference is not None
        robot = self.task.robot
        dt = self.task.control_dt
        pose = measured_pose(obs, self.task.reference, self.k)
        velocity = (float(obs[6]), float(obs[7]))
        model_pose = self._modelled_pose(pose) if self.use_identifier else pose

        ref_pose, v_r, w_r, a_r, alpha_r = _reference_sample(
            self.reference, self.k + self.lookahead
        )
        ref = (v_r, w_r, a_r, alpha_r)
        error = feedback.robot_frame_error(model_pose, ref_pose)
        k_star = np.array(feedback.pole_placement_gains(v_r, w_r, self.design))
        lo = self.design.gain_min
        hi = np.array(self.design.gain_max)
        gains_arr = np.clip(k_star + self.delta_k, lo, hi)
        gains = (float(gains_arr[0]), float(gains_arr[1]), float(gains_arr[2]))
        torque, _ = self._torque(error, velocity, ref, gains)

        st = self._ident
        if st is not None:
            inputs = ident.make_inputs(torque, pose, velocity)
            if self.adapt_gains:
                predicted, _ = ident.forward(st.params, st.context, inputs)
                target, *_ = _reference_sample(self.reference, self.k + 1)
                pe = np.array(target) - predicted
                pe[2] = math.remainder(float(pe[2]), 2.0 * math.pi)
                jac = ident.jacobian_torque(st.params, st.context, inputs)
                e_dot = feedback.error_rate(error, velocity[0], velocity[1], v_r, w_r)
                grad = feedback.gain_gradient(error, e_dot, v_r, pe, jac, robot, dt)
                # Δk(k) accumulates (eq. 22) but k*(k) + Δk(k) stays within the gain limits.
                self.delta_k = np.clip(self.delta_k - self.eta * grad, lo - k_star, hi - k_star)
                gains_arr = k_star + self.delta_k
                gains = (float(gains_arr[0]), float(gains_arr[1]), float(gains_arr[2]))
                torque, _ = self._torque(error, velocity, ref, gains)
                inputs = ident.make_inputs(torque, pose, velocity)
            predicted, _ = ident.forward(st.params, st.context, inputs)
            st.inputs = inputs
            st.modelled = (float(predicted[0]), float(predicted[1]), float(predicted[2]))
        self.gains = gains
        return _to_action(torque, robot)
