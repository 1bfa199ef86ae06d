"""Tests for gym_cnc.dynamics: the held-torque model against closed forms and a fine RK4."""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math

import numpy as np
import pytest

from gym_cnc import dynamics
from gym_cnc.dynamics import (
    DISTURBANCE_MODES,
    Disturbance,
    DisturbanceRows,
    Quadrature,
    RobotParams,
    accelerations,
    inverse_dynamics,
    wheel_speeds,
)

PARAMS = RobotParams()
DT = 0.5
OFF = Disturbance.off()


def rk4_reference(
    state: tuple[float, ...],
    torque: tuple[float, float],
    t0: float,
    params: RobotParams,
    disturbance: Disturbance,
    dt: float = DT,
    substeps: int = 20000,
) -> tuple[float, ...]:
    """Integrate the model of the dynamics docstring with classical RK4, independently of step.

    The right-hand side is written straight from the equations: the torques (plus the
    disturbance in torque mode) give v' and omega'; the pose moves with v and omega (plus the
    disturbance in velocity mode).
    """
    tau_l, tau_r = torque
    mass, inertia = params.mass, params.inertia
    base, radius = params.wheel_base, params.wheel_radius
    mode = disturbance.mode
    a1, a2 = disturbance.amplitude
    freq = disturbance.frequency
    phase = disturbance.phase

    def rhs(t: float, s: tuple[float, ...]) -> tuple[float, ...]:
        _, _, th, v, w = s
        w1 = a1 * math.sin(freq * t + phase)
        w2 = a2 * math.sin(freq * t + phase)
        left, right = (tau_l + w1, tau_r + w2) if mode == "torque" else (tau_l, tau_r)
        v_dot = (left + right) / (mass * radius)
        w_dot = base * (right - left) / (2.0 * inertia * radius)
        v_move, w_move = (v + w1, w + w2) if mode == "velocity" else (v, w)
        return v_move * math.cos(th), v_move * math.sin(th), w_move, v_dot, w_dot

    h = dt / substeps
    s = tuple(float(c) for c in state)
    t = t0
    for _ in range(substeps):
        k1 = rhs(t, s)
        k2 = rhs(t + h / 2, tuple(a + h / 2 * b for a, b in zip(s, k1, strict=True)))
        k3 = rhs(t + h / 2, tuple(a + h / 2 * b for a, b in zip(s, k2, strict=True)))
        k4 = rhs(t + h, tuple(a + h * b for a, b in zip(s, k3, strict=True)))
        s = tuple(
            a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
            for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4, strict=True)
        )
        t += h
    return s


def closed_form_theta_v_omega(
    state: tuple[float, ...],
    torque: tuple[float, float],
    t0: float,
    params: RobotParams,
    disturbance: Disturbance,
    dt: float = DT,
) -> tuple[float, float, float]:
    """theta, v, omega at t0 + dt, integrated by hand from the model."""
    _, _, th, v, w = state
    lin = 1.0 / (params.mass * params.wheel_radius)
    ang = params.wheel_base / (2.0 * params.inertia * params.wheel_radius)
    a_v = (torque[0] + torque[1]) * lin
    a_w = (torque[1] - torque[0]) * ang
    f = disturbance.frequency
    a1, a2 = disturbance.amplitude
    # I1 = ∫_{t0}^{t0+dt} sin(f u + p) du; I2 = ∫_0^dt ∫_{t0}^{t0+s} sin(f u + p) du ds, written
    # with the phase shifted into time: sin(f u + p) = sin(f (u + p / f)).
    t0 = t0 + disturbance.phase / f
    i1 = (math.cos(f * t0) - math.cos(f * (t0 + dt))) / f
    i2 = (dt * math.cos(f * t0) - (math.sin(f * (t0 + dt)) - math.sin(f * t0)) / f) / f
    theta = th + w * dt + 0.5 * a_w * dt**2
    v_new = v + a_v * dt
    w_new = w + a_w * dt
    if disturbance.mode == "velocity":
        theta += a2 * i1
    elif disturbance.mode == "torque":
        v_new += (a1 + a2) * lin * i1
        w_new += (a2 - a1) * ang * i1
        theta += (a2 - a1) * ang * i2
    return theta, v_new, w_new


