"""The back-stepping feedback law and its gains (eqs. 10–21)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from baselines.cognitive import feedback as fb
from gym_cnc import dynamics
from gym_cnc.dynamics import RobotParams, accelerations, inverse_dynamics


def test_poles_match_eq_19() -> None:
    design = fb.GainDesign(damping=0.7, natural_frequency=1.0, dt=0.5)
    z1, z2, z3 = design.poles()
    assert z1 == pytest.approx(-math.exp(-0.7))
    assert abs(z2) == pytest.approx(math.exp(-0.35))
    assert z3 == z2.conjugate()
    assert np.angle(-z2) == pytest.approx(math.sqrt(1 - 0.49) * 0.5)


def test_gains_match_eqs_20_21_on_known_values() -> None:
    design = fb.GainDesign(damping=0.7, natural_frequency=1.0, dt=0.5, gain_max=(1e9, 1e9, 1e9))
    z1, z2, z3 = design.poles()
    s = (z1 + z2 + z3).real
    p = (z1 * z2 + z1 * z3 + z2 * z3).real
    v, w, ts = 0.18, 0.5, 0.5
    kx, ky, kth = fb.pole_placement_gains(v, w, design)
    assert kx == pytest.approx((s + 3) / (ts * (1 + v))) and kth == kx
    expected = (p - 3 - ts**2 * w**2 + 2 * (s + 3) - v * ((s + 3) / (1 + v)) ** 2) / (ts * v) ** 2
    assert ky == pytest.approx(expected)
    # Hand-computed for these poles: S + 3 ≈ 1.183, P ≈ 1.152.
    assert kx == pytest.approx(2.005, abs=2e-3)
    assert ky == pytest.approx(34.1, abs=0.3)


def test_printed_form_differs_and_gains_stay_positive() -> None:
    derived = fb.pole_placement_gains(0.18, 0.5, fb.GainDesign())
    printed = fb.pole_placement_gains(0.18, 0.5, fb.GainDesign(form="printed"))
    assert derived[1] != printed[1]
    for v in (0.0, 0.01, 0.1, 0.3):
        for w in (-3.0, 0.0, 0.95, 3.0):
            gains = fb.pole_placement_gains(v, w, fb.GainDesign())
            assert all(g > 0 for g in gains)


def test_robot_frame_error_eq_10() -> None:
    e = fb.robot_frame_error((0.0, 0.0, math.pi / 2), (0.0, 1.0, math.pi / 2 + 0.1))
    assert e == pytest.approx((1.0, 0.0, 0.1))


def test_zero_error_gives_the_reference_velocity() -> None:
    assert fb.backstepping_command((0.0, 0.0, 0.0), 0.2, 0.4, (1, 2, 3)) == (0.2, 0.4)


def test_lyapunov_function_decreases_eq_17() -> None:
    # V = (e_x² + e_y²)/2 + (1 - cos e_θ)/k_y, V' = -k_x e_x² - v_r k_θ/k_y sin² e_θ.
    rng = np.random.default_rng(0)
    kx, ky, kth = 1.5, 20.0, 2.0
    for _ in range(50):
        error = tuple(rng.uniform(-0.3, 0.3, 3))
        v_r, w_r = rng.uniform(0.05, 0.3), rng.uniform(-1, 1)
        v_c, w_c = fb.backstepping_command(error, v_r, w_r, (kx, ky, kth))
        ex_d, ey_d, eth_d = fb.error_rate(error, v_c, w_c, v_r, w_r)
        e_x, e_y, e_th = error
        v_dot = e_x * ex_d + e_y * ey_d + math.sin(e_th) * eth_d / ky
        assert v_dot == pytest.approx(-kx * e_x**2 - v_r * kth / ky * math.sin(e_th) ** 2)


def test_torque_command_inverts_the_dynamics_and_clips() -> None:
    robot = RobotParams()
    tau = fb.torque_command((0.05, 0.2), robot)
    assert accelerations(*tau, robot) == pytest.approx((0.05, 0.2))
    big = fb.torque_command((100.0, -100.0), robot)
    assert max(abs(t) for t in big) == robot.torque_limit


def test_literal_and_corrected_laws() -> None:
    args = ((0.0, 0.0, 0.0), (0.0, 0.0), (0.2, 0.0), (0.0, 0.0), (1.0, 10.0, 1.0), 0.5)
    literal = fb.acceleration_command(*args, law="literal")
    corrected = fb.acceleration_command(*args, law="corrected")
    # At rest on the reference point, eq. 13 alone commands only k_x e_x' = k_x v_r; the
    # corrected law adds (v_c - v) / Ts, which brings v to v_c within one period.
    assert literal[0] == pytest.approx(1.0 * 0.2)
    assert corrected[0] == pytest.approx(0.2 + 0.2 / 0.5)
    with pytest.raises(ValueError, match="law"):
        fb.acceleration_command(*args, law="other")  # type: ignore[arg-type]


def test_lateral_damping_floor() -> None:
    """k_theta >= 2 xi sqrt(k_y) before the cap: the lateral loop gets the poles' damping xi."""
    plain = fb.GainDesign(damping=0.7, natural_frequency=1.0, dt=0.5, gain_max=(1e9, 1e9, 1e9))
    damped = dataclasses.replace(plain, lateral_damping=True)
    kx, ky, kth = fb.pole_placement_gains(0.18, 0.5, damped)
    assert (kx, ky) == fb.pole_placement_gains(0.18, 0.5, plain)[:2]  # only k_theta moves
    # k_x = k_theta* ≈ 2.0 of eq. 20 gives the lateral loop a damping of only 0.17 here.
    assert kx / (2 * math.sqrt(ky)) == pytest.approx(0.17, abs=0.01)
    assert kth == pytest.approx(2 * 0.7 * math.sqrt(ky))  # ≈ 8.15
    # At 1 m/s k_y* ≈ 0.67 and k_x ≈ 1.18 > 1.4 sqrt(0.67) ≈ 1.15: the floor does not bind.
    assert fb.pole_placement_gains(1.0, 0.0, damped) == fb.pole_placement_gains(1.0, 0.0, plain)
    # The floor uses the capped k_y, and k_theta is capped after it.
    capped_y = dataclasses.replace(damped, gain_max=(4.0, 10.0, 12.0))
    _, ky, kth = fb.pole_placement_gains(0.18, 0.5, capped_y)
    assert ky == 10.0 and kth == pytest.approx(1.4 * math.sqrt(10.0))
    capped_theta = dataclasses.replace(damped, gain_max=(4.0, 60.0, 4.0))
    assert fb.pole_placement_gains(0.18, 0.5, capped_theta)[2] == 4.0


