"""The evaluation helpers and the evaluate command."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from baselines.evaluate import Args, main
from gym_cnc.evaluation import Episode, metrics
from gym_cnc.trajectories import Reference


def _episode() -> Episode:
    return Episode(
        time=np.array([0.0, 0.5, 1.0]),
        pose=np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 3.0], [2.0, 1.0, 0.0]]),
        reference_pose=np.array([[0.0, 1.0, 0.0], [1.0, 0.0, -3.0], [2.0, 1.0, 0.0]]),
        torque=np.array([[0.1, -0.2], [0.3, 0.2]]),
        velocity=np.array([[0.0, 0.0], [0.2, -1.0], [0.4, 0.5]]),
        wheel_speed=np.zeros((3, 2)),
        clearance=np.array([0.5, 0.0, 0.2]),
        collided=np.array([False, True, False]),
        compute_time=np.array([1e-3, 3e-3]),
        actions=np.zeros((2, 2)),
        truncated=True,
    )


def test_metrics_by_hand() -> None:
    m = metrics(_episode())
    assert m["mse_x"] == pytest.approx(0.0)
    assert m["mse_y"] == pytest.approx(1.0 / 3.0)
    assert m["mse_theta"] == pytest.approx((2.0 * math.pi - 6.0) ** 2 / 3.0)  # wrapped
    assert m["collision_steps"] == 1.0 and m["collided"] == 1.0
    assert m["min_clearance"] == 0.0
    assert m["peak_torque"] == pytest.approx(0.3)
    assert m["rms_torque"] == pytest.approx(math.sqrt((0.01 + 0.04 + 0.09 + 0.04) / 4))
    assert m["torque_smoothness"] == pytest.approx(0.2**2 + 0.4**2)
    assert m["mean_speed"] == pytest.approx(0.2)
    assert m["peak_angular_speed"] == pytest.approx(1.0)
    assert m["median_compute_s"] == pytest.approx(2e-3)
    assert m["steps"] == 2.0 and m["truncated"] == 1.0


def test_metrics_against_another_reference() -> None:
    ref = Reference(
        "r",
        0.5,
        np.array([0.0, 1.0, 2.0]),
        np.array([0.0, 0.0, 0.0]),
        np.zeros(3),
        np.ones(3),
        np.zeros(3),
    )
    m = metrics(_episode(), ref)
    assert m["replanned_mse_x"] == pytest.approx(0.0)
    assert m["replanned_mse_y"] == pytest.approx(1.0 / 3.0)


def test_evaluate_writes_json_and_csv(tmp_path: Path) -> None:
    js, tr = tmp_path / "m.json", tmp_path / "t.csv"
    main(
        Args(
            policy="cognitive",
            env="gym_cnc/LemniscateObstacle-v0",
            episodes=1,
            seed=0,
            json=str(js),
            trajectory=str(tr),
        )
    )
    data = json.loads(js.read_text())
    assert data["mean"]["collided"] == 0.0 and "replanned_mse_x" in data["mean"]
    with open(tr) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 101
    assert {"time", "x", "x_ref", "x_replanned", "tau_left", "wheel_right"} <= set(rows[0])


def test_evaluate_unknown_policy() -> None:
    with pytest.raises(ValueError, match="valid names"):
        main(Args(policy="nope"))


def test_episodes_of_the_cognitive_policy_follow_the_seed() -> None:
    """Episode i uses PSO seed seed + i, as the comparison does: a 2-episode run = 2 runs."""
    both = main(Args(policy="cognitive", env="gym_cnc/SquareObstacle-v0", episodes=2, seed=3))
    for i, seed in enumerate((3, 4)):
        one = main(Args(policy="cognitive", env="gym_cnc/SquareObstacle-v0", episodes=1, seed=seed))
        assert both["episodes"][i]["replanned_mse_y"] == one["episodes"][0]["replanned_mse_y"]
    assert both["episodes"][0]["replanned_mse_y"] != both["episodes"][1]["replanned_mse_y"]


def test_an_rl_policy_is_evaluated_in_its_models_action_mode() -> None:
    """The shipped PPO commands velocities: evaluate builds the env in that mode by itself."""
    from baselines.evaluate import _environment
    from baselines.rl import policy as rl

    mode = rl.model_action_mode(rl.read_metadata(rl.shipped_model_dir("ppo", "gym_cnc/Square-v0")))
    env, _ = _environment(Args(policy="ppo", env="gym_cnc/Square-v0"))
    assert env.unwrapped.action_mode == mode
    env, _ = _environment(Args(policy="ppo", scenario="square-obstacle"))
    assert env.unwrapped.action_mode == mode
    env, _ = _environment(Args(policy="backstepping", env="gym_cnc/Square-v0"))
    assert env.unwrapped.action_mode.name == "torque"
    result = main(Args(policy="ppo", env="gym_cnc/Square-v0"))
    assert result["mean"]["truncated"] == 1.0  # the episode ran to the end
