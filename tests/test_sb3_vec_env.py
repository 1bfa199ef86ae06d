"""baselines.rl.vec_env: the numpy vector env as an SB3 VecEnv, step for step DummyVecEnv's."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    VecEnv,
    VecMonitor,
    VecNormalize,
    is_vecenv_wrapped,
)

import gym_cnc  # noqa: F401 - registers the ids
from baselines.rl.vec_env import NumpyVecEnv, make_vec_env
from gym_cnc.vector import TrackingVectorEnv

N_ENVS = 4
# Per copy: standing still (ends by truncation), small, medium and full random torques
# (leave the arena within a few steps: termination).
ACTION_SCALE = np.array([0.0, 0.02, 0.1, 1.0])[:, None]
CASES: list[tuple[str, dict[str, Any]]] = [
    ("gym_cnc/Lemniscate-v0", {}),
    ("gym_cnc/Lemniscate-v0", {"max_episode_steps": 30}),
    ("gym_cnc/SquareObstacle-v0", {}),
    ("gym_cnc/SquareObstacle-v0", {"terminate_on_collision": False}),
    ("gym_cnc/RandomTracking-v0", {}),
    ("gym_cnc/RandomTracking-v0", {"action_mode": "velocity", "terminate_on_collision": False}),
]
# Added by the SB3 side, compared apart from the env's own keys.
SB3_KEYS = ("terminal_observation", "TimeLimit.truncated", "episode")


def make_pair(
    env_id: str, seed: int, env_kwargs: dict[str, Any], normalize: bool = False, n: int = N_ENVS
) -> tuple[VecEnv, VecEnv]:
    """Ours and the reference: SB3's make_vec_env over single envs in a DummyVecEnv."""
    ours = make_vec_env(env_id, n, seed, normalize=normalize, env_kwargs=env_kwargs)
    theirs = sb3_make_vec_env(
        env_id, n_envs=n, seed=seed, vec_env_cls=DummyVecEnv, env_kwargs=env_kwargs
    )
    if normalize:
        theirs = VecNormalize(theirs, norm_obs=True, norm_reward=False, clip_obs=10.0)
    return ours, theirs


def assert_obs_equal(ours: Any, theirs: Any, what: str) -> None:
    assert isinstance(ours, np.ndarray), what
    assert ours.dtype == theirs.dtype == np.float32, what
    np.testing.assert_array_equal(ours, theirs, err_msg=what)


def assert_infos_equal(ours: list[dict[str, Any]], theirs: list[dict[str, Any]], what: str) -> None:
    assert len(ours) == len(theirs), what
    for i, (mine, ref) in enumerate(zip(ours, theirs, strict=True)):
        where = f"{what}, copy {i}"
        assert set(mine) == set(ref), f"{where}: keys differ by {set(mine) ^ set(ref)}"
        if "terminal_observation" in ref:
            assert_obs_equal(mine["terminal_observation"], ref["terminal_observation"], where)
        if "TimeLimit.truncated" in ref:
            assert mine["TimeLimit.truncated"] is ref["TimeLimit.truncated"], where
        if "episode" in ref:
            assert mine["episode"]["l"] == ref["episode"]["l"], where
            # VecMonitor sums float32 rewards, Monitor float64 ones rounded to 6 decimals.
            np.testing.assert_allclose(
                mine["episode"]["r"], ref["episode"]["r"], rtol=1e-5, atol=1e-5, err_msg=where
            )
        for key, value in ref.items():
            if key in SB3_KEYS:
                continue
            if isinstance(value, np.ndarray):
                assert isinstance(mine[key], np.ndarray), f"{where}: {key}"
                assert mine[key].shape == value.shape, f"{where}: {key}"
                if np.array_equal(mine[key], value):
                    continue
            else:
                assert isinstance(mine[key], type(value)), f"{where}: {key} {type(mine[key])}"
                if mine[key] == value:
                    continue
            # float64 values: numpy's sin/cos may differ from math's in the last bit.
            np.testing.assert_allclose(
                mine[key], value, rtol=1e-9, atol=1e-12, err_msg=f"{where}: {key}"
            )


