"""The CasADi model is the environment's integrator, and the face clearance is conservative."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from baselines.mpc import model
from gym_cnc import contact, dynamics
from gym_cnc.dynamics import Disturbance, Quadrature, RobotParams
from gym_cnc.obstacles import ObstacleMap

DISTURBANCES = (
    Disturbance.off(),
    Disturbance("velocity", (0.02, -0.03), 2.0, 0.4),
    Disturbance("torque", (0.01, 0.005), 1.5, -1.0),
)


@pytest.mark.parametrize("disturbance", DISTURBANCES, ids=lambda d: d.mode)
def test_period_step_equals_the_environment_integrator(disturbance: Disturbance) -> None:
    robot = RobotParams(mass=0.7, inertia=0.3)
    quadrature = Quadrature.make(0.5, panels=2)
    s = ca.SX.sym("s", 5)
    u = ca.SX.sym("u", 2)
    t0 = 3.7
    out = model.period_step(
        (s[0], s[1], s[2], s[3], s[4]), (u[0], u[1]), t0, robot, disturbance, quadrature
    )
    f = ca.Function("f", [s, u], [ca.vertcat(*out)])
    rng = np.random.default_rng(0)
    for _ in range(20):
        state = tuple(float(v) for v in rng.uniform(-1.0, 1.0, 5))
        torque = tuple(float(v) for v in rng.uniform(-0.25, 0.25, 2))
        expected = dynamics.step(state, torque, t0, robot, disturbance, quadrature)  # type: ignore[arg-type]
        got = np.asarray(f(state, torque)).ravel()
        np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-13)


def test_edge_halfplanes_either_orientation() -> None:
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    for poly in (square, square[::-1]):
        normals, offsets = model.edge_halfplanes(poly)
        # The centre is inside every half-plane, a point beyond each edge outside it.
        assert np.all(normals @ np.array([0.5, 0.5]) < offsets)
        for n, c in zip(normals, offsets, strict=True):
            assert n @ (np.array([0.5, 0.5]) + n) > c
        np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)


def test_face_clearance_is_a_lower_bound_of_the_distance() -> None:
    poly = np.array([[0.4, -0.05], [0.6, -0.05], [0.6, 0.05], [0.4, 0.05]])
    obstacles = ObstacleMap([poly])
    planes = model.edge_halfplanes(poly)
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    sharpness = 60.0
    f = ca.Function("f", [x, y], [model.face_clearance(x, y, planes, sharpness)])
    rng = np.random.default_rng(1)
    gap = []
    for px, py in rng.uniform(-0.5, 1.5, (400, 2)):
        true = obstacles.signed_distance(float(px), float(py))
        smooth = float(f(px, py))
        assert smooth <= true + 1e-12
        gap.append(true - smooth)
    # Beside an edge (far from corners) it is the distance less at most log(4) / β.
    beside = float(f(0.5, 0.3))
    assert 0.25 - math.log(4) / sharpness - 1e-12 <= beside <= 0.25
    assert min(gap) < 0.03


def test_heading_error_wraps() -> None:
    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    f = ca.Function("f", [a, b], [model.heading_error(a, b)])
    assert float(f(0.1, 2 * math.pi + 0.3)) == pytest.approx(0.2)
    assert float(f(3.0, -3.0)) == pytest.approx(2 * math.pi - 6.0)


def _swept(disturbance: Disturbance, checks: int) -> ca.Function:
    """(start state, torques) -> swept_clearances of one period against WALL."""
    robot = RobotParams()
    quadrature = Quadrature.make(0.5)
    s = ca.SX.sym("s", 5)
    u = ca.SX.sym("u", 2)
    state = (s[0], s[1], s[2], s[3], s[4])
    torque = (u[0], u[1])
    points = [(s[0], s[1], s[3])]
    points += model.period_points(state, torque, 0.3, robot, disturbance, quadrature, checks)
    end = model.period_step(state, torque, 0.3, robot, disturbance, quadrature)
    points.append((end[0], end[1], end[3]))
    h = 0.5 / checks
    g = model.swept_clearances(
        points,
        model.edge_halfplanes(WALL),
        60.0,
        robot.footprint_radius,
        0.0,
        h,
        model.speed_slack(disturbance, robot, h),
    )
    return ca.Function("g", [s, u], [ca.vertcat(*g)])


WALL = np.array([[0.25, -0.5], [0.27, -0.5], [0.27, 0.5], [0.25, 0.5]])


@pytest.mark.parametrize("disturbance", DISTURBANCES, ids=lambda d: d.mode)
def test_a_period_meeting_the_swept_constraints_touches_nothing(disturbance: Disturbance) -> None:
    """Random periods near a 2 cm wall: wherever every constraint holds, a dense check finds no
    contact; and the constraints rule out crossing the wall between samples, which the samples'
    own gaps alone do not."""
    robot = RobotParams()
    walls = ObstacleMap([WALL])
    f = _swept(disturbance, 4)
    rng = np.random.default_rng(5)
    met = crossed = 0
    for _ in range(300):
        state = (
            rng.uniform(-0.3, 0.0),
            rng.uniform(-0.6, 0.6),
            rng.uniform(-0.8, 0.8),
            rng.uniform(-0.2, 1.2),
            rng.uniform(-2.0, 2.0),
        )
        torque = tuple(float(v) for v in rng.uniform(-0.05, 0.05, 2))
        times = np.linspace(0.0, 0.5, 400)
        rows = tuple(np.full(len(times), v) for v in state)
        tau = (np.full(len(times), torque[0]), np.full(len(times), torque[1]))
        x, y, *_ = dynamics.step(
            rows, tau, 0.3, robot, disturbance, Quadrature.make(0.5), xp=np, duration=times
        )
        gaps = np.array(
            [walls.clearance(a, b, robot.footprint_radius) for a, b in zip(x, y, strict=True)]
        )
        constraints = np.asarray(f(state, torque)).ravel()
        if constraints.min() >= 0.0:
            met += 1
            assert gaps.min() > 0.0
        if gaps[0] > 0 and gaps[-1] > 0 and gaps.min() <= -contact.CONTACT_TOLERANCE:
            crossed += 1
            assert constraints.min() < 0.0
    assert met >= 30 and crossed >= 10  # both cases were exercised
