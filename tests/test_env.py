"""The single environment: Gymnasium/SB3 compliance, determinism, rewards and bad input."""

from __future__ import annotations

import math
import pickle
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gym_cnc
from gym_cnc.dynamics import inverse_dynamics
from gym_cnc.env import TrackingEnv
from gym_cnc.registration import ENV_IDS
from gym_cnc.rewards import REWARD_TERMS

INFO_KEYS = ("pose", "reference_pose", "time", "torque", "velocity", "collided", "clearance")


def tracking_action(env: TrackingEnv) -> np.ndarray:
    """A plain kinematic back-stepping tracker (eq. 12) with velocity-error feedback."""
    x, y, theta, v, omega = env.state
    k = env.step_index
    ref = env.task.reference
    kn = min(k + 1, ref.num_samples - 1)
    dx, dy = ref.x[k] - x, ref.y[k] - y
    e_x = math.cos(theta) * dx + math.sin(theta) * dy
    e_y = -math.sin(theta) * dx + math.cos(theta) * dy
    e_th = math.remainder(ref.theta[k] - theta, 2 * math.pi)
    v_c = ref.v[kn] * math.cos(e_th) + 1.0 * e_x
    w_c = ref.omega[kn] + ref.v[kn] * (8.0 * e_y + 3.0 * math.sin(e_th))
    dt = env.task.control_dt
    tau = inverse_dynamics((v_c - v) / dt, (w_c - omega) / dt, env.task.robot)
    return np.clip(np.array(tau) / env.task.robot.torque_limit, -1, 1).astype(np.float32)


def rollout(env: gym.Env, policy, seed: int = 0):
    obs, info = env.reset(seed=seed)
    observations, rewards, infos = [obs], [], [info]
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(env.unwrapped))
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            return np.array(observations), np.array(rewards), infos, terminated, truncated


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_check_env_without_warnings(env_id: str) -> None:
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env_without_warnings(env_id: str) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(gym.make(env_id).unwrapped, warn=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_info_on_reset_and_step(env_id: str) -> None:
    env = gym.make(env_id)
    _, info = env.reset(seed=1)
    assert set(INFO_KEYS) <= set(info)
    _, _, _, _, info = env.step(env.action_space.sample())
    assert set(INFO_KEYS) <= set(info)
    assert {f"reward_{t}" for t in REWARD_TERMS} <= set(info)
    assert info["time"] == pytest.approx(env.unwrapped.task.control_dt)
    assert info["torque"].shape == (2,) and info["pose"].shape == (3,)


def test_episode_lengths_and_truncation() -> None:
    for env_id, steps in (("gym_cnc/Lemniscate-v0", 100), ("gym_cnc/Square-v0", 64)):
        _, rewards, infos, terminated, truncated = rollout(gym.make(env_id), tracking_action)
        assert len(rewards) == steps and truncated and not terminated
        assert infos[-1]["time"] == pytest.approx(steps * 0.5)


def test_paper_initial_poses() -> None:
    _, info = gym.make("gym_cnc/LemniscateObstacle-v0").reset(seed=0)
    np.testing.assert_allclose(info["pose"], [0.75, -0.25, math.pi / 2])
    np.testing.assert_allclose(info["reference_pose"][:2], [0.75, 0.0], atol=1e-12)
    _, info = gym.make("gym_cnc/SquareObstacle-v0").reset(seed=0)
    np.testing.assert_allclose(info["pose"], [0.0, -0.1, 0.0])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_episode(env_id: str) -> None:
    rng = np.random.default_rng(7)
    actions = rng.uniform(-0.05, 0.05, size=(200, 2)).astype(np.float32)

    def run(seed: int) -> tuple[np.ndarray, np.ndarray]:
        env = gym.make(env_id)
        obs, _ = env.reset(seed=seed)
        obs_list, rew = [obs], []
        for a in actions:
            obs, r, term, trunc, _ = env.step(a)
            obs_list.append(obs)
            rew.append(r)
            if term or trunc:
                obs, _ = env.reset()
                obs_list.append(obs)
        return np.array(obs_list), np.array(rew)

    o1, r1 = run(3)
    o2, r2 = run(3)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)


def test_random_tracking_draws_different_tasks() -> None:
    env = gym.make("gym_cnc/RandomTracking-v0")
    env.reset(seed=0)
    first = env.unwrapped.task
    env.reset(seed=1)
    second = env.unwrapped.task
    assert first.reference.name != second.reference.name or not np.array_equal(
        first.reference.x, second.reference.x
    )


def test_pickle_round_trip() -> None:
    env = gym.make("gym_cnc/LemniscateObstacle-v0").unwrapped
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([0.01, 0.02], dtype=np.float32))
    clone = pickle.loads(pickle.dumps(env))
    a = np.array([0.03, -0.01], dtype=np.float32)
    out1, out2 = env.step(a), clone.step(a)
    np.testing.assert_array_equal(out1[0], out2[0])
    assert out1[1] == out2[1]


