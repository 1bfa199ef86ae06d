"""Per-episode randomisation: the draws, their order and ranges, and the envs that use them."""

from __future__ import annotations

import dataclasses
import math
import pickle
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gym_cnc  # noqa: F401 - registers the ids
from gym_cnc import dynamics
from gym_cnc.env import TrackingEnv
from gym_cnc.random_env import RandomTrackingEnv
from gym_cnc.randomization import EpisodeRandomization, parse_randomization
from gym_cnc.scenario import build_scenario

ALL: dict[str, Any] = {
    "disturbance_phase": True,
    "disturbance_scale": (0.5, 2.0),
    "start_offset": (0.1, 0.05, 0.3),
}
BASE = build_scenario(
    obstacles=[[[1.2, 0.95], [1.35, 0.95], [1.35, 1.05], [1.2, 1.05]]],
    initial_pose=(0.75, -0.25, math.pi / 2),
    disturbance={"mode": "velocity", "amplitude": (0.01, 0.02)},
)
ENV_ID = "gym_cnc/LemniscateObstacle-v0"


def rollout(env: gym.Env, seed: int | None, steps: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """Observations and rewards of ``steps`` fixed actions after ``reset(seed=seed)``."""
    actions = np.random.default_rng(1).uniform(-0.1, 0.1, (steps, 2)).astype(np.float32)
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards)


# ---------------------------------------------------------------------------------------------
# The draws


def test_defaults_draw_nothing() -> None:
    r = EpisodeRandomization()
    assert not r.active
    assert r.start_reach == 0.0
    assert parse_randomization(None) == r


@pytest.mark.parametrize(
    "fields",
    [
        {"disturbance_phase": True},
        {"disturbance_scale": (1.0, 1.5)},
        {"disturbance_scale": (0.0, 0.0)},
        {"start_offset": (0.0, 0.0, 0.1)},
    ],
)
def test_each_option_alone_is_active(fields: dict[str, Any]) -> None:
    assert EpisodeRandomization(**fields).active


def test_apply_follows_the_documented_order() -> None:
    drawn = EpisodeRandomization(**ALL).apply(BASE, np.random.default_rng(4))
    u = np.random.default_rng(4).random(5)
    scale = 0.5 + 1.5 * u[1]
    assert drawn.disturbance.phase == pytest.approx(2 * math.pi * u[0], rel=1e-15)
    assert drawn.disturbance.amplitude == pytest.approx((0.01 * scale, 0.02 * scale), rel=1e-15)
    x, y, theta = BASE.initial_pose
    expected = (x + 0.1 * (2 * u[2] - 1), y + 0.05 * (2 * u[3] - 1), theta + 0.3 * (2 * u[4] - 1))
    assert drawn.initial_pose == pytest.approx(expected, rel=1e-15)
    assert all(type(p) is float for p in drawn.initial_pose)
    assert type(drawn.disturbance.phase) is float
    # Only the disturbance and the start change.
    assert drawn.reference is BASE.reference and drawn.obstacles is BASE.obstacles
    assert drawn.robot is BASE.robot and drawn.nominal_robot is BASE.nominal_robot
    assert drawn.control_dt == BASE.control_dt
    assert (drawn.disturbance.mode, drawn.disturbance.frequency) == ("velocity", 2.0)
    assert BASE.initial_pose == (0.75, -0.25, math.pi / 2)  # the base is not changed


@pytest.mark.parametrize("settings", [{}, {"disturbance_phase": True}, ALL])
def test_apply_draws_five_values_whatever_the_settings(settings: dict[str, Any]) -> None:
    rng = np.random.default_rng(9)
    EpisodeRandomization(**settings).apply(BASE, rng)
    reference = np.random.default_rng(9)
    reference.random(5)
    assert rng.random() == reference.random()


