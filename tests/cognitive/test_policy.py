"""The composed controllers: interface, determinism and a performance floor (NOTES.md §7)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gym_cnc  # noqa: F401
from baselines.policies import make_policy
from gym_cnc.evaluation import metrics, rollout

# Measured at seed 0 (env reference): cognitive LemniscateObstacle (0.0002, 0.0023, 0.0435),
# SquareObstacle (0.0012, 0.0027, 0.0680); backstepping Lemniscate (0.0002, 0.0013, 0.0025),
# Square (0.0007, 0.0013, 0.0126). Floors are about 3-5x these.
FLOORS = {
    ("cognitive", "gym_cnc/LemniscateObstacle-v0"): (0.002, 0.01, 0.15),
    ("cognitive", "gym_cnc/SquareObstacle-v0"): (0.005, 0.01, 0.2),
    ("backstepping", "gym_cnc/Lemniscate-v0"): (0.002, 0.005, 0.01),
    ("backstepping", "gym_cnc/Square-v0"): (0.003, 0.005, 0.05),
}


@pytest.mark.parametrize(("name", "env_id"), sorted(FLOORS))
def test_performance_floor(name: str, env_id: str) -> None:
    env = gym.make(env_id)
    policy = make_policy(name, env)
    m = metrics(rollout(env, policy, seed=0), getattr(policy, "reference", None))
    assert m["collided"] == 0.0
    assert m["truncated"] == 1.0  # ran to the end of the reference
    fx, fy, ft = FLOORS[(name, env_id)]
    assert m["mse_x"] < fx and m["mse_y"] < fy and m["mse_theta"] < ft, m
    assert m["median_compute_s"] < 2e-3


def test_cognitive_replans_around_obstacle() -> None:
    env = gym.make("gym_cnc/LemniscateObstacle-v0")
    policy = make_policy("cognitive", env)
    m = metrics(rollout(env, policy, seed=0), policy.reference)
    assert policy.reference is not env.unwrapped.task.reference  # type: ignore[attr-defined]
    assert m["replanned_mse_y"] < m["mse_y"]  # it follows the detour, not the original


def test_unknown_name_lists_valid_ones() -> None:
    env = gym.make("gym_cnc/Lemniscate-v0")
    with pytest.raises(ValueError, match="backstepping, cognitive, cognitive-literal"):
        make_policy("nope", env)


@pytest.mark.parametrize("name", ["cognitive", "cognitive-literal", "backstepping"])
def test_predict_interface(name: str) -> None:
    env = gym.make("gym_cnc/Lemniscate-v0")
    policy = make_policy(name, env)
    obs, _ = env.reset(seed=0)
    state = object()
    action, out = policy.predict(obs, state=state, episode_start=np.array([True]))
    assert out is state
    assert action.dtype == np.float32 and action.shape == (2,)
    assert np.all(np.abs(action) <= 1.0)


@pytest.mark.parametrize("name", ["cognitive", "backstepping"])
def test_deterministic(name: str) -> None:
    runs = []
    for _ in range(2):
        env = gym.make("gym_cnc/SquareObstacle-v0")
        runs.append(rollout(env, make_policy(name, env), seed=0).actions)
    np.testing.assert_array_equal(runs[0], runs[1])


def test_episode_start_resets() -> None:
    env = gym.make("gym_cnc/Lemniscate-v0")
    policy = make_policy("cognitive", env)
    first = rollout(env, policy, seed=0).actions
    second = rollout(env, policy, seed=0).actions
    np.testing.assert_array_equal(first, second)