def run_step(
    state: tuple[float, ...],
    torque: tuple[float, float],
    t0: float = 0.0,
    disturbance: Disturbance = OFF,
    quadrature: Quadrature | None = None,
    params: RobotParams = PARAMS,
) -> tuple[float, ...]:
    quad = Quadrature.make(DT) if quadrature is None else quadrature
    return dynamics.step(state, torque, t0, params, disturbance, quad)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------------
# Closed forms


def test_straight_line_from_rest_follows_half_a_t_squared() -> None:
    tau = 0.004
    heading = 0.7
    a = 2.0 * tau / (PARAMS.mass * PARAMS.wheel_radius)
    state: tuple[float, ...] = (0.3, -0.2, heading, 0.0, 0.0)
    for k in range(1, 5):
        state = run_step(state, (tau, tau), t0=(k - 1) * DT)
        t = k * DT
        assert state[3] == pytest.approx(a * t, rel=1e-12)
        assert state[4] == 0.0
        assert state[2] == heading
        distance = 0.5 * a * t * t
        assert state[0] == pytest.approx(0.3 + distance * math.cos(heading), abs=1e-12)
        assert state[1] == pytest.approx(-0.2 + distance * math.sin(heading), abs=1e-12)


def test_spin_on_the_spot_keeps_position_and_follows_half_alpha_t_squared() -> None:
    tau = 0.01
    alpha = PARAMS.wheel_base * (2.0 * tau) / (2.0 * PARAMS.inertia * PARAMS.wheel_radius)
    state: tuple[float, ...] = (1.0, 2.0, -0.4, 0.0, 0.0)
    for k in range(1, 5):
        state = run_step(state, (-tau, tau), t0=(k - 1) * DT)
        t = k * DT
        assert state[0] == 1.0
        assert state[1] == 2.0
        assert state[3] == 0.0
        assert state[4] == pytest.approx(alpha * t, rel=1e-12)
        assert state[2] == pytest.approx(-0.4 + 0.5 * alpha * t * t, rel=1e-12)


def test_constant_speed_and_turn_rate_traces_a_circle() -> None:
    # No torque: v and omega stay constant, the robot drives an arc of radius v / omega.
    v, w = 0.2, 0.8
    state = (0.0, 0.0, 0.0, v, w)
    out = run_step(state, (0.0, 0.0))
    radius = v / w
    assert out[3] == v
    assert out[4] == w
    assert out[2] == pytest.approx(w * DT, rel=1e-14)
    assert out[0] == pytest.approx(radius * math.sin(w * DT), abs=1e-13)
    assert out[1] == pytest.approx(radius * (1.0 - math.cos(w * DT)), abs=1e-13)


def test_theta_is_not_wrapped() -> None:
    out = run_step((0.0, 0.0, 3.0, 0.0, 2.0), (0.0, 0.0))
    assert out[2] == pytest.approx(4.0)


# Cases: (initial state, torques, t0, disturbance amplitude); every case has nonzero v, omega
# and t0, and torques well inside the limit (0.25 N·m).
CASES = [
    ((0.1, -0.3, 0.4, 0.15, 0.3), (0.002, 0.006), 3.7, (0.01, 0.01)),
    ((-1.0, 0.5, -2.0, 0.25, -0.6), (0.01, -0.004), 12.25, (0.01, -0.02)),
    ((0.0, 0.0, 1.2, -0.05, 0.9), (-0.03, 0.05), 40.5, (0.02, 0.005)),
]


@functools.cache
def cached_rk4(case_index: int, mode: str) -> tuple[float, ...]:
    state, torque, t0, amplitude = CASES[case_index]
    return rk4_reference(state, torque, t0, PARAMS, Disturbance(mode, amplitude))  # type: ignore[arg-type]


