"""nmpc and oracle: they run, avoid obstacles, fall back safely, and the oracle is a floor."""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import gym_cnc  # noqa: F401  (registers the ids)
from baselines.comparison.scenarios import SCENARIOS
from baselines.mpc import oracle
from baselines.mpc.nmpc import (
    DisturbanceEstimate,
    GainEstimate,
    NMPCOptions,
    NMPCPolicy,
    scaled_torques,
)
from baselines.mpc.oracle import OracleOptions, OraclePolicy
from baselines.policies import make_policy
from gym_cnc import dynamics
from gym_cnc.dynamics import RobotParams
from gym_cnc.evaluation import metrics, rollout
from gym_cnc.geometry import rectangle
from gym_cnc.registration import PAPER_OBSTACLES


def _run(name: str, env_id: str, seed: int = 0, **options: Any) -> tuple[dict[str, float], Any]:
    env = gym.make(env_id)
    policy = make_policy(name, env, **options)
    episode = rollout(env, policy, seed=seed)
    return metrics(episode), policy


def _mse_sum(m: dict[str, float]) -> float:
    return m["mse_x"] + m["mse_y"] + m["mse_theta"]


def _completed(m: dict[str, float]) -> bool:
    return bool(m["truncated"]) and not m["terminated"]


@pytest.mark.parametrize(
    "field, value",
    [
        ("horizon", 0),
        ("horizon", 2.5),
        ("horizon", True),
        ("contact_checks", 0),
        ("contact_checks", 1.5),
        ("position_weight", -1.0),
        ("heading_weight", float("nan")),
        ("inflation", float("inf")),
        ("sharpness", 0.0),
        ("effort_weight", "1"),
        ("max_iter", 0),
        ("gain_adaptation", 1),
        ("adaptation_prior", 0.0),
        ("adaptation_forgetting", 0.0),
        ("adaptation_forgetting", 1.5),
        ("disturbance_estimate", "yes"),
        ("disturbance_frequency", 0.0),
        ("disturbance_prior", -1.0),
        ("disturbance_forgetting", 1.01),
        ("violation_weight", 0.0),
        ("violation_weight", -1e3),
        ("violation_weight", "hard"),
        ("reference", "replan"),
        ("reference", None),
        ("replan_seed", -1),
        ("replan_seed", 1.5),
        ("replan_seed", True),
    ],
)
def test_nmpc_options_name_the_bad_field(field: str, value: Any) -> None:
    with pytest.raises((ValueError, TypeError), match=f"NMPCOptions.{field}"):
        NMPCOptions(**{field: value})


@pytest.mark.parametrize(
    "field, value",
    [
        ("margin", -0.1),
        ("sharpness", 0.0),
        ("max_iter", 0),
        ("margin", "x"),
        ("contact_checks", 0),
        ("starts", ()),
        ("starts", ("up",)),
        ("starts", ("left", "left")),
        ("starts", "left"),
        ("weights", (1.0, 1.0)),
        ("weights", (0.0, 0.0, 0.0)),
        ("weights", (1.0, -1.0, 1.0)),
        ("weights", (1.0, float("nan"), 1.0)),
        ("weights", "111"),
    ],
)
def test_oracle_options_name_the_bad_field(field: str, value: Any) -> None:
    with pytest.raises((ValueError, TypeError), match=f"OracleOptions.{field}"):
        OracleOptions(**{field: value})


def test_scripted_references_refuse_the_velocity_mode() -> None:
    env = gym.make("gym_cnc/Square-v0", action_mode="velocity")
    for name in ("nmpc", "oracle"):
        with pytest.raises(ValueError, match="action_mode"):
            make_policy(name, env)


def test_nmpc_goes_round_the_obstacle_and_is_deterministic() -> None:
    first, policy = _run("nmpc", "gym_cnc/SquareObstacle-v0")
    second, _ = _run("nmpc", "gym_cnc/SquareObstacle-v0")
    assert _completed(first)
    assert first["collision_steps"] == 0
    assert policy.fallbacks == 0
    # The reference crosses the obstacle; the constraint keeps the inflated footprint off it,
    # to within the smooth bound's slack and the plant's disturbance.
    assert first["min_clearance"] > 0.5 * policy.options.inflation
    for key in ("mse_x", "mse_y", "mse_theta", "min_clearance", "rms_torque"):
        assert first[key] == second[key]


