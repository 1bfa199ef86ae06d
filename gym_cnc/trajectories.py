"""Reference trajectories sampled at the control period (eqs. 7, 8, 39, 40).

A :class:`Reference` holds, for every sample k at time t_k = k Ts, the reference pose
(x_r, y_r, theta_r) and velocities (v_r, omega_r). Only the positions come from the shape; the
rest follows the paper, with the corrections of ``docs/paper-notes.md`` §2:

* derivatives are finite differences over Ts (eqs. 7–8: "x_r' is Δx_r / Ts"); we take central
  differences (``numpy.gradient``, one-sided at the ends; second-order one-sided for the second
  derivatives of omega_r, so that it is not biased at the first and last samples);
* theta_r, eq. 40, is the half-angle form of atan2(Δy_r, Δx_r) (the sign under its root is a
  typo), so theta_r = atan2(y_r', x_r'); where the reference stops, the last heading is kept;
* v_r = sqrt(x_r'² + y_r'²) (eq. 7);
* omega_r = (x_r' y_r'' - y_r' x_r'') / (x_r'² + y_r'²) (eq. 8, with its lost dots restored),
  0 where v_r = 0.

Shapes: :func:`lemniscate` (eq. 39), :func:`square` (docs/paper-notes.md §2), :func:`circle`,
:func:`figure_eight` (Bernoulli's lemniscate) and :func:`waypoints` (piecewise-linear through
timed points).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gym_cnc.validation import real_array, real_number, real_numbers

FloatArray = NDArray[np.float64]
# The most control periods an episode may last: the reference table (and the vector env's) is
# allocated up front, and control_dt = 1e-9 over 50 s used to ask for 373 GiB.
MAX_EPISODE_STEPS = 100_000


@dataclasses.dataclass(frozen=True, eq=False)
class Reference:
    """A reference sampled every ``dt`` seconds from t = 0.

    Attributes:
        name: a label for tables and plots.
        dt: Ts, the sampling (control) period [s].
        x, y: (K,) reference positions [m].
        theta: (K,) reference heading theta_r [rad], eq. 40.
        v: (K,) reference linear velocity v_r [m/s], eq. 7.
        omega: (K,) reference angular velocity omega_r [rad/s], eq. 8.
    """

    name: str
    dt: float
    x: FloatArray
    y: FloatArray
    theta: FloatArray
    v: FloatArray
    omega: FloatArray

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"Reference.dt must be a finite number > 0 [s], got {self.dt!r}")
        n = len(self.x)
        for field in ("x", "y", "theta", "v", "omega"):
            arr = np.asarray(getattr(self, field), dtype=np.float64)
            if arr.shape != (n,):
                raise ValueError(f"Reference.{field} must have shape ({n},), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"Reference.{field} must be finite")
            arr.setflags(write=False)
            object.__setattr__(self, field, arr)
        if n < 2:
            raise ValueError(f"a Reference needs at least 2 samples, got {n}")

    @classmethod
    def from_positions(
        cls, x: ArrayLike, y: ArrayLike, dt: float, name: str = "reference"
    ) -> Reference:
        """Build a reference from sampled positions, deriving theta_r, v_r and omega_r.

        Args:
            x, y: (K,) positions at t = 0, dt, 2 dt, ... [m], K >= 2.
            dt: sampling period [s].
            name: label.
        """
        xs = np.asarray(x, dtype=np.float64)
        ys = np.asarray(y, dtype=np.float64)
        if xs.ndim != 1 or xs.shape != ys.shape or len(xs) < 2:
            raise ValueError(
                f"x and y must be 1-D of equal length >= 2, got shapes {xs.shape}, {ys.shape}"
            )
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite number > 0 [s], got {dt!r}")
        # Positions near the float limit overflow here; the check below names the shape.
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            xd = np.gradient(xs, dt)
            yd = np.gradient(ys, dt)
            # Second derivatives for omega_r (eq. 8). Differencing the first-order one-sided end
            # values of xd against the central ones made x_r'' exactly half the true value at the
            # first and last sample and 3/4 of it at the second and second-to-last (omega_r of a
            # circle started at half its rate). Second-order end differences remove that bias; the
            # interior values are the same central differences as before.
            edge: Literal[1, 2] = 2 if len(xs) >= 3 else 1
            xdd = np.gradient(np.gradient(xs, dt, edge_order=edge), dt, edge_order=edge)
            ydd = np.gradient(np.gradient(ys, dt, edge_order=edge), dt, edge_order=edge)
            speed2 = xd * xd + yd * yd
            v = np.sqrt(speed2)
            moving = v > 1e-9
            theta = np.arctan2(yd, xd)
            # Where the reference pauses, hold the previous heading (the first one for a start
            # at rest is taken from the first motion).
            if not moving.all():
                idx = np.where(moving, np.arange(len(xs)), -1)
                idx = np.maximum.accumulate(idx)
                first = int(np.argmax(moving)) if moving.any() else 0
                idx[idx < 0] = first
                theta = theta[idx]
            theta = np.unwrap(theta)
            omega = np.where(moving, (xd * ydd - yd * xdd) / speed2, 0.0)
        finite_positions = np.isfinite(xs).all() and np.isfinite(ys).all()  # else __post_init__
        if finite_positions and not (np.isfinite(v).all() and np.isfinite(omega).all()):
            raise ValueError(
                f"trajectory {name!r}: its speed v_r or turn rate omega_r is not finite (positions "
                f"up to {float(np.max(np.abs(np.concatenate((xs, ys))))):.3g} m every dt = {dt} s)"
            )
        return cls(name=name, dt=float(dt), x=xs, y=ys, theta=theta, v=v, omega=omega)

    @property
    def num_samples(self) -> int:
        """K, the number of samples."""
        return len(self.x)

    @property
    def duration(self) -> float:
        """(K - 1) Ts [s]."""
        return (self.num_samples - 1) * self.dt

    @property
    def t(self) -> FloatArray:
        """(K,) sample times [s]."""
        return np.arange(self.num_samples, dtype=np.float64) * self.dt

    @property
    def length(self) -> float:
        """Path length of the sampled polyline [m]."""
        return float(np.sum(np.hypot(np.diff(self.x), np.diff(self.y))))

    def pose(self, k: int) -> tuple[float, float, float]:
        """(x_r, y_r, theta_r) of sample k, clamped to the last sample."""
        k = min(k, self.num_samples - 1)
        return float(self.x[k]), float(self.y[k]), float(self.theta[k])

    def as_array(self) -> FloatArray:
        """(K, 5) columns x_r, y_r, theta_r, v_r, omega_r."""
        return np.stack([self.x, self.y, self.theta, self.v, self.omega], axis=1)

    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the reference positions [m]."""
        return float(self.x.min()), float(self.x.max()), float(self.y.min()), float(self.y.max())