def assert_step_equal(ours: tuple[Any, ...], theirs: tuple[Any, ...], what: str) -> None:
    obs, reward, done, infos = ours
    obs_ref, reward_ref, done_ref, infos_ref = theirs
    assert_obs_equal(obs, obs_ref, what)
    assert reward.dtype == reward_ref.dtype == np.float32, what
    np.testing.assert_array_equal(reward, reward_ref, err_msg=what)
    assert done.dtype == done_ref.dtype == np.bool_, what
    np.testing.assert_array_equal(done, done_ref, err_msg=what)
    assert_infos_equal(infos, infos_ref, what)


def run_side_by_side(ours: VecEnv, theirs: VecEnv, steps: int, seed: int) -> dict[str, int]:
    """Random actions on both for ``steps`` steps, with a seeded and an unseeded reset."""
    assert_obs_equal(ours.reset(), theirs.reset(), "first reset")
    assert_infos_equal(
        ours.unwrapped.reset_infos, theirs.unwrapped.reset_infos, "first reset infos"
    )
    rng = np.random.default_rng(seed)
    counts = {"truncated": 0, "terminated": 0}
    for t in range(steps):
        if t == steps // 2:
            assert ours.seed(seed + 100) == theirs.seed(seed + 100)
            assert_obs_equal(ours.reset(), theirs.reset(), f"seeded reset at {t}")
        if t == 3 * steps // 4:
            assert_obs_equal(ours.reset(), theirs.reset(), f"unseeded reset at {t}")
            assert_infos_equal(
                ours.unwrapped.reset_infos, theirs.unwrapped.reset_infos, f"reset infos at {t}"
            )
        actions = (rng.uniform(-1.0, 1.0, (ours.num_envs, 2)) * ACTION_SCALE).astype(np.float32)
        out, ref = ours.step(actions), theirs.step(actions)
        assert_step_equal(out, ref, f"step {t}")
        for info in ref[3]:
            if "terminal_observation" in info:
                counts["truncated" if info["TimeLimit.truncated"] else "terminated"] += 1
        assert_infos_equal(
            ours.unwrapped.reset_infos, theirs.unwrapped.reset_infos, f"auto-reset infos at {t}"
        )
    return counts


@pytest.mark.parametrize(("env_id", "env_kwargs"), CASES)
def test_step_for_step_equal_to_dummy_vec_env(env_id: str, env_kwargs: dict[str, Any]) -> None:
    ours, theirs = make_pair(env_id, seed=3, env_kwargs=env_kwargs)
    counts = run_side_by_side(ours, theirs, steps=400, seed=3)
    assert counts["truncated"] >= 1 and counts["terminated"] >= 1, counts
    ours.close()
    theirs.close()


def test_time_limit_is_the_ids() -> None:
    """Standing still on Lemniscate-v0 ends every episode at its 100 steps, truncated."""
    ours = make_vec_env("gym_cnc/Lemniscate-v0", 2, seed=0)
    assert ours.unwrapped.vector_env.max_episode_steps == 100  # type: ignore[attr-defined]
    ours.reset()
    for t in range(1, 101):
        _, _, done, infos = ours.step(np.zeros((2, 2), np.float32))
        assert done.tolist() == [t == 100] * 2
    assert [info["TimeLimit.truncated"] for info in infos] == [True, True]
    assert [info["episode"]["l"] for info in infos] == [100, 100]