def test_soft_obstacle_constraints_back_out_where_the_hard_ones_have_no_solution() -> None:
    # A margin wider than the start's clearance: no plan keeps it from the first instant on.
    env = gym.make("gym_cnc/SquareObstacle-v0")
    obs, info = env.reset(seed=0)
    inflation = info["clearance"] + 0.2
    hard = NMPCPolicy(env, NMPCOptions(inflation=inflation, violation_weight=None))
    with pytest.warns(RuntimeWarning, match="Infeasible_Problem_Detected"):
        braking, _ = hard.predict(obs, episode_start=True)
    assert hard.fallbacks == 1 and hard.softened == 0
    np.testing.assert_allclose(braking, 0.0, atol=1e-12)  # at rest: no torque
    soft = NMPCPolicy(env, NMPCOptions(inflation=inflation))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        action, _ = soft.predict(obs, episode_start=True)
    assert soft.solve_status == ["Solve_Succeeded"]
    assert soft.fallbacks == 0 and soft.softened == 1
    # The obstacle is ahead (+x): the plan backs away from it on both wheels.
    assert np.all(action < -0.5)


def test_soft_obstacle_constraints_soften_the_margin_not_the_footprint() -> None:
    # On this episode (a robot 20 % lighter than the nominal) a detour start at step 3 once
    # converged, with unbounded slacks, to a plan 0.33 m deep through the obstacle, and the
    # robot hit it at step 4. The slack is now at most the inflation. Pinned to w_v 0.03, the
    # default the bound was added under: with the dev-chosen 0.003 the robot, lighter than the
    # model, runs away within the first steps on this test scenario whatever the slack
    # (docs/references.md).
    env = SCENARIOS["lemniscate-obstacle-light"].make_env()
    policy = NMPCPolicy(env, NMPCOptions(velocity_weight=0.03))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        m = metrics(rollout(env, policy, seed=1001))
    assert _completed(m) and m["collision_steps"] == 0


def test_soft_obstacle_constraints_solve_the_hard_problem_where_it_has_a_solution() -> None:
    # An exact penalty above the constraints' multipliers changes nothing while the hard
    # problem is feasible, up to IPOPT's tolerance.
    # Pinned to an episode whose hard problem has a solution at every step (tracking the
    # environment's reference, 2 cm margin, w_v 0.03): with the defaults, the margin is
    # entered once, and with w_v 0.003 alone the two runs differ by 3 % in MSE x.
    pinned = {"reference": "task", "inflation": 0.02, "velocity_weight": 0.03}
    soft, policy = _run("nmpc", "gym_cnc/SquareObstacle-v0", **pinned)
    hard, _ = _run("nmpc", "gym_cnc/SquareObstacle-v0", violation_weight=None, **pinned)
    assert policy.softened == 0 and _completed(soft) and _completed(hard)
    for key in ("mse_x", "mse_y", "mse_theta", "min_clearance"):
        assert soft[key] == pytest.approx(hard[key], rel=1e-4)


def test_replanned_nmpc_tracks_cognitive_s_path_and_measures_on_the_env_s() -> None:
    # On this dev episode, rebuilding the pose from the re-planned reference (rather than the
    # environment's, which the observation is relative to) drove the robot into the obstacle.
    scenario = SCENARIOS["dev-lemniscate-obstacle-bottom"]
    seed = scenario.seeds[0]
    env = scenario.make_env()
    policy = make_policy("nmpc", env, reference="replanned", replan_seed=seed)
    m = metrics(rollout(env, policy, seed=seed), policy.reference)
    assert _completed(m) and m["collision_steps"] == 0 and policy.fallbacks == 0
    assert policy.replan_result.ok and policy.reference is policy.replan_result.reference
    # It follows the detour, not the original.
    assert m["replanned_mse_x"] + m["replanned_mse_y"] < m["mse_x"] + m["mse_y"]
    # cognitive, seeded alike, re-plans the same path.
    other = scenario.make_env()
    cognitive = make_policy("cognitive", other, seed=seed)
    other.reset(seed=seed)
    cognitive.reset()
    for name in ("x", "y", "theta", "v", "omega"):
        np.testing.assert_array_equal(
            getattr(cognitive.reference, name), getattr(policy.reference, name)
        )


