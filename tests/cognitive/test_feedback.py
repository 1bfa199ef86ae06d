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


WIDE = (1e9, 1e9, 1e9)  # gain limits that never bind
# Eqs. 20–21 in the derived form, no lateral damping floor, no binding limit.
PLAIN_DERIVED = fb.GainDesign(
    damping=0.7,
    natural_frequency=1.0,
    dt=0.5,
    placement="derived",
    lateral_damping=False,
    gain_max=WIDE,
)


def test_gains_match_eqs_20_21_on_known_values() -> None:
    design = PLAIN_DERIVED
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
    derived = fb.pole_placement_gains(0.18, 0.5, fb.GainDesign(placement="derived"))
    printed = fb.pole_placement_gains(0.18, 0.5, fb.GainDesign(placement="printed"))
    assert derived[1] != printed[1]
    for placement in fb.PLACEMENTS:
        design = fb.GainDesign(placement=placement)
        for v in (-0.2, 0.0, 0.01, 0.1, 0.3):
            for w in (-3.0, 0.0, 0.5, 0.95, 3.0):
                gains = fb.pole_placement_gains(v, w, design)
                assert all(
                    design.gain_min <= g <= m for g, m in zip(gains, design.gain_max, strict=True)
                )
    with pytest.raises(ValueError, match="placement"):
        fb.GainDesign(placement="other")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="gain_max"):
        fb.GainDesign(gain_max=(4.0, 0.01, 20.0))


def _matched(poles: np.ndarray, desired: tuple[complex, ...]) -> float:
    """The largest distance from a desired pole to the nearest achieved one."""
    return max(float(np.min(np.abs(poles - d))) for d in desired)


# Both paper paths: the lemniscate has v_r in 0.066–0.268 m/s and |omega_r| <= 0.95 rad/s, the
# square v_r in 0.088–0.125 m/s and omega_r in 0–2 rad/s (its corners).
GRID_V = np.linspace(0.05, 0.3, 11)
GRID_W = np.linspace(-2.0, 2.0, 41)


@pytest.mark.parametrize("natural_frequency", [0.6, 0.8, 1.0, 1.5])
def test_exact_placement_places_every_pole(natural_frequency: float) -> None:
    design = fb.GainDesign(
        natural_frequency=natural_frequency, placement="exact", lateral_damping=False, gain_max=WIDE
    )
    desired = design.desired_poles()
    for v in GRID_V:
        for w in GRID_W:
            gains = fb.exact_gains(v, w, desired, design.dt)
            assert _matched(fb.closed_loop_poles(v, w, gains, design.dt), desired) < 1e-9
            if min(gains) > design.gain_min:  # inside the limits the policy's gains are these
                assert fb.pole_placement_gains(v, w, design) == gains
    # omega_r = 0 decouples e_x: k_x places the real pole, the lateral loop the complex pair.
    kx, ky, kth = fb.exact_gains(0.1, 0.0, desired, 0.5)
    lam = [(p - 1) / 0.5 for p in desired]
    assert kx == pytest.approx(-lam[0].real)
    assert kth * 0.1 == pytest.approx(-(lam[1] + lam[2]).real)
    assert ky * 0.01 == pytest.approx((lam[1] * lam[2]).real)


def test_eqs_20_21_leave_the_determinant_free() -> None:
    """docs/controller.md §4: v_r = 0.178 m/s, omega_r = 0, xi = 0.7, omega_n = 0.8 rad/s."""
    v, w = 0.178, 0.0
    for placement in ("derived", "printed"):
        design = fb.GainDesign(
            natural_frequency=0.8, placement=placement, lateral_damping=False, gain_max=WIDE
        )
        desired = np.array(design.desired_poles())
        poles = fb.closed_loop_poles(v, w, fb.pole_placement_gains(v, w, design), 0.5)
        # The trace matches (so does the second coefficient for "derived"), the product not.
        assert np.sum(poles).real == pytest.approx(np.sum(desired).real)
        assert abs(np.prod(poles) - np.prod(desired)) > 0.05
        assert max(abs(poles)) > 1.0  # unstable
    design = fb.GainDesign(
        natural_frequency=0.8, placement="derived", lateral_damping=False, gain_max=WIDE
    )
    poles = fb.closed_loop_poles(v, w, fb.pole_placement_gains(v, w, design), 0.5)
    np.testing.assert_allclose(np.poly(poles)[:3], np.poly(design.desired_poles())[:3].real)
    np.testing.assert_allclose(poles, [0.169 + 0j, 0.926 - 0.478j, 0.926 + 0.478j], atol=1e-3)
    np.testing.assert_allclose(
        np.sort_complex(np.array(design.desired_poles())),
        [0.571 + 0j, 0.725 - 0.213j, 0.725 + 0.213j],
        atol=1e-3,
    )
    # The lateral damping floor brings them back inside the unit circle.
    floored = dataclasses.replace(design, lateral_damping=True)
    assert max(abs(fb.closed_loop_poles(v, w, fb.pole_placement_gains(v, w, floored), 0.5))) < 1


