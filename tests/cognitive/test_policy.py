"""The composed controllers: interface, determinism and a performance floor (docs/paper-notes.md
§7)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import gym_cnc  # noqa: F401
from baselines.cognitive.feedback import pole_placement_gains
from baselines.cognitive.planner import PlannerParams
from baselines.policies import make_policy
from gym_cnc import dynamics
from gym_cnc.evaluation import metrics, rollout
from gym_cnc.geometry import rectangle

# Regression floors, not targets: nothing is chosen by them (the defaults are chosen on the dev
# split, docs/controller.md). MSE (x, y, theta) against the env's reference with the defaults
# chosen on dev, reset seed 0, PSO seed 0: cognitive Lemniscate (0.00006, 0.00113, 0.00233),
# Square (0.00013, 0.00053, 0.01918), LemniscateObstacle (0.00006, 0.00294, 0.00432),
# SquareObstacle (0.00021, 0.00284, 0.04798) — with an obstacle mostly the planned detour's own
# distance from the path; backstepping Lemniscate (0.00016, 0.00128, 0.00250), Square (0.00069,
# 0.00130, 0.01259). Floors are about 3x these (or the earlier, looser floors).
FLOORS = {
    ("cognitive", "gym_cnc/Lemniscate-v0"): (0.0003, 0.004, 0.008),
    ("cognitive", "gym_cnc/Square-v0"): (0.0005, 0.002, 0.05),
    ("cognitive", "gym_cnc/LemniscateObstacle-v0"): (0.003, 0.03, 0.025),
    ("cognitive", "gym_cnc/SquareObstacle-v0"): (0.003, 0.02, 0.15),
    ("backstepping", "gym_cnc/Lemniscate-v0"): (0.0005, 0.004, 0.008),
    ("backstepping", "gym_cnc/Square-v0"): (0.002, 0.004, 0.04),
}
# Against the re-planned reference the cognitive policy follows, and the least clearance [m]:
# LemniscateObstacle (0.00006, 0.00113, 0.00241), 0.025 m; SquareObstacle (0.00021, 0.00056,
# 0.01464), 0.027 m. Floors about 3x the MSE and a third of the clearance.
REPLANNED_FLOORS = {
    ("cognitive", "gym_cnc/LemniscateObstacle-v0"): ((0.0006, 0.0034, 0.007), 0.008),
    ("cognitive", "gym_cnc/SquareObstacle-v0"): ((0.0008, 0.0017, 0.045), 0.009),
}


@pytest.mark.parametrize(("name", "env_id"), sorted(FLOORS))
def test_performance_floor(name: str, env_id: str) -> None:
    env = gym.make(env_id)
    policy = make_policy(name, env)
    episode = rollout(env, policy, seed=0)
    m = metrics(episode, policy.reference)  # the reference it followed (re-planned or not)
    assert m["collided"] == 0.0
    assert m["truncated"] == 1.0  # ran to the end of the reference
    fx, fy, ft = FLOORS[(name, env_id)]
    assert m["mse_x"] < fx and m["mse_y"] < fy and m["mse_theta"] < ft, m
    if (name, env_id) in REPLANNED_FLOORS:
        (rx, ry, rt), clearance = REPLANNED_FLOORS[(name, env_id)]
        assert m["replanned_mse_x"] < rx and m["replanned_mse_y"] < ry, m
        assert m["replanned_mse_theta"] < rt and m["min_clearance"] > clearance, m


def test_cognitive_replans_around_obstacle() -> None:
    env = gym.make("gym_cnc/LemniscateObstacle-v0")
    policy = make_policy("cognitive", env)
    m = metrics(rollout(env, policy, seed=0), policy.reference)
    assert policy.reference is not env.unwrapped.task.reference  # type: ignore[attr-defined]
    assert m["replanned_mse_y"] < m["mse_y"]  # it follows the detour, not the original


# The planner these mechanism tests were written for (the earlier defaults): a 0.10 m margin and
# windows extended by 8 samples. They test what the controller does with a given plan.
WIDE_PLANNER = PlannerParams(inflate=0.10, extend=8, smoothness=0.3)


def test_literal_law_cannot_take_the_square_detour() -> None:
    """Eq. 13 as printed (docs/paper-notes.md §4) cannot remove the robot's initial command offset:
    it drives on along y = -0.1 while the detour, planned from the robot's pose, bends down to
    pass below the box, and it hits the box's lower edge (y = -0.05) before reaching it."""
    env = gym.make("gym_cnc/SquareObstacle-v0")
    policy = make_policy("cognitive-literal", env, planner=WIDE_PLANNER)
    episode = rollout(env, policy, seed=0)
    assert episode.terminated and episode.collided[-1]
    steps = episode.steps
    assert np.all(policy.reference.y[1:steps] < -0.12)  # the plan: below the inflated box
    np.testing.assert_allclose(episode.pose[:, 1], -0.1, atol=0.01)  # the robot: straight on
    # The corrected law on the same plan follows it round.
    env = gym.make("gym_cnc/SquareObstacle-v0")
    corrected = make_policy("cognitive", env, planner=WIDE_PLANNER)
    episode = rollout(env, corrected, seed=0)
    np.testing.assert_allclose(corrected.reference.y[:steps], policy.reference.y[:steps])
    assert episode.truncated and not np.any(episode.collided)


