"""The generic particle swarm optimiser (eqs. 30–31) of the cognitive layer."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.cognitive.pso import PSOParams, init_swarm, minimize, pso_step

SHIFT = np.array([1.0, -2.0, 0.5, 3.0, -1.0])


def _sphere(x: np.ndarray) -> np.ndarray:
    return np.sum((x - SHIFT) ** 2, axis=1)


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
