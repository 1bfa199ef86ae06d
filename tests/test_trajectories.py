"""Tests for gym_cnc.trajectories: the sampled references and eqs. 7, 8, 39, 40."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gym_cnc.trajectories import (
    SHAPES,
    Reference,
    circle,
    figure_eight,
    lemniscate,
    make_reference,
    square,
    waypoints,
)


def angle_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b)))))


# ---------------------------------------------------------------------------------------------
# Lemniscate, eq. 39


@pytest.fixture(scope="module")
def lem() -> Reference:
    return lemniscate()


def lemniscate_derivatives(t: np.ndarray) -> tuple[np.ndarray, ...]:
    w = 2 * math.pi / 50
    xd = 0.75 * w * np.cos(w * t)
    yd = 2 * w * np.cos(2 * w * t)
    xdd = -0.75 * w * w * np.sin(w * t)
    ydd = -4 * w * w * np.sin(2 * w * t)
    return xd, yd, xdd, ydd


def test_lemniscate_samples_and_positions(lem: Reference) -> None:
    assert lem.name == "lemniscate"
    assert lem.dt == 0.5
    assert lem.num_samples == 101
    assert lem.duration == 50.0
    np.testing.assert_allclose(lem.t, np.arange(101) * 0.5)
    t = lem.t
    np.testing.assert_allclose(lem.x, 0.75 + 0.75 * np.sin(2 * math.pi * t / 50), atol=1e-15)
    np.testing.assert_allclose(lem.y, np.sin(4 * math.pi * t / 50), atol=1e-14)
    assert lem.pose(0)[:2] == pytest.approx((0.75, 0.0))
    assert (lem.x[-1], lem.y[-1]) == pytest.approx((0.75, 0.0), abs=1e-12)
    assert lem.bounds() == pytest.approx((0.0, 1.5, -1.0, 1.0), abs=2e-3)


def test_lemniscate_speed_length_and_turn_rate_match_the_notes(lem: Reference) -> None:
    # docs/paper-notes.md §2: speed 0.066–0.268 m/s (mean 0.178), |omega_r| <= 0.95 rad/s, length
    # 8.89 m.
    assert lem.v.min() == pytest.approx(0.066, abs=1e-3)
    assert lem.v.max() == pytest.approx(0.268, abs=1e-3)
    assert lem.v.mean() == pytest.approx(0.178, abs=1e-3)
    assert lem.length == pytest.approx(8.89, abs=1e-2)
    assert np.abs(lem.omega).max() == pytest.approx(0.95, abs=5e-3)


def test_lemniscate_heading_speed_and_turn_rate_match_the_analytic_derivatives(
    lem: Reference,
) -> None:
    xd, yd, xdd, ydd = lemniscate_derivatives(lem.t)
    speed = np.hypot(xd, yd)
    # Central differences over Ts = 0.5 s: relative error about (2 w Ts)^2 / 6 ≈ 0.3 %.
    assert angle_error(lem.theta, np.arctan2(yd, xd)).max() < 2e-3
    np.testing.assert_allclose(lem.v, speed, rtol=0, atol=1e-3)
    curvature = (xd * ydd - yd * xdd) / speed**3
    np.testing.assert_allclose(lem.omega, curvature * speed, rtol=0, atol=1e-2)


def test_lemniscate_heading_is_continuous_and_starts_up_and_to_the_right(lem: Reference) -> None:
    assert np.abs(np.diff(lem.theta)).max() < 0.5  # unwrapped: no 2 pi jumps
    assert 0 < lem.theta[0] < math.pi / 2
    # The robot starts at (0.75, -0.25, pi/2) in the paper, heading up like the reference.
    assert lem.theta[0] == pytest.approx(math.atan2(2.0, 0.75), abs=2e-3)


def test_lemniscate_options_and_validation() -> None:
    ref = lemniscate(dt=0.25, duration=40.0, center=(1.0, 2.0), amplitude=(0.5, 0.3))
    assert ref.num_samples == 161
    assert ref.pose(0)[:2] == pytest.approx((1.0, 2.0))
    assert ref.bounds() == pytest.approx((0.5, 1.5, 1.7, 2.3), abs=1e-3)
    for duration in (0.0, -50.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="duration"):
            lemniscate(duration=duration)
    with pytest.raises(ValueError, match="whole number"):
        lemniscate(dt=0.3)
    with pytest.raises(ValueError, match="dt"):
        lemniscate(dt=0.0)


# ---------------------------------------------------------------------------------------------
# Square


@pytest.fixture(scope="module")
def sq() -> Reference:
    return square()


def test_square_samples_and_corners(sq: Reference) -> None:
    assert sq.num_samples == 65
    assert sq.duration == 32.0
    corners = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.0, 0.0)]
    for i, corner in enumerate(corners):
        k = 16 * i  # every 8 s
        assert sq.t[k] == 8.0 * i
        assert (sq.x[k], sq.y[k]) == pytest.approx(corner, abs=1e-15)
    assert sq.length == pytest.approx(4.0)
    assert sq.bounds() == (0.0, 1.0, 0.0, 1.0)


def test_square_speed_and_headings_along_the_sides(sq: Reference) -> None:
    on_sides = np.array([k for k in range(65) if k % 16 != 0])
    np.testing.assert_allclose(sq.v[on_sides], 0.125, atol=1e-12)
    assert sq.v[0] == pytest.approx(0.125)
    assert sq.v[64] == pytest.approx(0.125)
    for side, heading in enumerate((0.0, math.pi / 2, math.pi, 3 * math.pi / 2)):
        ks = np.arange(16 * side + 1, 16 * side + 16)
        np.testing.assert_allclose(sq.theta[ks], heading, atol=1e-12)
    assert sq.theta[0] == pytest.approx(0.0)
    assert sq.theta[64] == pytest.approx(3 * math.pi / 2)
    # Straight parts do not turn; the corners turn counter-clockwise.
    straight = np.array([k for k in range(65) if k % 16 not in (15, 0, 1)])
    np.testing.assert_allclose(sq.omega[straight], 0.0, atol=1e-12)
    assert np.all(sq.omega >= -1e-12)
    for k in (16, 32, 48):
        assert sq.omega[k] > 1.0


def test_square_options_and_validation() -> None:
    ref = square(side=2.0, speed=0.25, origin=(1.0, -1.0))
    assert ref.num_samples == 65
    assert ref.bounds() == (1.0, 3.0, -1.0, 1.0)
    np.testing.assert_allclose(ref.v[1:16], 0.25)
    with pytest.raises(ValueError, match="side and speed"):
        square(side=0.0)
    with pytest.raises(ValueError, match="side and speed"):
        square(speed=-0.1)
    with pytest.raises(ValueError, match="whole number"):
        square(speed=0.3)  # 4 / 0.3 s is not a whole number of periods


# ---------------------------------------------------------------------------------------------
# Circle and figure eight


def test_circle_constant_speed_and_turn_rate() -> None:
    radius, period = 0.5, 40.0
    ref = circle(radius=radius, period=period)
    assert ref.num_samples == 81
    assert (ref.x[0], ref.y[0]) == pytest.approx((0.0, 0.0))
    assert (ref.x[-1], ref.y[-1]) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert ref.theta[0] == pytest.approx(0.0, abs=0.05)  # heading +x (forward chord)
    w = 2 * math.pi / period
    np.testing.assert_allclose(ref.v[1:-1], ref.v[1], rtol=1e-12)
    assert ref.v[1] == pytest.approx(radius * w, rel=(w * 0.5) ** 2 / 6 * 1.01)
    # Away from the ends (whose second differences are one-sided), omega = v / R exactly.
    np.testing.assert_allclose(ref.omega[2:-2], ref.v[2:-2] / radius, rtol=1e-12)
    # The end samples use one-sided differences; they stay within 1 % of omega = v / R.
    np.testing.assert_allclose(ref.omega, ref.v / radius, rtol=1e-2)
    assert ref.theta[-1] - ref.theta[0] == pytest.approx(2 * math.pi, abs=0.1)
    # omega_r integrates to one full turn.
    assert np.trapezoid(ref.omega, ref.t) == pytest.approx(2 * math.pi, rel=2e-3)


def test_circle_options_and_validation() -> None:
    ref = circle(radius=0.3, period=20.0, center=(1.0, 1.0), laps=2.0)
    assert ref.num_samples == 81
    assert ref.bounds() == pytest.approx((0.7, 1.3, 0.7, 1.3), abs=1e-12)
    np.testing.assert_allclose(ref.omega, ref.v / 0.3, rtol=1e-2)
    assert ref.theta[-1] == pytest.approx(4 * math.pi, abs=0.2)
    for kwargs in ({"radius": 0.0}, {"period": -1.0}, {"laps": 0.0}):
        with pytest.raises(ValueError, match="radius, period and laps"):
            circle(**kwargs)


def test_figure_eight_shape() -> None:
    size, period = 1.0, 60.0
    ref = figure_eight(size=size, period=period)
    assert ref.num_samples == 121
    assert (ref.x[0], ref.y[0]) == pytest.approx((1.0, 0.0))
    assert (ref.x[-1], ref.y[-1]) == pytest.approx((1.0, 0.0), abs=1e-12)
    assert (ref.x[30], ref.y[30]) == pytest.approx((0.0, 0.0), abs=1e-12)  # the crossing
    assert (ref.x[60], ref.y[60]) == pytest.approx((-1.0, 0.0), abs=1e-12)  # the left tip
    assert ref.theta[0] == pytest.approx(math.pi / 2, abs=0.1)  # heading +y
    x_min, x_max, y_min, y_max = ref.bounds()
    assert (x_min, x_max) == pytest.approx((-1.0, 1.0))
    assert y_max == pytest.approx(1 / (2 * math.sqrt(2)), abs=1e-3)
    assert y_min == pytest.approx(-y_max)
    # It turns hardest at the tips, where the curvature of Bernoulli's lemniscate is 3 / a
    # and the speed is a w.
    assert int(np.argmax(np.abs(ref.omega))) in (0, 60, 120)
    w = 2 * math.pi / period
    for k in (0, 60, 120):
        assert abs(ref.omega[k]) == pytest.approx(3 * w, rel=1e-2)
    assert ref.v.max() / ref.v.min() < 1.5


def test_figure_eight_validation_and_centre() -> None:
    ref = figure_eight(size=0.5, period=30.0, center=(2.0, 3.0))
    assert ref.num_samples == 61
    assert (ref.x[0], ref.y[0]) == pytest.approx((2.5, 3.0))
    with pytest.raises(ValueError, match="size and period"):
        figure_eight(size=-1.0)


# ---------------------------------------------------------------------------------------------
# Waypoints


def test_waypoints_interpolate_linearly() -> None:
    ref = waypoints([[0, 0, 0], [2, 1, 0], [4, 1, 1]], dt=0.5)
    assert ref.name == "waypoints"
    assert ref.num_samples == 9
    np.testing.assert_allclose(ref.x, [0, 0.25, 0.5, 0.75, 1, 1, 1, 1, 1])
    np.testing.assert_allclose(ref.y, [0, 0, 0, 0, 0, 0.25, 0.5, 0.75, 1])
    np.testing.assert_allclose(ref.v[[0, 1, 2, 6, 7, 8]], 0.5)
    np.testing.assert_allclose(ref.theta[[0, 1, 2]], 0.0)
    np.testing.assert_allclose(ref.theta[[6, 7, 8]], math.pi / 2)


def test_waypoints_pause_holds_the_heading() -> None:
    ref = waypoints([[0, 0, 0], [1, 0, 0], [2, 0.5, 0.5], [3, 0.5, 0.5]], dt=0.5)
    assert ref.num_samples == 7
    assert ref.v[0] == 0.0
    assert ref.v[-1] == 0.0
    assert ref.omega[0] == 0.0 and ref.omega[-1] == 0.0
    # Standing still at the start takes the heading of the first motion; at the end, the last.
    np.testing.assert_allclose(ref.theta, math.pi / 4, atol=1e-12)


@pytest.mark.parametrize(
    ("points", "match"),
    [
        ([[1, 0, 0], [2, 1, 0]], "start at t = 0"),
        ([[0, 0, 0], [2, 1, 0], [2, 2, 0]], "strictly increasing"),
        ([[0, 0, 0], [2, 1, 0], [1, 2, 0]], "strictly increasing"),
        ([[0, 0], [1, 1]], r"\(N, 3\)"),
        ([[0, 0, 0]], r"\(N, 3\)"),
        ([0, 1, 2], r"\(N, 3\)"),
        ([[0, 0, 0], [1.25, 1, 0]], "whole number"),
        ([[0, 0, 0], [1, math.nan, 0]], "finite"),
    ],
)
def test_waypoints_validation(points: list, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        waypoints(points, dt=0.5)


def test_waypoints_non_numbers_are_a_type_error() -> None:
    with pytest.raises(TypeError, match="numbers"):
        waypoints([[0, "a", 0], [1, 1, 1]])


def test_two_sample_reference() -> None:
    ref = waypoints([[0, 0, 0], [0.5, 0.1, 0]], dt=0.5)
    assert ref.num_samples == 2
    np.testing.assert_allclose(ref.v, 0.2)
    np.testing.assert_allclose(ref.omega, 0.0)


# ---------------------------------------------------------------------------------------------
# Reference


def test_reference_from_positions_and_accessors() -> None:
    t = np.arange(5) * 0.5
    ref = Reference.from_positions(2 * t, -t, dt=0.5, name="line")
    assert ref.name == "line"
    np.testing.assert_allclose(ref.v, math.sqrt(5))
    np.testing.assert_allclose(ref.theta, math.atan2(-1, 2))
    np.testing.assert_allclose(ref.omega, 0.0)
    assert ref.duration == 2.0
    assert ref.length == pytest.approx(2 * math.sqrt(5))
    assert ref.pose(2) == pytest.approx((2.0, -1.0, math.atan2(-1, 2)))
    assert ref.pose(99) == ref.pose(4)
    arr = ref.as_array()
    assert arr.shape == (5, 5)
    np.testing.assert_array_equal(arr[:, 3], ref.v)
    assert ref.bounds() == (0.0, 4.0, -2.0, 0.0)
    with pytest.raises(ValueError):
        ref.x[0] = 1.0  # read-only


def test_reference_heading_is_unwrapped_across_pi() -> None:
    # Counter-clockwise round the origin from (0, 1), heading -x: the heading passes +-pi.
    t = np.arange(41) * 0.5
    w = 2 * math.pi / 20
    ref = Reference.from_positions(-np.sin(w * t), np.cos(w * t), dt=0.5)
    assert np.abs(np.diff(ref.theta)).max() < 0.5
    # The end headings are those of the end chords, w Ts / 2 inside the tangents.
    assert ref.theta[-1] - ref.theta[0] == pytest.approx(2 * math.pi - w * 0.5, abs=1e-9)


def test_reference_validation() -> None:
    good = np.zeros(3)
    with pytest.raises(ValueError, match="dt"):
        Reference("r", 0.0, good, good, good, good, good)
    with pytest.raises(ValueError, match=r"Reference\.omega must have shape \(3,\)"):
        Reference("r", 0.5, good, good, good, good, np.zeros(4))
    with pytest.raises(ValueError, match=r"Reference\.v must be finite"):
        Reference("r", 0.5, good, good, good, np.array([0, math.inf, 0]), good)
    with pytest.raises(ValueError, match="at least 2"):
        Reference("r", 0.5, *(np.zeros(1),) * 5)
    with pytest.raises(ValueError, match="equal length"):
        Reference.from_positions([0, 1, 2], [0, 1], dt=0.5)
    with pytest.raises(ValueError, match="dt"):
        Reference.from_positions([0, 1, 2], [0, 1, 2], dt=-0.5)


# ---------------------------------------------------------------------------------------------
# make_reference


@pytest.mark.parametrize("name", ["lemniscate", "square", "circle", "figure_eight"])
def test_make_reference_by_name(name: str) -> None:
    ref = make_reference(name, 0.5)
    assert ref.name == name
    assert ref.dt == 0.5
    np.testing.assert_array_equal(ref.as_array(), SHAPES[name](dt=0.5).as_array())


def test_make_reference_from_mappings() -> None:
    spec = {"type": "circle", "radius": 0.25, "period": 20.0}
    ref = make_reference(spec, 0.25)
    assert spec == {"type": "circle", "radius": 0.25, "period": 20.0}  # not mutated
    assert ref.dt == 0.25
    assert ref.num_samples == 81
    assert ref.bounds() == pytest.approx((-0.25, 0.25, 0.25, 0.75), abs=1e-12)
    ref = make_reference({"type": "waypoints", "points": [[0, 0, 0], [1, 1, 0]]}, 0.5)
    np.testing.assert_allclose(ref.x, [0, 0.5, 1])
    ref = make_reference({"type": "lemniscate", "duration": 40.0}, 0.5)
    assert ref.num_samples == 81


def test_make_reference_passes_a_reference_through() -> None:
    ref = square()
    assert make_reference(ref, 0.5) is ref
    with pytest.raises(ValueError, match=r"sampled every 0\.5 s but control_dt is 0\.25 s"):
        make_reference(ref, 0.25)


def test_make_reference_unknown_type_lists_valid_ones() -> None:
    with pytest.raises(ValueError, match="hyperbola") as info:
        make_reference("hyperbola", 0.5)
    for name in ("lemniscate", "square", "circle", "figure_eight", "waypoints", "spiral"):
        assert name in str(info.value)
    with pytest.raises(ValueError, match="one of"):
        make_reference({"radius": 1.0}, 0.5)


def test_make_reference_bad_arguments() -> None:
    with pytest.raises(ValueError, match=r"'circle'.*radiu"):
        make_reference({"type": "circle", "radiu": 1.0}, 0.5)
    with pytest.raises(ValueError, match="duration"):
        make_reference({"type": "lemniscate", "duration": 0}, 0.5)
    with pytest.raises(TypeError, match="shape name"):
        make_reference(3, 0.5)  # type: ignore[arg-type]


def test_spiral_winds_outwards_at_a_constant_angular_rate() -> None:
    ref = make_reference(
        {
            "type": "spiral",
            "inner_radius": 0.2,
            "outer_radius": 0.8,
            "turns": 2.0,
            "duration": 60.0,
            "center": (1.0, 0.5),
        },
        0.5,
    )
    assert ref.num_samples == 121
    r = np.hypot(ref.x - 1.0, ref.y - 0.5)
    np.testing.assert_allclose(r, np.linspace(0.2, 0.8, 121), atol=1e-12)
    np.testing.assert_allclose([ref.x[0], ref.y[0]], [1.0, 0.3], atol=1e-12)
    angle = np.unwrap(np.arctan2(ref.y - 0.5, ref.x - 1.0))
    np.testing.assert_allclose(np.diff(angle), 2 * 2 * np.pi / 120, atol=1e-12)
    assert np.all(ref.omega[1:-1] > 0)  # counter-clockwise
    with pytest.raises(ValueError, match="turns must be > 0"):
        make_reference({"type": "spiral", "turns": 0.0}, 0.5)