def test_reward_terms_add_up() -> None:
    env = gym.make("gym_cnc/SquareObstacle-v0")
    env.reset(seed=0)
    for _ in range(20):
        _, reward, term, trunc, info = env.step(env.action_space.sample())
        assert reward == pytest.approx(sum(info[f"reward_{t}"] for t in REWARD_TERMS), abs=1e-12)
        if term or trunc:
            break


def test_spinning_and_circling_score_worse_than_tracking() -> None:
    def spin(_env: TrackingEnv) -> np.ndarray:
        return np.array([-0.2, 0.2], dtype=np.float32)

    def circle(env: TrackingEnv) -> np.ndarray:  # drive a tight circle near the start
        v, omega = env.state[3], env.state[4]
        tau = inverse_dynamics((0.15 - v) / 0.5, (0.8 - omega) / 0.5, env.task.robot)
        return np.clip(np.array(tau) / env.task.robot.torque_limit, -1, 1).astype(np.float32)

    for env_id in ("gym_cnc/Lemniscate-v0", "gym_cnc/Square-v0"):
        returns = {
            name: rollout(gym.make(env_id), policy)[1].sum()
            for name, policy in (("track", tracking_action), ("spin", spin), ("circle", circle))
        }
        assert returns["track"] > 1.5 * max(returns["spin"], returns["circle"]), (env_id, returns)


def test_tracking_controller_tracks() -> None:
    _, _, infos, _, _ = rollout(gym.make("gym_cnc/Lemniscate-v0"), tracking_action)
    errors = np.array([i["tracking_error"] for i in infos[20:]])
    assert errors.max() < 0.1


def test_collision_terminates_and_is_penalised() -> None:
    # Drive straight into a wall placed ahead of the start.
    env = TrackingEnv(
        trajectory={"type": "waypoints", "points": [[0, 0, 0], [10, 1, 0]]},
        obstacles=[[[0.4, -0.5], [0.6, -0.5], [0.6, 0.5], [0.4, 0.5]]],
        disturbance=None,
    )
    env.reset(seed=0)
    for _ in range(40):
        _, _, terminated, _, info = env.step(np.array([0.005, 0.005], dtype=np.float32))
        if terminated:
            break
    assert terminated and info["collided"] and info["clearance"] <= 0
    assert info["reward_collision"] == -env.reward_weights.collision


def test_collision_without_termination() -> None:
    env = TrackingEnv(
        trajectory={"type": "waypoints", "points": [[0, 0, 0], [10, 1, 0]]},
        obstacles=[[[0.4, -0.5], [0.6, -0.5], [0.6, 0.5], [0.4, 0.5]]],
        disturbance=None,
        terminate_on_collision=False,
    )
    env.reset(seed=0)
    collided = False
    for _ in range(12):
        _, _, terminated, _, info = env.step(np.array([0.002, 0.002], np.float32))
        collided |= info["collided"]
        assert not terminated
    assert collided


def test_leaving_the_arena_terminates() -> None:
    env = TrackingEnv(trajectory="circle", disturbance=None, arena_margin=0.2)
    env.reset(seed=0)
    for _ in range(80):
        _, _, terminated, truncated, _ = env.step(np.array([1.0, 1.0], np.float32))
        if terminated or truncated:
            break
    assert terminated and not truncated


def test_range_sensor_sees_obstacle_ahead() -> None:
    env = TrackingEnv(
        trajectory={"type": "waypoints", "points": [[0, 0, 0], [10, 1, 0]]},
        obstacles=[[[0.5, -0.1], [0.7, -0.1], [0.7, 0.1], [0.5, 0.1]]],
        disturbance=None,
    )
    obs, _ = env.reset(seed=0)
    names = gym_cnc.env.observation_names(env.preview_steps, len(env.sensor_angles))
    ahead = obs[names.index("range2")]
    assert ahead == pytest.approx(0.5 / env.sensor_range, abs=1e-6)
    assert obs[names.index("range0")] == 1.0  # -90°: nothing there


def test_model_mismatch_task_reports_nominal_robot() -> None:
    env = gym.make("gym_cnc/Tracking-v0", robot={"mass": 0.78}, nominal_robot={"mass": 0.65})
    assert env.unwrapped.task.robot.mass == 0.65
    assert env.unwrapped.scenario.robot.mass == 0.78


