"""The scenarios of the comparison: the paper's four and a generalisation set.

Paper scenarios are the registered ids themselves (``gym_cnc.registration``). Every
generalisation scenario is ``gym_cnc/Tracking-v0`` with the keywords below, and *derives from*
one paper scenario (its "base", ``gym_cnc/<base>-v0``), which decides the RL model it is run
with (see below).

| name                                 | base (gym_cnc/*-v0)| what differs from the base           |
|--------------------------------------|--------------------|--------------------------------------|
| lemniscate                           | Lemniscate         | — (paper)                            |
| lemniscate-obstacle                  | LemniscateObstacle | — (paper)                            |
| square                               | Square             | — (paper)                            |
| square-obstacle                      | SquareObstacle     | — (paper)                            |
| circle                               | Lemniscate         | circle r = 0.5 m, 25 s a lap         |
| figure-eight                         | Lemniscate         | Bernoulli's lemniscate a = 1 m, 60 s |
| waypoints                            | Square             | triangle, 8 s a leg, sharper corners |
| lemniscate-two-obstacles             | LemniscateObstacle | obstacles (1.28, -1.0), (0.22, 1.0)  |
| square-obstacle-top                  | SquareObstacle     | obstacle (0.5, 1.0), path heading -x |
| lemniscate-obstacle-heavy            | LemniscateObstacle | true M and I +20 %                   |
| lemniscate-obstacle-light            | LemniscateObstacle | true M and I -20 %                   |
| square-obstacle-heavy                | SquareObstacle     | true M and I +20 %                   |
| square-obstacle-light                | SquareObstacle     | true M and I -20 %                   |
| lemniscate-obstacle-disturbed        | LemniscateObstacle | velocity disturbance 0.05 sin 2t     |
| square-obstacle-disturbed            | SquareObstacle     | velocity disturbance 0.05 sin 2t     |
| lemniscate-obstacle-torque-disturbed | LemniscateObstacle | torque disturbance 0.01 sin 2t       |
| lemniscate-obstacle-start-offset     | LemniscateObstacle | start + U(±0.1 m, ±0.1 m, ±0.3 rad)  |
| square-obstacle-start-offset         | SquareObstacle     | start + U(±0.1 m, ±0.1 m, ±0.3 rad)  |

The circle starts 0.1 m outside its lowest point, the figure-eight 0.1 m behind its right tip
heading +y, the triangle (0,0)→(1,0)→(0.5,0.8)→(0,0) at (0, -0.1, 0) like the square; the
start-offset draws come from ``numpy.random.default_rng(seed)``.

The new obstacles are 0.2 m × 0.1 m rectangles like the paper's, each across a stretch where
the path runs along x (where the paper's planner can work, see ``gym_cnc.registration``).
"±20 %" scales mass and inertia together (``RobotParams.scaled``): the torque needed for a given
acceleration changes by 20 % on both axes, and the nominal model the controllers invert is wrong
by that much.

**Seeds.** A job's seed is the reset seed and, for the cognitive policies, the seed of the PSO
re-planner. The paper scenarios are deterministic otherwise, so their spread over seeds comes
from the re-planner alone; the two ``start-offset`` scenarios draw their start from the seed,
so every controller's spread shows there.

**RL models.** ``ppo``, ``sac`` and ``td3`` run on a paper scenario with the model trained on
that scenario's id, and on a generalisation scenario with the model of the paper scenario it
derives from (``trained_on=base``); ``ppo-random``, ``sac-random`` and ``td3-random`` run
everywhere with the model trained on ``gym_cnc/RandomTracking-v0``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

import gym_cnc  # noqa: F401  (registers the ids)
from gym_cnc.dynamics import RobotParams
from gym_cnc.geometry import rectangle
from gym_cnc.registration import PAPER_OBSTACLES

TRACKING_ID = "gym_cnc/Tracking-v0"
LEMNISCATE_START = (0.75, -0.25, math.pi / 2)
SQUARE_START = (0.0, -0.1, 0.0)
START_OFFSET = (0.1, 0.1, 0.3)  # the start-offset scenarios' half-ranges [m, m, rad]


@dataclasses.dataclass(frozen=True)
class ComparisonScenario:
    """One row group of the comparison.

    Attributes:
        name: short name used on the command line and in the tables.
        base: the paper scenario's registered id it is (or derives from).
        description: one line for the tables.
        kwargs: ``gym_cnc/Tracking-v0`` keywords; empty for a paper scenario (its own id).
        start_offset: (dx, dy, dtheta) half-ranges of a start offset drawn from the seed, or None.
    """

    name: str
    base: str
    description: str
    kwargs: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    start_offset: tuple[float, float, float] | None = None

    @property
    def paper(self) -> bool:
        """Whether this is one of the paper's registered scenarios."""
        return not self.kwargs

    @property
    def env_id(self) -> str:
        """The id the environment is made from."""
        return self.base if self.paper else TRACKING_ID

    def env_kwargs(self, seed: int) -> dict[str, Any]:
        """The keywords of ``gym.make(self.env_id, ...)`` for ``seed``."""
        kwargs = dict(self.kwargs)
        if self.start_offset is not None:
            x, y, theta = kwargs["initial_pose"]
            dx, dy, dth = np.random.default_rng(seed).uniform(-1.0, 1.0, 3) * self.start_offset
            kwargs["initial_pose"] = (x + float(dx), y + float(dy), theta + float(dth))
        return kwargs

    def make_env(self, seed: int) -> gym.Env[Any, Any]:
        """The environment of this scenario for ``seed`` (reset it with the same seed)."""
        return gym.make(self.env_id, **self.env_kwargs(seed))


