"""Crossing detection and detours (eqs. 32–38) of the cognitive layer's re-planner."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from baselines.cognitive.obstacle_model import build_nets
from baselines.cognitive.planner import (
    DEFAULT_INFLATE,
    Crossing,
    PlannerParams,
    ReplanResult,
    _plan_crossing,
    detour_cost,
    find_crossing,
    replan,
    stop_short,
)
from baselines.cognitive.pso import PSOParams
from gym_cnc.geometry import rectangle
from gym_cnc.obstacles import ObstacleMap
from gym_cnc.registration import PAPER_OBSTACLES
from gym_cnc.trajectories import Reference, lemniscate, square, waypoints

ROBOT_RADIUS = 0.06  # RobotParams.footprint_radius


def _dense(ref: Reference, per_segment: int = 40) -> np.ndarray:
    """Points along the straight segments between consecutive samples."""
    xy = np.stack([ref.x, ref.y], axis=1)
    s = np.linspace(0.0, 1.0, per_segment, endpoint=False)[None, :, None]
    pts = xy[:-1, None, :] + s * (xy[1:, None, :] - xy[:-1, None, :])
    return np.concatenate([pts.reshape(-1, 2), xy[-1:]])


def _assert_clear(
    result: ReplanResult, obstacles: list[np.ndarray], margin: float = DEFAULT_INFLATE
) -> None:
    """ok, same sampling, only the detours' samples moved, and the whole polyline ``margin``
    from every obstacle: segments are tested against the mitred inflated polygon, which
    covers every point within ``inflate`` of the obstacle."""
    assert result.ok, result.reason
    new, old = result.reference, result.original
    assert new.num_samples == old.num_samples
    assert new.dt == old.dt
    assert margin > ROBOT_RADIUS
    assert not np.any(ObstacleMap(obstacles).contains(_dense(new), margin=margin))
    rebuilt = Reference.from_positions(new.x, new.y, new.dt)
    for field in ("theta", "v", "omega"):
        np.testing.assert_allclose(getattr(new, field), getattr(rebuilt, field))
    changed = np.zeros(old.num_samples, dtype=bool)
    for d in result.detours:
        changed[d.start + 1 : d.end] = True
        assert d.ok and d.speed < PlannerParams().v_max
        assert d.via_points.shape == (d.phi, 2)
    np.testing.assert_array_equal(new.x[~changed], old.x[~changed])
    np.testing.assert_array_equal(new.y[~changed], old.y[~changed])


# The planner the mechanism tests below were written for (the earlier defaults: a 0.10 m margin,
# windows extended by 8 samples): their sample indices follow from it.
WIDE = PlannerParams(inflate=0.10, extend=8, smoothness=0.3)


# ------------------------------------------------------------------------------ crossings


def test_find_crossing_on_the_square() -> None:
    ref = square()
    nets = build_nets([PAPER_OBSTACLES["square"]], inflate=0.08)  # x in [0.32, 0.68]
    crossings = find_crossing(np.stack([ref.x, ref.y], axis=1), nets)
    assert crossings == [Crossing(5, 11)]  # samples 6..10 (x = 0.375..0.625) are inside
    assert crossings[0].phi == 5


def test_find_crossing_between_samples() -> None:
    """An obstacle thinner than the sample spacing is still found (docs/paper-notes.md §6)."""
    ref = square()  # 0.0625 m between samples
    thin = rectangle((0.53, 0.0), (0.03, 0.1))
    nets = build_nets([thin])
    xy = np.stack([ref.x, ref.y], axis=1)
    assert not np.any(nets[0].inside(xy))
    assert find_crossing(xy, nets) == [Crossing(8, 9)]
    result = replan(ref, [thin], PlannerParams(inflate=0.0))
    assert result.ok, result.reason
    assert not np.any(ObstacleMap([thin]).contains(_dense(result.reference)))


def test_find_crossing_sentinels() -> None:
    xy = np.stack([np.linspace(0.0, 1.0, 11), np.zeros(11)], axis=1)
    nets = build_nets([rectangle((0.0, 0.0), (0.1, 0.1)), rectangle((1.0, 0.0), (0.1, 0.1))])
    assert find_crossing(xy, nets) == [Crossing(-1, 1), Crossing(9, 11)]
    assert find_crossing(xy, ()) == []


# -------------------------------------------------------------------------------- detours


def test_lemniscate_paper_obstacle() -> None:
    obstacle = PAPER_OBSTACLES["lemniscate"]
    result = replan(lemniscate(), [obstacle], rng=np.random.default_rng(0))
    _assert_clear(result, [obstacle])
    assert len(result.crossings) == 1 and len(result.detours) == 1
    assert result.reference.name == "lemniscate_replanned"


def _left_normal(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    chord = b - a
    return np.array([-chord[1], chord[0]]) / math.hypot(chord[0], chord[1])


def test_square_paper_obstacle() -> None:
    params = WIDE
    obstacle = PAPER_OBSTACLES["square"]  # x in [0.4, 0.6], y in [-0.05, 0.05]
    ref = square()  # the first side runs along +x, sample k at x = 0.0625 k
    result = replan(ref, [obstacle], params, rng=np.random.default_rng(0))
    _assert_clear(result, [obstacle])
    (detour,) = result.detours
    # Inflated by 0.10 m the box spans x in [0.3, 0.7]: samples 5..11 (x = 0.3125..0.6875) are
    # inside, so the paper's start is sample 4 (x = 0.25) and its end sample 12 (x = 0.75).
    assert params.inflate == 0.10
    assert detour.crossing == Crossing(4, 12)
    # The window grows by ``extend`` samples on each side, clipped at the first sample.
    assert detour.start == max(4 - params.extend, 0) == 0
    assert detour.end >= 12 + params.extend
    # Every via-point is its original sample moved along the chord's left normal, to one side.
    xy = np.stack([ref.x, ref.y], axis=1)
    normal = _left_normal(xy[detour.start], xy[detour.end])
    np.testing.assert_allclose(
        detour.via_points, xy[detour.start + 1 : detour.end] + detour.offsets[:, None] * normal
    )
    assert np.all(detour.offsets * detour.side >= 0.0)
    # Over the inflated box's x range the detour is above or below it (|y| >= 0.05 + 0.10).
    over = np.abs(detour.via_points[:, 0] - 0.5) < 0.1 + params.inflate
    assert np.any(over)
    assert np.all(np.abs(detour.via_points[over, 1]) >= 0.05 + params.inflate)
    assert np.all(np.sign(detour.via_points[over, 1]) == detour.side)  # normal[1] > 0


@pytest.mark.parametrize(
    ("size", "crossing"),
    [
        # The side x = 1 runs up from sample 16 (y = 0) to 32 (y = 1), y = 0.0625 (k - 16).
        # 0.1 m tall, inflated: y in [0.35, 0.65], samples 22..26 inside.
        ((0.2, 0.1), Crossing(21, 27)),
        # 0.2 m tall, inflated: y in [0.3, 0.7], samples 21..27 inside.
        ((0.1, 0.2), Crossing(20, 28)),
    ],
)
def test_square_vertical_side(size: tuple[float, float], crossing: Crossing) -> None:
    """On the side x = 1 the paper's even-x spacing is impossible; the normal search works."""
    obstacle = rectangle((1.0, 0.5), size)
    ref = square()
    result = replan(ref, [obstacle], WIDE, rng=np.random.default_rng(0))
    _assert_clear(result, [obstacle])
    (detour,) = result.detours
    assert detour.crossing == crossing
    # The window, grown symmetrically round both corners, runs from (1 - d, 0) to (1 - d, 1):
    # its chord is vertical and the search is along x, the paper's y-search turned by 90°.
    assert detour.start + detour.end == 2 * 24
    np.testing.assert_allclose(
        _left_normal(*np.stack([ref.x, ref.y], axis=1)[[detour.start, detour.end]]),
        [-1.0, 0.0],
        atol=1e-12,
    )
    np.testing.assert_allclose(detour.via_points[:, 1], ref.y[detour.start + 1 : detour.end])
    beside = np.abs(detour.via_points[:, 1] - 0.5) < size[1] / 2 + WIDE.inflate
    assert np.count_nonzero(beside) >= crossing.phi
    assert np.all(np.abs(detour.via_points[beside, 0] - 1.0) >= size[0] / 2 + WIDE.inflate)