def test_each_options_draws_do_not_depend_on_the_others() -> None:
    phase_only = EpisodeRandomization(disturbance_phase=True)
    scale_only = EpisodeRandomization(disturbance_scale=(0.5, 2.0))
    start_only = EpisodeRandomization(start_offset=(0.1, 0.05, 0.3))
    every = EpisodeRandomization(**ALL)
    for seed in range(20):
        full = every.apply(BASE, np.random.default_rng(seed))
        phase = phase_only.apply(BASE, np.random.default_rng(seed))
        scale = scale_only.apply(BASE, np.random.default_rng(seed))
        start = start_only.apply(BASE, np.random.default_rng(seed))
        assert phase.disturbance.phase == full.disturbance.phase
        assert phase.disturbance.amplitude == BASE.disturbance.amplitude
        assert scale.disturbance.amplitude == full.disturbance.amplitude
        assert scale.disturbance.phase == 0.0
        assert start.initial_pose == full.initial_pose
        assert start.disturbance == BASE.disturbance
        assert phase.initial_pose == scale.initial_pose == BASE.initial_pose


def test_draws_stay_in_their_documented_ranges() -> None:
    r = EpisodeRandomization(**ALL)
    x, y, theta = BASE.initial_pose
    draws = [r.apply(BASE, np.random.default_rng(seed)) for seed in range(2000)]
    phase = np.array([d.disturbance.phase for d in draws])
    scale = np.array([d.disturbance.amplitude for d in draws]) / BASE.disturbance.amplitude
    pose = np.array([d.initial_pose for d in draws]) - (x, y, theta)
    assert phase.min() >= 0.0 and phase.max() < 2 * math.pi
    np.testing.assert_allclose(scale[:, 0], scale[:, 1], rtol=1e-14)
    assert scale.min() >= 0.5 - 1e-15 and scale.max() <= 2.0 + 1e-15
    for j, half in enumerate(ALL["start_offset"]):
        assert np.abs(pose[:, j]).max() <= half
    # They cover the ranges (2000 uniform draws leave no gap of 1 %).
    assert phase.min() < 0.06 and phase.max() > 2 * math.pi - 0.06
    assert scale.min() < 0.52 and scale.max() > 1.98
    assert pose[:, 0].min() < -0.098 and pose[:, 0].max() > 0.098


# ---------------------------------------------------------------------------------------------
# Validation


@pytest.mark.parametrize(
    ("fields", "error", "match"),
    [
        ({"disturbance_phase": 1}, TypeError, r"disturbance_phase.*1"),
        ({"disturbance_phase": "yes"}, TypeError, "disturbance_phase"),
        ({"disturbance_scale": 2.0}, TypeError, r"disturbance_scale.*2\.0"),
        ({"disturbance_scale": "ab"}, TypeError, "disturbance_scale"),
        ({"disturbance_scale": (1.0, "x")}, TypeError, "disturbance_scale"),
        ({"disturbance_scale": (1.0, True)}, TypeError, "disturbance_scale"),
        ({"disturbance_scale": (1.0,)}, ValueError, r"disturbance_scale.*2 finite"),
        ({"disturbance_scale": (2.0, 1.0)}, ValueError, r"0 <= lo <= hi.*\(2\.0, 1\.0\)"),
        ({"disturbance_scale": (-0.5, 1.0)}, ValueError, "0 <= lo <= hi"),
        ({"disturbance_scale": (1.0, math.inf)}, ValueError, "disturbance_scale"),
        ({"start_offset": (0.1, 0.1)}, ValueError, r"start_offset.*3 finite"),
        ({"start_offset": (0.1, -0.1, 0.0)}, ValueError, r"start_offset must be >= 0"),
        ({"start_offset": (0.1, math.nan, 0.0)}, ValueError, "start_offset"),
        ({"start_offset": None}, TypeError, "start_offset"),
    ],
)
def test_bad_fields_name_the_field(fields: dict[str, Any], error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        EpisodeRandomization(**fields)
    with pytest.raises(error, match=match):  # the same through a mapping and through the env
        TrackingEnv(randomize=fields)


def test_fields_are_stored_as_plain_values() -> None:
    r = parse_randomization(
        {
            "disturbance_phase": np.bool_(True),
            "disturbance_scale": [np.float32(0.5), 2],
            "start_offset": np.array([0.1, 0.0, 0.2]),
        }
    )
    assert r.disturbance_phase is True
    assert r.disturbance_scale == (0.5, 2.0)
    assert r.start_offset == (0.1, 0.0, 0.2)
    assert all(type(v) is float for v in (*r.disturbance_scale, *r.start_offset))
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.disturbance_phase = False  # type: ignore[misc]


def test_parse_randomization_variants_and_errors() -> None:
    r = EpisodeRandomization(disturbance_phase=True)
    assert parse_randomization(r) is r
    assert parse_randomization({"disturbance_phase": True}) == r
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['phase'\].*'disturbance_phase'"):
        parse_randomization({"phase": True})
    with pytest.raises(TypeError, match="randomize must be"):
        parse_randomization("phase")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="randomize must be"):
        gym.make(ENV_ID, randomize=True)