def _obstacle(center: tuple[float, float]) -> Any:
    return rectangle(center, (0.2, 0.1))


_ROBOT = RobotParams()
_LEMNISCATE = {
    "trajectory": "lemniscate",
    "initial_pose": LEMNISCATE_START,
    "obstacles": [PAPER_OBSTACLES["lemniscate"]],
}
_SQUARE = {
    "trajectory": "square",
    "initial_pose": SQUARE_START,
    "obstacles": [PAPER_OBSTACLES["square"]],
}
_LO = "gym_cnc/LemniscateObstacle-v0"
_SO = "gym_cnc/SquareObstacle-v0"


def _mismatch(factor: float) -> dict[str, Any]:
    return {"robot": _ROBOT.scaled(factor), "nominal_robot": _ROBOT}


_STRONG = {"disturbance": {"mode": "velocity", "amplitude": (0.05, 0.05), "frequency": 2.0}}
_TORQUE = {"disturbance": {"mode": "torque", "amplitude": (0.01, 0.01), "frequency": 2.0}}

_ALL: tuple[ComparisonScenario, ...] = (
    ComparisonScenario("lemniscate", "gym_cnc/Lemniscate-v0", "The paper's lemniscate (eq. 39)"),
    ComparisonScenario("lemniscate-obstacle", _LO, "The paper's lemniscate with its obstacle"),
    ComparisonScenario("square", "gym_cnc/Square-v0", "The paper's square"),
    ComparisonScenario("square-obstacle", _SO, "The paper's square with its obstacle"),
    ComparisonScenario(
        "circle",
        "gym_cnc/Lemniscate-v0",
        "Circle r = 0.5 m in 25 s, start 0.1 m outside",
        {
            "trajectory": {"type": "circle", "radius": 0.5, "period": 25.0, "center": (0.0, 0.5)},
            "initial_pose": SQUARE_START,
        },
    ),
    ComparisonScenario(
        "figure-eight",
        "gym_cnc/Lemniscate-v0",
        "Bernoulli figure-eight a = 1 m in 60 s",
        {
            "trajectory": {"type": "figure_eight", "size": 1.0, "period": 60.0},
            "initial_pose": (1.0, -0.1, math.pi / 2),
        },
    ),
    ComparisonScenario(
        "waypoints",
        "gym_cnc/Square-v0",
        "Triangle through waypoints, 8 s a leg",
        {
            "trajectory": {
                "type": "waypoints",
                "points": [[0.0, 0.0, 0.0], [8.0, 1.0, 0.0], [16.0, 0.5, 0.8], [24.0, 0.0, 0.0]],
            },
            "initial_pose": SQUARE_START,
        },
    ),
    ComparisonScenario(
        "lemniscate-two-obstacles",
        _LO,
        "Lemniscate, obstacles at (1.28, -1.0) and (0.22, 1.0)",
        {**_LEMNISCATE, "obstacles": [_obstacle((1.28, -1.0)), _obstacle((0.22, 1.0))]},
    ),
    ComparisonScenario(
        "square-obstacle-top",
        _SO,
        "Square, obstacle at (0.5, 1.0) on the third side",
        {**_SQUARE, "obstacles": [_obstacle((0.5, 1.0))]},
    ),
    ComparisonScenario(
        "lemniscate-obstacle-heavy",
        _LO,
        "True M and I +20 %, the controllers told the paper's",
        {**_LEMNISCATE, **_mismatch(1.2)},
    ),
    ComparisonScenario(
        "lemniscate-obstacle-light",
        _LO,
        "True M and I -20 %, the controllers told the paper's",
        {**_LEMNISCATE, **_mismatch(0.8)},
    ),
    ComparisonScenario(
        "square-obstacle-heavy",
        _SO,
        "True M and I +20 %, the controllers told the paper's",
        {**_SQUARE, **_mismatch(1.2)},
    ),
    ComparisonScenario(
        "square-obstacle-light",
        _SO,
        "True M and I -20 %, the controllers told the paper's",
        {**_SQUARE, **_mismatch(0.8)},
    ),
    ComparisonScenario(
        "lemniscate-obstacle-disturbed",
        _LO,
        "Velocity disturbance 0.05 sin 2t",
        {**_LEMNISCATE, **_STRONG},
    ),
    ComparisonScenario(
        "square-obstacle-disturbed",
        _SO,
        "Velocity disturbance 0.05 sin 2t",
        {**_SQUARE, **_STRONG},
    ),
    ComparisonScenario(
        "lemniscate-obstacle-torque-disturbed",
        _LO,
        "Torque disturbance 0.01 sin 2t",
        {**_LEMNISCATE, **_TORQUE},
    ),
    ComparisonScenario(
        "lemniscate-obstacle-start-offset",
        _LO,
        "Start pose offset by U(±0.1 m, ±0.1 m, ±0.3 rad) drawn from the seed",
        dict(_LEMNISCATE),
        START_OFFSET,
    ),
    ComparisonScenario(
        "square-obstacle-start-offset",
        _SO,
        "Start pose offset by U(±0.1 m, ±0.1 m, ±0.3 rad) drawn from the seed",
        dict(_SQUARE),
        START_OFFSET,
    ),
)