def test_normalized_equal_to_dummy_vec_env() -> None:
    ours, theirs = make_pair("gym_cnc/RandomTracking-v0", 5, {}, normalize=True)
    assert isinstance(ours, VecNormalize)
    run_side_by_side(ours, theirs, steps=200, seed=5)
    assert isinstance(theirs, VecNormalize)
    np.testing.assert_array_equal(ours.obs_rms.mean, theirs.obs_rms.mean)
    np.testing.assert_array_equal(ours.obs_rms.var, theirs.obs_rms.var)
    assert ours.obs_rms.count == theirs.obs_rms.count
    assert (ours.norm_obs, ours.norm_reward, ours.clip_obs) == (True, False, 10.0)


def test_vec_env_sanity() -> None:
    """What SB3's check_env checks of a single env, for the VecEnv: spaces, types, shapes."""
    venv = make_vec_env("gym_cnc/SquareObstacle-v0", 3, seed=0)
    single = gym.make("gym_cnc/SquareObstacle-v0")
    assert isinstance(venv, VecMonitor) and isinstance(venv.unwrapped, NumpyVecEnv)
    assert venv.num_envs == 3
    assert venv.observation_space == single.observation_space
    assert venv.action_space == single.action_space
    obs = venv.reset()
    assert isinstance(obs, np.ndarray) and obs.shape == (3, *single.observation_space.shape)
    assert all(single.observation_space.contains(row) for row in obs)
    for _ in range(20):
        actions = np.stack([venv.action_space.sample() for _ in range(3)])
        obs, reward, done, infos = venv.step(actions)
        assert obs.shape == (3, *single.observation_space.shape) and obs.dtype == np.float32
        assert all(single.observation_space.contains(row) for row in obs)
        assert reward.shape == (3,) and done.shape == (3,)
        assert isinstance(infos, list) and len(infos) == 3
        assert all(isinstance(info, dict) for info in infos)
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.full((3, 2), np.nan, np.float32))
    venv.close()
    single.close()


def test_attributes_and_methods_sb3_uses() -> None:
    ours, theirs = make_pair("gym_cnc/SquareObstacle-v0", 1, {"terminate_on_collision": False})
    ours.reset()
    theirs.reset()
    for _ in range(5):
        actions = np.zeros((N_ENVS, 2), np.float32)
        ours.step(actions)
        theirs.step(actions)
    # VecEnv.__init__ reads render_mode; the vector env does not render.
    assert ours.get_attr("render_mode") == [None] * N_ENVS
    assert ours.render_mode is None
    with pytest.warns(UserWarning, match="render_mode"):
        assert ours.render() is None
    assert ours.has_attr("terminate_on_collision") and not ours.has_attr("no_such_attribute")
    for name in ("terminate_on_collision", "reward_weights", "sensor_range", "observation_space"):
        assert ours.get_attr(name) == theirs.get_attr(name), name
    for name in ("state", "step_index"):
        np.testing.assert_allclose(ours.get_attr(name), theirs.get_attr(name), rtol=1e-12)
    assert ours.get_attr("step_index", indices=[1, -1]) == [5, 5]
    task, reference = ours.get_attr("task", indices=2)[0], theirs.get_attr("task", indices=2)[0]
    assert task.arena == reference.arena
    np.testing.assert_array_equal(task.reference.x, reference.reference.x)
    assert (
        ours.get_attr("scenario", 0)[0].initial_pose
        == theirs.get_attr("scenario", 0)[0].initial_pose
    )
    # evaluate_policy and VecMonitor ask for Monitor; the statistics come from VecMonitor.
    assert ours.env_is_wrapped(Monitor) == [False] * N_ENVS
    assert theirs.env_is_wrapped(Monitor) == [True] * N_ENVS
    assert is_vecenv_wrapped(ours, VecMonitor)
    rng = np.random.default_rng(0)
    drawn = ours.env_method("draw_scenario", rng, indices=0)[0]
    assert drawn.initial_pose == theirs.get_attr("base_scenario")[0].initial_pose
    for method in ("reset", "step", "render", "close"):
        with pytest.raises(AttributeError, match=method):
            ours.env_method(method)
    with pytest.raises(AttributeError, match="per-episode"):
        ours.get_attr("np_random")
    with pytest.raises(AttributeError, match="env_kwargs"):
        ours.set_attr("terminate_on_collision", True)
    with pytest.raises(IndexError):
        ours.get_attr("state", indices=N_ENVS)


