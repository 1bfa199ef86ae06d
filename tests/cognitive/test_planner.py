"""PSO (eqs. 30–31), crossing detection and detours (eqs. 32–38) of the cognitive layer."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from baselines.cognitive.obstacle_model import build_nets
from baselines.cognitive.planner import (
    Crossing,
    PlannerParams,
    PSOParams,
    ReplanResult,
    _plan_crossing,
    detour_cost,
    find_crossing,
    init_swarm,
    minimize,
    pso_step,
    replan,
)
from gym_cnc.geometry import rectangle
from gym_cnc.obstacles import ObstacleMap
from gym_cnc.registration import PAPER_OBSTACLES
from gym_cnc.trajectories import Reference, lemniscate, square, waypoints

ROBOT_RADIUS = 0.06  # RobotParams.footprint_radius
SHIFT = np.array([1.0, -2.0, 0.5, 3.0, -1.0])


def _sphere(x: np.ndarray) -> np.ndarray:
    return np.sum((x - SHIFT) ** 2, axis=1)


def _dense(ref: Reference, per_segment: int = 40) -> np.ndarray:
    """Points along the straight segments between consecutive samples."""
    xy = np.stack([ref.x, ref.y], axis=1)
    s = np.linspace(0.0, 1.0, per_segment, endpoint=False)[None, :, None]
    pts = xy[:-1, None, :] + s * (xy[1:, None, :] - xy[:-1, None, :])
    return np.concatenate([pts.reshape(-1, 2), xy[-1:]])


def _assert_clear(result: ReplanResult, obstacles: list[np.ndarray]) -> None:
    assert result.ok, result.reason
    new, old = result.reference, result.original
    assert new.num_samples == old.num_samples
    assert new.dt == old.dt
    assert not np.any(ObstacleMap(obstacles).contains(_dense(new), margin=ROBOT_RADIUS))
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


# ------------------------------------------------------------------------------------ PSO


def test_pso_finds_shifted_sphere_optimum() -> None:
    params = PSOParams(n_particles=30, n_iterations=150)
    best, value, history = minimize(
        _sphere, -5 * np.ones(5), 5 * np.ones(5), params, np.random.default_rng(0)
    )
    np.testing.assert_allclose(best, SHIFT, atol=1e-3)
    assert value < 1e-6
    assert history.shape == (151,)
    assert np.all(np.diff(history) <= 0.0)  # gbest never gets worse


def test_pso_is_deterministic_per_seed() -> None:
    params = PSOParams(n_iterations=40)
    args = (_sphere, -5 * np.ones(5), 5 * np.ones(5), params)
    a = minimize(*args, np.random.default_rng(7))
    b = minimize(*args, np.random.default_rng(7))
    c = minimize(*args, np.random.default_rng(8))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[2], b[2])
    assert not np.array_equal(a[2], c[2])


def test_paper_update_stays_in_bounds() -> None:
    """Eq. 30 with no inertia weight wanders, but the clamp and the walls keep it finite."""
    rng = np.random.default_rng(1)
    params = PSOParams.paper()
    assert params.inertia == 1.0 and params.c1 == params.c2 == 2.0
    swarm = init_swarm(_sphere, -np.ones(5), np.ones(5), 20, rng)
    for _ in range(50):
        swarm = pso_step(swarm, _sphere, params, rng)
        assert np.all(np.abs(swarm.positions) <= 1.0)
        assert np.all(np.abs(swarm.velocities) <= params.velocity_clamp * 2.0 + 1e-12)
    assert swarm.iteration == 50
    assert swarm.global_best_cost == pytest.approx(float(_sphere(swarm.global_best[None])[0]))


def test_infinite_costs_and_seeds() -> None:
    """Feasible only in a corner: a seeded particle gives the swarm something to follow."""

    def cost(x: np.ndarray) -> np.ndarray:
        return np.where(np.all(x > 0.9, axis=1), np.sum(x, axis=1), np.inf)

    best, value, _ = minimize(
        cost, np.zeros(3), np.ones(3), PSOParams(), np.random.default_rng(2), seeds=np.ones((1, 3))
    )
    assert 2.7 < value < 2.75  # from 3.0 at the seed; the infinite wall slows the last approach
    assert np.all(best > 0.9)


def test_bad_cost_shape_and_params() -> None:
    with pytest.raises(ValueError, match="n_particles"):
        init_swarm(lambda x: np.zeros(3), np.zeros(2), np.ones(2), 5, np.random.default_rng(0))
    with pytest.raises(ValueError):
        PSOParams(n_particles=0)
    with pytest.raises(ValueError):
        PSOParams(velocity_clamp=0.0)
    with pytest.raises(ValueError):
        init_swarm(_sphere, np.ones(5), np.zeros(5), 5, np.random.default_rng(0))


# ------------------------------------------------------------------------------ crossings


def test_find_crossing_on_the_square() -> None:
    ref = square()
    nets = build_nets([PAPER_OBSTACLES["square"]], inflate=0.08)  # x in [0.32, 0.68]
    crossings = find_crossing(np.stack([ref.x, ref.y], axis=1), nets)
    assert crossings == [Crossing(5, 11)]  # samples 6..10 (x = 0.375..0.625) are inside
    assert crossings[0].phi == 5


def test_find_crossing_between_samples() -> None:
    """An obstacle thinner than the sample spacing is still found (NOTES.md §6)."""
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


def test_square_paper_obstacle() -> None:
    obstacle = PAPER_OBSTACLES["square"]
    result = replan(square(), [obstacle], rng=np.random.default_rng(0))
    _assert_clear(result, [obstacle])
    (detour,) = result.detours
    assert detour.crossing == Crossing(5, 11)
    assert detour.start <= 5 and detour.end >= 11
    # A chord along +x: the normal search is the paper's y-search, x evenly spaced.
    x = result.reference.x[detour.start : detour.end + 1]
    np.testing.assert_allclose(np.diff(x), np.diff(x)[0])
    over = np.abs(detour.via_points[:, 0] - 0.5) < 0.18  # within the inflated box's x range
    assert np.all(np.abs(detour.via_points[over, 1]) > 0.13)
    assert np.all(np.sign(detour.via_points[:, 1]) == detour.side)


@pytest.mark.parametrize("size", [(0.2, 0.1), (0.1, 0.2)])
def test_square_vertical_side(size: tuple[float, float]) -> None:
    """On the side x = 1 the paper's even-x spacing is impossible; the normal search works."""
    obstacle = rectangle((1.0, 0.5), size)
    result = replan(square(), [obstacle], rng=np.random.default_rng(0))
    _assert_clear(result, [obstacle])
    (detour,) = result.detours
    assert np.all(np.abs(detour.via_points[:, 0] - 1.0) > 0.05)
    y = result.reference.y[detour.start : detour.end + 1]
    np.testing.assert_allclose(np.diff(y), np.diff(y)[0])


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