def test_replanned_nmpc_is_the_task_one_without_obstacles() -> None:
    task, _ = _run("nmpc", "gym_cnc/Square-v0", reference="task")
    replanned, policy = _run("nmpc", "gym_cnc/Square-v0", reference="replanned")
    assert policy.replan_result is None
    assert policy.reference is policy.env.unwrapped.task.reference
    timed = {key for key in task if "compute" in key}
    assert {k: v for k, v in task.items() if k not in timed} == {
        k: v for k, v in replanned.items() if k not in timed
    }


def test_replanned_nmpc_tracks_the_env_s_reference_where_re_planning_fails() -> None:
    # A straight line along +x whose last sample is inside a box: no detour reaches it.
    line = {"type": "waypoints", "points": [[0.0, 0.0, 0.0], [10.0, 1.25, 0.0]]}
    env = gym.make(
        "gym_cnc/Tracking-v0", trajectory=line, obstacles=[rectangle((1.25, 0.0), (0.2, 0.2))]
    )
    policy = NMPCPolicy(env, NMPCOptions(reference="replanned"))
    env.reset(seed=0)
    with pytest.warns(RuntimeWarning, match="re-planning failed .*tracking the environment's"):
        policy.reset()
    assert not policy.replan_result.ok
    assert policy.reference is env.unwrapped.task.reference


def test_nmpc_tracks_better_than_fixed_gain_backstepping() -> None:
    nmpc, _ = _run("nmpc", "gym_cnc/Lemniscate-v0")
    backstepping, _ = _run("backstepping", "gym_cnc/Lemniscate-v0")
    assert _completed(nmpc)
    assert _mse_sum(nmpc) < _mse_sum(backstepping)


def test_nmpc_falls_back_when_ipopt_fails() -> None:
    env = gym.make("gym_cnc/Square-v0")
    policy = NMPCPolicy(env, NMPCOptions(max_iter=1))
    obs, _ = env.reset(seed=0)
    with pytest.warns(RuntimeWarning, match="nmpc: IPOPT returned Maximum_Iterations_Exceeded"):
        action, _ = policy.predict(obs, episode_start=True)
    assert policy.solve_status == ["Maximum_Iterations_Exceeded"]
    assert policy.fallbacks == 1
    # No plan yet: brake, which at rest is no torque.
    np.testing.assert_allclose(action, 0.0, atol=1e-12)
    for _ in range(5):
        obs, *_ = env.step(action)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # one warning per episode, not per step
            action, _ = policy.predict(obs)
        assert np.all(np.abs(action) <= 1.0)
    assert policy.fallbacks == len(policy.solve_status)


def _task(env_id: str, **kwargs: Any) -> Any:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    return env.unwrapped.task  # type: ignore[attr-defined]


def test_gain_estimate_recovers_a_lighter_robot() -> None:
    task = _task("gym_cnc/Square-v0")
    light = task.robot.scaled(0.8)
    options = NMPCOptions()
    estimate = GainEstimate(task, options.adaptation_prior, options.adaptation_forgetting)
    assert estimate.ratios == (1.0, 1.0)  # nothing seen: the nominal robot
    rng = np.random.default_rng(0)
    dt = task.control_dt
    for _ in range(20):
        torque = tuple(task.robot.torque_limit * rng.uniform(-0.2, 0.2, 2))
        before = tuple(rng.uniform(-0.2, 0.2, 2))
        after = (
            before[0] + light.linear_gain * (torque[0] + torque[1]) * dt,
            before[1] + light.angular_gain * (torque[1] - torque[0]) * dt,
        )
        estimate.update(torque, before, after)  # type: ignore[arg-type]
    # 20 periods of up to a fifth of the torque limit against the prior: close to the true
    # 1.25, and pulled towards 1 by the prior only.
    for ratio in estimate.ratios:
        assert 1.24 < ratio < 1.25


