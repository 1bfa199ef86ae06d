"""The registered ids: their specs hold plain values, serialise, compare and remake the env."""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec

import gym_cnc
from gym_cnc.registration import ENV_IDS

PLAIN = (str, int, float, bool, type(None))


def _plain(value: Any) -> bool:
    """A JSON value as ``json.loads`` returns it: no tuple, no array, no object."""
    if isinstance(value, list):
        return all(_plain(v) for v in value)
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in value.items())
    return isinstance(value, PLAIN)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_registered_kwargs_are_plain_values(env_id: str) -> None:
    spec = gym.spec(env_id)
    assert _plain(spec.kwargs), spec.kwargs


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_spec_survives_json_and_compares_equal(env_id: str) -> None:
    spec = gym.spec(env_id)
    assert gym.spec(env_id) == spec
    assert EnvSpec.from_json(spec.to_json()) == spec
    assert dataclasses.replace(spec, kwargs=dict(spec.kwargs)) == spec


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_make_from_the_env_spec_gives_the_same_env(env_id: str) -> None:
    env = gym.make(env_id)
    again = gym.make(env.spec)
    assert again.spec == env.spec
    first, _ = env.reset(seed=3)
    second, _ = again.reset(seed=3)
    np.testing.assert_array_equal(first, second)
    action = np.full(env.action_space.shape, 0.1, dtype=np.float32)
    np.testing.assert_array_equal(env.step(action)[0], again.step(action)[0])
    env.close()
    again.close()


@pytest.mark.parametrize(
    ("env_id", "shape"), [("LemniscateObstacle", "lemniscate"), ("SquareObstacle", "square")]
)
def test_paper_obstacles_stay_arrays_and_are_the_registered_ones(env_id: str, shape: str) -> None:
    obstacle = gym_cnc.PAPER_OBSTACLES[shape]
    assert isinstance(obstacle, np.ndarray) and obstacle.shape == (4, 2)
    registered = gym.spec(f"gym_cnc/{env_id}-v0").kwargs["obstacles"]
    np.testing.assert_array_equal(np.asarray(registered), obstacle[None])
    env = gym.make(f"gym_cnc/{env_id}-v0")
    np.testing.assert_array_equal(env.unwrapped.base_scenario.obstacles.polygons[0], obstacle)
    env.close()