SCENARIOS: dict[str, ComparisonScenario] = {s.name: s for s in _ALL}
PAPER_SCENARIOS: tuple[str, ...] = tuple(s.name for s in _ALL if s.paper)
GENERALISATION_SCENARIOS: tuple[str, ...] = tuple(s.name for s in _ALL if not s.paper)
QUICK_SCENARIOS: tuple[str, ...] = (
    *PAPER_SCENARIOS,
    "circle",
    "lemniscate-obstacle-heavy",
    "lemniscate-obstacle-disturbed",
    "square-obstacle-start-offset",
)
SCENARIO_GROUPS: dict[str, tuple[str, ...]] = {
    "all": tuple(SCENARIOS),
    "paper": PAPER_SCENARIOS,
    "generalisation": GENERALISATION_SCENARIOS,
    "quick": QUICK_SCENARIOS,
}


def select_scenarios(names: list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """Expand group names (``all``, ``paper``, ``generalisation``, ``quick``) and check the rest.

    Returns:
        The scenario names, in the order of :data:`SCENARIOS`, each once.

    Raises:
        ValueError: an unknown name (the message lists the valid ones).
    """
    chosen: set[str] = set()
    for name in names:
        if name in SCENARIO_GROUPS:
            chosen.update(SCENARIO_GROUPS[name])
        elif name in SCENARIOS:
            chosen.add(name)
        else:
            raise ValueError(
                f"unknown scenario {name!r}; valid names: {', '.join(SCENARIOS)}; "
                f"groups: {', '.join(SCENARIO_GROUPS)}"
            )
    return tuple(s for s in SCENARIOS if s in chosen)