def test_gain_estimate_is_clipped_and_scaled_torques_match_the_ratios() -> None:
    task = _task("gym_cnc/Square-v0")
    estimate = GainEstimate(task, prior=0.1, forgetting=1.0)
    limit = task.robot.torque_limit
    for _ in range(5):  # ten times the nominal response, and the wrong way on omega
        torque = (0.1 * limit, 0.3 * limit)
        nominal = (
            task.robot.linear_gain * 0.4 * limit * task.control_dt,
            task.robot.angular_gain * 0.2 * limit * task.control_dt,
        )
        estimate.update(torque, (0.0, 0.0), (10 * nominal[0], -nominal[1]))
    assert estimate.ratios == (GainEstimate.HIGH, GainEstimate.LOW)
    left, right = scaled_torques((0.1, 0.3), (1.5, 0.5))
    assert left + right == pytest.approx(1.5 * 0.4)
    assert right - left == pytest.approx(0.5 * 0.2)


@pytest.mark.parametrize("observer", [False, True])
def test_nmpc_gain_adaptation_runs_and_sees_a_lighter_robot(observer: bool) -> None:
    robot = RobotParams()
    env = gym.make("gym_cnc/Square-v0", robot=robot.scaled(0.8), nominal_robot=robot)
    policy = NMPCPolicy(env, NMPCOptions(gain_adaptation=True, disturbance_estimate=observer))
    episode = rollout(env, policy, seed=0)
    assert _completed(metrics(episode))
    # Mass and inertia x 0.8: the true ratio is 1.25 on both axes. Turning is excited at every
    # corner; the square's speed barely changes, so the linear ratio stays nearer the prior's 1
    # (GainEstimate without the observer, the joint fit with it).
    linear, angular = policy.ratios
    assert policy.ratios == (policy.disturbance if observer else policy.gains).ratios
    assert 1.24 < angular < 1.26
    assert 1.0 < linear < angular
    assert NMPCPolicy(env, NMPCOptions(gain_adaptation=False)).ratios == (1.0, 1.0)


def test_nmpc_estimates_and_its_variants_do_not() -> None:
    env = gym.make("gym_cnc/Square-v0")
    default = make_policy("nmpc", env).options  # both estimates: the dev split's choice
    assert default.gain_adaptation and default.disturbance_estimate
    policy = make_policy("nmpc-nominal", env, horizon=6)
    assert policy.options == NMPCOptions(
        horizon=6, gain_adaptation=False, disturbance_estimate=False
    )
    policy = make_policy("nmpc-no-observer", env)
    assert policy.options == NMPCOptions(disturbance_estimate=False)
    with pytest.raises(ValueError, match="nmpc-nominal fixes disturbance_estimate, gain_adapt"):
        make_policy("nmpc-nominal", env, gain_adaptation=True, disturbance_estimate=True)
    with pytest.raises(ValueError, match="nmpc-no-observer fixes disturbance_estimate"):
        make_policy("nmpc-no-observer", env, disturbance_estimate=True)
    with pytest.raises(ValueError, match="nmpc-adaptive is now nmpc-no-observer"):
        make_policy("nmpc-adaptive", env)


def _periods(
    estimate: DisturbanceEstimate,
    robot: RobotParams,
    disturbance: dynamics.Disturbance,
    periods: int,
    seed: int,
) -> None:
    """Feed ``estimate`` the periods of random torques on ``robot`` under ``disturbance``."""
    rng = np.random.default_rng(seed)
    quadrature = dynamics.Quadrature.make(estimate.dt)
    state = (0.0, 0.0, 0.0, 0.1, 0.0)
    for k in range(periods):
        torque = tuple(robot.torque_limit * rng.uniform(-0.2, 0.2, 2))
        t0 = k * estimate.dt
        after = dynamics.step(state, torque, t0, robot, disturbance, quadrature)
        estimate.update(torque, state[3:], after[3:], t0)
        state = after