def test_keeps_the_shorter_side() -> None:
    path = waypoints([[0.0, 0.0, 0.0], [20.0, 1.0, 0.0]])
    obstacle = rectangle((0.5, 0.04), (0.1, 0.1))  # mostly above the path
    result = replan(path, [obstacle], rng=np.random.default_rng(0))
    _assert_clear(result, [obstacle])
    assert result.detours[0].side == -1
    assert np.all(result.detours[0].via_points[:, 1] < 0.0)


def test_two_obstacles() -> None:
    obstacles = [rectangle((0.3, 0.0), (0.1, 0.1)), rectangle((0.75, 0.0), (0.1, 0.1))]
    result = replan(square(), obstacles, rng=np.random.default_rng(0))
    _assert_clear(result, obstacles)
    assert len(result.crossings) == 2


def test_replan_is_deterministic() -> None:
    obstacle = PAPER_OBSTACLES["square"]
    a = replan(square(), [obstacle], rng=np.random.default_rng(5))
    b = replan(square(), [obstacle], rng=np.random.default_rng(5))
    np.testing.assert_array_equal(a.reference.y, b.reference.y)


def test_no_obstacle_on_the_path() -> None:
    ref = square()
    for obstacles in ([], [rectangle((5.0, 5.0), (0.2, 0.2))]):
        result = replan(ref, obstacles)
        assert result.ok and result.detours == () and result.crossings == ()
        np.testing.assert_array_equal(result.reference.x, ref.x)


