"""Inverse-dynamics neural feedback controller: back-stepping law, gains, torques (eqs. 7–25).

Pure functions; the policy composes them.

* :func:`robot_frame_error` — eq. 10: the pose error rotated into the robot frame.
* :func:`error_rate` — eq. 11: its time derivative under velocities (v, omega).
* :func:`backstepping_command` — eq. 12 (Kanayama's law):
  v_c = v_r cos e_theta + k_x e_x,  omega_c = omega_r + k_y v_r e_y + k_theta v_r sin e_theta.
* :func:`command_rate` — eq. 13: the time derivative of v_c for frozen v_r, omega_r and gains.
* :func:`pole_placement_gains` — eqs. 19–21: k* from the desired poles z_1, z_2, z_3, in the
  form docs/paper-notes.md §4 derives (``form="derived"``, default) or as printed
  (``form="printed"``), optionally with k_theta raised to 2 xi sqrt(k_y)
  (``GainDesign.lateral_damping``).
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

Law = Literal["corrected", "literal"]
GradientLaw = Literal["corrected", "literal", "step-ahead"]
GainForm = Literal["derived", "printed"]


@dataclasses.dataclass(frozen=True)
class GainDesign:
    """Pole placement of eqs. 19–21 and the limits put on its gains.

    Attributes:
        damping: xi in (0, 1), eq. 19.
        natural_frequency: omega_n [rad/s], eq. 19. At Ts = 0.5 s the gains are stable only for
            about 0.8–1.5 rad/s (docs/paper-notes.md §4).
        dt: Ts [s].
        form: ``"derived"`` (docs/paper-notes.md §4) or ``"printed"`` (eq. 21 as printed).
        v_floor: v_r is clamped to at least this in eqs. 20–21 (k_y* grows as 1 / v_r²) [m/s].
        gain_min: every gain is kept at least this (eq. 18 requires k > 0).
        gain_max: (k_x, k_y, k_theta) upper limits.
        lateral_damping: raise k_theta to at least 2 xi sqrt(k_y) (then cap it). Linearised
            about the reference, eqs. 11–12 give e_y'' + k_theta v_r e_y' + k_y v_r² e_y = 0
            for the lateral error, of damping k_theta / (2 sqrt(k_y)); with eq. 20's
            k_theta = k_x (about 1.7) and the k_y a slow reference needs (eq. 21 grows as
            1 / v_r²), that is 0.1–0.2, and the robot swings across the path after every
            corner. The floor gives the lateral loop the same damping xi as the poles.
    """

    damping: float = 0.7
    natural_frequency: float = 1.0
    dt: float = 0.5
    form: GainForm = "derived"
    v_floor: float = 0.05
    gain_min: float = 0.05
    gain_max: tuple[float, float, float] = (4.0, 60.0, 4.0)
    lateral_damping: bool = False

    def __post_init__(self) -> None:
        if not 0.0 < self.damping < 1.0:
            raise ValueError(f"GainDesign.damping must be in (0, 1), got {self.damping!r}")
        for name in ("natural_frequency", "dt", "v_floor", "gain_min"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"GainDesign.{name} must be a finite number > 0, got {value!r}")
        if self.form not in ("derived", "printed"):
            raise ValueError(f"GainDesign.form must be 'derived' or 'printed', got {self.form!r}")

    def poles(self) -> tuple[complex, complex, complex]:
        """z_1, z_2, z_3 of eq. 19.

        z_1 = -exp(-2 xi wn Ts), z_2,3 = -exp(-xi wn Ts ± j wn √(1 - xi²) Ts).
        """
        a = self.damping * self.natural_frequency * self.dt
        b = self.natural_frequency * math.sqrt(1.0 - self.damping**2) * self.dt
        z1 = complex(-math.exp(-2.0 * a), 0.0)
        z2 = -complex(math.exp(-a) * math.cos(b), math.exp(-a) * math.sin(b))
        return z1, z2, z2.conjugate()


def pole_placement_gains(
    v_ref: float, omega_ref: float, design: GainDesign
) -> tuple[float, float, float]:
    """k_x*, k_y*, k_theta* of eqs. 20–21, clamped to ``[gain_min, gain_max]``.

    With ``design.lateral_damping`` k_theta is raised to 2 xi sqrt(k_y) before the clamp.

    Eq. 20: k_x* = k_theta* = (S + 3) / (Ts (1 + v_r)), S = z_1 + z_2 + z_3.
    Eq. 21, derived (docs/paper-notes.md §4), with P = z_1 z_2 + z_1 z_3 + z_2 z_3:
    k_y* = [P - 3 - Ts² omega_r² + 2 (S + 3) - v_r ((S + 3) / (1 + v_r))²] / (Ts² v_r²);
    as printed: Ts² v_r² in place of Ts² omega_r², and Ts v_r in place of v_r.
    """
    z1, z2, z3 = design.poles()
    s = (z1 + z2 + z3).real
    p = (z1 * z2 + z1 * z3 + z2 * z3).real
    ts = design.dt
    v = max(abs(v_ref), design.v_floor)
    kx = (s + 3.0) / (ts * (1.0 + v))
    ratio2 = ((s + 3.0) / (1.0 + v)) ** 2
    if design.form == "derived":
        ky = (p - 3.0 - ts**2 * omega_ref**2 + 2.0 * (s + 3.0) - v * ratio2) / (ts**2 * v**2)
    else:
        ky = (p - 3.0 - ts**2 * v**2 + 2.0 * (s + 3.0) - ts * v * ratio2) / (ts**2 * v**2)
    lo, hi = design.gain_min, design.gain_max
    ky = min(max(ky, lo), hi[1])
    kth = kx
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
    e_theta = math.remainder(reference[2] - theta, 2.0 * math.pi)
    return c * dx + s * dy, -s * dx + c * dy, e_theta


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


def backstepping_command(
    error: tuple[float, float, float],
    v_ref: float,
    omega_ref: float,
    gains: tuple[float, float, float],
) -> tuple[float, float]:
    """Eq. 12: the velocity command (v_c, omega_c) [m/s, rad/s]."""
    e_x, e_y, e_th = error
    kx, ky, kth = gains
    return (
        v_ref * math.cos(e_th) + kx * e_x,
        omega_ref + ky * v_ref * e_y + kth * v_ref * math.sin(e_th),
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
    law: GradientLaw = "corrected",
) -> np.ndarray:
    """Eq. 22's ∂J/∂(k_x, k_y, k_theta), J = ½ |q_r(k+1) - q_m(k+1)|², for one of the laws.

    The chain: k → (v_c, omega_c) (eq. 12) and/or (v_c', omega_c') (eq. 13) → the law's
    acceleration → torques by the (linear) inverse dynamics → q_m(k+1) by the identifier. The
    torque clip is ignored (the gradient of the unclipped command). With ``"step-ahead"`` the
    error is the predicted one of :func:`step_ahead_acceleration`, held fixed (its own small
    dependence on the gains through the prediction is left out).

    Args:
        error: (e_x, e_y, e_theta) used for the command.
        error_dot: its rate, eq. 11.
        v_ref: v_r.
        prediction_error: (3,) q_r(k+1) - q_m(k+1) [m, m, rad].
        torque_jacobian: (3, 2) ∂q_m(k+1)/∂(tau_L, tau_R) from the identifier.
        robot: nominal robot.
        dt: Ts [s].
        law: ``"corrected"`` (v_c' + (v_c - v) / Ts), ``"literal"`` (v_c') or ``"step-ahead"``
            ((v_c - v) / Ts).

    Returns:
        (3,) gradient; Δk = -eta × this (eq. 22).
    """
    if law not in ("corrected", "literal", "step-ahead"):
        raise ValueError(f"law must be 'corrected', 'literal' or 'step-ahead', got {law!r}")
    e_x, e_y, e_th = error
    ex_dot, ey_dot, eth_dot = error_dot
    # ∂v_c/∂k (eq. 12) enters through (v_c - v) / Ts, ∂v_c'/∂k (eq. 13) through v_c'.
    c = 0.0 if law == "literal" else 1.0 / dt
    r = 0.0 if law == "step-ahead" else 1.0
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