@pytest.mark.parametrize("amplitude", [(0.01, 0.01), (0.004, -0.006)])
def test_disturbance_estimate_recovers_a_torque_disturbance(amplitude: tuple[float, float]) -> None:
    task = _task("gym_cnc/Square-v0")
    estimate = DisturbanceEstimate(task, frequency=2.0, prior=1e-3, forgetting=1.0, gains=False)
    assert estimate.torques(0.0)[:2] == (0.0, 0.0)  # nothing seen: no disturbance
    truth = dynamics.Disturbance("torque", amplitude, frequency=2.0, phase=0.7)
    _periods(estimate, task.robot, truth, periods=12, seed=0)
    assert estimate.ratios == (1.0, 1.0)
    # The wheel torques the estimate predicts at any time are the true ones, up to the
    # prior's pull (a sign flip of both the amplitude and the sine is the same torque).
    w_1, w_2, phase = estimate.torques(3.0)
    for s in np.linspace(0.0, 5.0, 11):
        predicted = np.array([w_1, w_2]) * np.sin(2.0 * s + phase)
        assert predicted == pytest.approx(truth.value(3.0 + s), abs=2e-5)


def test_disturbance_estimate_with_gains_separates_mass_from_disturbance() -> None:
    task = _task("gym_cnc/Square-v0")
    light = task.robot.scaled(0.8)
    estimate = DisturbanceEstimate(task, frequency=2.0, prior=1e-3, forgetting=1.0, gains=True)
    truth = dynamics.Disturbance("torque", (0.01, 0.01), frequency=2.0, phase=-1.0)
    _periods(estimate, light, truth, periods=30, seed=1)
    # Mass and inertia x 0.8: ratio 1.25 on both axes; the torque disturbance is seen through
    # the lighter robot, so the estimate (in nominal torques) is 1.25 times the true one.
    for ratio in estimate.ratios:
        assert ratio == pytest.approx(1.25, abs=2e-3)
    w_1, w_2, phase = estimate.torques(0.0)
    predicted = np.array([w_1, w_2]) * np.sin(phase)
    assert predicted == pytest.approx(1.25 * np.array(truth.value(0.0)), abs=2e-4)


def test_the_joint_fit_weighs_the_ratio_and_the_sinusoid_by_their_own_priors() -> None:
    # One period of a robot 20 % lighter, no disturbance: the fit cannot yet tell a gain error
    # from the sinusoid, and the two prior weights decide how it splits the extra acceleration.
    task = _task("gym_cnc/Square-v0")
    light = task.robot.scaled(0.8)

    def after_one_period(**priors: float) -> DisturbanceEstimate:
        estimate = DisturbanceEstimate(task, 2.0, forgetting=1.0, gains=True, **priors)
        _periods(estimate, light, dynamics.Disturbance("none"), periods=1, seed=2)
        return estimate

    same = after_one_period(prior=1e-3)
    assert same.ratios == after_one_period(prior=1e-3, gain_prior=1e-3).ratios  # None: prior
    stiff_ratio = after_one_period(prior=1e-3, gain_prior=1.0)
    stiff_sinusoid = after_one_period(prior=1.0, gain_prior=1e-3)
    # The linear axis (this period's differential torque is too small to inform the other):
    # the true ratio is 1.25. Equal weights (the defaults) put nearly all of it in the sinusoid.
    assert stiff_ratio.ratios[0] < same.ratios[0] < 1.01 < 1.15 < stiff_sinusoid.ratios[0]
    assert max(abs(w) for w in stiff_ratio.torques(0.0)[:2]) > 5e-3
    assert max(abs(w) for w in stiff_sinusoid.torques(0.0)[:2]) < 1e-3