# A straight line along +x, sample k at x = 0.0625 k (21 samples), with a 0.2 m box on its end
# (inflated by 0.10 m, samples 17..20 are inside: it stops at sample 16, x = 1.0) or on its
# first sample, the robot starting 0.3 m to the side (samples 0..3 inside: it holds its pose).
LINE = {"type": "waypoints", "points": [[0.0, 0.0, 0.0], [10.0, 1.25, 0.0]]}
BLOCKED: dict[str, tuple[dict[str, Any], str, int, tuple[float, float]]] = {
    "end": (
        {"obstacles": [rectangle((1.25, 0.0), (0.2, 0.2))]},
        "last reference sample is inside an obstacle",
        16,
        (1.0, 0.0),
    ),
    "first": (
        {"obstacles": [rectangle((0.0, 0.0), (0.2, 0.2))], "initial_pose": (0.0, -0.3, 0.0)},
        "first reference sample is inside an obstacle",
        0,
        (0.0, -0.3),
    ),
}


@pytest.mark.parametrize("case", sorted(BLOCKED))
def test_unavoidable_obstacle_falls_back_to_stopping_short(case: str) -> None:
    options, reason, sample, held = BLOCKED[case]
    env = gym.make("gym_cnc/Tracking-v0", trajectory=LINE, **options)
    policy = make_policy("cognitive", env, planner=WIDE_PLANNER)
    env.reset(seed=0)
    with pytest.warns(RuntimeWarning, match=f"re-planning failed \\(.*{reason}"):
        policy.reset()
    assert policy.fallback_sample == sample
    assert not policy.replan_result.ok
    reference = policy.reference
    original = env.unwrapped.task.reference  # type: ignore[attr-defined]
    assert reference.num_samples == original.num_samples
    np.testing.assert_array_equal(reference.x[:sample], original.x[:sample])
    np.testing.assert_array_equal(reference.x[sample:], held[0])
    np.testing.assert_array_equal(reference.y[sample:], held[1])
    np.testing.assert_array_equal(reference.v[sample + 1 :], 0.0)  # held still
    np.testing.assert_array_equal(reference.omega[sample + 1 :], 0.0)

    with pytest.warns(RuntimeWarning, match=reason):
        episode = rollout(env, policy, seed=0)
    m = metrics(episode, policy.reference)
    assert m["collided"] == 0.0 and m["truncated"] == 1.0  # the whole run, no contact
    # At the held point the footprint is 0.09 m (end) or 0.14 m (first) from the box.
    assert m["min_clearance"] > 0.05
    np.testing.assert_allclose(episode.pose[-1, :2], held, atol=0.02)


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


# Each ablation and the one switch of CognitivePolicy it turns off.
ABLATIONS = {
    "cognitive-no-identifier": "use_identifier",
    "cognitive-no-adaptation": "adapt_gains",
    "cognitive-no-replan": "replan",
}


def _steps(env: gym.Env[Any, Any], policy: Any, seed: int = 0) -> list[dict[str, Any]]:
    """Roll one episode, recording the policy's state after every step."""
    obs, _ = env.reset(seed=seed)
    records, start, done = [], True, False
    while not done:
        action, _ = policy.predict(obs, episode_start=start)
        start = False
        records.append({"delta_k": policy.delta_k.copy(), "gains": policy.gains, "k": policy.k})
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    return records


