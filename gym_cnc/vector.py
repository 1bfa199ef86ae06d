"""The batched numpy vector environment: N robots, one per row, the single env's physics.

:class:`TrackingVectorEnv` steps N copies of :class:`gym_cnc.env.TrackingEnv` at once and
:class:`RandomTrackingVectorEnv` N copies of :class:`gym_cnc.random_env.RandomTrackingEnv`.
Every row gives what a single env reset with the same seed gives (observation, reward,
termination, truncation and info), because both call the same functions:

* the plant, eqs. 2–3: :func:`gym_cnc.dynamics.step` with ``xp=numpy`` on (N,) arrays;
* the observation, the episode's end and the info: :mod:`gym_cnc.observation`, with
  ``xp=numpy`` on (N,) arrays;
* the reward: :func:`gym_cnc.rewards.reward_terms` with ``xp=numpy``;
* clearance and range sensing: :func:`gym_cnc.geometry.edges_signed_distance` and
  :func:`gym_cnc.geometry.edges_ray_distance` over all robots × polygons × edges at once, on
  the obstacles' :func:`gym_cnc.geometry.padded_edges` computed once per scenario;
* the scenarios: the public ``draw_scenario(rng)`` of one template single env (its
  ``sample_scenario`` and then its ``randomize``).

Registered as the ``vector_entry_point`` of every id, so
``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` builds one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import error, spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from gym_cnc import contact, dynamics, observation
from gym_cnc.dynamics import Disturbance, DisturbanceRows
from gym_cnc.env import INFO_KEYS, TrackingEnv
from gym_cnc.geometry import (
    FloatArray,
    PaddedEdges,
    edges_ray_distance,
    edges_signed_distance,
    padded_edges,
    wrap_angle,
)
from gym_cnc.random_env import RandomTrackingEnv
from gym_cnc.rewards import REWARD_INFO_KEYS, reward_terms
from gym_cnc.scenario import Scenario, Task

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]
State = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]
# SyncVectorEnv's "_<key>" mask names of the info keys, formatted once rather than every step.
_INFO_MASK_KEYS: tuple[str, ...] = tuple(f"_{key}" for key in INFO_KEYS)
_REWARD_MASK_KEYS: tuple[str, ...] = tuple(f"_{key}" for key in REWARD_INFO_KEYS)


class TrackingVectorEnv(VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """N torque-driven robots tracking their references, batched in numpy (one robot a row).

    ## Description

    Row i behaves exactly like a :class:`~gym_cnc.env.TrackingEnv` built with the same keyword
    arguments, wrapped in ``TimeLimit(max_episode_steps)`` when that is given, and reset with
    seed ``s + i``: same observation (float32, equal or within an ulp), reward, ``terminated``,
    ``truncated`` and info values (float64, equal to ~1e-12 relative; numpy's ``sin``/``cos``
    may differ from ``math``'s in the last bit). ``tests/test_vector.py`` checks this step for
    step against Gymnasium's ``SyncVectorEnv`` of single envs, auto-resets included.

    One template single env is built from the keyword arguments: it validates them and supplies
    the scenarios (``template.draw_scenario(rng)``) and every setting. The robot, the
    disturbance's mode and frequency and the control period Ts are shared by all rows (they come
    from the template's base scenario); each row has its own reference, obstacles, arena and
    initial pose, and with ``randomize`` its own disturbance amplitude and phase
    (:class:`gym_cnc.dynamics.DisturbanceRows`).

    ## Spaces

    | attribute                 | value                                             |
    |---------------------------|---------------------------------------------------|
    | single_action_space       | ``Box(-1, 1, (2,), float32)``: as the single env's |
    | action_space              | ``Box(-1, 1, (N, 2), float32)``                   |
    | single_observation_space  | the single env's ``Box(float32)``, (D,), D = 21 by default |
    | observation_space         | ``Box(float32)`` of shape (N, D)                  |

    Actions are an (N, 2) array-like; each row means what the template's ``action_mode`` says
    (``gym_cnc.actions``: tau = a · torque_limit [N·m] in the default torque mode, a commanded
    (v, omega) reached by the servo in velocity mode, shared by all rows).
    Values outside [-1, 1] are clipped; NaN or infinite values (in any row, also one about to
    be reset) raise ``ValueError``, as do any other shape than (N, 2) and anything but real
    numbers (strings, bools, complex numbers).

    ## Step, termination and auto-reset

    ``step`` returns ``(obs (N, D) float32, reward (N,) float64, terminated (N,) bool,
    truncated (N,) bool, info)``. ``terminated``: the footprint touches an obstacle (when
    ``terminate_on_collision``) or the robot leaves its row's arena. ``truncated``: the row's last
    reference sample is reached and it did not terminate, or ``max_episode_steps`` steps have
    been taken (the time limit is checked as Gymnasium's ``TimeLimit`` does, regardless of
    ``terminated``).

    Auto-reset follows ``autoreset_mode``, as Gymnasium's ``SyncVectorEnv`` does:

    * ``AutoresetMode.NEXT_STEP`` (default, as ``CartPoleVectorEnv``): a row that ended at
      step t is reset at step t + 1 instead of being stepped. Its action is ignored; it
      returns the reset observation, reward 0 and ``terminated = truncated = False``.
    * ``AutoresetMode.SAME_STEP``: a row that ends is reset within the step. The step returns
      its reward, ``terminated`` and ``truncated``, but its reset observation and reset info
      values; its step observation is in ``info["final_obs"]`` (an object array, None for
      the other rows) and its step info in ``info["final_info"]`` (a dict of arrays with
      masks, zero for the other rows). Its ``reward_<term>`` entries are 0 and masked out.
      What SB3 wants (``baselines.rl.vec_env.NumpyVecEnv``).

    A fixed-scenario env resets a row by copying its initial state; ``RandomTrackingVectorEnv``
    and any env with ``randomize`` draw the row's next scenario from the row's own generator,
    which is the only per-row Python work of a step.

    ## Info

    A dict of arrays, one entry per row, with the single env's keys and, as Gymnasium's
    ``SyncVectorEnv`` does, a boolean mask ``_<key>`` telling which rows have the key:

    | key             | shape   | meaning                                          | unit       |
    |-----------------|---------|--------------------------------------------------|------------|
    | pose            | (N, 3)  | true (x, y, theta), theta wrapped to [-π, π)     | m, m, rad  |
    | reference_pose  | (N, 3)  | (x_r, y_r, theta_r) at the same instant          | m, m, rad  |
    | time            | (N,)    | t = k Ts                                         | s          |
    | torque          | (N, 2)  | applied (tau_L, tau_R), before any disturbance   | N·m        |
    | velocity        | (N, 2)  | (v, omega)                                       | m/s, rad/s |
    | collided        | (N,)    | the footprint touched an obstacle during the     | bool       |
    |                 |         | period that ended here (``gym_cnc.contact``)     |            |
    | clearance       | (N,)    | footprint-to-nearest-obstacle gap (inf if none)  | m          |
    | tracking_error  | (N,)    | distance to the reference point                  | m          |
    | reward_<term>   | (N,)    | each reward term; 0 and masked out in reset rows | -          |

    ``reward_<term>`` is absent from ``reset``'s info and from a step where every row resets.

    ## Seeding

    ``reset(seed=s)`` gives row i the generator ``gymnasium.utils.seeding.np_random(s + i)``,
    the one a single env reset with seed s + i gets; ``reset(seed=[s_0, ..., s_{N-1}])`` gives
    row i ``s_i`` (None: keep the row's generator). Each row keeps drawing from its own
    generator at later auto-resets, so the scenarios of ``RandomTrackingVectorEnv`` and the
    draws of ``randomize`` follow those of the single envs. ``options={"reset_mask": mask}``
    ((N,) bool) resets only those rows.

    ## Performance

    ``benchmarks/bench_env.py`` measures it. A step is a fixed number of numpy calls on (N,)
    and (V, P, N) arrays, so small N pays their overhead (use the single env for one robot);
    up to :attr:`scalar_plant_rows` rows the plant is integrated row by row on floats (the same
    ``dynamics.step``, as the single env calls it), which costs less there. Work that cannot
    change is skipped: robots whose nearest obstacle lies beyond ``sensor_range`` are not
    ray-cast (they read 1 exactly); the disturbance's terms are computed once when every row
    is at the same instant with the same disturbance; rows that share their reference and
    obstacles (no ``sample_scenario`` override) share one table of each; a fixed-scenario
    row's reset observation and info are evaluated once. None of this changes a result.

    ## Arguments

    * ``num_envs``: N, the number of robots (>= 1).
    * ``render_mode``: must be None (render a single env instead).
    * ``max_episode_steps``: optional time limit per episode [steps] (``gym.make_vec`` passes
      the id's).
    * ``autoreset_mode``: ``AutoresetMode.NEXT_STEP`` (default) or ``SAME_STEP`` (or their
      values ``"NextStep"``, ``"SameStep"``); see above.
    * every other keyword: those of :class:`~gym_cnc.env.TrackingEnv`
      (:class:`~gym_cnc.random_env.RandomTrackingEnv` for ``RandomTrackingVectorEnv``).

    ## Version history

    * v0: initial version.

    ## Example

    >>> import gymnasium as gym, gym_cnc
    >>> envs = gym.make_vec("gym_cnc/LemniscateObstacle-v0", num_envs=3,
    ...                     vectorization_mode="vector_entry_point")
    >>> obs, info = envs.reset(seed=0)
    >>> obs.shape, info["pose"].shape
    ((3, 21), (3, 3))
    >>> obs, reward, terminated, truncated, info = envs.step(np.zeros((3, 2), np.float32))
    >>> reward.shape, info["time"].tolist()
    ((3,), [0.5, 0.5, 0.5])
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 - Gymnasium's convention
        "render_modes": [],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }
    env_class: type[TrackingEnv] = TrackingEnv
    # Up to this many rows the plant is integrated row by row on floats (the single env's
    # xp=math path of the same dynamics.step), where numpy's per-call overhead on (N,) arrays
    # costs more than the arithmetic; beyond, on (N,) arrays.
    scalar_plant_rows: int = 16

    def __init__(
        self,
        num_envs: int = 1,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        if (
            isinstance(num_envs, bool)
            or not isinstance(num_envs, (int, np.integer))
            or (num_envs < 1)
        ):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError(
                f"render_mode must be None ({type(self).__name__} does not render; render a "
                f"single env instead), got {render_mode!r}"
            )
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(
                f"max_episode_steps must be an integer >= 1 or None, got {max_episode_steps!r}"
            )
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self.num_envs = int(num_envs)
        self.render_mode = None
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)

        template = self.env_class(**kwargs)
        self.template: TrackingEnv = template
        scenario = template.base_scenario
        self._robot = scenario.robot
        self._nominal = scenario.nominal_robot
        self._action_mode = template.action_mode
        self._disturbance: Disturbance | DisturbanceRows = scenario.disturbance
        # Each row its own amplitude and phase, when randomize may draw them.
        self._per_row_disturbance = template.randomization.active and scenario.disturbance.active
        self._control_dt = scenario.control_dt
        self._quadrature = dynamics.Quadrature.make(scenario.control_dt, template.quadrature_panels)
        self._weights = template.reward_weights
        self._terminate_on_collision = template.terminate_on_collision
        self._arena_margin = template.arena_margin
        self._sensor_angles = np.array(template.sensor_angles, dtype=np.float64)
        self._sensor_scale = 1.0 / template.sensor_range
        self._sensor_range = template.sensor_range
        # Reference rows looked up per step: the current sample and the previews.
        self._lookahead = np.array((0, *template.preview_steps), dtype=np.int64)
        # A subclass that does not override sample_scenario keeps one reference and one
        # obstacle map for ever (randomize changes neither): the rows share one table of each.
        self._shared_tables = type(template).sample_scenario is TrackingEnv.sample_scenario
        # Without randomize either, every episode of every row is the same scenario.
        self._fixed = self._shared_tables and not template.randomization.active

        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.single_observation_space = template.observation_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)

        n = self.num_envs
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._tasks: list[Task] = [template.task] * n
        self._scenarios: list[Scenario] = [scenario] * n
        self._last = np.zeros(n, dtype=np.int64)
        self._arena = np.zeros((4, n))  # (x_min, x_max, y_min, y_max) rows
        self._initial_pose = np.zeros((n, 3))
        self._amplitude = np.tile(scenario.disturbance.amplitude, (n, 1))  # (rows, 2)
        self._phase = np.full(n, scenario.disturbance.phase)
        self._has_obstacles = np.zeros(n, dtype=bool)
        # Reference tables (rows, K_max, columns), see _reference_tables; one row when shared.
        self._ref_xy = np.zeros((n, 2, 2))
        self._ref_now = np.zeros((n, 2, 6))
        self._polys = np.zeros((n, 0, 3, 2))  # (rows, P_max, V_max, 2), ObstacleMap.padded
        self._mask = np.zeros((n, 0, 3), dtype=bool)
        if self._shared_tables:
            self._ref_xy, self._ref_now = (t[None] for t in _reference_tables(scenario))
            polys, mask = scenario.obstacles.padded()
            self._polys, self._mask = polys[None], mask[None]
            self._write_task_rows(np.arange(n), [scenario] * n, [template.task] * n)
        self._edges = padded_edges(self._polys, self._mask)
        self._row_base: IntArray | None = None
        self._update_row_base()

        self._state: State | None = None
        self._k = np.zeros(n, dtype=np.int64)
        self._action = np.zeros((n, 2))
        self._torque = np.zeros((n, 2))
        self._effort = np.zeros((n, 2))  # torque / torque_limit, for the reward
        self._prev_done = np.zeros(n, dtype=bool)
        self._reset_cache: tuple[np.ndarray, dict[str, Any]] | None = None

    # -- Gymnasium API ---------------------------------------------------------------------

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every row (or the rows of ``options["reset_mask"]``).

        Args:
            seed: None (keep each row's generator, drawing a random seed where it has none),
                an int s (row i gets s + i) or a sequence of N ints or None.
            options: ``{"reset_mask": (N,) bool array}`` to reset only some rows; other
                options are ignored, as in the single env.

        Returns:
            (observations (N, D) float32, info): the info of every row, its masks true for the
            reset rows.
        """
        seeds = self._row_seeds(seed)
        super().reset(seed=seeds[0] if isinstance(seed, (int, np.integer)) else None)
        rows_mask = self._reset_mask(options)
        if self._state is None and not rows_mask.all():
            raise error.ResetNeeded("the first reset() must reset every row (no reset_mask)")
        rows = np.flatnonzero(rows_mask)
        if not self._fixed:
            for i in rows:
                if seeds[i] is not None or self._rngs[i] is None:
                    self._rngs[i], _ = seeding.np_random(seeds[i])
        if self._state is None:
            n = self.num_envs
            self._state = tuple(np.zeros(n) for _ in range(5))  # type: ignore[assignment]
        self._start_episodes(rows)
        self._prev_done[rows_mask] = False
        obs, info, _ = self._evaluate(None)
        _add_masks(info, _INFO_MASK_KEYS, rows_mask)
        return obs, info

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, FloatArray, BoolArray, BoolArray, dict[str, Any]]:
        """Step every row; rows that ended are reset as ``autoreset_mode`` says.

        Args:
            actions: (N, 2) normalised actions, clipped to [-1, 1]: wheel torques (a_L, a_R)
                or, in velocity mode, commands (v_c, omega_c) (``gym_cnc.actions``).

        Returns:
            (observations (N, D) float32, rewards (N,), terminated (N,), truncated (N,), info).

        Raises:
            ValueError: actions of another shape than (N, 2), or NaN/infinite.
            gymnasium.error.ResetNeeded: ``step`` before the first ``reset``.
        """
        if self._state is None:
            raise error.ResetNeeded("call reset() before step()")
        clipped = self._check_actions(actions)
        resetting = self._prev_done  # never set in SAME_STEP mode
        any_reset = np.count_nonzero(resetting) > 0
        previous = self._effort
        self._action = clipped
        (tau_l, tau_r), (u_l, u_r) = self._action_mode.torques(
            (clipped[:, 0], clipped[:, 1]),
            (self._state[3], self._state[4]),
            self._robot,
            self._nominal,
            self._control_dt,
            xp=np,
        )
        self._torque = _columns(tau_l, tau_r)
        self._effort = _columns(u_l, u_r)
        start = self._current_state()
        self._state = self._integrate()
        self._k += 1
        if any_reset:
            self._start_episodes(resetting.nonzero()[0])

        obs, info, (e_theta, distance, collided) = self._evaluate(None)
        collided = self._touched(start, info["clearance"], resetting)
        info["collided"] = collided
        terms = reward_terms(
            distance,
            wrap_angle(e_theta),
            (self._effort[:, 0], self._effort[:, 1]),
            (previous[:, 0], previous[:, 1]),
            collided,
            info["clearance"],
            self._weights,
            xp=np,
        )
        terminated, truncated = self._episode_end(collided)
        if any_reset:
            for term in terms:
                term[resetting] = 0.0
            terminated[resetting] = False
            truncated[resetting] = False
        reward = terms[0] + terms[1] + terms[2] + terms[3] + terms[4] + terms[5]
        done = terminated | truncated

        _add_masks(info, _INFO_MASK_KEYS, np.ones(self.num_envs, dtype=bool))
        stepped = ~resetting
        # As SyncVectorEnv: a key is present when some row has it.
        if not any_reset or stepped.any():
            for key, mask_key, term in zip(REWARD_INFO_KEYS, _REWARD_MASK_KEYS, terms, strict=True):
                info[key] = term
                info[mask_key] = stepped.copy()
        if self.autoreset_mode is AutoresetMode.NEXT_STEP:
            self._prev_done = done
        elif np.count_nonzero(done):
            self._reset_ended(done, obs, info)
        return obs, reward, terminated, truncated, info

    def close_extras(self, **kwargs: Any) -> None:
        self.template.close()

    # -- for controllers and plots ---------------------------------------------------------

    @property
    def state(self) -> FloatArray:
        """(N, 5) true states (x, y, theta, v, omega) [m, m, rad, m/s, rad/s], theta unwrapped."""
        return np.stack(self._current_state(), axis=1)

    @property
    def step_index(self) -> IntArray:
        """(N,) k, the index of each row's current reference sample."""
        return self._k.copy()

    def task(self, index: int) -> Task:
        """Privileged knowledge about row ``index``'s episode (see ``TrackingEnv.task``)."""
        return self._tasks[self._row_index(index)]

    def scenario(self, index: int) -> Scenario:
        """Row ``index``'s episode scenario as drawn: its initial pose and disturbance included."""
        return self._scenarios[self._row_index(index)]

    def _row_index(self, index: int) -> int:
        if not (isinstance(index, (int, np.integer)) and 0 <= index < self.num_envs):
            raise ValueError(f"index must be an integer in [0, {self.num_envs}), got {index!r}")
        return int(index)

    # -- pieces of the pipeline ------------------------------------------------------------

    def _current_state(self) -> State:
        if self._state is None:
            raise error.ResetNeeded("call reset() first")
        return self._state

    def _row_seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        n = self.num_envs
        if seed is None:
            return [None] * n
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(n)]
        if isinstance(seed, (str, bytes)) or not isinstance(seed, Sequence):
            raise TypeError(f"seed must be None, an int or a list of {n} ints/None, got {seed!r}")
        seeds = list(seed)
        if len(seeds) != n:
            raise ValueError(f"seed must hold num_envs={n} entries, got {len(seeds)}: {seed!r}")
        for i, s in enumerate(seeds):
            if s is not None and (isinstance(s, bool) or not isinstance(s, (int, np.integer))):
                raise TypeError(f"seed[{i}] must be an int or None, got {s!r}")
        return [None if s is None else int(s) for s in seeds]

    def _reset_mask(self, options: dict[str, Any] | None) -> BoolArray:
        n = self.num_envs
        if options is None or "reset_mask" not in options:
            return np.ones(n, dtype=bool)
        mask = options["reset_mask"]
        if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (n,)):
            got = (
                f"{mask.dtype} array of shape {mask.shape}"
                if isinstance(mask, np.ndarray)
                else type(mask).__name__
            )
            raise ValueError(
                f"options['reset_mask'] must be a bool numpy array of shape ({n},), got a {got}"
            )
        if not mask.any():
            raise ValueError("options['reset_mask'] must select at least one row, got none")
        return mask.copy()

    def _check_actions(self, actions: Any) -> FloatArray:
        shape = (self.num_envs, 2)
        try:
            a = np.asarray(actions)
        except (TypeError, ValueError) as err:
            raise ValueError(
                f"actions must be an array of shape {shape} (normalised tau_L, tau_R per row), "
                f"got a {type(actions).__name__} that is not numeric"
            ) from err
        # Real numbers only: a float64 conversion read strings as numbers, bools as 0/1 and
        # complex numbers as their real parts.
        if a.dtype.kind not in "fiu":
            raise ValueError(
                f"actions must be an array of shape {shape} of real numbers (normalised tau_L, "
                f"tau_R per row), got an array of dtype {a.dtype}"
            )
        a = np.asarray(a, dtype=np.float64)
        if a.shape != shape:
            raise ValueError(
                f"actions must have shape {shape} (normalised tau_L, tau_R per row), "
                f"got shape {a.shape}"
            )
        # One sum instead of an isfinite array: finite unless some entry is not (or the sum
        # of huge finite ones overflows, which the full check then lets through).
        if not math.isfinite(np.add.reduce(a, axis=None)):
            finite = np.isfinite(a)
            if not finite.all():
                bad = np.flatnonzero(~finite.all(axis=1)).tolist()
                raise ValueError(f"actions must be finite, got NaN or inf in rows {bad}")
        # min(max(a, -1), 1) as in the single env; np.clip is slower on small arrays
        # (docs/performance.md; benchmarks/bench_env.py measures the vector env).
        clipped = np.maximum(a, -1.0)
        return np.minimum(clipped, 1.0, out=clipped)

    def _integrate(self) -> State:
        """Eqs. 2–3 over one control period for every row (``gym_cnc.dynamics.step``)."""
        state, torque, k = self._current_state(), self._torque, self._k
        if self.num_envs <= self.scalar_plant_rows:
            return self._integrate_rows(state, torque, k)
        # Rows at one instant with one disturbance: its terms are the same for every row, so
        # dynamics.step computes them once on the float t0 (the same numbers).
        t0: Any
        if not self._per_row_disturbance and k[0] == k[-1] and (k == k[0]).all():
            t0 = int(k[0]) * self._control_dt
        else:
            t0 = k * self._control_dt
        return dynamics.step(
            state,
            (torque[:, 0], torque[:, 1]),
            t0,
            self._robot,
            self._disturbance,
            self._quadrature,
            xp=np,
        )

    def _integrate_rows(self, state: State, torque: FloatArray, k: IntArray) -> State:
        """:meth:`_integrate` row by row on floats, with the single env's scenario disturbance."""
        dt = self._control_dt
        if self._per_row_disturbance:
            disturbances = [scenario.disturbance for scenario in self._scenarios]
        else:
            disturbances = [self._disturbance] * self.num_envs  # type: ignore[list-item]
        rows = [
            dynamics.step(row, (tau_l, tau_r), k_i * dt, self._robot, w, self._quadrature)
            for row, tau_l, tau_r, k_i, w in zip(
                zip(*(s.tolist() for s in state), strict=True),
                torque[:, 0].tolist(),
                torque[:, 1].tolist(),
                k.tolist(),
                disturbances,
                strict=True,
            )
        ]
        x, y, theta, v, omega = (np.array(column) for column in zip(*rows, strict=True))
        return x, y, theta, v, omega

    def _start_episodes(self, rows: IntArray) -> None:
        """Start the rows' next episodes: draw their scenarios (unless fixed), reset them."""
        if not self._fixed:
            self._draw_scenarios(rows)
        self._reset_rows(rows)

    def _reset_rows(self, rows: IntArray) -> None:
        """Put the rows (indices) at their initial pose, at rest, at sample 0."""
        state = self._current_state()
        pose = self._initial_pose[rows]
        for j in range(3):
            state[j][rows] = pose[:, j]
        state[3][rows] = 0.0
        state[4][rows] = 0.0
        self._k[rows] = 0
        self._action[rows] = 0.0
        self._torque[rows] = 0.0
        self._effort[rows] = 0.0

    def _reset_ended(self, done: BoolArray, obs: np.ndarray, info: dict[str, Any]) -> None:
        """SAME_STEP auto-reset: start the ended rows' next episodes within this step.

        As Gymnasium's ``SyncVectorEnv`` in that mode: the ended rows' step observation and
        info go to ``info["final_obs"]`` (an object array, None elsewhere) and
        ``info["final_info"]`` (zero and masked out elsewhere); ``obs`` and the info keys get
        their reset values, and their ``reward_<term>`` entries are 0 and masked out. Only
        the ended rows are evaluated again.
        """
        rows = done.nonzero()[0]
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i, row_obs in zip(rows, obs[rows], strict=True):
            final_obs[i] = row_obs
        final_info: dict[str, Any] = {}
        for key in [key for key in info if not key.startswith("_")]:
            value = info[key]
            final = np.zeros(value.shape, dtype=value.dtype)
            np.copyto(final, value, where=done if value.ndim == 1 else done[:, None])
            final_info[key] = final
            final_info[f"_{key}"] = done.copy()
        self._start_episodes(rows)
        obs[rows], reset_info = self._reset_values(rows)
        for key in INFO_KEYS:
            info[key][rows] = reset_info[key]
        for key, mask_key in zip(REWARD_INFO_KEYS, _REWARD_MASK_KEYS, strict=True):
            if rows.size == self.num_envs:
                del info[key], info[mask_key]
            else:
                info[key][rows] = 0.0
                info[mask_key][rows] = False
        info["final_obs"], info["_final_obs"] = final_obs, done.copy()
        info["final_info"], info["_final_info"] = final_info, done.copy()

    def _reset_values(self, rows: IntArray) -> tuple[np.ndarray, dict[str, Any]]:
        """The observations and info of the rows just reset (:meth:`_evaluate` of them).

        A fixed-scenario row always starts from the same state, so its reset values are
        evaluated once and reused (broadcast over the rows).
        """
        if not self._fixed:
            return self._evaluate(rows)[:2]
        if self._reset_cache is None:
            self._reset_cache = self._evaluate(rows[:1])[:2]
        return self._reset_cache

    def _evaluate(
        self, rows: IntArray | None
    ) -> tuple[np.ndarray, dict[str, Any], tuple[FloatArray, FloatArray, BoolArray]]:
        """Observations and info (without masks) of every row (None) or of ``rows``.

        Also returns what the reward needs: (heading error theta_r - theta, unwrapped [rad],
        distance to the reference point [m], collided).
        """
        sel: IntArray | slice = slice(None) if rows is None else rows
        state = tuple(column[sel] for column in self._current_state())
        x, y, theta = state[:3]
        k = self._k[sel]
        # The reference samples at k and at k + preview (clamped to the last). Arrays here
        # put the rows last: numpy is slow on many short inner loops.
        index = np.minimum(k + self._lookahead[:, None], self._last[sel])  # (1 + n_preview, n)
        if self._row_base is not None:
            index += self._row_base[sel]
        # (2, 1 + n_preview, n) positions and (6, n) samples (_reference_tables).
        ref_xy = self._ref_xy.reshape(-1, 2).take(index, axis=0).transpose(2, 0, 1)
        ref_now = self._ref_now.reshape(-1, 6).take(index[0], axis=0).T
        points = _columns(x, y)
        nearest = self._nearest(points, rows)

        entries = observation.observation(
            state,
            (ref_now[0], ref_now[1], ref_now[3], ref_now[4], ref_now[5]),
            zip(ref_xy[0, 1:], ref_xy[1, 1:], strict=True),
            (self._action[sel, 0], self._action[sel, 1]),
            list(self._ranges(points, theta, nearest, rows)),
            xp=np,
        )
        # Written straight into float32: the same rounding as the single env's np.array(...).
        obs = np.empty((len(x), len(entries)), dtype=np.float32)
        for j, column in enumerate(entries):
            obs[:, j] = column

        clearance = nearest - self._robot.footprint_radius
        collided = clearance <= 0.0
        distance = np.hypot(ref_now[0] - x, ref_now[1] - y)
        info = observation.info(
            state,
            (ref_now[0], ref_now[1]),
            ref_now[2],
            k * self._control_dt,
            self._torque[sel].copy(),
            collided,
            clearance,
            distance,
            _stack_columns,
        )
        return obs, info, (ref_now[3] - theta, distance, collided)

    def _touched(self, start: State, clearance: Any, resetting: BoolArray) -> BoolArray:
        """(N,) whether each row's footprint touched an obstacle during the period that just
        ended (``gym_cnc.contact``); rows that were reset instead of stepped did not move."""
        end_gap = np.where(resetting, np.inf, clearance)
        if self._polys.shape[1] == 0:
            return end_gap <= 0.0
        radius = self._robot.footprint_radius

        def gap(x: FloatArray, y: FloatArray, rows: IntArray) -> FloatArray:
            return self._nearest(_columns(x, y), rows) - radius

        return contact.touched(
            start,
            (self._torque[:, 0], self._torque[:, 1]),
            (self._k - 1) * self._control_dt,  # the period's start, k already advanced
            self._robot,
            self._disturbance,
            self._quadrature,
            end_gap,
            gap,
        )

    def _row_edges(self, rows: IntArray | None) -> PaddedEdges:
        """The obstacle edges of the rows (every row's when None)."""
        if rows is None or self._shared_tables:
            return self._edges
        return self._edges.rows(rows)

    def _nearest(self, points: FloatArray, rows: IntArray | None) -> FloatArray:
        """(n,) signed distance from each robot's centre (``points``, (n, 2)) to its nearest
        obstacle [m] (or inf)."""
        if self._polys.shape[1] == 0:
            return np.full(len(points), math.inf)
        distance = edges_signed_distance(points, self._row_edges(rows))
        return np.minimum.reduce(distance, axis=1)

    def _ranges(
        self, points: FloatArray, theta: FloatArray, nearest: FloatArray, rows: IntArray | None
    ) -> FloatArray:
        """(R, n) range readings divided by sensor_range: 1 where nothing is within range.

        Only robots with an obstacle nearer than ``sensor_range`` are ray-cast: along any ray
        the first hit lies at least the centre's distance to the polygon away, so the others
        read ``sensor_range`` exactly (the margin covers rounding in the hit distance).
        """
        n, n_rays = len(points), len(self._sensor_angles)
        if self._polys.shape[1] == 0:
            return np.ones((n_rays, n))
        near_mask = nearest < self._sensor_range * (1.0 + 1e-9) + 1e-12
        n_near = np.count_nonzero(near_mask)
        # sensor_range * (1 / sensor_range), as a far row's reading (not always exactly 1).
        far = self._sensor_range * self._sensor_scale
        if n_near == 0:
            scaled = np.full((n_rays, n), far)
        else:
            near: IntArray | slice
            if n_near == n:
                near, edge_rows = slice(None), rows
            else:
                near = near_mask.nonzero()[0]
                edge_rows = near if rows is None else rows[near]
            heading = self._sensor_angles[:, None] + theta[near]  # (R, n_near)
            directions = np.empty((2, *heading.shape))
            np.cos(heading, out=directions[0])
            np.sin(heading, out=directions[1])
            edges = self._row_edges(edge_rows)
            readings = edges_ray_distance(
                points[near], directions.T, edges, self._sensor_range
            ).T  # (R, n_near)
            readings *= self._sensor_scale
            if n_near == n:
                scaled = readings
            else:
                scaled = np.full((n_rays, n), far)
                scaled[:, near] = readings
        if self._shared_tables:
            return scaled
        # The single env reports exactly 1 without obstacles; max_range / max_range may not be.
        has_obstacles = self._has_obstacles if rows is None else self._has_obstacles[rows]
        return np.where(has_obstacles, scaled, 1.0)

    def _episode_end(self, collided: BoolArray) -> tuple[BoolArray, BoolArray]:
        """The single env's end (:func:`gym_cnc.observation.episode_end`), then the time limit."""
        position = self._current_state()[:2]
        terminated, truncated = observation.episode_end(
            position, self._arena, collided, self._terminate_on_collision, self._k, self._last
        )
        if self.max_episode_steps is not None:
            truncated |= self._k >= self.max_episode_steps
        return terminated, truncated

    # -- per-row scenarios -----------------------------------------------------------------

    def _draw_scenarios(self, rows: IntArray) -> None:
        """Draw the next scenario of each row from its own generator and store it."""
        scenarios = []
        for i in rows:
            rng = self._rngs[i]
            if rng is None:
                rng, _ = seeding.np_random()
                self._rngs[i] = rng
            scenarios.append(self.template.draw_scenario(rng))
        self._write_scenarios(rows, scenarios)

    def _write_scenarios(self, rows: IntArray, scenarios: list[Scenario]) -> None:
        """Store the scenarios: their references and obstacles in the per-row tables."""
        if self._shared_tables:
            tasks = [scenario.task(self._arena_margin) for scenario in scenarios]
            self._write_task_rows(rows, scenarios, tasks)
            return
        k_max = max(s.reference.num_samples for s in scenarios)
        p_max = max(len(s.obstacles) for s in scenarios)
        v_max = max([len(p) for s in scenarios for p in s.obstacles.polygons] + [3])
        grown = self._grow(k_max, p_max, v_max)
        _, p_cap, v_cap, _ = self._polys.shape
        tasks = []
        for i, scenario in zip(rows, scenarios, strict=True):
            for table, ref in zip(
                (self._ref_xy, self._ref_now), _reference_tables(scenario), strict=True
            ):
                table[i, : len(ref)] = ref
                table[i, len(ref) :] = ref[-1]  # padding repeats the last sample
            polys, mask = scenario.obstacles.padded(p_cap, v_cap)
            self._polys[i] = polys
            self._mask[i] = mask
            tasks.append(scenario.task(self._arena_margin))
        if grown:
            self._edges = padded_edges(self._polys, self._mask)
        else:
            new_edges = padded_edges(self._polys[rows], self._mask[rows])
            for edge_table, part in zip(self._edges, new_edges, strict=True):
                edge_table[..., rows] = part
        self._write_task_rows(rows, scenarios, tasks)

    def _write_task_rows(
        self, rows: IntArray, scenarios: Sequence[Scenario], tasks: Sequence[Task]
    ) -> None:
        for i, scenario, task in zip(rows, scenarios, tasks, strict=True):
            self._tasks[i] = task
            self._scenarios[i] = scenario
            self._last[i] = scenario.reference.num_samples - 1
            self._arena[:, i] = task.arena
            self._initial_pose[i] = scenario.initial_pose
            self._has_obstacles[i] = len(scenario.obstacles) > 0
            self._amplitude[i] = scenario.disturbance.amplitude
            self._phase[i] = scenario.disturbance.phase
        if self._per_row_disturbance:
            self._disturbance = self._disturbance_rows(scenarios)

    def _disturbance_rows(self, scenarios: Sequence[Scenario]) -> DisturbanceRows:
        """Every row's disturbance; the new ``scenarios`` must keep the shared mode, frequency."""
        shared = self.template.base_scenario.disturbance
        for scenario in scenarios:
            drawn = scenario.disturbance
            if (drawn.mode, drawn.frequency) != (shared.mode, shared.frequency):
                raise ValueError(
                    f"{type(self).__name__} rows share the disturbance's mode and frequency "
                    f"{(shared.mode, shared.frequency)}; a drawn scenario has "
                    f"{(drawn.mode, drawn.frequency)}"
                )
        return DisturbanceRows(
            mode=shared.mode,
            amplitude=(self._amplitude[:, 0].copy(), self._amplitude[:, 1].copy()),
            frequency=shared.frequency,
            phase=self._phase.copy(),
        )

    def _grow(self, k_max: int, p_max: int, v_max: int) -> bool:
        """Enlarge the per-row tables to hold k_max samples, p_max polygons of v_max vertices.

        Returns:
            Whether the obstacle tables grew (their edges must be computed again).
        """
        n, k_cap, _ = self._ref_xy.shape
        if k_max > k_cap:
            k_new = max(k_max, k_cap + k_cap // 4)  # headroom: later draws rarely regrow
            for name in ("_ref_xy", "_ref_now"):
                old = getattr(self, name)
                table = np.empty((n, k_new, old.shape[2]))
                table[:, :k_cap] = old
                table[:, k_cap:] = old[:, k_cap - 1 : k_cap]
                setattr(self, name, table)
            self._update_row_base()
        _, p_cap, v_cap, _ = self._polys.shape
        if p_max > p_cap or v_max > v_cap:
            p_new, v_new = max(p_max, p_cap), max(v_max, v_cap)
            polys = np.zeros((n, p_new, v_new, 2))
            mask = np.zeros((n, p_new, v_new), dtype=bool)
            polys[:, :p_cap, :v_cap] = self._polys
            polys[:, :p_cap, v_cap:] = self._polys[:, :, :1]  # padding repeats vertex 0
            mask[:, :p_cap, :v_cap] = self._mask
            self._polys, self._mask = polys, mask
            return True
        return False

    def _update_row_base(self) -> None:
        """Each row's offset into the flattened reference tables (None: one shared row)."""
        rows, k_cap, _ = self._ref_xy.shape
        if rows == 1:
            self._row_base = None
        else:
            self._row_base = np.arange(self.num_envs, dtype=np.int64) * k_cap


def _reference_tables(scenario: Scenario) -> tuple[FloatArray, FloatArray]:
    """The reference as (K, 2) positions (x_r, y_r), looked up for the previews too, and (K, 6)
    samples (x_r, y_r, theta_r wrapped to [-pi, pi), theta_r, v_r, omega_r)."""
    ref = scenario.reference.as_array()
    now = np.concatenate((ref[:, :2], wrap_angle(ref[:, 2])[:, None], ref[:, 2:5]), axis=1)
    return np.ascontiguousarray(ref[:, :2]), now


def _columns(*columns: FloatArray) -> FloatArray:
    """The (n,) arrays as the columns of a new (n, len(columns)) array (np.stack costs more)."""
    out = np.empty((len(columns[0]), len(columns)))
    for j, column in enumerate(columns):
        out[:, j] = column
    return out


def _stack_columns(columns: Sequence[FloatArray]) -> FloatArray:
    """:func:`_columns` of a sequence: the info's arrays (``gym_cnc.observation.info``)."""
    return _columns(*columns)


def _add_masks(info: dict[str, Any], mask_keys: Sequence[str], present: BoolArray) -> None:
    """SyncVectorEnv's ``_<key>`` masks (``mask_keys``: the "_<key>" names): which rows have
    each key."""
    for mask_key in mask_keys:
        info[mask_key] = present.copy()


def _autoreset_mode(mode: AutoresetMode | str) -> AutoresetMode:
    """NEXT_STEP or SAME_STEP, from the enum or its value; other modes raise ValueError."""
    supported = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
    for option in supported:
        if mode is option or mode == option.value:
            return option
    raise ValueError(
        f"autoreset_mode must be one of {[m.value for m in supported]} (AutoresetMode), "
        f"got {mode!r}"
    )


class RandomTrackingVectorEnv(TrackingVectorEnv):
    """:class:`TrackingVectorEnv` of :class:`~gym_cnc.random_env.RandomTrackingEnv` rows.

    Each row draws a new reference, start pose and obstacles from its own generator at every
    reset, as the single env does; the keyword arguments are ``RandomTrackingEnv``'s
    (``max_obstacles``, ``pose_offset`` and those of :class:`~gym_cnc.env.TrackingEnv` but
    ``trajectory``, ``obstacles``, ``initial_pose`` and ``scenario``). References of different
    lengths are padded to the longest by repeating their last sample; obstacle maps by
    ``ObstacleMap.padded``. Drawing a scenario is per-row Python and costs far more than a step
    (see ``benchmarks/bench_env.py``).
    """

    env_class = RandomTrackingEnv