def test_obstacle_on_the_start_is_reported() -> None:
    obstacle = rectangle((0.0, 0.0), (0.1, 0.1))  # the square starts and ends at (0, 0)
    result = replan(square(), [obstacle])
    assert not result.ok
    assert "first reference sample" in result.reason
    assert "last reference sample" in result.reason
    assert result.reference.num_samples == square().num_samples


def test_obstacle_on_the_end_is_reported() -> None:
    path = waypoints([[0.0, 0.0, 0.0], [10.0, 1.0, 0.0]])
    result = replan(path, [rectangle((1.0, 0.0), (0.1, 0.1))])
    assert not result.ok and "last reference sample" in result.reason
    np.testing.assert_array_equal(result.reference.x, path.x)


def test_speed_limit_is_reported() -> None:
    obstacle = PAPER_OBSTACLES["square"]
    result = replan(square(), [obstacle], PlannerParams(v_max=0.05, max_widen=2))
    assert not result.ok
    assert "v_max" in result.reason
    assert not result.detours[0].ok
    np.testing.assert_array_equal(result.reference.y, square().y)


def test_huge_obstacle_is_reported_without_exception() -> None:
    result = replan(square(), [rectangle((0.5, 0.5), (3.0, 0.3))], PlannerParams(max_widen=3))
    assert not result.ok and result.reason


def test_segment_speed_check() -> None:
    obstacle = rectangle((1.0, 0.5), (0.2, 0.1))
    params = PlannerParams()
    plain = replan(square(), [obstacle], params)
    strict = replan(square(), [obstacle], dataclasses.replace(params, check_segment_speed=True))
    assert plain.ok and strict.ok
    assert strict.detours[0].max_segment_speed < params.v_max
    assert strict.detours[0].phi >= plain.detours[0].phi


def _straight_window(n: int = 5) -> np.ndarray:
    """(n, 2) samples evenly spaced from (0, 0) to (1, 0)."""
    return np.stack([np.linspace(0.0, 1.0, n), np.zeros(n)], axis=1)


def test_detour_cost_flags_collisions() -> None:
    nets = build_nets([rectangle((0.5, 0.0), (0.2, 0.1))])
    cost, base, normal = detour_cost(_straight_window(), nets)
    np.testing.assert_allclose(normal, [0.0, 1.0])
    np.testing.assert_allclose(base, [[0.25, 0.0], [0.5, 0.0], [0.75, 0.0]])
    values = cost(np.array([[0.0, 0.0, 0.0], [0.3, 0.3, 0.3], [0.1, -0.1, 0.1]]))
    assert values[0] == np.inf
    assert values[1] == pytest.approx(2 * np.hypot(0.25, 0.3) + 0.5)
    assert values[2] == np.inf  # via-points clear, but segments cut the obstacle (eq. 33)


def test_detour_cost_smoothness() -> None:
    """smoothness = 0 is the paper's pure length; otherwise + smoothness × Σ (ψ - ψ°)²."""
    lift = np.array([[0.3, 0.3, 0.3]])
    plain, _, _ = detour_cost(_straight_window(), ())
    smooth, _, _ = detour_cost(_straight_window(), (), smoothness=0.5)
    length = 2 * math.hypot(0.25, 0.3) + 0.5
    assert plain(lift)[0] == pytest.approx(length)
    # Up by atan(0.3 / 0.25), flat, flat, down by as much; the original path is flat.
    turn = math.atan2(0.3, 0.25)
    assert smooth(lift)[0] == pytest.approx(length + 0.5 * 2 * turn**2)
    # Zero offsets give back the original path, curved or not, and turn nowhere.
    angle = np.linspace(0.0, math.pi / 2, 7)
    arc = np.stack([np.cos(angle), np.sin(angle)], axis=1)  # a quarter of the unit circle
    curved, _, _ = detour_cost(arc, (), smoothness=0.5)
    assert curved(np.zeros((1, 5)))[0] == pytest.approx(6 * 2 * math.sin(math.pi / 24))