def test_a_start_offset_that_could_reach_an_obstacle_is_rejected() -> None:
    # The paper's lemniscate obstacle lies about 1.2 m from its start.
    TrackingEnv(obstacles=BASE.obstacles, randomize={"start_offset": (0.5, 0.5, 0.0)})
    with pytest.raises(ValueError, match=r"randomize\.start_offset.*initial_pose"):
        TrackingEnv(
            obstacles=BASE.obstacles,
            initial_pose=(1.0, 1.0, 0.0),
            randomize={"start_offset": (0.2, 0.0, 0.0)},
        )


# ---------------------------------------------------------------------------------------------
# The environments


def test_gym_make_a_registered_id_with_randomize() -> None:
    env = gym.make(ENV_ID, randomize=ALL)
    _, info = env.reset(seed=5)
    drawn = env.unwrapped.scenario
    assert drawn is not env.unwrapped.base_scenario
    np.testing.assert_allclose(info["pose"][:2], drawn.initial_pose[:2])
    assert env.unwrapped.task.initial_pose == drawn.initial_pose
    assert drawn.disturbance.phase != 0.0
    assert env.spec is not None and env.spec.max_episode_steps == 100
    # Without randomize the registered id is deterministic: the base scenario every time.
    plain = gym.make(ENV_ID).unwrapped
    plain.reset(seed=5)
    assert plain.scenario is plain.base_scenario
    assert plain.draw_scenario(np.random.default_rng(0)) is plain.base_scenario


@pytest.mark.parametrize("env_class", [TrackingEnv, RandomTrackingEnv])
def test_any_episode_reruns_alone(env_class: type[TrackingEnv]) -> None:
    """Episodes 0..9 of one env equal each episode run in a fresh env with its seed."""
    kwargs: dict[str, Any] = {"randomize": ALL}
    if env_class is TrackingEnv:
        kwargs["obstacles"] = BASE.obstacles
    env = env_class(**kwargs)
    in_sequence = [rollout(env, seed) for seed in range(10)]
    for seed, (observations, rewards) in enumerate(in_sequence):
        alone = rollout(env_class(**kwargs), seed)
        np.testing.assert_array_equal(observations, alone[0])
        np.testing.assert_array_equal(rewards, alone[1])


def test_different_seeds_draw_different_episodes() -> None:
    env = gym.make(ENV_ID, randomize=ALL).unwrapped
    drawn = []
    for seed in range(10):
        env.reset(seed=seed)
        drawn.append((env.scenario.disturbance.phase, env.scenario.initial_pose))
    assert len({phase for phase, _ in drawn}) == 10
    assert len({pose for _, pose in drawn}) == 10