def _numbers(shape: str, **values: Any) -> tuple[float, ...]:
    """The shape's arguments as floats, each a finite number (not a bool, not a string)."""
    return tuple(real_number(f"{shape}: {key}", value) for key, value in values.items())


def _sample(
    name: str,
    position: Callable[[FloatArray], tuple[FloatArray, FloatArray]],
    duration: float,
    dt: float,
) -> Reference:
    duration = real_number(f"{name}: duration", duration, "> 0", " [s]")
    dt = real_number(f"{name}: dt", dt, "> 0", " [s]")
    # Checked before round() (duration / dt can overflow to inf) and before allocating.
    if not duration / dt <= MAX_EPISODE_STEPS + 0.5:
        raise ValueError(
            f"{name}: duration {duration} s at control_dt = {dt} s is {duration / dt:.3g} "
            f"control periods, more than MAX_EPISODE_STEPS = {MAX_EPISODE_STEPS}; use a longer "
            "control_dt or a shorter duration"
        )
    steps = round(duration / dt)
    if abs(steps * dt - duration) > 1e-9 * max(1.0, duration) or steps < 1:
        raise ValueError(
            f"{name}: duration {duration} s must be a whole number (>= 1) of control periods "
            f"dt = {dt} s"
        )
    t = np.arange(steps + 1, dtype=np.float64) * dt
    x, y = position(t)
    return Reference.from_positions(x, y, dt, name=name)


def lemniscate(
    dt: float = 0.5,
    duration: float = 50.0,
    center: Sequence[float] = (0.75, 0.0),
    amplitude: Sequence[float] = (0.75, 1.0),
) -> Reference:
    """The paper's lemniscate, eq. 39: x_r = 0.75 + 0.75 sin(2πt/50), y_r = sin(4πt/50).

    One loop takes ``duration`` seconds (paper: 50 s, i.e. 101 samples at Ts = 0.5 s).

    Args:
        dt: Ts [s].
        duration: period of the loop [s].
        center: (x, y) of the crossing point [m].
        amplitude: (x, y) half-extents [m].
    """
    cx, cy = real_numbers("lemniscate: center", center, 2, "x [m], y [m]")
    ax, ay = real_numbers("lemniscate: amplitude", amplitude, 2, "x [m], y [m]")
    # The angular rate is computed inside the lambda, which _sample calls only after it has
    # validated ``duration``: computing it here raised ZeroDivisionError for duration = 0.
    return _sample(
        "lemniscate",
        lambda t: (
            cx + ax * np.sin(2.0 * math.pi / duration * t),
            cy + ay * np.sin(2.0 * (2.0 * math.pi / duration) * t),
        ),
        duration,
        dt,
    )


