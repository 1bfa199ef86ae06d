"""Inverse-dynamics neural feedback controller: back-stepping law, gains, torques (eqs. 7–25).

Pure functions; the policy composes them.

* :func:`robot_frame_error` — eq. 10: the pose error rotated into the robot frame.
* :func:`error_rate` — eq. 11: its time derivative under velocities (v, omega).
* :func:`backstepping_command` — eq. 12 (Kanayama's law):
  v_c = v_r cos e_theta + k_x e_x,  omega_c = omega_r + k_y v_r e_y + k_theta v_r sin e_theta;
  the one implementation is :func:`gym_cnc.tracking.backstepping_command`, imported here (the
  demo's tracker uses it too).
* :func:`command_rate` — eq. 13: the time derivative of v_c for frozen v_r, omega_r and gains.
* :func:`pole_placement_gains` — eqs. 19–21: k* from the desired poles, three ways
  (``GainDesign.placement``): ``"exact"`` (default) assigns all three poles of the linearised
  discrete error dynamics (:func:`exact_gains`); ``"derived"`` is eqs. 20–21 in the form
  docs/paper-notes.md §4 derives and ``"printed"`` eqs. 20–21 as printed. Optionally k_theta is
  raised to 2 xi sqrt(k_y) (``GainDesign.lateral_damping``).
* :func:`error_dynamics` and :func:`closed_loop_poles` — eqs. 11–12 linearised about the
  reference (e = 0, v = v_c, omega = omega_c) and stepped by forward Euler over Ts:
  e(k+1) = (I + Ts A) e(k), A = [[-k_x, omega_r, 0], [-omega_r, 0, v_r],
  [0, -k_y v_r, -k_theta v_r]] (docs/paper-notes.md §4).

  With k_x = k_theta (eq. 20) eqs. 20–21 fix only the trace and the second coefficient of the
  characteristic polynomial of I + Ts A; its determinant is left free, so the achieved poles
  are not the desired ones and can lie outside the unit circle (docs/controller.md §4).
* :func:`gain_gradient` — eq. 22's ∂J/∂k for J = ½ |q_r(k+1) - q_m(k+1)|², through the
  identifier's Jacobian with respect to its torque inputs (the paper does not write J out; this is
  docs/paper-notes.md §4's most plausible reading); eqs. 23–25 then read k(k) = k*(k) + Δk(k).
* The acceleration the inverse dynamics turn into torques, three ways:

  - ``"literal"``: eq. 13 alone, a = v_c' (:func:`acceleration_command`; docs/paper-notes.md §4: it
    cannot remove a velocity offset, the robot starts at rest and lags);
  - ``"corrected"``: docs/paper-notes.md §4's a = v_c' + (v_c - v) / t_v with v_c' from eq. 13 at
    the measured velocities, the reference's own acceleration (v_r', omega_r') fed forward and
    t_v = Ts (:func:`acceleration_command`; the back-stepping baseline's law);
  - ``"step-ahead"``: the same correction in discrete time, a = (v_c(k+1) - v(k)) / Ts
    (:func:`step_ahead_acceleration`), with v_c(k+1) computed by eq. 12 on the *predicted*
    error at the next sample. To first order v_c(k+1) = v_c(k) + Ts v_c', so this is
    v_c' + (v_c - v) / Ts with v_c' taken as a one-step difference through the prediction,
    and the held torque brings the velocity to the command at the sample where it is meant to
    act. With v_c' from eq. 11 at the measured velocity instead, the "corrected" law feeds the
    velocity back twice (once through (v_c - v) / Ts, once through k_x e_x' = -k_x v + ...):
    its velocity loop has a pole at -k_x Ts, about -0.9 with the pole-placement gains at
    Ts = 0.5 s, and the speed alternates from one sample to the next.

The torques follow from :func:`gym_cnc.dynamics.inverse_dynamics` with the *nominal* robot.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np

from gym_cnc.dynamics import RobotParams, inverse_dynamics
from gym_cnc.geometry import robot_frame, wrap_angle
from gym_cnc.tracking import backstepping_command

Law = Literal["corrected", "literal"]
GradientLaw = Literal["step-ahead", "literal"]
Placement = Literal["exact", "derived", "printed"]
PLACEMENTS: tuple[Placement, ...] = ("exact", "derived", "printed")


@dataclasses.dataclass(frozen=True)
class GainDesign:
    """Pole placement of eqs. 19–21 and the limits put on its gains.

    The defaults are the one shipped design: ``CognitivePolicy`` uses ``GainDesign(dt=Ts)`` with
    its episode's control period, and the tuner's candidates start from it. ``placement``,
    ``natural_frequency``, ``lateral_damping`` and the k_y cap ``gain_max[1]`` are chosen on the
    dev split by ``python -m baselines.cognitive.tune``, which records the scenarios, the seeds
    and every candidate's score in ``baselines/cognitive/data/tuning.json``
    (docs/controller.md §2).

    Attributes:
        damping: xi in (0, 1), eq. 19.
        natural_frequency: omega_n [rad/s], eq. 19.
        dt: Ts [s].
        placement: ``"exact"`` (:func:`exact_gains`: all three poles placed), ``"derived"``
            (eqs. 20–21 as docs/paper-notes.md §4 derives them) or ``"printed"`` (eq. 21 as
            printed).
        v_floor: v_r is clamped to at least this in the design (the gains grow as 1 / v_r and
            1 / v_r²; at v_r = 0 the lateral error is not controllable) [m/s].
        gain_min: every gain is kept at least this (eq. 18 requires k > 0).
        gain_max: (k_x, k_y, k_theta) upper limits.
        lateral_damping: raise k_theta to at least 2 xi sqrt(k_y) (then cap it). Linearised
            about the reference, eqs. 11–12 give e_y'' + k_theta v_r e_y' + k_y v_r² e_y = 0
            for the lateral error (omega_r = 0), of damping k_theta / (2 sqrt(k_y)); with
            eq. 20's k_theta = k_x that is low. The floor gives the lateral loop the damping xi,
            and moves every pole, exact placement's included.
    """

    damping: float = 0.7
    natural_frequency: float = 1.0
    dt: float = 0.5
    placement: Placement = "derived"
    v_floor: float = 0.05
    gain_min: float = 0.05
    gain_max: tuple[float, float, float] = (4.0, 240.0, 20.0)
    lateral_damping: bool = True

    def __post_init__(self) -> None:
        if not 0.0 < self.damping < 1.0:
            raise ValueError(f"GainDesign.damping must be in (0, 1), got {self.damping!r}")
        for name in ("natural_frequency", "dt", "v_floor", "gain_min"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"GainDesign.{name} must be a finite number > 0, got {value!r}")
        if self.placement not in PLACEMENTS:
            raise ValueError(
                f"GainDesign.placement must be one of {', '.join(PLACEMENTS)}, "
                f"got {self.placement!r}"
            )
        if len(self.gain_max) != 3 or not all(g > self.gain_min for g in self.gain_max):
            raise ValueError(
                f"GainDesign.gain_max must be three limits > gain_min = {self.gain_min}, "
                f"got {self.gain_max!r}"
            )

    def poles(self) -> tuple[complex, complex, complex]:
        """z_1, z_2, z_3 of eq. 19, the roots of the characteristic polynomial being -z_i.

        z_1 = -exp(-2 xi wn Ts), z_2,3 = -exp(-xi wn Ts ± j wn √(1 - xi²) Ts): eq. 19 writes
        the polynomial as (Z + z_1)(Z + z_2)(Z + z_3).
        """
        a = self.damping * self.natural_frequency * self.dt
        b = self.natural_frequency * math.sqrt(1.0 - self.damping**2) * self.dt
        z1 = complex(-math.exp(-2.0 * a), 0.0)
        z2 = -complex(math.exp(-a) * math.cos(b), math.exp(-a) * math.sin(b))
        return z1, z2, z2.conjugate()

    def desired_poles(self) -> tuple[complex, complex, complex]:
        """The desired eigenvalues of the discrete error dynamics, -z_1, -z_2, -z_3."""
        z1, z2, z3 = self.poles()
        return -z1, -z2, -z3


def error_dynamics(
    v_ref: float, omega_ref: float, gains: tuple[float, float, float], dt: float
) -> np.ndarray:
    """(3, 3) I + Ts A: eqs. 11–12 linearised at e = 0, one forward-Euler step of Ts.

    With v = v_c, omega = omega_c of eq. 12, the first-order terms of eq. 11 are
    e_x' = -k_x e_x + omega_r e_y, e_y' = -omega_r e_x + v_r e_theta and
    e_theta' = -k_y v_r e_y - k_theta v_r e_theta.
    """
    kx, ky, kth = gains
    a = np.array(
        [
            [-kx, omega_ref, 0.0],
            [-omega_ref, 0.0, v_ref],
            [0.0, -ky * v_ref, -kth * v_ref],
        ]
    )
    return np.eye(3) + dt * a


def closed_loop_poles(
    v_ref: float, omega_ref: float, gains: tuple[float, float, float], dt: float
) -> np.ndarray:
    """(3,) eigenvalues of :func:`error_dynamics`, sorted by real then imaginary part."""
    return np.sort_complex(np.linalg.eigvals(error_dynamics(v_ref, omega_ref, gains, dt)))


def exact_gains(
    v_ref: float, omega_ref: float, poles: tuple[complex, complex, complex], dt: float
) -> tuple[float, float, float]:
    """(k_x, k_y, k_theta) that place every eigenvalue of I + Ts A (:func:`error_dynamics`).

    The poles p_i are those of the discrete loop; lambda_i = (p_i - 1) / Ts are the ones A must
    have. With c_1 = -Σ lambda_i, c_2 = Σ_{i<j} lambda_i lambda_j, c_3 = -Π lambda_i, and the
    rates u = k_x, a = k_theta v_r, b = k_y v_r², matching det(s I - A) =
    s³ + (u + a) s² + (u a + b + omega_r²) s + (u b + omega_r² a) gives a = c_1 - u,
    b = c_2 - omega_r² - u a, and u a root of the cubic
    u³ - c_1 u² + (c_2 - 2 omega_r²) u + omega_r² c_1 - c_3 = 0.

    **Which root.** Every real root places the poles. The rule takes the one whose smallest
    rate min(u, a, b) is largest: a root with all three gains > 0 whenever one exists (at
    omega_r = 0 it is the only real root, u = -lambda_1, the lateral pair getting the complex
    poles). For some omega_r no real root gives three positive gains; the rule then returns the
    least negative one, and :func:`pole_placement_gains` clamps it to the gain limits (the
    poles are then not placed; docs/controller.md §4 gives the bands of omega_r). The choice
    depends on omega_r only, not on v_r.

    Args:
        v_ref: v_r [m/s], nonzero (at v_r = 0 the lateral error is not controllable).
        omega_ref: omega_r [rad/s].
        poles: the desired eigenvalues, real or in conjugate pairs (``desired_poles()``).
        dt: Ts [s].

    Raises:
        ValueError: v_r = 0 or not finite, or poles not closed under conjugation.
    """
    if not (math.isfinite(v_ref) and v_ref != 0.0):
        raise ValueError(f"exact_gains needs a finite v_ref != 0, got {v_ref!r}")
    lam = (np.asarray(poles, dtype=np.complex128) - 1.0) / dt
    coefficients = np.poly(lam)  # s³ + c_1 s² + c_2 s + c_3
    if np.max(np.abs(coefficients.imag)) > 1e-9 * np.max(np.abs(coefficients)):
        raise ValueError(f"poles must be real or conjugate pairs, got {poles!r}")
    _, c1, c2, c3 = coefficients.real
    w2 = omega_ref**2
    cubic = np.array([1.0, -c1, c2 - 2.0 * w2, w2 * c1 - c3])
    roots = np.roots(cubic)
    real = roots.real[np.abs(roots.imag) <= 1e-7 * (1.0 + np.abs(roots))]
    if real.size == 0:  # rounding on a multiple root: its real part is the root
        real = roots.real[np.argsort(np.abs(roots.imag))[:1]]
    real = np.array([_newton(cubic, u) for u in real])

    def rates(u: float) -> tuple[float, float, float]:
        a = c1 - u
        return u, a, c2 - w2 - u * a

    u, a, b = max((rates(float(u)) for u in real), key=min)
    return u, b / v_ref**2, a / v_ref


def _newton(cubic: np.ndarray, u: float) -> float:
    """Two Newton steps on a root of the cubic (np.roots is accurate to ~1e-12 only)."""
    derivative = np.polyder(cubic)
    for _ in range(2):
        slope = float(np.polyval(derivative, u))
        if slope == 0.0:
            break
        u -= float(np.polyval(cubic, u)) / slope
    return u


def pole_placement_gains(
    v_ref: float, omega_ref: float, design: GainDesign
) -> tuple[float, float, float]:
    """k_x*, k_y*, k_theta* of the design's placement, clamped to ``[gain_min, gain_max]``.

    v_r is replaced by max(|v_r|, v_floor) (the design is that of a forward reference). With
    ``design.lateral_damping`` k_theta is raised to 2 xi sqrt(k_y) before the clamp.

    ``"exact"``: :func:`exact_gains` for ``design.desired_poles()``.
    Eq. 20 (``"derived"``, ``"printed"``): k_x* = k_theta* = (S + 3) / (Ts (1 + v_r)),
    S = z_1 + z_2 + z_3. Eq. 21, derived (docs/paper-notes.md §4), with
    P = z_1 z_2 + z_1 z_3 + z_2 z_3:
    k_y* = [P - 3 - Ts² omega_r² + 2 (S + 3) - v_r ((S + 3) / (1 + v_r))²] / (Ts² v_r²);
    as printed: Ts² v_r² in place of Ts² omega_r², and Ts v_r in place of v_r.
    """
    ts = design.dt
    v = max(abs(v_ref), design.v_floor)
    if design.placement == "exact":
        kx, ky, kth = exact_gains(v, omega_ref, design.desired_poles(), ts)
    else:
        z1, z2, z3 = design.poles()
        s = (z1 + z2 + z3).real
        p = (z1 * z2 + z1 * z3 + z2 * z3).real
        kx = kth = (s + 3.0) / (ts * (1.0 + v))
        ratio2 = ((s + 3.0) / (1.0 + v)) ** 2
        if design.placement == "derived":
            ky = (p - 3.0 - ts**2 * omega_ref**2 + 2.0 * (s + 3.0) - v * ratio2) / (ts**2 * v**2)
        else:
            ky = (p - 3.0 - ts**2 * v**2 + 2.0 * (s + 3.0) - ts * v * ratio2) / (ts**2 * v**2)
    lo, hi = design.gain_min, design.gain_max
    ky = min(max(ky, lo), hi[1])
    if design.lateral_damping:
        kth = max(kth, 2.0 * design.damping * math.sqrt(ky))
    return min(max(kx, lo), hi[0]), ky, min(max(kth, lo), hi[2])


def robot_frame_error(
    pose: tuple[float, float, float], reference: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Eq. 10: (e_x, e_y, e_theta), the reference minus the pose in the robot frame.

    Args:
        pose: (x, y, theta) [m, m, rad] (the identifier's modelled pose q_m in the paper).
        reference: (x_r, y_r, theta_r).

    Returns:
        (e_x, e_y) [m] and e_theta wrapped to [-pi, pi) [rad].
    """
    x, y, theta = pose
    dx, dy = reference[0] - x, reference[1] - y
    c, s = math.cos(theta), math.sin(theta)
    e_theta = wrap_angle(reference[2] - theta)
    e_x, e_y = robot_frame(dx, dy, c, s)
    return e_x, e_y, e_theta