def test_step_ahead_acceleration_reaches_the_command_in_one_period() -> None:
    assert fb.step_ahead_acceleration((0.2, 0.5), (0.1, -0.5), 0.5) == pytest.approx((0.2, 2.0))
    # Held over Ts through the nominal inverse dynamics, it brings (v, omega) to the command.
    robot, dt = RobotParams(), 0.5
    command, velocity = (0.15, 0.3), (0.1, -0.1)
    torque = fb.torque_command(fb.step_ahead_acceleration(command, velocity, dt), robot)
    assert max(abs(t) for t in torque) < robot.torque_limit  # not clipped
    *_, v, omega = dynamics.step(
        (0.0, 0.0, 0.0, *velocity),
        torque,
        0.0,
        robot,
        dynamics.Disturbance.off(),
        dynamics.Quadrature.make(dt),
    )
    assert (v, omega) == pytest.approx(command)


def _law_acceleration(
    law: fb.GradientLaw,
    error: tuple[float, float, float],
    velocity: tuple[float, float],
    reference: tuple[float, float],
    gains: tuple[float, float, float],
    dt: float,
) -> tuple[float, float]:
    if law == "step-ahead":
        command = fb.backstepping_command(error, *reference, gains)
        return fb.step_ahead_acceleration(command, velocity, dt)
    a_v, a_w, *_ = fb.acceleration_command(
        error, velocity, reference, (0.01, -0.02), gains, dt, law
    )
    return a_v, a_w


@pytest.mark.parametrize("law", ["corrected", "literal", "step-ahead"])
def test_gain_gradient_matches_finite_differences(law: fb.GradientLaw) -> None:
    robot = RobotParams()
    jac = np.array([[0.5, 0.5], [0.1, -0.1], [-2.0, 2.0]])
    target = np.array([0.1, 0.05, 0.02])
    error, velocity, reference, dt = (0.05, 0.03, 0.1), (0.1, 0.0), (0.2, 0.3), 0.5

    def prediction(gains: np.ndarray) -> np.ndarray:
        accel = _law_acceleration(law, error, velocity, reference, tuple(gains), dt)
        return jac @ np.array(inverse_dynamics(*accel, robot))

    def cost(gains: np.ndarray) -> float:
        return 0.5 * float(np.sum((target - prediction(gains)) ** 2))

    gains = np.array([1.0, 10.0, 2.0])
    e_dot = fb.error_rate(error, *velocity, *reference)
    grad = fb.gain_gradient(
        error, e_dot, reference[0], target - prediction(gains), jac, robot, dt, law
    )
    h = 1e-6
    numeric = [
        (cost(gains + h * np.eye(3)[i]) - cost(gains - h * np.eye(3)[i])) / (2 * h)
        for i in range(3)
    ]
    np.testing.assert_allclose(grad, numeric, rtol=1e-4, atol=1e-12)


def test_gain_gradient_default_is_the_corrected_law_and_rejects_other_names() -> None:
    args = (
        (0.05, 0.03, 0.1),
        (0.0, 0.01, -0.3),
        0.2,
        np.array([0.1, 0.05, 0.02]),
        np.ones((3, 2)),
        RobotParams(),
        0.5,
    )
    np.testing.assert_array_equal(fb.gain_gradient(*args), fb.gain_gradient(*args, "corrected"))
    assert not np.allclose(fb.gain_gradient(*args, "literal"), fb.gain_gradient(*args))
    with pytest.raises(ValueError, match="law must be"):
        fb.gain_gradient(*args, "step_ahead")  # type: ignore[arg-type]
