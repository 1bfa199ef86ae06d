"""The back-stepping feedback law and its gains (eqs. 10–21)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.cognitive import feedback as fb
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


def test_gain_gradient_matches_finite_differences() -> None:
    robot = RobotParams()
    jac = np.array([[0.5, 0.5], [0.1, -0.1], [-2.0, 2.0]])
    target = np.array([0.1, 0.05, 0.02])
    error, v_ref, dt = (0.05, 0.03, 0.1), 0.2, 0.5

    def cost(gains: np.ndarray) -> float:
        a_v, a_w, *_ = fb.acceleration_command(
            error, (0.1, 0.0), (v_ref, 0.3), (0.0, 0.0), tuple(gains), dt
        )
        tau = np.array(inverse_dynamics(a_v, a_w, robot))
        prediction = jac @ tau
        return 0.5 * float(np.sum((target - prediction) ** 2))

    gains = np.array([1.0, 10.0, 2.0])
    a_v, a_w, *_ = fb.acceleration_command(
        error, (0.1, 0.0), (v_ref, 0.3), (0.0, 0.0), tuple(gains), dt
    )
    tau = np.array(inverse_dynamics(a_v, a_w, robot))
    e_dot = fb.error_rate(error, 0.1, 0.0, v_ref, 0.3)
    grad = fb.gain_gradient(error, e_dot, v_ref, target - jac @ tau, jac, robot, dt)
    h = 1e-6
    numeric = [
        (cost(gains + h * np.eye(3)[i]) - cost(gains - h * np.eye(3)[i])) / (2 * h)
        for i in range(3)
    ]
    np.testing.assert_allclose(grad, numeric, rtol=1e-4, atol=1e-12)