def test_options_and_bad_input() -> None:
    venv = make_vec_env("gym_cnc/Lemniscate-v0", 2, seed=0, monitor=False)
    assert isinstance(venv, NumpyVecEnv)
    venv.set_options({"ignored": 1})  # the env ignores unknown options, as the single env
    venv.reset()
    venv.set_options([{"a": 1}, {"a": 2}])
    with pytest.raises(ValueError, match="same options"):
        venv.reset()
    venv.set_options({"reset_mask": np.array([True, False])})
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset()
    with pytest.raises(ValueError, match="vector_entry_point"):
        make_vec_env("Pendulum-v1", 2, seed=0)
    with pytest.raises(TypeError, match="TrackingVectorEnv"):
        NumpyVecEnv(gym.make_vec("gym_cnc/Lemniscate-v0", num_envs=2, vectorization_mode="sync"))
    with pytest.raises(ValueError, match="SAME_STEP"):  # SB3 resets within the step
        NumpyVecEnv(
            gym.make_vec(
                "gym_cnc/Lemniscate-v0", num_envs=2, vectorization_mode="vector_entry_point"
            )
        )
    assert isinstance(venv.vector_env, TrackingVectorEnv)


def _parameters(model: Any) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in model.policy.state_dict().items()}


def _assert_same_parameters(ours: Any, theirs: Any) -> None:
    mine, ref = _parameters(ours), _parameters(theirs)
    assert set(mine) == set(ref)
    for key in ref:
        assert torch.equal(mine[key], ref[key]), key


@pytest.mark.slow
def test_ppo_trains_to_identical_parameters() -> None:
    """PPO, 2048 steps with observation normalisation: the same weights on either VecEnv."""
    torch.set_num_threads(1)
    models = []
    for venv in make_pair("gym_cnc/SquareObstacle-v0", 0, {}, normalize=True):
        model = PPO(
            "MlpPolicy",
            venv,
            seed=0,
            device="cpu",
            n_steps=128,
            batch_size=128,
            n_epochs=2,
            policy_kwargs={"net_arch": [32, 32], "log_std_init": -2.0},
        )
        model.learn(2048)
        assert model.num_timesteps == 2048
        models.append(model)
    ours, theirs = models
    assert len(ours.ep_info_buffer) == len(theirs.ep_info_buffer) > 0
    _assert_same_parameters(ours, theirs)
    np.testing.assert_array_equal(ours.get_env().obs_rms.mean, theirs.get_env().obs_rms.mean)
    # evaluate_policy finds the VecMonitor on ours (and the Monitors on DummyVecEnv's copies).
    for model in models:
        model.get_env().training = False
    rewards = [evaluate_policy(m, m.get_env(), n_eval_episodes=4)[0] for m in models]
    assert rewards[0] == pytest.approx(rewards[1], rel=1e-5)


@pytest.mark.slow
def test_sac_trains_to_identical_parameters() -> None:
    """SAC, whose replay buffer reads terminal_observation and TimeLimit.truncated."""
    torch.set_num_threads(1)
    models = []
    for venv in make_pair("gym_cnc/Lemniscate-v0", 0, {"max_episode_steps": 20}, n=2):
        model = SAC(
            "MlpPolicy",
            venv,
            seed=0,
            device="cpu",
            learning_starts=100,
            batch_size=32,
            buffer_size=1000,
            policy_kwargs={"net_arch": [16, 16]},
        )
        model.learn(300)
        models.append(model)
    _assert_same_parameters(*models)
    buffers = [m.replay_buffer for m in models]
    for field in ("observations", "next_observations", "rewards", "dones", "timeouts"):
        np.testing.assert_array_equal(getattr(buffers[0], field), getattr(buffers[1], field))
