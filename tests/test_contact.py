"""Contact between samples (gym_cnc.contact): a robot that passes through an obstacle within one
control period has collided, whatever its two samples say."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gym_cnc import contact, dynamics
from gym_cnc.env import TrackingEnv
from gym_cnc.geometry import rectangle, signed_distance_batch
from gym_cnc.vector import TrackingVectorEnv

ROBOT = dynamics.RobotParams()
DT = 0.5
QUADRATURE = dynamics.Quadrature.make(DT)
# A 2 cm wall across the x-axis, 0.25 m ahead of a robot starting at the origin.
WALL = rectangle((0.26, 0.0), (0.02, 1.0))
STRAIGHT = {"type": "waypoints", "points": [[0, 0, 0], [10, 1, 0]]}


def wall_gap(x: np.ndarray, y: np.ndarray, rows: np.ndarray) -> np.ndarray:
    return signed_distance_batch(np.stack([x, y], axis=1), WALL) - ROBOT.footprint_radius


def scalar_wall_gap(x: float, y: float) -> float:
    return float(wall_gap(np.array([x]), np.array([y]), np.arange(1))[0])


def dense_gaps(start, torque, t0, disturbance, count=2000):
    """The gap at ``count`` instants of the period, for checking the advancement against."""
    times = np.linspace(0.0, DT, count)
    state = tuple(np.full(count, value) for value in start)
    tau = (np.full(count, torque[0]), np.full(count, torque[1]))
    x, y, *_ = dynamics.step(state, tau, t0, ROBOT, disturbance, QUADRATURE, xp=np, duration=times)
    return wall_gap(x, y, np.arange(count))


def test_step_over_a_duration_is_the_step_over_that_part_of_the_period() -> None:
    start = (0.1, -0.2, 0.3, 0.15, -0.4)
    torque = (0.02, -0.01)
    w = dynamics.Disturbance("torque", (0.01, 0.004), 2.0, 0.3)
    whole = dynamics.step(start, torque, 1.5, ROBOT, w, QUADRATURE)
    assert dynamics.step(start, torque, 1.5, ROBOT, w, QUADRATURE, duration=DT) == pytest.approx(
        whole, abs=1e-15
    )
    # The first 0.2 s then the last 0.3 s, each with its own rule, reach the same state.
    first = dynamics.step(start, torque, 1.5, ROBOT, w, dynamics.Quadrature.make(DT), duration=0.2)
    second = dynamics.step(first, torque, 1.7, ROBOT, w, dynamics.Quadrature.make(0.3))
    assert second == pytest.approx(whole, abs=1e-12)


def test_reach_bounds_the_distance_moved_in_the_period() -> None:
    rng = np.random.default_rng(3)
    for mode in ("none", "velocity", "torque"):
        w = dynamics.Disturbance(mode, (0.01, -0.02), 2.0, 1.1)
        for _ in range(50):
            start = (0.0, 0.0, rng.uniform(-3, 3), rng.uniform(-0.5, 0.5), rng.uniform(-2, 2))
            torque = tuple(rng.uniform(-0.25, 0.25, size=2))
            times = np.linspace(0.0, DT, 400)
            state = tuple(np.full(len(times), value) for value in start)
            tau = (np.full(len(times), torque[0]), np.full(len(times), torque[1]))
            x, y, *_ = dynamics.step(state, tau, 0.7, ROBOT, w, QUADRATURE, xp=np, duration=times)
            travelled = np.sum(np.hypot(np.diff(x), np.diff(y)))
            assert travelled <= contact.reach(start[3], torque, ROBOT, w, DT) + 1e-12


def test_a_robot_crossing_a_wall_between_samples_touched_it() -> None:
    start = (np.array([0.0]), np.array([0.0]), np.array([0.0]), np.array([0.9]), np.array([0.0]))
    torque = (np.zeros(1), np.zeros(1))
    end = dynamics.step(start, torque, 0.0, ROBOT, dynamics.Disturbance.off(), QUADRATURE, xp=np)
    end_gap = wall_gap(end[0], end[1], np.arange(1))
    start_gap = wall_gap(start[0], start[1], np.arange(1))
    assert end_gap[0] > 0 and start_gap[0] > 0  # both samples are clear of the wall
    hit = contact.touched(
        start, torque, 0.0, ROBOT, dynamics.Disturbance.off(), QUADRATURE, end_gap, wall_gap
    )
    assert hit.tolist() == [True]
    # Beside the wall instead: no contact.
    beside = (start[0], np.array([0.7]), *start[2:])
    far = dynamics.step(beside, torque, 0.0, ROBOT, dynamics.Disturbance.off(), QUADRATURE, xp=np)
    hit = contact.touched(
        beside,
        torque,
        0.0,
        ROBOT,
        dynamics.Disturbance.off(),
        QUADRATURE,
        wall_gap(far[0], far[1], np.arange(1)),
        wall_gap,
    )
    assert hit.tolist() == [False]


@pytest.mark.parametrize("torque_limit", [0.02, 0.1])
@pytest.mark.parametrize("mode", ["none", "velocity", "torque"])
def test_contact_agrees_with_a_dense_check(mode: str, torque_limit: float) -> None:
    """Never a contact that a dense check does not see; every touch deeper than the tolerance
    found. Random periods passing near the wall, with each disturbance mode; the larger torques
    accelerate by up to 9 m/s², where the check's interval grows over the period."""
    rng = np.random.default_rng(11)
    w = dynamics.Disturbance(mode, (0.02, -0.01), 2.0, 0.4)
    found = {True: 0, False: 0}
    for _ in range(150):
        start = (
            rng.uniform(-0.2, 0.0),
            rng.uniform(-0.7, 0.7),
            rng.uniform(-0.6, 0.6),
            rng.uniform(0.0, 0.8),
            rng.uniform(-2.0, 2.0),
        )
        torque = tuple(rng.uniform(-torque_limit, torque_limit, size=2))
        gaps = dense_gaps(start, torque, 0.9, w)
        if gaps[0] <= 0:
            continue
        hit = contact.touched(
            tuple(np.array([value]) for value in start),
            (np.array([torque[0]]), np.array([torque[1]])),
            0.9,
            ROBOT,
            w,
            QUADRATURE,
            gaps[-1:],
            wall_gap,
        )[0]
        one = contact.touched_one(
            start, torque, 0.9, ROBOT, w, QUADRATURE, float(gaps[-1]), scalar_wall_gap
        )
        assert one == hit  # the single env's float path decides as the row does
        if gaps.min() > 0:
            assert not hit
        if gaps.min() <= -contact.CONTACT_TOLERANCE:
            assert hit
        found[bool(hit)] += 1
    assert min(found.values()) >= 10  # both outcomes were exercised


def test_the_envs_report_a_collision_between_samples() -> None:
    """Accelerating through a 2 cm wall: both samples are clear of it, the robot was not."""
    kwargs = {"trajectory": STRAIGHT, "obstacles": [WALL.tolist()], "disturbance": None}
    env = TrackingEnv(**kwargs)
    vec = TrackingVectorEnv(num_envs=2, **kwargs)
    env.reset(seed=0)
    vec.reset(seed=[0, 0])
    action = np.array([0.05, 0.05], np.float32)
    for step in range(2):
        _, _, terminated, _, info = env.step(action)
        _, _, vec_terminated, _, vec_info = vec.step(np.stack([action, np.zeros(2, np.float32)]))
        assert info["clearance"] > 0 and vec_info["clearance"][0] == pytest.approx(
            info["clearance"], abs=1e-12
        )
        assert info["collided"] == bool(vec_info["collided"][0]) == terminated == (step == 1)
        assert bool(vec_terminated[0]) == terminated
        assert not vec_info["collided"][1]  # the row at rest touched nothing
    assert info["pose"][0] > 0.27 + ROBOT.footprint_radius  # it is past the wall
    assert info["reward_collision"] == -env.reward_weights.collision
    assert math.isfinite(info["clearance"])