def test_nmpc_keeps_clear_under_a_torque_disturbance_by_estimating_it() -> None:
    # Not a comparison scenario: the paper's square with its obstacle and a torque disturbance
    # of 0.015 N·m per wheel (1.5 times the test split's; 1.4 m/s² of forward acceleration) at
    # phase 0.7.
    def env(amplitude: float = 0.015) -> gym.Env[Any, Any]:
        return gym.make(
            "gym_cnc/Tracking-v0",
            trajectory="square",
            initial_pose=(0.0, -0.1, 0.0),
            obstacles=[PAPER_OBSTACLES["square"]],
            disturbance={"mode": "torque", "amplitude": (amplitude, amplitude), "phase": 0.7},
        )

    # Tracking the environment's reference: with the re-planned one (the default) nmpc fails
    # at this amplitude too, at step 2: its first plan turns onto the detour before the
    # estimate has seen a period, the disturbance takes the robot to 1.5 m/s and every start
    # of step 1 fails (docs/references.md).
    task = {"reference": "task"}
    for name in ("nmpc-nominal", "nmpc-no-observer"):  # without the estimate, both collide
        plain = env()
        assert metrics(rollout(plain, make_policy(name, plain, **task), seed=None))["terminated"]
    observer_env = env()
    policy = make_policy("nmpc", observer_env, **task)
    observed = metrics(rollout(observer_env, policy, seed=None))
    assert _completed(observed) and observed["min_clearance"] > 0.0
    # At the test split's amplitude nmpc (the defaults) completes, and each variant either
    # fails or tracks worse in position. (Measured: nmpc 0.0042 m², nmpc-nominal 0.024 m²,
    # nmpc-no-observer collides at step 3.)
    position = {}
    for name in ("nmpc", "nmpc-no-observer", "nmpc-nominal"):
        m = metrics(rollout(weaker := env(0.01), make_policy(name, weaker), seed=None))
        position[name] = m["mse_x"] + m["mse_y"] if _completed(m) else math.inf
    assert math.isfinite(position["nmpc"])
    assert position["nmpc"] < min(position["nmpc-no-observer"], position["nmpc-nominal"])
    w_1, w_2, _ = policy.disturbance.torques(0.0)
    assert abs(w_1) == pytest.approx(0.015, rel=1e-3)
    assert abs(w_2) == pytest.approx(0.015, rel=1e-3)


def _replayed(env_id: str, seed: int) -> tuple[dict[str, float], OraclePolicy]:
    env = gym.make(env_id)
    policy = OraclePolicy(env)
    return metrics(rollout(env, policy, seed=seed)), policy


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["gym_cnc/Lemniscate-v0", "gym_cnc/SquareObstacle-v0"])
def test_oracle_replays_its_optimum_and_is_a_floor(env_id: str) -> None:
    oracle, policy = _replayed(env_id, seed=3)
    assert policy.solved, policy.status
    assert _completed(oracle) and oracle["collision_steps"] == 0
    # The environment replays the optimised trajectory: its MSE is the objective.
    assert _mse_sum(oracle) == pytest.approx(policy.objective, rel=1e-6)
    env = gym.make(env_id)
    for name in ("nmpc", "cognitive", "backstepping"):
        other = metrics(rollout(env, make_policy(name, env), seed=3))
        assert _mse_sum(oracle) <= _mse_sum(other), name


def test_the_weighted_oracle_minimises_its_own_weighting() -> None:
    """With (1, 1, 0.01) the oracle trades heading for position: each optimum is the better one
    under its own weights, and the replayed MSEs give the objective it reports."""
    weights = np.array([1.0, 1.0, 0.01])
    env = gym.make("gym_cnc/Square-v0")
    summed = OraclePolicy(env)
    plain = metrics(rollout(env, summed, seed=0))
    weighted = OraclePolicy(env, OracleOptions(weights=(1.0, 1.0, 0.01)))
    tilted = metrics(rollout(env, weighted, seed=0))
    assert summed.solved and weighted.solved
    assert OracleOptions().weights == (1.0, 1.0, 1.0)

    def mse(m: dict[str, float]) -> np.ndarray:
        return np.array([m["mse_x"], m["mse_y"], m["mse_theta"]])

    assert weights @ mse(tilted) == pytest.approx(weighted.objective, rel=1e-6)
    assert weights @ mse(tilted) <= weights @ mse(plain)
    assert mse(plain).sum() <= mse(tilted).sum()
    assert mse(tilted)[:2].sum() < mse(plain)[:2].sum()
    assert mse(tilted)[2] > mse(plain)[2]


class _Replay:
    """Replays fixed actions, one per step."""

    def __init__(self, actions: np.ndarray) -> None:
        self.actions = actions
        self.k = 0

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = False,
    ) -> tuple[Any, Any]:
        if episode_start:
            self.k = 0
        action = self.actions[min(self.k, len(self.actions) - 1)]
        self.k += 1
        return action.astype(np.float32), state