def test_the_drawn_disturbance_is_the_one_simulated() -> None:
    env = TrackingEnv(disturbance={"mode": "velocity", "amplitude": 0.05}, randomize=ALL)
    env.reset(seed=2)
    state = tuple(env.state)
    action = np.array((0.2, 0.1), dtype=np.float32)
    env.step(action)
    disturbance = env.scenario.disturbance
    assert disturbance.phase != 0.0 and disturbance.amplitude != (0.05, 0.05)
    expected = dynamics.step(
        state,  # type: ignore[arg-type]
        (float(action[0]) * 0.25, float(action[1]) * 0.25),
        0.0,
        env.scenario.robot,
        disturbance,
        dynamics.Quadrature.make(0.5),
    )
    np.testing.assert_array_equal(env.state, expected)
    # The phase alone changes the episode: same start, other phase, other path.
    a = rollout(TrackingEnv(randomize={"disturbance_phase": True}), 0)
    b = rollout(TrackingEnv(randomize={"disturbance_phase": True}), 1)
    assert np.abs(a[0][1:, :2] - b[0][1:, :2]).max() > 1e-4
    np.testing.assert_array_equal(a[0][0], b[0][0])


@pytest.mark.parametrize("env_class", [TrackingEnv, RandomTrackingEnv])
def test_draws_never_compound_across_resets(env_class: type[TrackingEnv]) -> None:
    randomize = {"disturbance_scale": (0.5, 0.5), "start_offset": (0.1, 0.1, 0.2)}
    env = env_class(randomize=randomize)
    base = env.base_scenario
    env.reset(seed=0)
    first = env.scenario
    for _ in range(30):
        env.reset()
        assert env.scenario.disturbance.amplitude == (0.005, 0.005)  # never 0.0025, ...
        if env_class is TrackingEnv:
            offset = np.subtract(env.scenario.initial_pose, base.initial_pose)
            assert np.all(np.abs(offset) <= (0.1, 0.1, 0.2))
    assert env.base_scenario is base
    assert base.disturbance.amplitude == (0.01, 0.01)
    env.reset(seed=0)
    assert env.scenario.initial_pose == first.initial_pose
    assert env.scenario.disturbance == first.disturbance


def test_random_tracking_draws_its_task_first_then_randomize() -> None:
    """The task draws do not move with randomize: the same references and obstacles."""
    plain, randomized = (
        RandomTrackingEnv(),
        RandomTrackingEnv(randomize={"disturbance_phase": True}),
    )
    for seed in range(5):
        plain.reset(seed=seed)
        randomized.reset(seed=seed)
        np.testing.assert_array_equal(plain.task.reference.x, randomized.task.reference.x)
        assert plain.task.initial_pose == randomized.task.initial_pose
        assert randomized.scenario.disturbance.phase != 0.0


@pytest.mark.parametrize("env_id", [ENV_ID, "gym_cnc/RandomTracking-v0"])
def test_gymnasium_check_env_without_warnings(env_id: str) -> None:
    env = gym.make(env_id, randomize=ALL)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", [ENV_ID, "gym_cnc/RandomTracking-v0"])
def test_sb3_check_env_without_warnings(env_id: str) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(gym.make(env_id, randomize=ALL).unwrapped, warn=True)


def test_pickle_round_trip() -> None:
    env = gym.make(ENV_ID, randomize=ALL).unwrapped
    env.reset(seed=3)
    for _ in range(5):
        env.step(np.array([0.01, 0.02], dtype=np.float32))
    clone = pickle.loads(pickle.dumps(env))
    assert clone.randomization == env.randomization
    a = np.array([0.03, -0.01], dtype=np.float32)
    out1, out2 = env.step(a), clone.step(a)
    np.testing.assert_array_equal(out1[0], out2[0])
    assert out1[1] == out2[1]
    # The generator travels too: the next unseeded episode is the same draw.
    env.reset()
    clone.reset()
    assert env.scenario.initial_pose == clone.scenario.initial_pose
    assert env.scenario.disturbance == clone.scenario.disturbance