def test_detour_cost_origin_replaces_the_first_sample() -> None:
    """The detour begins at the robot, 0.1 m below the first sample, heading along theta."""
    window = _straight_window()
    robot = np.array([0.0, -0.1, 0.0])
    cost, base, normal = detour_cost(window, (), smoothness=1.0, origin=robot)
    np.testing.assert_allclose(base, window[1:-1])  # the via samples are still the path's
    np.testing.assert_allclose(normal, np.array([-0.1, 1.0]) / math.hypot(0.1, 1.0))
    rise = math.atan2(0.1, 0.25)  # the first segment, robot -> (0.25, 0)
    zero = np.zeros((1, 3))
    assert cost(zero)[0] == pytest.approx(math.hypot(0.25, 0.1) + 0.75 + rise**2)
    # The turning term compares that first segment with the robot's heading.
    aligned, _, _ = detour_cost(window, (), smoothness=1.0, origin=[0.0, -0.1, rise])
    assert aligned(zero)[0] == pytest.approx(math.hypot(0.25, 0.1) + 0.75)
    # The segment from the robot is checked for collisions: a pin on it, off the path.
    pin = build_nets([rectangle((0.125, -0.05), (0.02, 0.02))])
    assert detour_cost(window, pin)[0](zero)[0] == pytest.approx(1.0)
    assert detour_cost(window, pin, origin=robot)[0](zero)[0] == np.inf
    with pytest.raises(ValueError, match="origin"):
        detour_cost(window, (), origin=[1.0, 0.0, 0.0])


@pytest.mark.parametrize(
    ("ends", "crossings"),
    [
        # Sample k at x = k / 32. Inflated, the boxes span x in [0.31, 0.71] (samples 10..22)
        # and [0.76, 1.06] (samples 25..33); samples 23 and 24 lie between, 9 and 10 mm from
        # them.
        ([[0.0, 0.0, 0.0], [24.0, 1.5, 0.0]], [Crossing(9, 23), Crossing(24, 34)]),
        # The same boxes met the other way, sample k at x = 1.5 - k / 32.
        ([[0.0, 1.5, 0.0], [24.0, 0.0, 0.0]], [Crossing(14, 24), Crossing(25, 39)]),
    ],
)
def test_neighbouring_crossings_are_merged(
    ends: list[list[float]], crossings: list[Crossing]
) -> None:
    """A window that cannot widen without overlapping its neighbour is merged with it.

    The second window cannot widen backwards past the first detour, and from a start sample
    about 1 cm before its inflated box the next via-point, 3.1 cm on and 0.15 m off the path,
    cannot be reached without cutting the box.
    """
    obstacles = [rectangle((0.51, 0.0), (0.2, 0.1)), rectangle((0.91, 0.0), (0.1, 0.1))]
    result = replan(waypoints(ends), obstacles, WIDE, rng=np.random.default_rng(0))
    _assert_clear(result, obstacles)
    assert list(result.crossings) == crossings
    (detour,) = result.detours
    assert detour.crossing == Crossing(crossings[0].start, crossings[1].end)


def test_window_boxed_in_by_the_next_crossing_asks_to_merge() -> None:
    """The paper's square window ends 7.5 mm from the inflated box; it must grow forwards."""
    ref = square()
    xy = np.stack([ref.x, ref.y], axis=1)
    nets = build_nets([PAPER_OBSTACLES["square"]], inflate=0.08)
    params = PlannerParams(pso=PSOParams(n_iterations=30))
    rng = np.random.default_rng(0)
    detour, blocked = _plan_crossing(xy, Crossing(5, 11), 0, 11, nets, ref.dt, params, rng)
    assert not detour.ok and blocked == 1
    detour, blocked = _plan_crossing(xy, Crossing(5, 11), 5, 12, nets, ref.dt, params, rng)
    assert not detour.ok and blocked == -1
    detour, blocked = _plan_crossing(xy, Crossing(5, 11), 0, 64, nets, ref.dt, params, rng)
    assert detour.ok and blocked == 0


# ----------------------------------------------------------------------------- stop_short