def test_task_exposes_obstacle_vertices() -> None:
    task = gym.make("gym_cnc/LemniscateObstacle-v0").unwrapped.task
    assert len(task.obstacles.polygons) == 1
    assert task.obstacles.polygons[0].shape == (4, 2)
    assert task.reference.num_samples == 101


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_raises(bad: float) -> None:
    env = gym.make("gym_cnc/Lemniscate-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0.0, bad], dtype=np.float32))


def test_out_of_range_action_is_clipped() -> None:
    env = gym.make("gym_cnc/Lemniscate-v0")
    env.reset(seed=0)
    *_, info = env.step(np.array([5.0, -5.0], dtype=np.float32))
    limit = env.unwrapped.task.robot.torque_limit
    np.testing.assert_allclose(info["torque"], [limit, -limit])


def test_wrong_action_shape_raises() -> None:
    env = TrackingEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="two numbers"):
        env.step(np.zeros(3, dtype=np.float32))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"robot": {"mass": -1.0}}, "RobotParams.mass"),
        ({"robot": {"massa": 1.0}}, "unknown field 'massa'"),
        ({"control_dt": 0.0}, "control_dt"),
        ({"control_dt": -0.5}, "control_dt"),
        ({"obstacles": [[]]}, r"obstacles\[0\]"),
        ({"obstacles": [[[0, 0], [1, 1], [1, 0], [0, 1]]]}, "convex"),
        (
            {
                "initial_pose": (1.28, 1.0, 0.0),
                "obstacles": [gym_cnc.PAPER_OBSTACLES["lemniscate"]],
            },
            "initial_pose",
        ),
        ({"trajectory": "hyperbola"}, "trajectory type must be one of"),
        ({"disturbance": "wind"}, "disturbance must be one of"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"sensor_range": 0.0}, "sensor_range"),
    ],
)
def test_invalid_parameters_name_the_field(kwargs: dict, message: str) -> None:
    with pytest.raises((ValueError, TypeError), match=message):
        TrackingEnv(**kwargs)


def test_scenario_file(tmp_path) -> None:
    path = tmp_path / "scene.yaml"
    path.write_text(
        "control_dt: 0.25\n"
        "trajectory: {type: circle, radius: 0.4, period: 20.0}\n"
        "obstacles:\n"
        "  - {type: rectangle, center: [0.4, 0.4], size: [0.1, 0.1]}\n"
        "initial_pose: [0.0, 0.05, 0.0]\n"
        "disturbance: none\n"
    )
    env = gym.make("gym_cnc/Tracking-v0", scenario=str(path))
    task = env.unwrapped.task
    assert task.control_dt == 0.25 and task.reference.num_samples == 81
    assert task.initial_pose == (0.0, 0.05, 0.0)
    assert not env.unwrapped.scenario.disturbance.active
    # Keywords override the file.
    env = gym.make("gym_cnc/Tracking-v0", scenario=str(path), disturbance="torque")
    assert env.unwrapped.scenario.disturbance.mode == "torque"


def test_scenario_file_errors(tmp_path) -> None:
    bad_key = tmp_path / "bad_key.yaml"
    bad_key.write_text("trajectory: square\nobstacle: []\n")
    with pytest.raises(ValueError, match=r"bad_key.yaml.*unknown key\(s\) \['obstacle'\]"):
        gym.make("gym_cnc/Tracking-v0", scenario=str(bad_key))
    broken = tmp_path / "broken.yaml"
    broken.write_text("trajectory: square\nobstacles: [[1, 2]\n")
    with pytest.raises(ValueError, match=r"broken.yaml.*line \d+, column \d+"):
        gym.make("gym_cnc/Tracking-v0", scenario=str(broken))


def _wall_ahead(**kwargs: Any) -> TrackingEnv:
    """A straight path into a wall 0.4 m ahead of the start (no disturbance), 30 s long."""
    return TrackingEnv(
        trajectory={"type": "waypoints", "points": [[0, 0, 0], [30, 1, 0]]},
        obstacles=[[[0.4, -0.5], [0.6, -0.5], [0.6, 0.5], [0.4, 0.5]]],
        disturbance=None,
        terminate_on_collision=False,
        **kwargs,
    )


def test_proximity_term_is_off_by_default() -> None:
    env = _wall_ahead()
    env.reset(seed=0)
    clearances = []
    for _ in range(30):
        _, reward, _, _, info = env.step(np.array([0.02, 0.02], dtype=np.float32))
        clearances.append(info["clearance"])
        assert info["reward_proximity"] == 0.0
        assert reward == sum(info[f"reward_{t}"] for t in REWARD_TERMS[:5])
    assert min(clearances) < 0.05  # the robot did come close


def test_proximity_term_follows_the_clearance() -> None:
    weight, scale = 2.0, 0.15
    env = _wall_ahead(reward_weights={"proximity": weight, "proximity_scale": scale})
    env.reset(seed=0)
    seen = {"far": 0, "near": 0, "contact": 0}
    for _ in range(40):
        _, reward, _, _, info = env.step(np.array([0.02, 0.02], dtype=np.float32))
        c = info["clearance"]
        expected = -weight * min(max(1.0 - c / scale, 0.0), 1.0) ** 2
        assert info["reward_proximity"] == pytest.approx(expected, rel=1e-12, abs=1e-15)
        assert reward == pytest.approx(sum(info[f"reward_{t}"] for t in REWARD_TERMS), abs=1e-12)
        seen["far" if c >= scale else "near" if c > 0 else "contact"] += 1
    assert all(seen.values()), seen  # approached from afar, came near, touched


@pytest.mark.parametrize(
    ("weights", "field"),
    [({"proximity": -1.0}, "proximity"), ({"proximity_scale": 0.0}, "proximity_scale")],
)
def test_bad_proximity_weights_name_the_field(weights: dict[str, float], field: str) -> None:
    with pytest.raises(ValueError, match=rf"RewardWeights\.{field}"):
        TrackingEnv(reward_weights=weights)