def error_rate(
    error: tuple[float, float, float], v: float, omega: float, v_ref: float, omega_ref: float
) -> tuple[float, float, float]:
    """Eq. 11: d/dt (e_x, e_y, e_theta) = (omega e_y - v + v_r cos e_theta,
    -omega e_x + v_r sin e_theta, omega_r - omega)."""
    e_x, e_y, e_th = error
    return (
        omega * e_y - v + v_ref * math.cos(e_th),
        -omega * e_x + v_ref * math.sin(e_th),
        omega_ref - omega,
    )


def command_rate(
    error: tuple[float, float, float],
    error_dot: tuple[float, float, float],
    v_ref: float,
    gains: tuple[float, float, float],
) -> tuple[float, float]:
    """Eq. 13: d/dt (v_c, omega_c) with v_r, omega_r and the gains frozen [m/s², rad/s²]."""
    _, _, e_th = error
    ex_dot, ey_dot, eth_dot = error_dot
    kx, ky, kth = gains
    return (
        kx * ex_dot - v_ref * math.sin(e_th) * eth_dot,
        ky * v_ref * ey_dot + kth * v_ref * math.cos(e_th) * eth_dot,
    )


def acceleration_command(
    error: tuple[float, float, float],
    velocity: tuple[float, float],
    reference_velocity: tuple[float, float],
    reference_acceleration: tuple[float, float],
    gains: tuple[float, float, float],
    dt: float,
    law: Law = "corrected",
) -> tuple[float, float, float, float]:
    """The acceleration command of the chosen law.

    Args:
        error: (e_x, e_y, e_theta), eq. 10.
        velocity: the robot's (v, omega).
        reference_velocity: (v_r, omega_r).
        reference_acceleration: (v_r', omega_r'), used by the corrected law only.
        gains: (k_x, k_y, k_theta).
        dt: Ts [s]; the corrected law's velocity time constant.
        law: ``"corrected"`` or ``"literal"`` (see the module docstring).

    Returns:
        (a_v, a_omega, v_c, omega_c) [m/s², rad/s², m/s, rad/s].
    """
    v, omega = velocity
    v_ref, omega_ref = reference_velocity
    v_c, w_c = backstepping_command(error, v_ref, omega_ref, gains)
    e_dot = error_rate(error, v, omega, v_ref, omega_ref)
    a_v, a_w = command_rate(error, e_dot, v_ref, gains)
    if law == "corrected":
        a_v += reference_acceleration[0] * math.cos(error[2]) + (v_c - v) / dt
        a_w += reference_acceleration[1] + (w_c - omega) / dt
    elif law != "literal":
        raise ValueError(f"law must be 'corrected' or 'literal', got {law!r}")
    return a_v, a_w, v_c, w_c