def test_exact_gains_singular_cases() -> None:
    design = fb.GainDesign(placement="exact", lateral_damping=False)
    desired = design.desired_poles()
    with pytest.raises(ValueError, match="v_ref"):
        fb.exact_gains(0.0, 0.3, desired, 0.5)
    with pytest.raises(ValueError, match="conjugate"):
        fb.exact_gains(0.1, 0.3, (0.5, 0.6 + 0.1j, 0.6 + 0.1j), 0.5)
    # Below v_floor (and backwards) the design is that of v_floor.
    at_floor = fb.pole_placement_gains(design.v_floor, 0.3, design)
    for v in (0.0, 0.01, -0.01, -design.v_floor):
        assert fb.pole_placement_gains(v, 0.3, design) == at_floor


def test_robot_frame_error_eq_10() -> None:
    e = fb.robot_frame_error((0.0, 0.0, math.pi / 2), (0.0, 1.0, math.pi / 2 + 0.1))
    assert e == pytest.approx((1.0, 0.0, 0.1))


def test_zero_error_gives_the_reference_velocity() -> None:
    assert fb.backstepping_command((0.0, 0.0, 0.0), 0.2, 0.4, (1, 2, 3)) == (0.2, 0.4)


def test_error_rate_is_the_derivative_of_eq_10() -> None:
    """Robot and reference on circular arcs (closed form): d/dt of eq. 10 is eq. 11."""

    def arc(q0: tuple[float, ...], v: float, w: float, t: float) -> tuple[float, float, float]:
        x, y, th = q0
        return (
            x + v / w * (math.sin(th + w * t) - math.sin(th)),
            y - v / w * (math.cos(th + w * t) - math.cos(th)),
            th + w * t,
        )

    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(20):
        robot0, ref0 = tuple(rng.uniform(-1, 1, 3)), tuple(rng.uniform(-1, 1, 3))
        v, w, v_r, w_r = rng.uniform(0.05, 0.3), rng.uniform(0.1, 1), *rng.uniform(0.1, 1, 2)
        t = rng.uniform(0, 2)
        error = [
            np.array(fb.robot_frame_error(arc(robot0, v, w, s), arc(ref0, v_r, w_r, s)))
            for s in (t - h, t, t + h)
        ]
        numeric = (error[2] - error[0]) / (2 * h)
        expected = fb.error_rate(tuple(error[1]), v, w, v_r, w_r)  # type: ignore[arg-type]
        np.testing.assert_allclose(expected, numeric, atol=1e-7)
    # A robot on the reference point, heading along it, at the reference's velocity: no change.
    assert fb.error_rate((0.0, 0.0, 0.0), 0.2, 0.5, 0.2, 0.5) == (0.0, 0.0, 0.0)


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
    plain = PLAIN_DERIVED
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


@pytest.mark.parametrize("law", ["literal", "step-ahead"])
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


def test_gain_gradient_default_is_the_step_ahead_law_and_rejects_other_names() -> None:
    args = (
        (0.05, 0.03, 0.1),
        (0.0, 0.01, -0.3),
        0.2,
        np.array([0.1, 0.05, 0.02]),
        np.ones((3, 2)),
        RobotParams(),
        0.5,
    )
    np.testing.assert_array_equal(fb.gain_gradient(*args), fb.gain_gradient(*args, "step-ahead"))
    assert not np.allclose(fb.gain_gradient(*args, "literal"), fb.gain_gradient(*args))
    for name in ("step_ahead", "corrected"):  # the continuous-time law has no gain gradient
        with pytest.raises(ValueError, match="law must be"):
            fb.gain_gradient(*args, name)  # type: ignore[arg-type]
