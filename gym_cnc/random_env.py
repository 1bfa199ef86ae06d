"""``gym_cnc/RandomTracking-v0``: a new reference, start offset and obstacles every episode.

At each reset the scenario is drawn from the environment's seeded ``np_random``:

* the shape, uniformly from lemniscate, square, circle and figure-eight, with its size and
  period drawn so that the reference speed stays in the paper's range (about 0.05–0.3 m/s);
* the initial pose: the reference's first pose plus a uniform offset of up to ``pose_offset``
  = (0.15 m, 0.15 m, 0.5 rad);
* 0 to ``max_obstacles`` (2) rectangles of 0.08–0.22 m × 0.06–0.16 m, each centred within
  0.05 m of a reference sample drawn from the middle 80 % of the episode, rotated to the
  path's local heading, and redrawn (up to 20 times, then dropped) if it would touch the
  start footprint with a 0.1 m margin.

The robot, disturbance and control period stay those given at construction. With
``randomize`` (see :class:`gym_cnc.env.TrackingEnv`), its draws follow these, from the same
generator, and the obstacles keep clear of every start within its offset's reach.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from gym_cnc import trajectories
from gym_cnc.env import TrackingEnv
from gym_cnc.geometry import rectangle
from gym_cnc.obstacles import MAX_OBSTACLES, ObstacleMap
from gym_cnc.scenario import Scenario, build_scenario
from gym_cnc.trajectories import Reference
from gym_cnc.validation import integer, real_numbers


def random_reference(rng: np.random.Generator, dt: float) -> Reference:
    """A reference of a random shape and size (see the module docstring)."""
    kind = ("lemniscate", "square", "circle", "figure_eight")[int(rng.integers(4))]

    def periods(low: float, high: float) -> float:  # a whole number of control periods
        return round(float(rng.uniform(low, high)) / dt) * dt

    if kind == "lemniscate":
        scale = float(rng.uniform(0.6, 1.2))
        return trajectories.lemniscate(
            dt=dt,
            duration=periods(40.0, 60.0),
            center=(0.75 * scale, 0.0),
            amplitude=(0.75 * scale, scale),
        )
    if kind == "square":
        side = float(rng.uniform(0.6, 1.4))
        speed = side / periods(6.0, 10.0)
        return trajectories.square(dt=dt, side=side, speed=speed)
    if kind == "circle":
        radius = float(rng.uniform(0.3, 0.8))
        return trajectories.circle(
            dt=dt,
            radius=radius,
            period=periods(2 * math.pi * radius / 0.2, 2 * math.pi * radius / 0.08),
            center=(0.0, radius),
        )
    size = float(rng.uniform(0.6, 1.2))
    return trajectories.figure_eight(dt=dt, size=size, period=periods(30.0 * size, 50.0 * size))


def random_obstacles(
    rng: np.random.Generator,
    reference: Reference,
    start: Sequence[float],
    keep_out: float,
    max_obstacles: int,
) -> ObstacleMap:
    """0..max_obstacles rectangles on the path, none within ``keep_out`` of ``start``."""
    polygons = []
    count = int(rng.integers(max_obstacles + 1))
    n = reference.num_samples
    for _ in range(count):
        for _attempt in range(20):
            k = int(rng.integers(int(0.1 * n), max(int(0.9 * n), int(0.1 * n) + 1)))
            offset = rng.uniform(-0.05, 0.05, size=2)
            center = (reference.x[k] + offset[0], reference.y[k] + offset[1])
            size = (float(rng.uniform(0.08, 0.22)), float(rng.uniform(0.06, 0.16)))
            poly = rectangle(center, size, float(reference.theta[k]))
            if ObstacleMap([poly]).signed_distance(start[0], start[1]) > keep_out:
                polygons.append(poly)
                break
    return ObstacleMap(polygons)


class RandomTrackingEnv(TrackingEnv):
    """:class:`TrackingEnv` whose scenario is drawn from the seed at every reset.

    Extra arguments: ``max_obstacles`` (2) and ``pose_offset`` ((0.15, 0.15, 0.5): the largest
    initial-pose offset in x [m], y [m], theta [rad]). The other arguments are
    :class:`TrackingEnv`'s; ``trajectory``, ``obstacles`` and ``initial_pose`` are drawn.
    """

    def __init__(
        self,
        max_obstacles: int = 2,
        pose_offset: Sequence[float] = (0.15, 0.15, 0.5),
        **kwargs: Any,
    ) -> None:
        for key in ("trajectory", "obstacles", "initial_pose", "scenario"):
            if kwargs.get(key) is not None:
                raise ValueError(f"RandomTracking draws {key!r} itself; do not pass it")
        max_obstacles = integer("max_obstacles", max_obstacles, 0, MAX_OBSTACLES)
        offset = real_numbers("pose_offset", pose_offset, 3, "x [m], y [m], theta [rad]")
        if any(not (p >= 0) for p in offset):
            raise ValueError(f"pose_offset must be three numbers >= 0, got {pose_offset!r}")
        self.max_obstacles = max_obstacles
        self.pose_offset = offset
        super().__init__(**kwargs)

    def observation_bound(
        self, duration: float | None = None, extent: float | None = None
    ) -> float:
        # Every drawn reference lasts at most 60 s and fits in a 3 m square; a drawn start (held
        # by the arena) lies within pose_offset of it, and within randomize's reach of that.
        reach = (
            math.hypot(self.pose_offset[0], self.pose_offset[1]) + self.randomization.start_reach
        )
        return super().observation_bound(
            duration=60.0 if duration is None else duration,
            extent=(
                (3.0 + 2 * self.arena_margin) * math.sqrt(2) + 2.0 * reach
                if extent is None
                else extent
            ),
        )

    def sample_scenario(self, rng: np.random.Generator) -> Scenario:
        base = self.base_scenario
        reference = random_reference(rng, base.control_dt)
        x0, y0, th0 = reference.pose(0)
        dx, dy, dth = (rng.uniform(-p, p) if p > 0 else 0.0 for p in self.pose_offset)
        start = (x0 + float(dx), y0 + float(dy), th0 + float(dth))
        # Clear of the start footprint by 0.1 m, wherever randomize moves the start.
        keep_out = base.robot.footprint_radius + 0.1 + self.randomization.start_reach
        obstacles = random_obstacles(rng, reference, start, keep_out, self.max_obstacles)
        return build_scenario(
            trajectory=reference,
            obstacles=obstacles,
            initial_pose=start,
            disturbance=base.disturbance,
            robot=base.robot,
            nominal_robot=base.nominal_robot,
            control_dt=base.control_dt,
        )