def step_ahead_acceleration(
    command: tuple[float, float], velocity: tuple[float, float], dt: float
) -> tuple[float, float]:
    """The "step-ahead" law: a = (v_c(k+1) - v(k)) / Ts (see the module docstring).

    Args:
        command: (v_c, omega_c) of eq. 12 on the error predicted for the next sample.
        velocity: the robot's (v, omega) now.
        dt: Ts [s].

    Returns:
        (a_v, a_omega) [m/s², rad/s²]: held over the period, they bring (v, omega) to the
        command at the next sample.
    """
    return (command[0] - velocity[0]) / dt, (command[1] - velocity[1]) / dt


def torque_command(accel: tuple[float, float], robot: RobotParams) -> tuple[float, float]:
    """Wheel torques (tau_L, tau_R) [N·m] for an acceleration command, clipped to the limit."""
    tau_l, tau_r = inverse_dynamics(accel[0], accel[1], robot)
    lim = robot.torque_limit
    return min(max(tau_l, -lim), lim), min(max(tau_r, -lim), lim)


def gain_gradient(
    error: tuple[float, float, float],
    error_dot: tuple[float, float, float],
    v_ref: float,
    prediction_error: np.ndarray,
    torque_jacobian: np.ndarray,
    robot: RobotParams,
    dt: float,
    law: GradientLaw = "step-ahead",
) -> np.ndarray:
    """Eq. 22's ∂J/∂(k_x, k_y, k_theta), J = ½ |q_r(k+1) - q_m(k+1)|², for one of the laws.

    The chain: k → (v_c, omega_c) (eq. 12) or (v_c', omega_c') (eq. 13) → the law's
    acceleration → torques by the (linear) inverse dynamics → q_m(k+1) by the identifier. The
    torque clip is ignored (the gradient of the unclipped command). With ``"step-ahead"`` the
    error is the predicted one of :func:`step_ahead_acceleration`, held fixed (its own small
    dependence on the gains through the prediction is left out).

    The two laws are the two that ``CognitivePolicy`` runs: ``"step-ahead"`` for its default
    ``law="corrected"`` and ``"literal"`` for eq. 13 as printed. (The continuous-time
    ``"corrected"`` law of :func:`acceleration_command`, the back-stepping baseline's, has fixed
    gains and no gradient.)

    Args:
        error: (e_x, e_y, e_theta) used for the command.
        error_dot: its rate, eq. 11.
        v_ref: v_r.
        prediction_error: (3,) q_r(k+1) - q_m(k+1) [m, m, rad].
        torque_jacobian: (3, 2) ∂q_m(k+1)/∂(tau_L, tau_R) from the identifier.
        robot: nominal robot.
        dt: Ts [s].
        law: ``"step-ahead"`` (default; a = (v_c - v) / Ts) or ``"literal"`` (a = v_c').

    Returns:
        (3,) gradient; Δk = -eta × this (eq. 22).
    """
    if law not in ("step-ahead", "literal"):
        raise ValueError(f"law must be 'step-ahead' or 'literal', got {law!r}")
    e_x, e_y, e_th = error
    ex_dot, ey_dot, eth_dot = error_dot
    # a = c v_c + r v_c' + (terms free of k): ∂v_c/∂k (eq. 12) enters through (v_c - v) / Ts,
    # ∂v_c'/∂k (eq. 13) through v_c'; one of the two weights is zero.
    c, r = (1.0 / dt, 0.0) if law == "step-ahead" else (0.0, 1.0)
    d_accel = np.array(
        [  # ∂(a_v, a_omega)/∂(k_x, k_y, k_theta)
            [c * e_x + r * ex_dot, 0.0, 0.0],
            [
                0.0,
                v_ref * (c * e_y + r * ey_dot),
                v_ref * (c * math.sin(e_th) + r * math.cos(e_th) * eth_dot),
            ],
        ]
    )
    tl_v, tr_v = inverse_dynamics(1.0, 0.0, robot)
    tl_w, tr_w = inverse_dynamics(0.0, 1.0, robot)
    d_tau = np.array([[tl_v, tl_w], [tr_v, tr_w]])
    d_q = torque_jacobian @ d_tau @ d_accel  # (3, 3): ∂q_m / ∂k
    return np.asarray(-(prediction_error @ d_q), dtype=np.float64)
