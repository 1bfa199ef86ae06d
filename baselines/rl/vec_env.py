"""Gym-cnc's batched numpy vector env behind Stable-Baselines3's ``VecEnv`` interface.

:func:`make_vec_env` is the drop-in for SB3's ``make_vec_env(env_id, n_envs, seed,
vec_env_cls=DummyVecEnv, env_kwargs=...)`` that ``baselines.rl.training.make_vec_env`` builds:
instead of ``n_envs`` single envs stepped one after the other in Python, one
:class:`gym_cnc.vector.TrackingVectorEnv` steps every copy at once. Step for step it returns
the same thing:

* observations (float32) and rewards (float32, as ``DummyVecEnv`` stores them) bit for bit,
  ``dones = terminated | truncated``, and per-copy infos with the single env's keys (float64
  values equal to ~1e-12 relative, see :mod:`gym_cnc.vector`), ``"TimeLimit.truncated"``
  (``truncated and not terminated``) and, where an episode ended, ``"terminal_observation"``;
* SB3's auto-reset: a copy whose episode ends is reset within the same ``step`` and the step
  returns its reset observation (the vector env auto-resets in ``AutoresetMode.SAME_STEP``,
  which evaluates only the reset rows again);
* the seeds: ``seed(s)`` makes the next ``reset()`` start copy i from seed ``s + i``; resets
  without a seed, and the auto-resets, continue each copy's own generator;
* the time limit: the id's ``max_episode_steps`` (``gym.make_vec`` passes it, or an
  ``env_kwargs`` entry of that name), checked as Gymnasium's ``TimeLimit`` checks it;
* ``info["episode"]`` from SB3's ``VecMonitor`` instead of one ``Monitor`` per copy. Its
  length is the same; its return is summed in float32 (``Monitor`` sums the float64 rewards
  and rounds to 6 decimals), so the two agree to float32 precision only.

``tests/test_sb3_vec_env.py`` checks all of this against ``DummyVecEnv``, and that PPO and SAC
trained with the same seed on either end with the same parameters.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

import gym_cnc  # noqa: F401 - registers the ids
from gym_cnc.vector import TrackingVectorEnv

# baselines.rl.training's observation normalisation, as VecNormalize keywords.
NORMALIZE_KWARGS: dict[str, Any] = {"norm_obs": True, "norm_reward": False, "clip_obs": 10.0}
# What differs per copy, read from the vector env's per-row accessors.
ROW_ATTRIBUTES: dict[str, Callable[[TrackingVectorEnv, int], Any]] = {
    "task": lambda envs, i: envs.task(i),
    "scenario": lambda envs, i: envs.scenario(i),
    "state": lambda envs, i: envs.state[i],
    "step_index": lambda envs, i: int(envs.step_index[i]),
}
# Per-episode state of a single env that the vector env keeps in no per-row form.
_EPISODE_ATTRIBUTES = frozenset({"path", "np_random", "np_random_seed", "spec"})
# Methods that would act on the shared template instead of a copy: the VecEnv's own
# reset/step/close do that work for every copy.
_ENV_METHODS_REFUSED = frozenset({"reset", "step", "render", "close"})


class NumpyVecEnv(VecEnv):
    """An SB3 ``VecEnv`` of the ``num_envs`` rows of one :class:`TrackingVectorEnv`.

    Behaves as ``DummyVecEnv`` over single envs built with the same keyword arguments (see the
    module docstring for what is equal and how).

    Attributes and methods of the copies (``get_attr``, ``env_method``):

    * ``task``, ``scenario``, ``state``, ``step_index``: each row's own (the vector env's
      per-row accessors, :data:`ROW_ATTRIBUTES`);
    * ``render_mode``: the vector env's, None (it does not render);
    * any other name: the vector env's template single env's, which holds the settings every
      row shares (``terminate_on_collision``, ``reward_weights``, ``observation_space`` ...)
      and its pure methods (``draw_scenario``, ``observation_bound``);
    * ``path``, ``np_random``, ``np_random_seed``, ``spec`` (a single env's per-episode state
      that the rows do not have) and the methods ``reset``, ``step``, ``render``, ``close``
      raise ``AttributeError``; ``set_attr`` too: the settings are fixed when the vector env
      is built, so pass them as ``env_kwargs`` to :func:`make_vec_env`.

    ``env_is_wrapped`` is False for every wrapper class: the rows are not ``gym.Env`` objects,
    the time limit is the vector env's ``max_episode_steps`` and the episode statistics are
    ``VecMonitor``'s.

    Args:
        vector_env: the vector env, built with ``autoreset_mode=AutoresetMode.SAME_STEP``;
            its rows become the copies.

    Raises:
        TypeError: ``vector_env`` is not a :class:`TrackingVectorEnv` (nor wraps one).
        ValueError: it does not auto-reset in ``AutoresetMode.SAME_STEP``.
    """

    def __init__(self, vector_env: gym.vector.VectorEnv) -> None:
        envs = vector_env.unwrapped
        if not isinstance(envs, TrackingVectorEnv):
            raise TypeError(
                f"vector_env must be a gym_cnc TrackingVectorEnv, got {type(envs).__name__}"
            )
        if envs.autoreset_mode is not AutoresetMode.SAME_STEP:
            raise ValueError(
                "vector_env must auto-reset within the step, as SB3 does: build it with "
                "autoreset_mode=AutoresetMode.SAME_STEP (make_vec_env does), got "
                f"{envs.autoreset_mode}"
            )
        # Before VecEnv.__init__, which asks get_attr("render_mode").
        self.vector_env: TrackingVectorEnv = envs
        self._actions: np.ndarray | None = None
        super().__init__(envs.num_envs, envs.single_observation_space, envs.single_action_space)

    # -- stepping --------------------------------------------------------------------------

    def reset(self) -> VecEnvObs:
        """Reset every copy, with the seeds of :meth:`seed` if it was called since."""
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        obs, info = self.vector_env.reset(seed=seeds, options=self._shared_options())
        self.reset_infos = self._row_infos(info)
        # As DummyVecEnv: seeds and options are used once.
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs, reward, terminated, truncated, info = self.vector_env.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        # SAME_STEP: the ended rows are reset already; obs and info hold their reset values,
        # final_obs and final_info their last step's.
        final_obs = info.pop("final_obs", None)
        final_info = info.pop("final_info", None)
        info.pop("_final_obs", None)
        info.pop("_final_info", None)
        infos = self._row_infos(info)
        ended = dones.nonzero()[0]
        if final_info is not None:
            for i, row in zip(ended, self._row_infos(final_info, ended), strict=True):
                self.reset_infos[i] = infos[i]
                infos[i] = row
        for row, time_limit in zip(infos, (truncated & ~terminated).tolist(), strict=True):
            row["TimeLimit.truncated"] = time_limit
        if final_obs is not None:
            for i in ended:
                infos[i]["terminal_observation"] = final_obs[i]
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.vector_env.close()

    # -- the copies' attributes ------------------------------------------------------------

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Each selected copy's ``attr_name`` (see the class docstring for where it comes from)."""
        return [self._row_attr(attr_name, i) for i in self._rows(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            f"cannot set {attr_name!r}: the copies share one TrackingVectorEnv whose settings "
            "are fixed when it is built; pass them as env_kwargs to make_vec_env instead"
        )

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call ``method_name`` for each selected copy (the template's pure methods)."""
        if method_name in _ENV_METHODS_REFUSED:
            raise AttributeError(
                f"env_method({method_name!r}) is not available: the copies are rows of one "
                f"vector env; use the VecEnv's own {method_name}() instead"
            )
        return [
            self._row_attr(method_name, i)(*method_args, **method_kwargs)
            for i in self._rows(indices)
        ]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._rows(indices)]

    # -- helpers ---------------------------------------------------------------------------

    def _rows(self, indices: VecEnvIndices) -> list[int]:
        """The row numbers of ``indices``; negative ones count from the end, as for a list."""
        rows = range(self.num_envs)
        return [rows[int(i)] for i in self._get_indices(indices)]

    def _row_attr(self, name: str, row: int) -> Any:
        if name in ROW_ATTRIBUTES:
            return ROW_ATTRIBUTES[name](self.vector_env, row)
        if name == "render_mode":
            return self.vector_env.render_mode
        if name in _EPISODE_ATTRIBUTES:
            raise AttributeError(
                f"{name!r} is a single env's per-episode state, which the rows of "
                f"{type(self.vector_env).__name__} do not keep"
            )
        return getattr(self.vector_env.template, name)

    def _shared_options(self) -> dict[str, Any] | None:
        """The options of :meth:`set_options` for the next reset: one dict for every row."""
        first = self._options[0]
        if any(options != first for options in self._options[1:]):
            raise ValueError(
                "NumpyVecEnv resets every copy with the same options; set_options gave "
                f"different ones: {self._options!r}"
            )
        if "reset_mask" in first:
            raise ValueError("options must not hold 'reset_mask': reset() resets every copy")
        return first or None

    def _row_infos(
        self, info: dict[str, Any], rows: np.ndarray | None = None
    ) -> list[dict[str, Any]]:
        """The vector env's dict of (N, ...) arrays as one dict per row, with the row's keys.

        1-D entries become Python scalars (``float``, ``bool``), as a single env reports them;
        the others (N, k) arrays' rows. ``rows``: only these rows' dicts (default: all).
        """
        keys: list[str] = []
        columns: list[Sequence[Any]] = []
        absent: list[tuple[str, np.ndarray]] = []  # (key, the rows without it)
        for key, value in info.items():
            if key[:1] == "_" and key[1:] in info:
                continue
            present = info.get("_" + key)
            if rows is not None:
                value = value[rows]
                present = None if present is None else present[rows]
            keys.append(key)
            columns.append(value.tolist() if value.ndim == 1 else list(value))
            if present is not None and np.count_nonzero(present) < len(present):
                absent.append((key, (~present).nonzero()[0]))
        out = [dict(zip(keys, row, strict=True)) for row in zip(*columns, strict=True)]
        for key, missing in absent:
            for i in missing:
                del out[i][key]
        return out


class PicklableVecMonitor(VecMonitor):
    """SB3's ``VecMonitor``, picklable (a training checkpoint pickles its environments).

    SB3's ``VecEnvWrapper`` keeps ``class_attributes``, a dict of the class's members that holds
    a ``mappingproxy``, which pickle refuses; it is rebuilt on unpickling.
    """

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state.pop("class_attributes", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.class_attributes = dict(inspect.getmembers(self.__class__))


def make_vec_env(
    env_id: str,
    n_envs: int,
    seed: int | None,
    normalize: bool = False,
    env_kwargs: dict[str, Any] | None = None,
    monitor: bool = True,
) -> VecEnv:
    """``n_envs`` copies of ``env_id`` as rows of its numpy vector env, in SB3 ``VecEnv`` form.

    The counterpart of ``baselines.rl.training.make_vec_env`` (``DummyVecEnv`` of ``Monitor``-ed
    single envs), step for step equal to it (see the module docstring).

    Args:
        env_id: a registered id with a ``vector_entry_point`` (every gym-cnc id).
        n_envs: number of copies (rows), >= 1.
        seed: copy i starts from seed ``seed + i`` at the first ``reset()``; None draws one.
        normalize: wrap in ``VecNormalize(**NORMALIZE_KWARGS)``: observations only, clipped at
            10, as training does.
        env_kwargs: keyword arguments of the env, passed to ``gym.make_vec`` untouched.
        monitor: wrap in ``VecMonitor``, which puts ``info["episode"]`` at episode ends.

    Raises:
        ValueError: the id has no vector entry point.
    """
    spec = gym.spec(env_id)
    if spec.vector_entry_point is None:
        raise ValueError(f"{env_id!r} has no vector_entry_point; use DummyVecEnv for it")
    vector_env = gym.make_vec(
        env_id,
        num_envs=n_envs,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,
        **(env_kwargs or {}),
    )
    venv: VecEnv = NumpyVecEnv(vector_env)
    venv.seed(seed)  # used at the first reset, as SB3's make_vec_env does
    if monitor:
        venv = PicklableVecMonitor(venv)
    if normalize:
        venv = VecNormalize(venv, **NORMALIZE_KWARGS)
    return venv