def test_detour_cost_flags_collisions() -> None:
    nets = build_nets([rectangle((0.5, 0.0), (0.2, 0.1))])
    cost, base, normal = detour_cost(np.array([0.0, 0.0]), np.array([1.0, 0.0]), 3, nets)
    np.testing.assert_allclose(normal, [0.0, 1.0])
    np.testing.assert_allclose(base[:, 0], [0.25, 0.5, 0.75])
    values = cost(np.array([[0.0, 0.0, 0.0], [0.3, 0.3, 0.3], [0.1, -0.1, 0.1]]))
    assert values[0] == np.inf
    assert values[1] == pytest.approx(2 * np.hypot(0.25, 0.3) + 0.5)
    assert values[2] == np.inf  # via-points clear, but segments cut the obstacle (eq. 33)


@pytest.mark.parametrize(
    "ends",
    [
        [[0.0, 0.0, 0.0], [24.0, 1.5, 0.0]],  # the second window cannot widen backwards
        [[0.0, 1.5, 0.0], [24.0, 0.0, 0.0]],
    ],
)
def test_neighbouring_crossings_are_merged(ends: list[list[float]]) -> None:
    """A window that cannot widen without overlapping its neighbour is merged with it."""
    obstacles = [rectangle((0.5, 0.0), (0.2, 0.1)), rectangle((0.85, 0.0), (0.1, 0.1))]
    result = replan(waypoints(ends), obstacles, rng=np.random.default_rng(0))
    _assert_clear(result, obstacles)
    assert len(result.crossings) == 2
    (detour,) = result.detours
    assert detour.crossing == Crossing(result.crossings[0].start, result.crossings[1].end)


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