LINE = [[0.0, 0.0, 0.0], [10.0, 1.25, 0.0]]  # along +x, sample k at x = 0.0625 k, 21 samples
END_BOX = rectangle((1.25, 0.0), (0.2, 0.2))  # inflated: x > 1.05, samples 17..20 inside
START_BOX = rectangle((0.0, 0.0), (0.2, 0.2))  # inflated: x < 0.2, samples 0..3 inside


def test_stop_short_is_the_plan_when_it_worked() -> None:
    result = replan(square(), [PAPER_OBSTACLES["square"]], rng=np.random.default_rng(0))
    assert result.ok
    reference, sample = stop_short(result, (0.0, -0.1, 0.0))
    assert reference is result.reference and sample == -1


def test_stop_short_before_an_obstacle_on_the_end() -> None:
    path = waypoints(LINE)
    result = replan(path, [END_BOX], WIDE)
    assert not result.ok and result.crossings == (Crossing(16, 21),)
    reference, sample = stop_short(result, (0.0, 0.0, 0.0))
    assert sample == 16  # x = 1.0, 0.05 m short of the inflated box
    assert reference.num_samples == path.num_samples and reference.dt == path.dt
    np.testing.assert_array_equal(reference.x[:17], path.x[:17])
    np.testing.assert_array_equal(reference.x[16:], 1.0)
    np.testing.assert_array_equal(reference.y, 0.0)
    np.testing.assert_array_equal(reference.v[17:], 0.0)  # held: v_r = omega_r = 0
    np.testing.assert_array_equal(reference.omega[17:], 0.0)
    assert not np.any(ObstacleMap([END_BOX]).contains(_dense(reference), margin=WIDE.inflate))


def test_stop_short_keeps_the_detours_that_worked() -> None:
    path = waypoints([[0.0, 0.0, 0.0], [20.0, 2.5, 0.0]])
    boxes = [rectangle((1.0, 0.0), (0.2, 0.1)), rectangle((2.5, 0.0), (0.2, 0.2))]
    result = replan(path, boxes, WIDE, rng=np.random.default_rng(0))
    # Inflated: x in [0.8, 1.2] (samples 13..19 inside) and x > 2.3 (samples 37..40).
    assert result.crossings == (Crossing(12, 20), Crossing(36, 41))
    assert [d.ok for d in result.detours] == [True, False]
    reference, sample = stop_short(result)
    assert sample == 36
    np.testing.assert_array_equal(reference.y[:37], result.reference.y[:37])
    assert np.max(np.abs(reference.y[13:20])) >= 0.05 + WIDE.inflate  # round the first box
    np.testing.assert_array_equal(reference.x[36:], 2.25)
    np.testing.assert_array_equal(reference.v[37:], 0.0)
    assert not np.any(ObstacleMap(boxes).contains(_dense(reference), margin=WIDE.inflate))


def test_stop_short_holds_the_origin_when_the_first_sample_is_blocked() -> None:
    result = replan(waypoints(LINE), [START_BOX], WIDE)
    assert not result.ok and result.crossings == (Crossing(-1, 4),)
    reference, sample = stop_short(result, (0.0, -0.3, 0.0))
    assert sample == 0
    np.testing.assert_array_equal(reference.x, 0.0)
    np.testing.assert_array_equal(reference.y, -0.3)
    np.testing.assert_array_equal(reference.v, 0.0)
    # Without an origin it holds the reference's first sample.
    reference, sample = stop_short(result)
    assert sample == 0
    np.testing.assert_array_equal(reference.x, 0.0)
    np.testing.assert_array_equal(reference.y, 0.0)


def test_stop_short_when_the_spliced_reference_still_crosses() -> None:
    """Every detour ok but the result not (a crossing left): stop before that crossing."""
    path = waypoints(LINE)
    planned = replan(path, [rectangle((0.6, 0.0), (0.2, 0.1))], rng=np.random.default_rng(0))
    assert planned.ok
    # The same plan judged against a second box it never saw, on the path at x = 1.0.
    late = rectangle((1.0, 0.0), (0.1, 0.1))
    nets = (*planned.nets, *replan(path, [late]).nets)
    result = dataclasses.replace(planned, ok=False, reason="still crosses", nets=nets)
    reference, sample = stop_short(result)
    # Inflated by 0.10 m the late box starts at x = 0.85: samples 14.. are inside, crossing 13..
    assert sample == 13
    np.testing.assert_array_equal(reference.x[13:], reference.x[13])
    np.testing.assert_array_equal(reference.v[14:], 0.0)
