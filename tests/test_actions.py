"""Action modes: torque (the paper's) and a commanded (v, omega) reached by a servo."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gym_cnc  # noqa: F401 - registers the ids
from gym_cnc.actions import ActionMode, parse_action_mode
from gym_cnc.dynamics import RobotParams
from gym_cnc.env import TrackingEnv, observation_names

ROBOT = RobotParams()


def test_parse_action_mode_forms() -> None:
    assert parse_action_mode(None) == ActionMode("torque")
    assert parse_action_mode("velocity") == ActionMode("velocity")
    assert parse_action_mode({"mode": "velocity", "max_speed": 0.3}) == ActionMode(
        "velocity", max_speed=0.3
    )
    mode = ActionMode("velocity", 0.2, 1.0)
    assert parse_action_mode(mode) is mode
    assert parse_action_mode(mode.to_dict()) == mode


@pytest.mark.parametrize(
    ("value", "error", "match"),
    [
        ("speed", ValueError, "action_mode must be one of"),
        ({"name": "velocity", "max_sped": 0.3}, ValueError, "unknown field.*max_sped"),
        ({"name": "velocity", "mode": "torque"}, ValueError, "both 'mode' and 'name'"),
        ({"name": "velocity", "max_speed": 0.0}, ValueError, "max_speed must be a finite"),
        ({"name": "velocity", "max_turn_rate": math.nan}, ValueError, "max_turn_rate"),
        ({"name": "velocity", "max_speed": True}, ValueError, "max_speed"),
        (3, TypeError, "action_mode must be a mode name"),
    ],
)
def test_bad_action_modes_name_the_field(value: object, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        parse_action_mode(value)  # type: ignore[arg-type]
    with pytest.raises(error, match=match):
        TrackingEnv(action_mode=value)  # type: ignore[arg-type]


def test_torque_mode_scales_by_the_limit_and_passes_the_action_through() -> None:
    torque, effort = ActionMode().torques((0.3, -1.0), (0.1, 0.2), ROBOT, ROBOT, 0.5)
    assert torque == (0.3 * ROBOT.torque_limit, -ROBOT.torque_limit)
    assert effort == (0.3, -1.0)  # no rounding through the limit


def test_velocity_servo_reaches_the_command_in_one_period() -> None:
    env = TrackingEnv(action_mode="velocity", disturbance="none")
    env.reset(seed=0)
    for command in [(0.5, 0.2), (0.25, -0.4), (-0.3, 0.0), (0.0, 0.6)]:
        _, _, _, _, info = env.step(np.array(command, dtype=np.float32))
        expected = (np.float32(command[0]) * 0.4, np.float32(command[1]) * 1.5)
        np.testing.assert_allclose(info["velocity"], expected, atol=1e-12)
        assert np.all(np.abs(info["torque"]) <= ROBOT.torque_limit)


def test_velocity_servo_saturates_with_priority_to_turning() -> None:
    mode = ActionMode("velocity", max_speed=50.0, max_turn_rate=5.0)  # beyond 23 m/s² · Ts
    limit = ROBOT.torque_limit
    # Far beyond the authority in both axes: all torque goes to turning.
    (tau_l, tau_r), (u_l, u_r) = mode.torques((1.0, 1.0), (0.0, 0.0), ROBOT, ROBOT, 0.5)
    assert (tau_l, tau_r) == (-limit, limit)
    assert (u_l, u_r) == (-1.0, 1.0)
    # A turn within reach keeps its torque difference; the speed takes what is left.
    omega_c = 0.5  # needs D = 0.5 / (0.5 * g_w) < 2 * limit
    (tau_l, tau_r), _ = mode.torques((1.0, omega_c / 5.0), (0.0, 0.0), ROBOT, ROBOT, 0.5)
    assert tau_r - tau_l == pytest.approx(omega_c / (0.5 * ROBOT.angular_gain))
    assert max(abs(tau_l), abs(tau_r)) == pytest.approx(limit)
    # Arrays (the vector env) give what floats give.
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (50, 2))
    velocity = rng.uniform(-0.5, 0.5, (50, 2))
    (bl, br), (el, er) = mode.torques(
        (actions[:, 0], actions[:, 1]), (velocity[:, 0], velocity[:, 1]), ROBOT, ROBOT, 0.5, xp=np
    )
    for i in range(50):
        (fl, fr), (gl, gr) = mode.torques(tuple(actions[i]), tuple(velocity[i]), ROBOT, ROBOT, 0.5)
        assert (bl[i], br[i], el[i], er[i]) == (fl, fr, gl, gr)
    assert np.all(np.abs(np.stack([bl, br])) <= limit * (1 + 1e-12))


def test_servo_uses_the_nominal_robot() -> None:
    heavy = ROBOT.scaled(1.2)
    env = TrackingEnv(action_mode="velocity", disturbance="none", robot=heavy, nominal_robot=ROBOT)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.5, 0.2], dtype=np.float32))
    # The servo's torques are sized for the lighter nominal robot: the heavy one falls short.
    v, omega = info["velocity"]
    assert v == pytest.approx(0.2 / 1.2) and omega == pytest.approx(0.3 / 1.2)


@pytest.mark.parametrize("env_id", ["gym_cnc/LemniscateObstacle-v0", "gym_cnc/Square-v0"])
def test_velocity_mode_equals_torque_mode_given_the_same_torques(env_id: str) -> None:
    """Replaying the servo's torques in torque mode gives the same episode and rewards."""
    velocity = gym.make(env_id, action_mode="velocity")
    torque = gym.make(env_id)
    obs_v, _ = velocity.reset(seed=4)
    obs_t, _ = torque.reset(seed=4)
    rng = np.random.default_rng(1)
    limit = ROBOT.torque_limit
    for t in range(60):
        command = rng.uniform(-1.2, 1.2, 2).astype(np.float32)  # some out of range: clipped
        obs_v, r_v, te_v, tr_v, info_v = velocity.step(command)
        obs_t, r_t, te_t, tr_t, info_t = torque.step(info_v["torque"] / limit)
        np.testing.assert_allclose(info_t["torque"], info_v["torque"], rtol=1e-15, err_msg=t)
        np.testing.assert_allclose(info_t["pose"], info_v["pose"], rtol=1e-12, atol=1e-12)
        # Everything but the previous-action entries (the command here, the torque there).
        keep = np.r_[0:8, 10 : obs_v.shape[0]]
        np.testing.assert_allclose(obs_t[keep], obs_v[keep], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(obs_v[8:10], np.clip(command, -1, 1))
        assert r_t == pytest.approx(r_v, rel=1e-9, abs=1e-12)
        assert (te_t, tr_t) == (te_v, tr_v)
        if te_v or tr_v:
            break


def test_velocity_mode_spaces_names_and_check_env() -> None:
    env = TrackingEnv(action_mode="velocity")
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    assert env.action_mode.labels == ("command_v", "command_omega")
    names = observation_names(env.preview_steps, len(env.sensor_angles), env.action_mode.labels)
    assert names[8:10] == ["command_v", "command_omega"] and len(names) == 21
    check_env(
        gym.make("gym_cnc/SquareObstacle-v0", action_mode="velocity").unwrapped,
        skip_render_check=True,
    )
    with pytest.raises(ValueError, match=r"command_v, command_omega"):
        env.reset(seed=0)
        env.step("fast")


def test_random_commands_keep_episodes_long() -> None:
    """Why the mode exists: random torques end episodes in a few steps, commands do not."""
    lengths = {}
    for mode in ("torque", "velocity"):
        env = gym.make("gym_cnc/Lemniscate-v0", action_mode=mode)
        env.action_space.seed(0)
        steps = []
        for seed in range(10):
            env.reset(seed=seed)
            k, done = 0, False
            while not done:
                _, _, terminated, truncated, _ = env.step(env.action_space.sample())
                k, done = k + 1, terminated or truncated
            steps.append(k)
        lengths[mode] = float(np.median(steps))
    assert lengths["torque"] <= 6 and lengths["velocity"] >= 50, lengths


def test_scenario_file_sets_the_action_mode(tmp_path: Path) -> None:
    path = tmp_path / "scenario.yaml"
    path.write_text("trajectory: square\naction_mode: {name: velocity, max_speed: 0.3}\n")
    env = TrackingEnv(scenario=path)
    assert env.action_mode == ActionMode("velocity", max_speed=0.3)
    assert TrackingEnv(scenario=path, action_mode="torque").action_mode.name == "torque"
    path.write_text("action_mode: speed\n")
    with pytest.raises(ValueError, match="action_mode must be one of"):
        TrackingEnv(scenario=path)


def test_scripted_controllers_refuse_a_velocity_mode_env() -> None:
    from baselines import make_policy

    env = gym.make("gym_cnc/Lemniscate-v0", action_mode="velocity")
    for name in ("cognitive", "cognitive-literal", "backstepping"):
        with pytest.raises(ValueError, match=f"{name} outputs wheel torques"):
            make_policy(name, env)