def test_oracle_uses_the_true_disturbance() -> None:
    """Optimised for a wrong disturbance phase, the torques replay to a worse MSE."""
    env = gym.make("gym_cnc/Square-v0", disturbance={"amplitude": [0.05, 0.05]})
    policy = OraclePolicy(env)
    informed = metrics(rollout(env, policy, seed=0))
    scenario = env.unwrapped.scenario  # type: ignore[attr-defined]
    wrong = dataclasses.replace(
        scenario, disturbance=dataclasses.replace(scenario.disturbance, phase=np.pi)
    )
    blind = metrics(rollout(env, _Replay(policy._solve(wrong, 1)), seed=0))
    assert policy.solved
    assert _mse_sum(informed) < 0.5 * _mse_sum(blind)


@pytest.mark.parametrize("name", ["nmpc", "oracle"])
def test_a_kept_solver_gives_the_episode_a_fresh_one_gives(name: str) -> None:
    """Solvers are kept per process; what ran before must not change an episode."""
    from baselines.mpc import nmpc, oracle

    cache = {"nmpc": nmpc._SOLVERS, "oracle": oracle._SOLVERS}[name]
    cache._items.clear()
    fresh, _ = _run(name, "gym_cnc/SquareObstacle-v0", seed=2)
    _run(name, "gym_cnc/SquareObstacle-v0", seed=5)  # the same solver, other parameters
    kept, _ = _run(name, "gym_cnc/SquareObstacle-v0", seed=2)
    assert len(cache._items) == 1
    for key in ("mse_x", "mse_y", "mse_theta", "min_clearance", "rms_torque"):
        assert fresh[key] == kept[key], key


def test_oracle_warns_when_ipopt_fails() -> None:
    env = gym.make("gym_cnc/Square-v0")
    policy = OraclePolicy(env, OracleOptions(max_iter=2))
    obs, _ = env.reset(seed=0)
    with pytest.warns(RuntimeWarning, match="oracle: IPOPT returned Maximum_Iterations_Exceeded"):
        policy.predict(obs, episode_start=True)
    assert not policy.solved


def test_oracle_side_starts_move_the_near_samples_beside_the_obstacle() -> None:
    """The left and right starts: every sample near the obstacle moved along the reference's
    normal, on its side, clear of the obstacle by the detour gap; the others left as they are.
    Without obstacles there is one start, the reference."""
    env = gym.make("gym_cnc/SquareObstacle-v0")
    env.reset(seed=0)
    scenario = env.unwrapped.scenario  # type: ignore[attr-defined]
    steps = scenario.reference.num_samples - 1
    states, _ = oracle._initial_guess(scenario, steps)
    keep_out = scenario.robot.footprint_radius + OracleOptions().margin
    policy = OraclePolicy(env)
    assert policy._sides(scenario, states, keep_out) == [0.0, 1.0, -1.0]
    near = np.array(
        [
            scenario.obstacles.signed_distance(x, y) < keep_out + oracle.DETOUR_GAP
            for x, y in states[:, :2]
        ]
    )
    assert near.any()
    for side in (1.0, -1.0):
        moved = oracle._side_guess(states, scenario, keep_out, side)
        np.testing.assert_array_equal(moved[~near], states[~near])
        np.testing.assert_array_equal(moved[:, 2:], states[:, 2:])
        shift = moved[near, :2] - states[near, :2]
        normal = np.stack([-np.sin(states[near, 2]), np.cos(states[near, 2])], axis=1)
        assert np.all(np.einsum("ij,ij->i", shift, normal) * side > 0)  # on that side
        np.testing.assert_allclose(np.abs(np.cross(shift, normal)), 0.0, atol=1e-12)
        for x, y in moved[near, :2]:
            assert scenario.obstacles.signed_distance(x, y) >= keep_out + oracle.DETOUR_GAP
    free = gym.make("gym_cnc/Square-v0")
    free.reset(seed=0)
    plain = free.unwrapped.scenario  # type: ignore[attr-defined]
    assert OraclePolicy(free)._sides(plain, oracle._initial_guess(plain, steps)[0], keep_out) == [
        0.0
    ]
