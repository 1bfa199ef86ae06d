"""The paper's torque-driven differential-drive robot (eqs. 2–3) and its integrator.

State ``(x, y, theta, v, omega)``: position of the axle centre c [m], heading from the x-axis
[rad], linear velocity [m/s] and angular velocity [rad/s]. Kinematics, eq. 2::

    x' = v cos(theta),   y' = v sin(theta),   theta' = omega

Dynamics, eq. 3 with the constraint force lambda eliminated by projecting on the heading
(``docs/paper-notes.md`` §1)::

    v'     = (tau_L + tau_R) / (M r)
    omega' = L (tau_R - tau_L) / (2 I r)

**Sign convention.** Eq. 3 as printed puts +L/2 on tau_L, so a larger *left* torque turns the
robot counter-clockwise. This package uses the usual convention instead: a larger **right**
torque turns it counter-clockwise (omega > 0). Everything here, the plots' wheel labels
included, follows that one convention.

**Disturbance** w(t) = (A_1 sin(f t + phi), A_2 sin(f t + phi)), by default A = 0.01,
f = 2 rad/s and phi = 0 (the paper's w̄ = 0.01 sin 2t). The paper does not say where it enters;
:class:`Disturbance` offers

* ``"velocity"`` (default): an unmodelled *kinematic* disturbance added to the velocities that
  move the pose, x' = (v + w_1) cos(theta), ..., theta' = omega + w_2; the velocity states
  themselves are not changed;
* ``"torque"``: added to the wheel torques, tau_L + w_1 and tau_R + w_2 (with equal components
  it accelerates the robot by 2 A / (M r) ≈ 0.93 m/s² and does not turn it);
* ``"none"``.

**Integration.** The torque is held over one control period. With it held, v, omega and theta
have closed forms (a quadratic in time plus, for the disturbance, a cosine); x and y are their
integrals of v cos(theta) and v sin(theta), taken by Gauss–Legendre quadrature on ``panels``
sub-intervals of the period. The same function serves plain floats (``xp=math``, the single
environment) and numpy arrays (``xp=numpy``, the vector environment, which may give each row its
own amplitude and phase with :class:`DisturbanceRows`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
from types import ModuleType
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from gym_cnc.validation import is_real, real_number, string_hint

DisturbanceMode = Literal["velocity", "torque", "none"]
DISTURBANCE_MODES: tuple[str, ...] = ("velocity", "torque", "none")
# step() on arrays evaluates every quadrature node in one pass while rows x nodes is at most
# this (3072: 512 rows of the default 6 nodes); beyond it, node after node, which is faster
# there (the (K, N) temporaries leave the cache; docs/performance.md). Same numbers either way.
NODES_AT_ONCE = 3072
MAX_QUADRATURE_PANELS = 1000  # Quadrature.make's limit: 6000 nodes a step is already very slow


def _require_positive(owner: str, name: str, value: float) -> float:
    # Numpy scalars are numbers too (np.float32, np.int64 used to be rejected, e.g. by
    # RobotParams().scaled(np.float32(1.1))); a bool or a string is not a physical quantity.
    return real_number(f"{owner}.{name}", value, "> 0")


@dataclasses.dataclass(frozen=True)
class RobotParams:
    """Physical parameters of the robot. Defaults: the paper's §4 values.

    Attributes:
        mass: M, mass [kg] (paper: 0.65).
        inertia: I, moment of inertia about the vertical axis through c [kg·m²] (paper: 0.36;
            far too large for a 0.65 kg robot, but it is the paper's model).
        wheel_base: L, distance between the two wheels [m] (paper: 0.105).
        wheel_radius: r [m] (paper: 0.033).
        torque_limit: largest torque magnitude per wheel [N·m]. The paper gives none. 0.25 N·m
            allows an angular acceleration of 2 · 0.25 · L / (2 I r) ≈ 2.2 rad/s², enough to
            reverse the lemniscate's peak reference turn rate (0.95 rad/s) in under one second
            and to take the square's 90° corners within a few control periods, while one
            saturated action held for Ts = 0.5 s cannot spin the robot faster than 1.1 rad/s.
            The linear axis has far more authority (2 · 0.25 / (M r) ≈ 23 m/s²): the paper's
            large I makes turning the limiting motion. The value is of the order of the stall
            torque of the hobby servos that drive the paper's Boe-Bot.
        footprint_radius: radius of the disc used for collision and clearance [m]. 0.06 m
            covers the Boe-Bot's chassis (about 0.11 m × 0.10 m) from its axle centre.
    """

    mass: float = 0.65
    inertia: float = 0.36
    wheel_base: float = 0.105
    wheel_radius: float = 0.033
    torque_limit: float = 0.25
    footprint_radius: float = 0.06

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = _require_positive("RobotParams", field.name, getattr(self, field.name))
            # Store plain floats: numpy scalars in the state slow the float hot path.
            object.__setattr__(self, field.name, value)
        # Each field finite and > 0 is not enough: M r can overflow or underflow (a mass of
        # 1e-300 gave infinite accelerations, hence infinite observations).
        for gain, fields in (
            ("linear_gain", "1 / (mass · wheel_radius)"),
            ("angular_gain", "wheel_base / (2 · inertia · wheel_radius)"),
        ):
            try:
                value = getattr(self, gain)
            except ZeroDivisionError:  # M r or I r underflowed to 0
                value = math.inf
            if not (math.isfinite(value) and value > 0):
                raise ValueError(
                    f"RobotParams: {fields} = {value!r} must be finite and > 0 (mass={self.mass}, "
                    f"inertia={self.inertia}, wheel_base={self.wheel_base}, "
                    f"wheel_radius={self.wheel_radius})"
                )

    @property
    def linear_gain(self) -> float:
        """d v / dt per unit of summed wheel torque, 1 / (M r) [1/(kg·m)]."""
        return 1.0 / (self.mass * self.wheel_radius)

    @property
    def angular_gain(self) -> float:
        """d omega / dt per unit of torque difference, L / (2 I r) [1/(kg·m²)]."""
        return self.wheel_base / (2.0 * self.inertia * self.wheel_radius)

    def scaled(self, factor: float) -> RobotParams:
        """The same robot with mass and inertia multiplied by ``factor`` (model mismatch)."""
        return dataclasses.replace(self, mass=self.mass * factor, inertia=self.inertia * factor)


@dataclasses.dataclass(frozen=True)
class Disturbance:
    """The additive disturbance w(t) = amplitude * sin(frequency * t + phase) (paper §4, w̄).

    Attributes:
        mode: where it enters: ``"velocity"`` (v and omega of eq. 2), ``"torque"`` (tau_L and
            tau_R of eq. 3) or ``"none"``.
        amplitude: (A_1, A_2): [m/s, rad/s] in velocity mode, [N·m, N·m] in torque mode.
        frequency: f [rad/s] (paper: 2).
        phase: phi, the sine's argument at t = 0 [rad] (paper: 0), any finite number.
    """

    mode: DisturbanceMode = "velocity"
    amplitude: tuple[float, float] = (0.01, 0.01)
    frequency: float = 2.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        if self.mode not in DISTURBANCE_MODES:
            raise ValueError(
                f"Disturbance.mode must be one of {DISTURBANCE_MODES}, got {self.mode!r}"
            )
        try:
            # A set or a mapping iterates in an order of its own: not two ordered numbers.
            if isinstance(self.amplitude, (str, bytes, set, frozenset, dict)):
                raise TypeError(type(self.amplitude).__name__)
            items = tuple(self.amplitude)
        except TypeError as error:
            raise TypeError(
                f"Disturbance.amplitude must be two numbers, got {self.amplitude!r}"
            ) from error
        # A bool or a string is not an amplitude (float("0.01") and float(True) used to be).
        strings = [a for a in items if not is_real(a)]
        if strings:
            raise TypeError(
                f"Disturbance.amplitude must be two numbers, got {self.amplitude!r}"
                f"{string_hint(strings[0])}"
            )
        amplitude = tuple(float(a) for a in items)
        if len(amplitude) != 2 or not all(math.isfinite(a) for a in amplitude):
            raise ValueError(
                f"Disturbance.amplitude must be two finite numbers, got {self.amplitude!r}"
            )
        object.__setattr__(self, "amplitude", amplitude)
        # Numpy scalars are valid frequencies and phases too (see _require_positive).
        frequency = real_number("Disturbance.frequency", self.frequency, unit=" [rad/s]")
        object.__setattr__(self, "frequency", frequency)
        object.__setattr__(
            self, "phase", real_number("Disturbance.phase", self.phase, unit=" [rad]")
        )

    @classmethod
    def off(cls) -> Disturbance:
        """No disturbance."""
        return cls(mode="none", amplitude=(0.0, 0.0))

    @property
    def active(self) -> bool:
        # Two comparisons rather than any() over a generator: read on every step.
        return self.mode != "none" and (self.amplitude[0] != 0.0 or self.amplitude[1] != 0.0)

    def value(self, t: float) -> tuple[float, float]:
        """w(t) [units of ``mode``]."""
        if not self.active:
            return 0.0, 0.0
        s = math.sin(self.frequency * t + self.phase)
        return self.amplitude[0] * s, self.amplitude[1] * s


@dataclasses.dataclass(frozen=True, eq=False)
class DisturbanceRows:
    """N disturbances of one mode and frequency, each row with its own amplitude and phase.

    What :func:`step` takes with ``xp=numpy`` when the rows of a vector environment drew
    different disturbances (``gym_cnc.randomization``): row i is
    ``Disturbance(mode, (amplitude[0][i], amplitude[1][i]), frequency, phase[i])``. A row of
    zero amplitude adds zero; unlike :class:`Disturbance` the rows are not switched off by it.

    Attributes:
        mode: where every row's disturbance enters (see :class:`Disturbance`).
        amplitude: (A_1, A_2), two (N,) arrays [units of ``mode``].
        frequency: f, shared by the rows [rad/s].
        phase: (N,) array of phi [rad].
    """

    mode: DisturbanceMode
    amplitude: tuple[NDArray[np.float64], NDArray[np.float64]]
    frequency: float
    phase: NDArray[np.float64]

    def __post_init__(self) -> None:
        if self.mode not in DISTURBANCE_MODES:
            raise ValueError(
                f"DisturbanceRows.mode must be one of {DISTURBANCE_MODES}, got {self.mode!r}"
            )
        if not math.isfinite(self.frequency):
            raise ValueError(
                f"DisturbanceRows.frequency must be a finite number [rad/s], got {self.frequency!r}"
            )
        a1, a2 = (np.asarray(a, dtype=np.float64) for a in self.amplitude)
        phase = np.asarray(self.phase, dtype=np.float64)
        if not (a1.ndim == 1 and a1.shape == a2.shape == phase.shape):
            raise ValueError(
                "DisturbanceRows.amplitude and .phase must be (N,) arrays of one length, got "
                f"shapes {a1.shape}, {a2.shape} and {phase.shape}"
            )
        if not (np.isfinite(a1).all() and np.isfinite(a2).all() and np.isfinite(phase).all()):
            raise ValueError("DisturbanceRows.amplitude and .phase must be finite")
        object.__setattr__(self, "amplitude", (a1, a2))
        object.__setattr__(self, "phase", phase)
        object.__setattr__(self, "frequency", float(self.frequency))

    @property
    def active(self) -> bool:
        return self.mode != "none"


@dataclasses.dataclass(frozen=True)
class Quadrature:
    """Gauss–Legendre nodes and weights over one control period.

    Attributes:
        dt: the control period [s].
        offsets: times of the nodes from the start of the period [s].
        weights: quadrature weights [s] (they sum to ``dt``).
    """

    dt: float
    offsets: tuple[float, ...]
    weights: tuple[float, ...]

    @classmethod
    def make(cls, dt: float, panels: int = 1, nodes: int = 6) -> Quadrature:
        """Composite Gauss–Legendre rule with ``panels`` sub-intervals of ``nodes`` nodes.

        Raises:
            ValueError: ``dt`` not a finite number > 0, or ``panels`` and ``nodes`` not integers
                in [1, :data:`MAX_QUADRATURE_PANELS`] (a float such as 1.7 is not truncated).
        """
        _require_positive("Quadrature", "dt", dt)
        if not all(
            isinstance(n, numbers.Integral)
            and not isinstance(n, (bool, np.bool_))
            and 1 <= n <= MAX_QUADRATURE_PANELS
            for n in (panels, nodes)
        ):
            raise ValueError(
                f"panels and nodes must be integers in [1, {MAX_QUADRATURE_PANELS}], "
                f"got {panels!r} and {nodes!r}"
            )
        unit, unit_w = np.polynomial.legendre.leggauss(nodes)
        h = dt / panels
        # float(): leggauss returns numpy scalars, which leaked into the float (xp=math) state
        # through x and y and slow the single environment's hot path (docs/performance.md).
        offsets = [float((p + 0.5 * (u + 1.0)) * h) for p in range(panels) for u in unit]
        weights = [float(0.5 * h * w) for _ in range(panels) for w in unit_w]
        return cls(dt=float(dt), offsets=tuple(offsets), weights=tuple(weights))


def accelerations(tau_left: Any, tau_right: Any, params: RobotParams) -> tuple[Any, Any]:
    """Linear and angular acceleration from the wheel torques (reduced eq. 3).

    Args:
        tau_left, tau_right: wheel torques [N·m] (floats or arrays).
        params: the robot.

    Returns:
        (v', omega') [m/s², rad/s²].
    """
    return (
        (tau_left + tau_right) * params.linear_gain,
        (tau_right - tau_left) * params.angular_gain,
    )


def inverse_dynamics(accel_linear: Any, accel_angular: Any, params: RobotParams) -> tuple[Any, Any]:
    """Wheel torques that produce the given accelerations (docs/paper-notes.md §1).

    tau_L,R = (M r / 2) a_v ∓ (I r / L) a_omega, the inverse of :func:`accelerations`.

    Returns:
        (tau_L, tau_R) [N·m].
    """
    common = 0.5 * accel_linear / params.linear_gain
    differential = 0.5 * accel_angular / params.angular_gain
    return common - differential, common + differential


def wheel_speeds(v: Any, omega: Any, params: RobotParams) -> tuple[Any, Any]:
    """Wheel angular speeds (left, right) [rad/s] for body velocities (v, omega)."""
    half = 0.5 * params.wheel_base * omega
    return (v - half) / params.wheel_radius, (v + half) / params.wheel_radius


def step(
    state: tuple[Any, Any, Any, Any, Any],
    torque: tuple[Any, Any],
    t0: Any,
    params: RobotParams,
    disturbance: Disturbance | DisturbanceRows,
    quadrature: Quadrature,
    xp: ModuleType = math,
    duration: Any = None,
) -> tuple[Any, Any, Any, Any, Any]:
    """Advance the robot over one control period with the wheel torques held.

    v, omega and theta are integrated exactly; x and y by ``quadrature``.

    Args:
        state: (x, y, theta, v, omega) [m, m, rad, m/s, rad/s]: floats, or (N,) arrays.
        torque: (tau_L, tau_R) [N·m] applied over the period, before the disturbance.
        t0: time at the start of the period [s] (the disturbance's argument is f t0 + phi); a
            float, or an (N,) array with ``xp=numpy``.
        params: the robot's true parameters.
        disturbance: the additive disturbance; with ``xp=numpy`` also a
            :class:`DisturbanceRows` of one amplitude and phase per row.
        quadrature: nodes over the period; its ``dt`` is the control period [s].
        xp: ``math`` for floats, ``numpy`` for arrays.
        duration: None for the whole period; else the state after only the first ``duration``
            seconds of it (0 <= duration <= dt; a float, or an (N,) array with ``xp=numpy``),
            with the period's nodes scaled to that interval: where the robot is between two
            samples (``gym_cnc.contact``).

    Returns:
        The state at t0 + dt, or at t0 + duration (theta is not wrapped).
    """
    x, y, theta, v, omega = state
    a_v, a_w = accelerations(torque[0], torque[1], params)
    dt: Any = quadrature.dt
    offsets: Any = quadrature.offsets
    weights: Any = quadrature.weights
    if duration is not None:
        # Scaled, not rebuilt: a per-row duration makes every node an (N,) array.
        scale = duration / dt
        offsets = [s * scale for s in offsets]
        weights = [w * scale for w in weights]
        dt = duration
    cos, sin = xp.cos, xp.sin

    # Disturbance terms, integrated in closed form: ∫ sin(f u + phi) du from t0.
    mode = disturbance.mode if disturbance.active else "none"
    f = disturbance.frequency
    phase = disturbance.phase
    a1, a2 = disturbance.amplitude
    dv: Any = 0.0  # disturbance coefficients on v and on theta
    dw: Any = 0.0
    if mode == "torque":
        dv = (a1 + a2) * params.linear_gain
        dw = (a2 - a1) * params.angular_gain
    # t0 (rows of a vector env at different times) and the rows' phases may be arrays: use xp
    # throughout. f (t0 + s) + phi, not f t0 + f s + phi: with phi = 0 the numbers are exactly
    # those of the sine without a phase.
    argument0: Any = f * t0 + phase if mode != "none" else 0.0
    cos0: Any = cos(argument0) if mode != "none" else 0.0
    sin0: Any = sin(argument0) if mode == "torque" or (mode != "none" and xp is np) else 0.0
    # f = 0: w is the constant A sin(phi), whose integrals are polynomials in s.
    const: Any = sin(phase) if f == 0.0 and mode != "none" else 0.0
    # Arrays (xp=numpy: rows at their own times or phases): the sine and cosine at t0 + s by
    # the angle-addition formulas from those at t0 and those of f s, which is a float unless
    # the duration is per row, so that a row costs one sine and cosine per step instead of one
    # per quadrature node; the last digits differ from the direct evaluation, which floats
    # (xp=math, the single env) and CasADi expressions (baselines.mpc.model) keep.
    rows = xp is np and f != 0.0

    def phases(s: Any, of_s: tuple[Any, Any] | None = None) -> tuple[Any, Any]:
        """sin and cos of f (t0 + s) + phi; ``of_s``: cos and sin of f s if known."""
        if not rows:
            return sin(f * (t0 + s) + phase), cos(f * (t0 + s) + phase)
        if of_s is not None:
            c, z = of_s
        elif isinstance(s, float):
            c, z = math.cos(f * s), math.sin(f * s)
        else:
            c, z = cos(f * s), sin(f * s)
        return sin0 * c + cos0 * z, cos0 * c - sin0 * z

    def primitive(s: Any, at: tuple[Any, Any]) -> Any:  # ∫_{t0}^{t0+s} sin(f u + phi) du
        if f == 0.0:
            return const * s
        return (cos0 - at[1]) / f

    def primitive2(s: Any, at: tuple[Any, Any]) -> Any:  # ∫_0^s ∫_{t0}^{t0+u} sin(f w + phi)
        if f == 0.0:
            return 0.5 * const * s * s
        return (cos0 * s - (at[0] - sin0) / f) / f

    # Arrays of few rows (xp=numpy): every node at once, as the rows of (K, N) arrays, summed
    # over the nodes in their order at the end (np.add.reduce along the first axis adds row
    # after row, as the loop does, to the bit), so that a node costs no numpy calls of its own:
    # at a few dozen rows the calls, not the arithmetic, are the cost. of_s: the nodes' cosines
    # and sines of f s, computed by math as for floats (None: phases() computes them).
    nodes: Any = zip(offsets, weights, strict=True)
    of_s: tuple[Any, Any] | None = None
    at_once = xp is np and np.size(theta) * len(offsets) <= NODES_AT_ONCE
    if at_once:
        if isinstance(offsets[0], float):  # the period's nodes, or all scaled by one duration
            s_column, w_column, of_s = _node_columns(tuple(offsets), tuple(weights), f)
            of_s = of_s if rows else None
        else:  # per-row durations: (K, N) nodes
            s_column, w_column = np.array(offsets), np.array(weights)
        nodes = [(s_column, w_column)]

    sum_x: Any = 0.0
    sum_y: Any = 0.0
    for s, w in nodes:
        heading = theta + (omega + 0.5 * a_w * s) * s
        speed = v + a_v * s
        if mode == "velocity":  # phases and primitive inlined for floats: the env's hot path
            if f != 0.0:
                if rows:
                    sine_s, cosine_s = phases(s, of_s)
                else:
                    sine_s = sin(f * (t0 + s) + phase)
                    cosine_s = cos(f * (t0 + s) + phase)
                speed = speed + a1 * sine_s
                heading = heading + a2 * ((cos0 - cosine_s) / f)
            else:
                speed = speed + a1 * const
                heading = heading + a2 * (const * s)
        elif mode == "torque":
            at = phases(s, of_s) if f != 0.0 else (const, 0.0)
            speed = speed + dv * primitive(s, at)
            heading = heading + dw * primitive2(s, at)
        ws = w * speed
        sum_x = sum_x + ws * cos(heading)
        sum_y = sum_y + ws * sin(heading)
    if at_once:
        sum_x = np.add.reduce(sum_x, axis=0)
        sum_y = np.add.reduce(sum_y, axis=0)

    theta_new = theta + (omega + 0.5 * a_w * dt) * dt
    v_new = v + a_v * dt
    omega_new = omega + a_w * dt
    if mode != "none":
        at = phases(dt) if f != 0.0 else (const, 0.0)
        if mode == "velocity":
            theta_new = theta_new + a2 * primitive(dt, at)
        else:
            v_new = v_new + dv * primitive(dt, at)
            omega_new = omega_new + dw * primitive(dt, at)
            theta_new = theta_new + dw * primitive2(dt, at)
    return x + sum_x, y + sum_y, theta_new, v_new, omega_new


@functools.lru_cache(maxsize=64)
def _node_columns(
    offsets: tuple[float, ...], weights: tuple[float, ...], frequency: float
) -> tuple[
    NDArray[np.float64], NDArray[np.float64], tuple[NDArray[np.float64], NDArray[np.float64]]
]:
    """(K, 1) columns of the nodes' offsets, their weights and (cos, sin) of f s, for
    :func:`step`'s one pass; the same for every step of a quadrature, so made once (read-only:
    they are shared). The cosines and sines are math's, as the node loop computes them."""
    columns = (
        list(offsets),
        list(weights),
        [math.cos(frequency * s) for s in offsets],
        [math.sin(frequency * s) for s in offsets],
    )
    s_column, w_column, cos_fs, sin_fs = (np.array(c, dtype=np.float64)[:, None] for c in columns)
    for column in (s_column, w_column, cos_fs, sin_fs):
        column.flags.writeable = False
    return s_column, w_column, (cos_fs, sin_fs)