def _polyline_position(
    times: FloatArray, points: FloatArray
) -> Callable[[FloatArray], tuple[FloatArray, FloatArray]]:
    return lambda t: (np.interp(t, times, points[:, 0]), np.interp(t, times, points[:, 1]))


def square(
    dt: float = 0.5, side: float = 1.0, speed: float = 0.125, origin: Sequence[float] = (0.0, 0.0)
) -> Reference:
    """The paper's square (docs/paper-notes.md §2): 1 m sides at 0.125 m/s, 8 s a side.

    Counter-clockwise from ``origin`` heading +x; one lap takes 4 side / speed seconds (32 s,
    65 samples at Ts = 0.5 s). The paper's robot finishes it "after 32.5 s".

    Args:
        dt: Ts [s].
        side: side length [m].
        speed: constant speed along the sides [m/s].
        origin: the first corner (x, y) [m].
    """
    side, speed = (real_number(f"square: {k}", v) for k, v in (("side", side), ("speed", speed)))
    if not (side > 0 and speed > 0):
        raise ValueError(f"square: side and speed must be > 0, got {side!r} and {speed!r}")
    ox, oy = real_numbers("square: origin", origin, 2, "x [m], y [m]")
    corners = np.array(
        [[0, 0], [side, 0], [side, side], [0, side], [0, 0]], dtype=np.float64
    ) + np.array([ox, oy])
    times = np.arange(5, dtype=np.float64) * side / speed
    return _sample("square", _polyline_position(times, corners), float(times[-1]), dt)


def circle(
    dt: float = 0.5,
    radius: float = 0.5,
    period: float = 40.0,
    center: Sequence[float] = (0.0, 0.5),
    laps: float = 1.0,
) -> Reference:
    """A counter-clockwise circle starting at its lowest point, heading +x.

    Args:
        dt: Ts [s].
        radius: [m].
        period: time for one lap [s].
        center: (x, y) [m].
        laps: number of laps (the duration is ``laps * period``).
    """
    radius, period, laps = _numbers("circle", radius=radius, period=period, laps=laps)
    if not (radius > 0 and period > 0 and laps > 0):
        raise ValueError(
            f"circle: radius, period and laps must be > 0, got {radius!r}, {period!r}, {laps!r}"
        )
    cx, cy = real_numbers("circle: center", center, 2, "x [m], y [m]")
    w = 2.0 * math.pi / period
    return _sample(
        "circle",
        lambda t: (cx + radius * np.sin(w * t), cy - radius * np.cos(w * t)),
        laps * period,
        dt,
    )


def figure_eight(
    dt: float = 0.5,
    size: float = 1.0,
    period: float = 60.0,
    center: Sequence[float] = (0.0, 0.0),
) -> Reference:
    """Bernoulli's lemniscate, x = a cos s / (1 + sin² s), y = a sin s cos s / (1 + sin² s).

    It starts at its right tip, heading +y, with s = 2πt / period + 0 (one loop per period).
    Unlike eq. 39 its speed varies little along the loop and it turns hardest at the tips.

    Args:
        dt: Ts [s].
        size: a, half the tip-to-tip width [m].
        period: time for one loop [s].
        center: the crossing point (x, y) [m].
    """
    size, period = _numbers("figure_eight", size=size, period=period)
    if not (size > 0 and period > 0):
        raise ValueError(f"figure_eight: size and period must be > 0, got {size!r}, {period!r}")
    cx, cy = real_numbers("figure_eight: center", center, 2, "x [m], y [m]")
    w = 2.0 * math.pi / period

    def position(t: FloatArray) -> tuple[FloatArray, FloatArray]:
        s = w * t
        den = 1.0 + np.sin(s) ** 2
        return cx + size * np.cos(s) / den, cy + size * np.sin(s) * np.cos(s) / den

    return _sample("figure_eight", position, period, dt)