@pytest.mark.parametrize("mode", DISTURBANCE_MODES)
@pytest.mark.parametrize("case_index", range(len(CASES)))
def test_constant_torque_step_matches_closed_form_and_fine_rk4(case_index: int, mode: str) -> None:
    state, torque, t0, amplitude = CASES[case_index]
    disturbance = Disturbance(mode, amplitude)  # type: ignore[arg-type]
    out = run_step(state, torque, t0=t0, disturbance=disturbance)
    theta, v, w = closed_form_theta_v_omega(state, torque, t0, PARAMS, disturbance)
    assert out[2] == pytest.approx(theta, abs=1e-12)
    assert out[3] == pytest.approx(v, abs=1e-12)
    assert out[4] == pytest.approx(w, abs=1e-12)
    reference = cached_rk4(case_index, mode)
    np.testing.assert_allclose(out[:2], reference[:2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(out[2:], reference[2:], rtol=0, atol=1e-10)


def test_velocity_mode_leaves_the_velocity_states_undisturbed() -> None:
    state, torque, t0, _ = CASES[0]
    plain = run_step(state, torque, t0=t0)
    disturbed = run_step(state, torque, t0=t0, disturbance=Disturbance("velocity", (0.05, 0.05)))
    assert disturbed[3] == plain[3]
    assert disturbed[4] == plain[4]
    assert disturbed[2] != plain[2]
    assert disturbed[:2] != plain[:2]


PHASES = (1.1, -2.5)


@functools.cache
def cached_rk4_phase(case_index: int, mode: str, phase: float) -> tuple[float, ...]:
    state, torque, t0, amplitude = CASES[case_index]
    disturbance = Disturbance(mode, amplitude, phase=phase)  # type: ignore[arg-type]
    return rk4_reference(state, torque, t0, PARAMS, disturbance)


@pytest.mark.parametrize("phase", PHASES)
@pytest.mark.parametrize("mode", ["velocity", "torque"])
@pytest.mark.parametrize("case_index", [0, 2])
def test_step_with_a_phase_matches_closed_form_and_fine_rk4(
    case_index: int, mode: str, phase: float
) -> None:
    state, torque, t0, amplitude = CASES[case_index]
    disturbance = Disturbance(mode, amplitude, phase=phase)  # type: ignore[arg-type]
    out = run_step(state, torque, t0=t0, disturbance=disturbance)
    theta, v, w = closed_form_theta_v_omega(state, torque, t0, PARAMS, disturbance)
    assert out[2] == pytest.approx(theta, abs=1e-12)
    assert out[3] == pytest.approx(v, abs=1e-12)
    assert out[4] == pytest.approx(w, abs=1e-12)
    reference = cached_rk4_phase(case_index, mode, phase)
    np.testing.assert_allclose(out[:2], reference[:2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(out[2:], reference[2:], rtol=0, atol=1e-10)
    # The phase matters: the step differs from the one without it by more than the tolerance.
    plain = run_step(state, torque, t0=t0, disturbance=dataclasses.replace(disturbance, phase=0))
    assert max(abs(a - b) for a, b in zip(out, plain, strict=True)) > 1e-6


@pytest.mark.parametrize("mode", ["velocity", "torque"])
def test_phase_is_a_shift_in_time(mode: str) -> None:
    # sin(f t + p) = sin(f (t + p / f)): a phase p at t0 is no phase at t0 + p / f.
    state, torque, t0, amplitude = CASES[0]
    f, p = 2.0, 0.9
    shifted = run_step(state, torque, t0, Disturbance(mode, amplitude, f, phase=p))  # type: ignore[arg-type]
    later = run_step(state, torque, t0 + p / f, Disturbance(mode, amplitude, f))  # type: ignore[arg-type]
    np.testing.assert_allclose(shifted, later, rtol=0, atol=1e-13)


@pytest.mark.parametrize("mode", ["velocity", "torque"])
def test_zero_frequency_with_a_phase_is_a_constant_disturbance(mode: str) -> None:
    state, torque, t0, amplitude = CASES[0]
    disturbance = Disturbance(mode, amplitude, frequency=0.0, phase=0.7)  # type: ignore[arg-type]
    assert disturbance.value(5.0) == pytest.approx(
        (amplitude[0] * math.sin(0.7), amplitude[1] * math.sin(0.7))
    )
    out = run_step(state, torque, t0=t0, disturbance=disturbance)
    reference = rk4_reference(state, torque, t0, PARAMS, disturbance, substeps=2000)
    np.testing.assert_allclose(out, reference, rtol=0, atol=1e-10)


# ---------------------------------------------------------------------------------------------
# Quadrature


def test_quadrature_make_nodes_and_weights() -> None:
    quad = Quadrature.make(0.5, panels=3, nodes=4)
    assert quad.dt == 0.5
    assert len(quad.offsets) == len(quad.weights) == 12
    assert sum(quad.weights) == pytest.approx(0.5, rel=1e-14)
    assert all(0.0 < s < 0.5 for s in quad.offsets)
    assert list(quad.offsets) == sorted(quad.offsets)
    assert all(w > 0 for w in quad.weights)
    # Each panel holds `nodes` nodes: 4 nodes in (0, 1/6), 4 in (1/6, 1/3), 4 in (1/3, 1/2).
    for p in range(3):
        assert all(p / 6 < s < (p + 1) / 6 for s in quad.offsets[4 * p : 4 * p + 4])


@pytest.mark.parametrize("nodes", [1, 2, 3, 5])
def test_quadrature_is_exact_for_polynomials_up_to_degree_2n_minus_1(nodes: int) -> None:
    dt = 0.7
    quad = Quadrature.make(dt, panels=2, nodes=nodes)
    for degree in range(2 * nodes):
        approx = sum(w * s**degree for s, w in zip(quad.offsets, quad.weights, strict=True))
        assert approx == pytest.approx(dt ** (degree + 1) / (degree + 1), rel=1e-12)
    degree = 2 * nodes
    approx = sum(w * s**degree for s, w in zip(quad.offsets, quad.weights, strict=True))
    assert approx != pytest.approx(dt ** (degree + 1) / (degree + 1), rel=1e-12)


@pytest.mark.parametrize(
    ("dt", "panels", "nodes"),
    [(0.0, 1, 6), (-0.5, 1, 6), (math.nan, 1, 6), (0.5, 0, 6), (0.5, 1, 0)],
)
def test_quadrature_make_rejects_bad_settings(dt: float, panels: int, nodes: int) -> None:
    with pytest.raises(ValueError, match=r"dt|panels"):
        Quadrature.make(dt, panels=panels, nodes=nodes)


def test_integration_accuracy_improves_with_quadrature_settings() -> None:
    # The hardest case: strong angular acceleration and a torque-mode disturbance.
    index, mode = 2, "torque"
    state, torque, t0, amplitude = CASES[index]
    disturbance = Disturbance(mode, amplitude)
    reference = cached_rk4(index, mode)

    def error(panels: int, nodes: int) -> float:
        out = run_step(state, torque, t0, disturbance, Quadrature.make(DT, panels, nodes))
        return math.hypot(out[0] - reference[0], out[1] - reference[1])

    by_nodes = [error(1, n) for n in (1, 2, 3, 4)]
    assert by_nodes[0] > 1e-5  # the midpoint rule is visibly off
    assert all(b < a / 10 for a, b in itertools.pairwise(by_nodes))
    by_panels = [error(p, 1) for p in (1, 2, 4, 8)]
    # Composite midpoint: second order, the error falls about 4x per halving.
    for a, b in itertools.pairwise(by_panels):
        assert 3.0 < a / b < 5.0
    assert error(1, 6) < 1e-10
    assert error(4, 3) < 1e-9
    assert error(8, 3) < 1e-10


# ---------------------------------------------------------------------------------------------
# Sign convention, inverse dynamics, wheel speeds


def test_larger_right_torque_turns_counter_clockwise() -> None:
    a_v, a_w = accelerations(0.01, 0.02, PARAMS)
    assert a_v > 0
    assert a_w > 0
    out = run_step((0.0, 0.0, 0.0, 0.1, 0.0), (0.01, 0.02))
    assert out[4] > 0
    assert out[2] > 0
    assert out[1] > 0  # heading +x and turning left: y grows
    mirrored = run_step((0.0, 0.0, 0.0, 0.1, 0.0), (0.02, 0.01))
    assert mirrored[4] == pytest.approx(-out[4])
    assert mirrored[1] == pytest.approx(-out[1])
    assert mirrored[0] == pytest.approx(out[0])


def test_accelerations_match_the_reduced_equation_three() -> None:
    tau_l, tau_r = 0.03, -0.01
    a_v, a_w = accelerations(tau_l, tau_r, PARAMS)
    assert a_v == pytest.approx((tau_l + tau_r) / (0.65 * 0.033))
    assert a_w == pytest.approx(0.105 * (tau_r - tau_l) / (2 * 0.36 * 0.033))
    assert PARAMS.linear_gain == pytest.approx(1 / (0.65 * 0.033))
    assert PARAMS.angular_gain == pytest.approx(0.105 / (2 * 0.36 * 0.033))


def test_inverse_dynamics_is_the_exact_inverse_of_accelerations() -> None:
    rng = np.random.default_rng(3)
    params = RobotParams(mass=1.3, inertia=0.02, wheel_base=0.2, wheel_radius=0.05)
    for a_v, a_w in rng.uniform(-5, 5, size=(50, 2)):
        back = accelerations(*inverse_dynamics(a_v, a_w, params), params)
        assert back == pytest.approx((a_v, a_w), rel=1e-12, abs=1e-12)
    for tau_l, tau_r in rng.uniform(-0.3, 0.3, size=(50, 2)):
        back = inverse_dynamics(*accelerations(tau_l, tau_r, params), params)
        assert back == pytest.approx((tau_l, tau_r), rel=1e-12, abs=1e-14)
    # Array inputs work the same way.
    a = rng.uniform(-5, 5, size=(2, 10))
    back_v, back_w = accelerations(*inverse_dynamics(a[0], a[1], params), params)
    np.testing.assert_allclose(back_v, a[0], rtol=1e-12)
    np.testing.assert_allclose(back_w, a[1], rtol=1e-12)


def test_inverse_dynamics_matches_the_notes_formula() -> None:
    a_v, a_w = 0.4, -1.5
    tau_l, tau_r = inverse_dynamics(a_v, a_w, PARAMS)
    m, inertia, base, r = PARAMS.mass, PARAMS.inertia, PARAMS.wheel_base, PARAMS.wheel_radius
    # tau_L,R = (M r / 2) a_v ∓ (I r / L) a_omega with this package's sign convention.
    assert tau_l == pytest.approx(m * r / 2 * a_v - inertia * r / base * a_w)
    assert tau_r == pytest.approx(m * r / 2 * a_v + inertia * r / base * a_w)


def test_wheel_speeds() -> None:
    left, right = wheel_speeds(0.1, 0.0, PARAMS)
    assert left == pytest.approx(right) == pytest.approx(0.1 / 0.033)
    left, right = wheel_speeds(0.0, 1.0, PARAMS)
    assert right == pytest.approx(0.0525 / 0.033)
    assert left == pytest.approx(-right)


# ---------------------------------------------------------------------------------------------
# Disturbance behaviour


@pytest.mark.parametrize(
    "disturbance",
    [
        Disturbance.off(),
        Disturbance("none", (0.5, 0.5)),
        Disturbance("velocity", (0.0, 0.0)),
        Disturbance("torque", (0.0, 0.0)),
    ],
)
def test_disturbance_off_gives_the_undisturbed_closed_form(disturbance: Disturbance) -> None:
    assert not disturbance.active
    assert disturbance.value(0.8) == (0.0, 0.0)
    state, torque, t0, _ = CASES[1]
    out = run_step(state, torque, t0=t0, disturbance=disturbance)
    theta, v, w = closed_form_theta_v_omega(state, torque, t0, PARAMS, Disturbance.off())
    assert out[2:] == pytest.approx((theta, v, w), abs=1e-13)
    reference = cached_rk4(1, "none")
    np.testing.assert_allclose(out[:2], reference[:2], rtol=0, atol=1e-9)
    assert out == run_step(state, torque, t0=t0, disturbance=Disturbance.off())


def test_disturbance_value_and_active() -> None:
    d = Disturbance("velocity", (0.01, 0.03), frequency=2.0)
    assert d.active
    assert d.value(0.4) == pytest.approx((0.01 * math.sin(0.8), 0.03 * math.sin(0.8)))
    assert Disturbance("torque", [0.01, 0.0]).active
    assert Disturbance().mode == "velocity"
    assert Disturbance().amplitude == (0.01, 0.01)
    assert Disturbance().frequency == 2.0


def test_equal_torque_disturbance_does_not_turn_and_accelerates_by_2a_over_mr() -> None:
    amplitude = 0.01
    disturbance = Disturbance("torque", (amplitude, amplitude), frequency=2.0)
    state = (0.0, 0.0, 0.3, 0.1, 0.2)
    for t0 in (0.0, 1.3, 7.9):
        plain = run_step(state, (0.0, 0.0), t0=t0)
        out = run_step(state, (0.0, 0.0), t0=t0, disturbance=disturbance)
        assert out[2] == plain[2]
        assert out[4] == plain[4]
    # At the disturbance's crest (sin(2 t) = 1), over a tiny period, dv/dt = 2 A / (M r).
    gain = 2 * amplitude / (PARAMS.mass * PARAMS.wheel_radius)
    assert gain == pytest.approx(0.932, abs=1e-3)  # docs/paper-notes.md §1: ≈ 0.93 m/s²
    tiny = 1e-6
    out = dynamics.step(state, (0.0, 0.0), math.pi / 4, PARAMS, disturbance, Quadrature.make(tiny))
    assert (out[3] - state[3]) / tiny == pytest.approx(gain, rel=1e-6)


def test_disturbance_value_honours_the_phase() -> None:
    d = Disturbance("velocity", (0.01, 0.03), frequency=2.0, phase=0.5)
    assert d.value(0.4) == pytest.approx((0.01 * math.sin(1.3), 0.03 * math.sin(1.3)))
    assert Disturbance().phase == 0.0
    assert Disturbance.off().value(1.0) == (0.0, 0.0)


def test_disturbance_phase_depends_on_t0() -> None:
    d = Disturbance("velocity", (0.05, 0.05))
    state = (0.0, 0.0, 0.0, 0.1, 0.0)
    assert run_step(state, (0.0, 0.0), 0.0, d) != run_step(state, (0.0, 0.0), 1.0, d)
    # sin(2 t) has period pi: the same step from t0 and t0 + pi agrees.
    a = run_step(state, (0.0, 0.0), 0.3, d)
    b = run_step(state, (0.0, 0.0), 0.3 + math.pi, d)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-13)


def test_zero_frequency_disturbance_is_inert() -> None:
    state, torque, t0, _ = CASES[0]
    plain = run_step(state, torque, t0=t0)
    for mode in ("velocity", "torque"):
        out = run_step(state, torque, t0=t0, disturbance=Disturbance(mode, (0.1, 0.1), 0.0))
        np.testing.assert_allclose(out, plain, rtol=0, atol=1e-15)


# ---------------------------------------------------------------------------------------------
# numpy / math agreement


def random_rows(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, 5) states and (n, 2) torques well inside the limit, for the numpy path."""
    states = np.column_stack(
        [
            rng.uniform(-2, 2, n),
            rng.uniform(-2, 2, n),
            rng.uniform(-4, 4, n),
            rng.uniform(-0.3, 0.3, n),
            rng.uniform(-1, 1, n),
        ]
    )
    return states, rng.uniform(-0.25, 0.25, size=(n, 2))


@pytest.mark.parametrize("mode", DISTURBANCE_MODES)
def test_numpy_arrays_give_the_same_numbers_as_math_per_row(mode: str) -> None:
    rng = np.random.default_rng(11)
    n = 9
    states, torques = random_rows(rng, n)
    t0 = 6.5
    disturbance = Disturbance(mode, (0.01, -0.015))  # type: ignore[arg-type]
    quad = Quadrature.make(DT, panels=2, nodes=4)
    batch = dynamics.step(
        tuple(states.T), (torques[:, 0], torques[:, 1]), t0, PARAMS, disturbance, quad, xp=np
    )
    assert all(isinstance(c, np.ndarray) and c.shape == (n,) for c in batch)
    for i in range(n):
        row = dynamics.step(
            tuple(float(c) for c in states[i]),
            (float(torques[i, 0]), float(torques[i, 1])),
            t0,
            PARAMS,
            disturbance,
            quad,
            xp=math,
        )
        assert all(type(c) is float for c in row)
        np.testing.assert_allclose([c[i] for c in batch], row, rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize(
    ("frequency", "per_row_duration"), [(2.0, False), (2.0, True), (0.0, True)]
)
@pytest.mark.parametrize("mode", DISTURBANCE_MODES)
def test_disturbance_rows_give_each_row_its_own_amplitude_and_phase(
    mode: str, frequency: float, per_row_duration: bool
) -> None:
    # With xp=numpy the disturbance at the nodes comes from the angle-addition formulas; with a
    # per-row duration the nodes themselves are per row (gym_cnc.contact's bisection).
    rng = np.random.default_rng(5)
    n = 6
    states, torques = random_rows(rng, n)
    t0 = rng.uniform(0.0, 40.0, n)
    amplitude = rng.uniform(-0.03, 0.03, size=(n, 2))
    amplitude[2] = 0.0  # a row without disturbance among disturbed ones
    phase = rng.uniform(0.0, 2 * math.pi, n)
    duration = rng.uniform(0.0, DT, n) if per_row_duration else None
    rows = DisturbanceRows(mode, (amplitude[:, 0], amplitude[:, 1]), frequency, phase)  # type: ignore[arg-type]
    quad = Quadrature.make(DT, panels=2, nodes=4)
    batch = dynamics.step(
        tuple(states.T),
        (torques[:, 0], torques[:, 1]),
        t0,
        PARAMS,
        rows,
        quad,
        xp=np,
        duration=duration,
    )
    for i in range(n):
        disturbance = Disturbance(mode, tuple(amplitude[i]), frequency, float(phase[i]))  # type: ignore[arg-type]
        row = dynamics.step(
            tuple(float(c) for c in states[i]),
            (float(torques[i, 0]), float(torques[i, 1])),
            float(t0[i]),
            PARAMS,
            disturbance,
            quad,
            duration=None if duration is None else float(duration[i]),
        )
        np.testing.assert_allclose([c[i] for c in batch], row, rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("duration", [None, "shared", "per row"])
@pytest.mark.parametrize("per_row_disturbance", [False, True])
@pytest.mark.parametrize("mode", DISTURBANCE_MODES)
def test_all_nodes_at_once_equal_node_after_node_to_the_bit(
    monkeypatch: pytest.MonkeyPatch, mode: str, per_row_disturbance: bool, duration: str | None
) -> None:
    # Few rows take every quadrature node in one pass of (K, N) arrays; many rows go node
    # after node (NODES_AT_ONCE). The two must be the same numbers, not merely close.
    rng = np.random.default_rng(17)
    n = 7
    states, torques = random_rows(rng, n)
    t0 = rng.uniform(0.0, 40.0, n)
    disturbance: Disturbance | DisturbanceRows = Disturbance(mode, (0.01, -0.02), 2.0, 0.4)  # type: ignore[arg-type]
    if per_row_disturbance:
        amplitude = rng.uniform(-0.03, 0.03, size=(n, 2))
        disturbance = DisturbanceRows(
            mode,  # type: ignore[arg-type]
            (amplitude[:, 0], amplitude[:, 1]),
            2.0,
            rng.uniform(0.0, 2 * math.pi, n),
        )
    span = {None: None, "shared": 0.3, "per row": rng.uniform(0.0, DT, n)}[duration]
    quad = Quadrature.make(DT)

    def run() -> tuple[np.ndarray, ...]:
        return dynamics.step(
            tuple(states.T),
            (torques[:, 0], torques[:, 1]),
            t0,
            PARAMS,
            disturbance,
            quad,
            xp=np,
            duration=span,
        )

    assert n * len(quad.offsets) <= dynamics.NODES_AT_ONCE
    at_once = run()
    monkeypatch.setattr(dynamics, "NODES_AT_ONCE", 0)
    one_by_one = run()
    for a, b in zip(at_once, one_by_one, strict=True):
        assert a.shape == b.shape == (n,)
        np.testing.assert_array_equal(a, b)


def test_disturbance_rows_validation() -> None:
    ok = (np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="mode"):
        DisturbanceRows("wind", ok, 2.0, np.zeros(3))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="frequency"):
        DisturbanceRows("velocity", ok, math.nan, np.zeros(3))
    with pytest.raises(ValueError, match="shapes"):
        DisturbanceRows("velocity", ok, 2.0, np.zeros(2))
    with pytest.raises(ValueError, match="finite"):
        DisturbanceRows("velocity", ok, 2.0, np.array([0.0, math.inf, 0.0]))
    assert not DisturbanceRows("none", ok, 2.0, np.zeros(3)).active


# ---------------------------------------------------------------------------------------------
# Validation


def test_robot_params_defaults_are_the_papers() -> None:
    p = RobotParams()
    assert (p.mass, p.inertia, p.wheel_base, p.wheel_radius) == (0.65, 0.36, 0.105, 0.033)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.mass = 1.0  # type: ignore[misc]


@pytest.mark.parametrize("field", [f.name for f in dataclasses.fields(RobotParams)])
@pytest.mark.parametrize("value", [0.0, -0.2, math.nan, math.inf, "heavy", None, True])
def test_robot_params_rejects_bad_values_naming_field_and_value(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=rf"RobotParams\.{field}.*{value!r}"):
        RobotParams(**{field: value})  # type: ignore[arg-type]


def test_robot_params_accepts_numpy_scalars_and_stores_floats() -> None:
    p = RobotParams(mass=np.float32(0.5), inertia=np.int64(2))  # type: ignore[arg-type]
    assert type(p.mass) is float and p.mass == pytest.approx(0.5)
    assert type(p.inertia) is float and p.inertia == 2.0
    q = RobotParams().scaled(np.float32(1.5))  # type: ignore[arg-type]
    assert type(q.mass) is float


def test_robot_params_scaled() -> None:
    p = RobotParams().scaled(2.0)
    assert p.mass == pytest.approx(1.3)
    assert p.inertia == pytest.approx(0.72)
    assert p.wheel_base == 0.105
    assert p.wheel_radius == 0.033
    with pytest.raises(ValueError, match="mass"):
        RobotParams().scaled(-1.0)


def test_disturbance_rejects_an_unknown_mode_listing_the_allowed_ones() -> None:
    with pytest.raises(ValueError, match="wind") as info:
        Disturbance(mode="wind")  # type: ignore[arg-type]
    for mode in DISTURBANCE_MODES:
        assert repr(mode) in str(info.value)


@pytest.mark.parametrize("amplitude", [(0.01,), (0.01, 0.02, 0.03), (math.nan, 0.0), (0, math.inf)])
def test_disturbance_rejects_bad_amplitude_lengths_and_values(amplitude: tuple[float, ...]) -> None:
    with pytest.raises(ValueError, match="amplitude"):
        Disturbance(amplitude=amplitude)  # type: ignore[arg-type]


@pytest.mark.parametrize("amplitude", [0.01, ("a", "b"), None])
def test_disturbance_rejects_non_numeric_amplitude(amplitude: object) -> None:
    with pytest.raises(TypeError, match="amplitude"):
        Disturbance(amplitude=amplitude)  # type: ignore[arg-type]


@pytest.mark.parametrize("frequency", [math.nan, math.inf, "fast", True])
def test_disturbance_rejects_bad_frequency(frequency: object) -> None:
    with pytest.raises(ValueError, match="frequency"):
        Disturbance(frequency=frequency)  # type: ignore[arg-type]


@pytest.mark.parametrize("phase", [math.nan, math.inf, -math.inf, "late", None, True])
def test_disturbance_rejects_bad_phase_naming_field_and_value(phase: object) -> None:
    with pytest.raises(ValueError, match=rf"Disturbance\.phase.*{phase!r}"):
        Disturbance(phase=phase)  # type: ignore[arg-type]


def test_disturbance_phase_accepts_numpy_scalars_and_stores_a_float() -> None:
    d = Disturbance(phase=np.float32(0.5))  # type: ignore[arg-type]
    assert type(d.phase) is float and d.phase == 0.5
    assert Disturbance(phase=-7).phase == -7.0


def test_disturbance_accepts_numpy_scalars_and_stores_floats() -> None:
    d = Disturbance(amplitude=np.array([0.01, 0.02]), frequency=np.float32(3.0))  # type: ignore[arg-type]
    assert d.amplitude == (0.01, 0.02)
    assert type(d.frequency) is float and d.frequency == 3.0


def test_disturbance_amplitude_is_stored_as_a_float_tuple() -> None:
    d = Disturbance(amplitude=[1, 2])  # type: ignore[arg-type]
    assert d.amplitude == (1.0, 2.0)
    assert all(type(a) is float for a in d.amplitude)