@pytest.mark.parametrize("name", sorted(ABLATIONS))
def test_ablation_runs_an_episode_with_cognitive_settings(name: str) -> None:
    env = gym.make("gym_cnc/LemniscateObstacle-v0")
    policy = make_policy(name, env)
    full = make_policy("cognitive", env)
    episode = rollout(env, policy, seed=0)
    assert np.all(np.isfinite(episode.actions))
    # Only the one without re-planning drives into the obstacle (early on this path).
    assert episode.truncated == (name != "cognitive-no-replan")
    # The same law, gains and look-ahead: only the removed part's switch differs.
    same = ("law", "design", "iterations", "eta", "identifier_lr", "planner", "seed")
    assert all(getattr(policy, a) == getattr(full, a) for a in same)
    switches = ("use_identifier", "adapt_gains", "replan")
    changed = [a for a in switches if getattr(policy, a) != getattr(full, a)]
    assert changed == [ABLATIONS[name]]
    with pytest.raises(ValueError, match="fixes"):
        make_policy(name, env, **{changed[0]: True})


def test_no_replan_follows_the_env_reference_into_the_obstacle() -> None:
    env = gym.make("gym_cnc/LemniscateObstacle-v0")
    policy = make_policy("cognitive-no-replan", env)
    m = metrics(rollout(env, policy, seed=0), policy.reference)
    assert policy.reference is env.unwrapped.task.reference  # type: ignore[attr-defined]
    assert policy.replan_result is None
    assert m["collided"] == 1.0
    # Without obstacles there is nothing to re-plan: it is cognitive, action for action.
    env = gym.make("gym_cnc/Lemniscate-v0")
    np.testing.assert_array_equal(
        rollout(env, make_policy("cognitive-no-replan", env), seed=0).actions,
        rollout(env, make_policy("cognitive", env), seed=0).actions,
    )


def test_no_adaptation_keeps_delta_k_zero() -> None:
    env = gym.make("gym_cnc/Square-v0")
    policy = make_policy("cognitive-no-adaptation", env)
    for record in _steps(env, policy):
        assert np.all(record["delta_k"] == 0.0)
        ref = policy.reference
        assert ref is not None
        k = min(record["k"], ref.num_samples - 1)  # the step-ahead sample, k + 1 before the step
        expected = pole_placement_gains(float(ref.v[k]), float(ref.omega[k]), policy.design)
        assert record["gains"] == pytest.approx(expected)
    full = make_policy("cognitive", env)
    assert any(np.any(r["delta_k"] != 0.0) for r in _steps(env, full))
    # Δk is all it removes: the same actions as cognitive with eq. 22's step eta = 0.
    np.testing.assert_array_equal(
        rollout(env, policy, seed=0).actions,
        rollout(env, make_policy("cognitive", env, eta=0.0), seed=0).actions,
    )


def test_no_identifier_predicts_with_the_nominal_model() -> None:
    env = gym.make("gym_cnc/Square-v0")
    policy = make_policy("cognitive-no-identifier", env)
    records = _steps(env, policy)
    assert policy._ident is None
    pose, velocity, torque = (0.1, -0.2, 0.3), (0.12, 0.4), (0.05, -0.02)
    state = (*pose, *velocity)
    expected = dynamics.step(
        state,
        torque,
        0.0,
        env.unwrapped.task.robot,  # type: ignore[attr-defined]
        dynamics.Disturbance.off(),
        dynamics.Quadrature.make(0.5),
    )[:3]
    assert policy._predict(pose, velocity, torque) == pytest.approx(expected, abs=1e-15)
    # Eq. 22 stays on, through the nominal model's torque Jacobian.
    assert any(np.any(r["delta_k"] != 0.0) for r in records)


def test_non_finite_observation_is_rejected() -> None:
    env = gym.make("gym_cnc/Lemniscate-v0")
    obs, _ = env.reset(seed=0)
    for name in ("cognitive", "backstepping"):
        policy = make_policy(name, env)
        for bad in (np.nan, np.inf):
            broken = obs.copy()
            broken[1] = bad
            with pytest.raises(ValueError, match="observation must be finite"):
                policy.predict(broken, episode_start=True)