def spiral(
    dt: float = 0.5,
    inner_radius: float = 0.2,
    outer_radius: float = 0.8,
    turns: float = 2.0,
    duration: float = 60.0,
    center: Sequence[float] = (0.0, 0.0),
) -> Reference:
    """An Archimedean spiral winding outwards counter-clockwise at a constant angular rate.

    r(t) = r_0 + (r_1 - r_0) t / T, φ(t) = 2π n t / T - π/2, so that it starts below the
    centre heading about +x; its speed grows with the radius (r ω at the ends, plus the small
    radial drift) and its curvature falls from 1 / r_0 to 1 / r_1.

    Args:
        dt: Ts [s].
        inner_radius: r_0, the radius at t = 0 [m].
        outer_radius: r_1, the radius at t = T [m].
        turns: n, the number of turns.
        duration: T [s].
        center: (x, y) [m].
    """
    inner_radius, outer_radius, turns, duration = _numbers(
        "spiral",
        inner_radius=inner_radius,
        outer_radius=outer_radius,
        turns=turns,
        duration=duration,
    )
    if not (inner_radius > 0 and outer_radius > 0 and turns > 0):
        raise ValueError(
            f"spiral: inner_radius, outer_radius and turns must be > 0, got {inner_radius!r}, "
            f"{outer_radius!r}, {turns!r}"
        )
    cx, cy = real_numbers("spiral: center", center, 2, "x [m], y [m]")
    r0, r1 = float(inner_radius), float(outer_radius)

    def position(t: FloatArray) -> tuple[FloatArray, FloatArray]:
        u = t / duration
        r = r0 + (r1 - r0) * u
        phi = 2.0 * math.pi * turns * u - 0.5 * math.pi
        return cx + r * np.cos(phi), cy + r * np.sin(phi)

    return _sample("spiral", position, duration, dt)


def waypoints(points: ArrayLike, dt: float = 0.5) -> Reference:
    """Piecewise-linear reference through timed waypoints.

    Args:
        points: (N, 3) rows (t [s], x [m], y [m]), N >= 2, t starting at 0 and strictly
            increasing; the last time must be a whole number of control periods.
        dt: Ts [s].
    """
    pts = real_array("waypoints", points, "(N, 3) rows of numbers (t, x, y)")
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
        raise ValueError(
            f"waypoints must be (N, 3) rows (t, x, y) with N >= 2, got shape {pts.shape}"
        )
    if not np.all(np.isfinite(pts)):
        raise ValueError("waypoints must be finite")
    if pts[0, 0] != 0.0:
        raise ValueError(f"waypoints must start at t = 0, got t = {pts[0, 0]}")
    if np.any(np.diff(pts[:, 0]) <= 0):
        raise ValueError(f"waypoint times must be strictly increasing, got {pts[:, 0].tolist()}")
    return _sample("waypoints", _polyline_position(pts[:, 0], pts[:, 1:]), float(pts[-1, 0]), dt)


SHAPES: dict[str, Callable[..., Reference]] = {
    "lemniscate": lemniscate,
    "square": square,
    "circle": circle,
    "figure_eight": figure_eight,
    "waypoints": waypoints,
    "spiral": spiral,
}


def make_reference(spec: str | Mapping[str, Any] | Reference, dt: float) -> Reference:
    """Build a reference from a name, a mapping or a ready :class:`Reference`.

    Args:
        spec: ``"lemniscate"``, ``"square"``, ``"circle"``, ``"figure_eight"``; or a mapping
            ``{"type": NAME, **arguments}`` (for ``"waypoints"``: ``{"type": "waypoints",
            "points": [[t, x, y], ...]}``); or a :class:`Reference`, whose ``dt`` must equal
            ``dt``.
        dt: the control period [s].

    Raises:
        ValueError: unknown shape, bad argument, or a Reference sampled at another period.
    """
    if isinstance(spec, Reference):
        if abs(spec.dt - dt) > 1e-12:
            raise ValueError(f"trajectory is sampled every {spec.dt} s but control_dt is {dt} s")
        return spec
    if isinstance(spec, str):
        spec = {"type": spec}
    if not isinstance(spec, Mapping):
        raise TypeError(
            f"trajectory must be a shape name, a mapping with 'type', or a Reference; got {spec!r}"
        )
    options = dict(spec)
    kind = options.pop("type", None)
    if kind not in SHAPES:
        raise ValueError(f"trajectory type must be one of {sorted(SHAPES)}, got {kind!r}")
    try:
        return SHAPES[kind](dt=dt, **options)
    except TypeError as error:
        raise ValueError(f"trajectory {kind!r}: {error}") from error
