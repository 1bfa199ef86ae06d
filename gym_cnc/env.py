"""The Gymnasium environment: a torque-driven differential-drive robot tracking a reference."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from gym_cnc import contact, dynamics, observation
from gym_cnc.actions import ActionMode, parse_action_mode
from gym_cnc.geometry import FloatArray, wrap_angle
from gym_cnc.randomization import EpisodeRandomization, parse_randomization
from gym_cnc.rewards import REWARD_INFO_KEYS, RewardWeights, reward_terms
from gym_cnc.scenario import Scenario, Task, build_scenario, load_scenario_file
from gym_cnc.validation import flag, integer, is_real, real_number

DEFAULT_SENSOR_ANGLES: tuple[float, ...] = (
    -math.pi / 2,
    -math.pi / 4,
    0.0,
    math.pi / 4,
    math.pi / 2,
)
DEFAULT_PREVIEW_STEPS: tuple[int, ...] = (1, 2, 4)
INFO_KEYS: tuple[str, ...] = (
    "pose",
    "reference_pose",
    "time",
    "torque",
    "velocity",
    "collided",
    "clearance",
    "tracking_error",
)  # every reset's and step's info; steps add reward_<term>
_UNSET: Any = object()  # "not given": the scenario file's value, else the default
# The largest observation bound (TrackingEnv.observation_bound) the parameters may imply: beyond
# it (a speed above that of light in m/s) they are a mistake, such as a mass of 1e-300 kg, and
# the float32 observations would overflow to inf not far beyond.
MAX_OBSERVATION_BOUND = 1e9


def observation_names(
    preview_steps: Sequence[int],
    n_rays: int,
    action_labels: tuple[str, str] = ("action_left", "action_right"),
) -> list[str]:
    """Names of the observation entries, in order (see :class:`TrackingEnv`).

    ``action_labels`` names entries 8 and 9, the previous action: ``ActionMode.labels``.
    """
    names = [
        "e_x",
        "e_y",
        "sin_e_theta",
        "cos_e_theta",
        "v_ref",
        "omega_ref",
        "v",
        "omega",
        *action_labels,
    ]
    for k in preview_steps:
        names += [f"preview{k}_x", f"preview{k}_y"]
    names += [f"range{i}" for i in range(n_rays)]
    return names


def observation_space(preview_steps: Sequence[int], n_rays: int, bound: float = 1e4) -> spaces.Box:
    """The Box of :func:`observation_names`.

    Ranges lie in [0, 1], sines, cosines and actions in [-1, 1]; every other entry in
    [-bound, bound], a loose finite bound that no reachable value exceeds (see
    :meth:`TrackingEnv.observation_bound`).
    """
    n = 10 + 2 * len(preview_steps) + n_rays
    low = np.full(n, -bound, dtype=np.float32)
    high = np.full(n, bound, dtype=np.float32)
    low[2:4], high[2:4] = -1.0, 1.0
    low[8:10], high[8:10] = -1.0, 1.0
    low[n - n_rays :], high[n - n_rays :] = 0.0, 1.0
    return spaces.Box(low, high, dtype=np.float32)


class TrackingEnv(gym.Env[np.ndarray, np.ndarray]):
    """Trajectory tracking with the paper's torque-driven differential-drive robot.

    ## Description

    The robot of Al-Araji et al. (eqs. 2–3; ``gym_cnc.dynamics``) must follow a time-indexed
    reference (``gym_cnc.trajectories``) past static convex obstacles. Each step holds the two
    wheel torques for one control period Ts (the paper's 0.5 s) while the plant is integrated
    exactly in v, omega, theta and by Gauss–Legendre quadrature in x, y. A disturbance
    0.01 sin 2t enters the velocities (default) or the torques.

    ## Action space

    ``Box(-1, 1, (2,), float32)``. Values outside [-1, 1] are clipped; NaN or infinite values
    raise ``ValueError``, and so does anything but two real numbers (a string, bytes, a set,
    complex or bool values, another shape). What the two entries mean is the ``action_mode``
    (``gym_cnc.actions``):

    | mode             | index 0                          | index 1                              |
    |------------------|----------------------------------|--------------------------------------|
    | torque (default) | tau_L = a_0 · torque_limit [N·m] | tau_R = a_1 · torque_limit [N·m]     |
    | velocity         | v_c = a_0 · max_speed [m/s]      | omega_c = a_1 · max_turn_rate [rad/s] |

    In velocity mode an inverse-dynamics servo on the nominal robot picks the torques that
    reach (v_c, omega_c) at the end of the period, saturated at the torque limit with priority
    to turning (defaults 0.4 m/s and 1.5 rad/s). The torque mode is the paper's input. A larger
    right torque turns the robot counter-clockwise (see ``gym_cnc.dynamics``).

    ## Observation space

    ``Box(float32)`` of 10 + 2·len(preview_steps) + len(sensor_angles) entries, 21 by default.
    "Robot frame" means rotated by -theta: x forward, y to the left (eq. 10).

    | index   | name            | meaning                                              | unit  |
    |---------|-----------------|------------------------------------------------------|-------|
    | 0       | e_x             | reference minus position, robot frame, forward       | m     |
    | 1       | e_y             | reference minus position, robot frame, left          | m     |
    | 2       | sin_e_theta     | sin(theta_r - theta)                                 | -     |
    | 3       | cos_e_theta     | cos(theta_r - theta)                                 | -     |
    | 4       | v_ref           | v_r of the current sample (eq. 7)                    | m/s   |
    | 5       | omega_ref       | omega_r of the current sample (eq. 8)                | rad/s |
    | 6       | v               | linear velocity                                      | m/s   |
    | 7       | omega           | angular velocity                                     | rad/s |
    | 8, 9    | action_left/right | the previous (clipped) action, 0 after reset;    | -     |
    |         |                 | ``command_v``/``command_omega`` in velocity mode     |       |
    | 10, 11  | preview1_x/y    | reference k+1 steps ahead minus position, robot frame | m    |
    | 12, 13  | preview2_x/y    | the same 2 steps ahead                               | m     |
    | 14, 15  | preview4_x/y    | the same 4 steps ahead                               | m     |
    | 16–20   | range0–4        | range reading / sensor_range at -90°, -45°, 0°, 45°, 90° | - |

    Preview samples beyond the end of the reference repeat its last sample. Range readings are
    1 where no obstacle lies within ``sensor_range``.

    ## Reward

    The sum of the named terms of ``gym_cnc.rewards`` (position, heading, effort, smoothness,
    collision, proximity), each reported in ``info`` as ``reward_<name>``::

        r = exp(-d / 0.2) + 0.25 exp(-|e_theta| / 0.5) - 0.05 |u|²/2 - 0.05 |Δu|²/8 - 10 [collided]
            - w_q min(1, max(0, 1 - c / s_q))²

    with u = (tau_L, tau_R) / torque_limit the applied torque (in torque mode the clipped action),
    so the reward is the same function of the physics in every action mode, and c the clearance
    [m]. The proximity term (in [-w_q, 0]) is off by default (w_q = 0);
    ``reward_weights`` sets w_q and s_q (default 0.1 m).

    ## Starting state

    The scenario's initial pose (the paper's: (0.75, -0.25, π/2) for the lemniscate,
    (0, -0.1, 0) for the square) at rest, t = 0, reference sample 0. Nothing is random unless
    the subclass draws the task (``RandomTrackingEnv``) or ``randomize`` is given.

    With ``randomize`` (a :class:`gym_cnc.randomization.EpisodeRandomization` or a mapping of
    its fields) each reset draws, from the seeded ``np_random`` and after the subclass's draw,
    the disturbance's phase phi ~ U[0, 2π) and/or an amplitude scale ~ U[lo, hi] and/or a
    uniform offset of the initial pose within ±(dx, dy, dθ); ``gym_cnc.randomization`` gives
    the order of the draws. ``env.reset(seed=E)`` therefore reproduces episode E exactly, alone
    or after other episodes. The draws never compound: each starts from
    ``env.unwrapped.base_scenario``, the scenario built from the arguments, while
    ``env.unwrapped.scenario`` is the episode's drawn scenario: the initial pose and the
    disturbance actually used.

    ## Episode end

    * ``terminated``: the footprint touches an obstacle (when ``terminate_on_collision``), or
      the robot leaves the arena (the reference's bounding box grown by ``arena_margin``).
    * ``truncated``: the last reference sample is reached (K - 1 steps: 100 for the paper's
      lemniscate, 64 for its square). Stepping on from there raises ``RuntimeError``: call
      ``reset()``. So does stepping an env built directly (not by ``gym.make``, whose
      ``OrderEnforcing`` raises ``ResetNeeded``) before its first ``reset()``.

    ## Info (on reset and on every step)

    | key              | meaning                                               | unit       |
    |------------------|-------------------------------------------------------|------------|
    | pose             | true (x, y, theta), theta wrapped to [-π, π)          | m, m, rad  |
    | reference_pose   | (x_r, y_r, theta_r) at the same instant               | m, m, rad  |
    | time             | t                                                     | s          |
    | torque           | applied (tau_L, tau_R), before any disturbance        | N·m        |
    | velocity         | (v, omega)                                            | m/s, rad/s |
    | collided         | the footprint touched an obstacle during the period   | bool       |
    |                  | that ended here, not only at the sample (contact.py)  |            |
    | clearance        | footprint-to-nearest-obstacle gap, inf without any    | m          |
    | tracking_error   | distance to the reference point                       | m          |
    | reward_<term>    | each reward term (on steps)                           | -          |

    ## Privileged knowledge

    ``env.unwrapped.task`` (a :class:`gym_cnc.scenario.Task`): the episode's reference, the
    obstacles with their vertices, the initial pose (drawn, with ``randomize``: the robot's
    start is measured) and the *nominal* robot parameters; not the disturbance. A scripted
    controller may read it at each episode start; a learning agent sees only the observation.

    ## Arguments

    * ``trajectory``: a shape name, ``{"type": ..., **arguments}`` or a ``Reference``.
    * ``obstacles``: a list of (N, 2) convex vertex arrays [m] (or rectangle mappings).
    * ``initial_pose``: (x, y, theta); default the reference's first pose.
    * ``disturbance``: ``"velocity"`` (default), ``"torque"``, ``"none"``/None, a mapping or a
      ``Disturbance``.
    * ``robot``: true ``RobotParams`` (or a mapping); ``nominal_robot``: what the task reports.
    * ``control_dt``: Ts [s], default 0.5.
    * ``scenario``: a YAML file holding any of the above (keywords given too override it).
    * ``randomize``: what to draw per episode (see Starting state); default None, nothing. A
      start offset that could put the footprint inside an obstacle raises ``ValueError``.
    * ``action_mode``: ``"torque"`` (default), ``"velocity"``, a mapping of
      :class:`gym_cnc.actions.ActionMode`'s fields (``{"name": "velocity", "max_speed": 0.3}``)
      or an ``ActionMode``; also a scenario file key.
    * ``terminate_on_collision`` (True), ``arena_margin`` (1.0 m), ``reward_weights``,
      ``sensor_angles``, ``sensor_range`` (1.0 m), ``preview_steps``, ``quadrature_panels`` (1),
      ``render_mode`` (``"rgb_array"`` or ``"human"``).

    Every argument is checked: a number must be a finite real number (not a bool, not a string,
    not even one that spells a number), a flag a bool, a count an integer, and a value of the
    wrong kind raises ``ValueError`` or ``TypeError`` naming it. So are parameters that imply an
    observation bound above ``MAX_OBSERVATION_BOUND`` (1e9), an episode of more than
    ``gym_cnc.trajectories.MAX_EPISODE_STEPS`` steps, more obstacles than
    ``gym_cnc.obstacles.MAX_OBSTACLES`` or a scenario file above
    ``gym_cnc.scenario.MAX_SCENARIO_FILE_BYTES``.

    ## Version history

    * v0: initial version; ``randomize`` and ``action_mode`` added later, off and ``"torque"``
      by default (episodes unchanged).

    ## Example

    >>> import gymnasium as gym, gym_cnc
    >>> env = gym.make("gym_cnc/LemniscateObstacle-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, info["time"]
    ((21,), 0.0)
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    >>> info["time"]
    0.5
    """

    # Ts = 0.5 s: 2 frames per second plays an episode in real time.
    # gymnasium.Env declares metadata an instance attribute, so no ClassVar here.
    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "human"], "render_fps": 2}  # noqa: RUF012

    def __init__(
        self,
        trajectory: Any = None,
        obstacles: Any = None,
        initial_pose: Sequence[float] | None = None,
        disturbance: Any = _UNSET,
        robot: Any = None,
        nominal_robot: Any = None,
        control_dt: float | None = None,
        scenario: str | os.PathLike[str] | None = None,
        terminate_on_collision: bool = True,
        arena_margin: float = 1.0,
        reward_weights: RewardWeights | Mapping[str, float] | None = None,
        sensor_angles: Sequence[float] = DEFAULT_SENSOR_ANGLES,
        sensor_range: float = 1.0,
        preview_steps: Sequence[int] = DEFAULT_PREVIEW_STEPS,
        quadrature_panels: int = 1,
        render_mode: str | None = None,
        randomize: EpisodeRandomization | Mapping[str, Any] | None = None,
        action_mode: ActionMode | Mapping[str, Any] | str | None = _UNSET,
    ) -> None:
        self.randomization: EpisodeRandomization = parse_randomization(randomize)
        options: dict[str, Any] = load_scenario_file(scenario) if scenario is not None else {}
        if action_mode is _UNSET:
            action_mode = options.get("action_mode")
        options.pop("action_mode", None)
        self.action_mode: ActionMode = parse_action_mode(action_mode)
        given = {
            "trajectory": trajectory,
            "obstacles": obstacles,
            "initial_pose": initial_pose,
            "robot": robot,
            "nominal_robot": nominal_robot,
            "control_dt": control_dt,
        }
        options.update({k: v for k, v in given.items() if v is not None})
        if disturbance is not _UNSET:
            options["disturbance"] = disturbance
        options.setdefault("disturbance", "velocity")
        options.setdefault("trajectory", "lemniscate")
        self.scenario_options = options
        self.base_scenario: Scenario = build_scenario(**options)
        self.randomization.check_start(self.base_scenario)
        self.scenario: Scenario = self.base_scenario

        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        self.arena_margin = real_number("arena_margin", arena_margin, "> 0", " [m]")
        self.sensor_range = real_number("sensor_range", sensor_range, "> 0", " [m]")
        # The readings are divided by the range: inf gave NaN, 5e-324 an infinite scale.
        if not math.isfinite(1.0 / self.sensor_range):
            raise ValueError(f"sensor_range must be >= 1e-300 [m], got {sensor_range!r}")
        self.sensor_angles = _finite_sequence("sensor_angles", sensor_angles, " [rad]")
        self.preview_steps = tuple(
            integer(f"preview_steps[{i}]", k, 1)
            for i, k in enumerate(_sequence("preview_steps", preview_steps))
        )
        self.quadrature_panels = integer(
            "quadrature_panels", quadrature_panels, 1, dynamics.MAX_QUADRATURE_PANELS
        )
        self.terminate_on_collision = flag("terminate_on_collision", terminate_on_collision)
        self.reward_weights = _reward_weights(reward_weights)
        self.render_mode = render_mode

        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._renderer: Any = None
        self._set_scenario(self.scenario)
        self.observation_space = observation_space(
            self.preview_steps, len(self.sensor_angles), self.observation_bound()
        )
        self._check_servo()
        self._reset_state()
        self._needs_reset = True  # until the first reset(): step() refuses to run

    # -- the episode's task ----------------------------------------------------------------

    def sample_scenario(self, rng: np.random.Generator) -> Scenario:
        """The next episode's scenario before ``randomize``: ``base_scenario`` here.

        Subclasses draw it from ``rng``, building on ``base_scenario`` (never on the last
        episode's ``scenario``).
        """
        return self.base_scenario

    def draw_scenario(self, rng: np.random.Generator) -> Scenario:
        """The next episode's scenario: :meth:`sample_scenario`, then ``randomize`` applied.

        The one path by which the single env (at ``reset``, with ``np_random``) and the vector
        env (per row, with the row's generator) get their scenarios.
        """
        scenario = self.sample_scenario(rng)
        if self.randomization.active:
            scenario = self.randomization.apply(scenario, rng)
        return scenario

    def observation_bound(
        self, duration: float | None = None, extent: float | None = None
    ) -> float:
        """A finite bound on the unnormalised observation entries.

        The largest of: the arena's diagonal plus the distance the robot can cover in one
        period at its top speed plus a velocity disturbance (positions); the speed and turn
        rate reachable from rest at full torque, plus a torque disturbance, over the episode
        (velocities); ten times the reference's peak v_r and omega_r. The disturbance counts
        at the largest amplitude ``randomize`` can draw.

        Args:
            duration: episode length to assume [s]; default this scenario's.
            extent: arena diagonal to assume [m]; default this scenario's, plus twice the
                reach of ``randomize``'s start offset.

        Raises:
            ValueError: the bound exceeds :data:`MAX_OBSERVATION_BOUND`, or the disturbance's
                sine argument overflows within the episode; the message names the parameters
                behind it.
        """
        ref = self.scenario.reference
        robot = self.scenario.robot
        if duration is None:
            duration = ref.duration
        if extent is None:
            x0, x1, y0, y1 = self.task.arena
            # A drawn start can grow the arena (it holds the start) by up to the offset's reach.
            extent = math.hypot(x1 - x0, y1 - y0) + 2.0 * self.randomization.start_reach
        disturbance = self.scenario.disturbance
        if not math.isfinite(disturbance.frequency * (duration + self.scenario.control_dt)):
            raise ValueError(
                f"disturbance.frequency {disturbance.frequency} rad/s times the episode's "
                f"{duration} s overflows; use a smaller frequency"
            )
        a1, a2 = (
            abs(a) * self.randomization.disturbance_scale[1] if disturbance.active else 0.0
            for a in disturbance.amplitude
        )
        # With the torque held at the limit on both wheels; a torque disturbance adds to it.
        torque = 2.0 * robot.torque_limit + (a1 + a2 if disturbance.mode == "torque" else 0.0)
        top_speed = torque * robot.linear_gain * duration
        top_turn = torque * robot.angular_gain * duration
        # A velocity disturbance moves the pose by up to a1 [m/s] more (not the velocities).
        travel = top_speed + (a1 if disturbance.mode == "velocity" else 0.0)
        reference_peak = 10.0 * float(max(np.abs(ref.v).max(), np.abs(ref.omega).max(), 1.0))
        terms = {
            "positions: the arena's diagonal plus one control period at top speed [m] "
            "(trajectory, obstacles, initial_pose, arena_margin, randomize, control_dt, robot, "
            "disturbance)": extent + travel * self.scenario.control_dt,
            "the speed reachable at full torque over the episode [m/s] (robot.torque_limit, "
            "robot.mass, robot.wheel_radius, disturbance, trajectory duration)": top_speed,
            "the turn rate reachable at full torque over the episode [rad/s] "
            "(robot.torque_limit, robot.inertia, robot.wheel_base, robot.wheel_radius, "
            "disturbance, trajectory duration)": top_turn,
            "ten times the reference's peak v_r, omega_r (trajectory, control_dt)": reference_peak,
        }
        what, bound = max(terms.items(), key=lambda item: item[1])
        if not bound <= MAX_OBSERVATION_BOUND:  # also NaN
            raise ValueError(
                f"these parameters let observation entries reach {bound:.3g}, above "
                f"MAX_OBSERVATION_BOUND = {MAX_OBSERVATION_BOUND:.0e}: {what}"
            )
        return float(np.ceil(bound))

    def _check_servo(self) -> None:
        """Refuse a velocity-mode servo whose gains divide by zero (``gym_cnc.actions``)."""
        if self.action_mode.name != "velocity":
            return
        nominal = self.scenario.nominal_robot
        for gain in (nominal.linear_gain, nominal.angular_gain):
            if not math.isfinite(1.0 / (self.scenario.control_dt * gain)):
                raise ValueError(
                    f"action_mode 'velocity': control_dt {self.scenario.control_dt} s times the "
                    f"nominal_robot's gains (1 / (M r), L / (2 I r)) underflows; the servo "
                    "cannot be designed for these parameters"
                )

    def _set_scenario(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.task: Task = scenario.task(self.arena_margin)
        ref = scenario.reference
        self._ref = ref
        self._ref_rows = ref.as_array().tolist()  # plain floats for the hot path
        self._ref_headings = wrap_angle(ref.theta).tolist()  # theta_r wrapped, for the info
        self._last = ref.num_samples - 1
        self._robot = scenario.robot
        self._nominal = scenario.nominal_robot
        self._quadrature = dynamics.Quadrature.make(scenario.control_dt, self.quadrature_panels)

    def _reset_state(self) -> None:
        x, y, theta = self.scenario.initial_pose
        self._state = (x, y, theta, 0.0, 0.0)
        self._k = 0
        self._action = (0.0, 0.0)
        self._torque = (0.0, 0.0)
        self._effort = (0.0, 0.0)  # the torque / torque_limit, for the reward
        self.path: list[tuple[float, float]] = [(x, y)]

    # -- Gymnasium API ---------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        scenario = self.draw_scenario(self.np_random)
        if scenario is not self.scenario:
            self._set_scenario(scenario)
        self._reset_state()
        self._needs_reset = False
        clearance = self._clearance()
        info = self._info(clearance, clearance <= 0.0)
        if self.render_mode == "human":
            self.render()
        return self._observation(), info

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("step() before the first reset(): call reset() before step()")
        if self._k >= self._last:
            raise RuntimeError(
                f"the episode has ended: step {self._k} reached the reference's last sample "
                "(truncated); call reset() before step()"
            )
        self._action = self._clip_action(action)
        previous = self._effort
        self._torque, self._effort = self.action_mode.torques(
            self._action,
            (self._state[3], self._state[4]),
            self._robot,
            self._nominal,
            self.scenario.control_dt,
        )
        t0 = self._k * self.scenario.control_dt
        start = self._state
        self._state = dynamics.step(
            start,
            self._torque,
            t0,
            self._robot,
            self.scenario.disturbance,
            self._quadrature,
        )
        self._k += 1
        x, y, theta = self._state[0], self._state[1], self._state[2]
        self.path.append((x, y))

        clearance = self._clearance()
        collided = self._touched(start, t0, clearance)
        xr, yr, thr = self._ref_rows[self._k][:3]
        distance = math.hypot(xr - x, yr - y)
        terms = reward_terms(
            distance,
            wrap_angle(thr - theta),
            self._effort,
            previous,
            collided,
            clearance,
            self.reward_weights,
        )
        terminated, truncated = observation.episode_end(
            (x, y), self.task.arena, collided, self.terminate_on_collision, self._k, self._last
        )

        info = self._info(clearance, collided, distance)
        info.update(zip(REWARD_INFO_KEYS, terms, strict=True))
        if self.render_mode == "human":
            self.render()
        return self._observation(), float(sum(terms)), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """Draw the robot, reference, driven path and obstacles (``gym_cnc.rendering``)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode=...")
            return None
        if self._renderer is None:
            from gym_cnc.rendering import Renderer

            self._renderer = Renderer(self.render_mode)
        return self._renderer.draw(self)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state

    # -- pieces of the pipeline ------------------------------------------------------------

    def _clip_action(self, action: Any) -> tuple[float, float]:
        # One asarray and a dtype kind: unpacking with float() read "01" as (0, 1), bytes as
        # their codes, a set in its order and a complex number as its real part.
        a = np.asarray(action)
        if a.shape != (2,) or a.dtype.kind not in "fiu":
            labels = ", ".join(self.action_mode.labels)
            raise ValueError(
                f"action must be two numbers ({labels}, each in [-1, 1]): real numbers of shape "
                f"(2,), got {action!r}"
            )
        a_left, a_right = a.tolist()
        a_left, a_right = float(a_left), float(a_right)
        if not (math.isfinite(a_left) and math.isfinite(a_right)):
            raise ValueError(f"action must be finite, got {action!r}")
        return min(max(a_left, -1.0), 1.0), min(max(a_right, -1.0), 1.0)

    def _touched(
        self, start: tuple[float, float, float, float, float], t0: float, clearance: float
    ) -> bool:
        """Whether the footprint touched an obstacle during the period that just ended
        (``gym_cnc.contact``), not only at its end sample."""
        obstacles, radius = self.task.obstacles, self._robot.footprint_radius

        def gap(x: float, y: float) -> float:
            return obstacles.clearance(x, y, radius)

        return contact.touched_one(
            start,
            self._torque,
            t0,
            self._robot,
            self.scenario.disturbance,
            self._quadrature,
            clearance,
            gap,
        )

    def _clearance(self) -> float:
        if not len(self.task.obstacles):
            return math.inf
        return self.task.obstacles.clearance(
            self._state[0], self._state[1], self._robot.footprint_radius
        )

    def _observation(self) -> np.ndarray:
        x, y, theta = self._state[:3]
        rows, k, last = self._ref_rows, self._k, self._last
        previews = [rows[min(k + j, last)] for j in self.preview_steps]
        if len(self.task.obstacles):
            scale = 1.0 / self.sensor_range
            ranges = [
                r * scale
                for r in self.task.obstacles.ranges(
                    x, y, theta, self.sensor_angles, self.sensor_range
                )
            ]
        else:
            ranges = [1.0] * len(self.sensor_angles)
        entries = observation.observation(self._state, rows[k], previews, self._action, ranges)
        return np.array(entries, dtype=np.float32)

    def _info(
        self, clearance: float, collided: bool, distance: float | None = None
    ) -> dict[str, Any]:
        x, y = self._state[:2]
        xr, yr = self._ref_rows[self._k][:2]
        if distance is None:
            distance = math.hypot(xr - x, yr - y)
        return observation.info(
            self._state,
            (xr, yr),
            self._ref_headings[self._k],
            self._k * self.scenario.control_dt,
            np.array(self._torque),
            bool(collided),
            clearance,
            distance,
            np.array,
        )

    # -- for controllers and plots ---------------------------------------------------------

    @property
    def state(self) -> FloatArray:
        """The true state (x, y, theta, v, omega) [m, m, rad, m/s, rad/s], theta unwrapped."""
        return np.array(self._state)

    @property
    def step_index(self) -> int:
        """k, the index of the current reference sample."""
        return self._k


def _sequence(name: str, value: Any) -> list[Any]:
    """The items of a list, tuple or 1-D array (a string or a mapping is refused)."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        return value.tolist()
    if not isinstance(value, (list, tuple)):
        raise TypeError(f"{name} must be a list of numbers, got {value!r}")
    return list(value)


def _finite_sequence(name: str, value: Any, unit: str) -> tuple[float, ...]:
    """Finite real numbers: a NaN sensor angle read 0.0 everywhere, an infinite one failed."""
    items = _sequence(name, value)
    return tuple(real_number(f"{name}[{i}]", v, unit=unit) for i, v in enumerate(items))


def _reward_weights(value: RewardWeights | Mapping[str, Any] | None) -> RewardWeights:
    """The weights from themselves, a mapping of their fields or None (the defaults)."""
    if value is None:
        return RewardWeights()
    if isinstance(value, Mapping):
        bad = [key for key, item in value.items() if not is_real(item)]
        if bad:  # RewardWeights checks the ranges, but a bool is an int to it
            raise ValueError(f"reward_weights.{bad[0]} must be a number, got {value[bad[0]]!r}")
        value = RewardWeights(**value)
    if not isinstance(value, RewardWeights):
        raise TypeError(
            f"reward_weights must be a RewardWeights, a mapping of its fields or None, "
            f"got {value!r}"
        )
    # Each term is at most its weight in size (rewards.py), so a finite sum keeps r finite.
    total = sum(
        abs(getattr(value, f)) for f in ("position", "heading", "effort", "smoothness", "proximity")
    )
    if not math.isfinite(total + value.collision):
        raise ValueError(f"reward_weights must sum to a finite number, got {value!r}")
    return value
