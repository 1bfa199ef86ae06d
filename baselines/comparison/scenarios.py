"""The scenarios of the comparison, each in exactly one split: ``dev`` or ``test``.

The benchmark protocol (README, "Results"):

* ``train``: what the RL baselines train on, the registered ids (``gym_cnc/Lemniscate-v0``,
  ...) and ``gym_cnc/RandomTracking-v0``'s distribution. No comparison scenario is in it
  (:data:`TRAIN_SPLIT` names them for the tables).
* ``dev``: the only scenarios on which anything is tuned or selected: the cognitive
  controller's defaults (``python -m baselines.cognitive.tune``), the RL runs' ``keep: best``
  evaluations, hyperparameters, and which training seed ``make_policy`` loads. The paper's two
  shapes at other sizes, one obstacle each where the path runs along x, ±10 % model error and
  a mild disturbance.
* ``test``: scored, never looked at while tuning. The paper's four scenarios and a
  generalisation set that differs from dev in kind: other shapes (circle, figure-eight,
  spiral, a zig-zag polyline with sharp turns), obstacles where the path turns or runs along y,
  two and three obstacles, ±20 % mass and inertia, a 5× velocity disturbance and a
  torque-level one, start offsets of up to 0.1 m and 0.3 rad.

**Episodes.** Every scenario but the exact paper episodes is scored over :data:`EPISODES`
episodes, and episode seed E is what ``env.reset(seed=E)`` is given (and the cognitive
policies' PSO seed). Each reset draws from E what a real run varies
(:data:`EPISODE_RANDOMIZATION`, ``gym_cnc.randomization``): the disturbance's phase, uniform
in [0, 2π), its amplitude scaled by U[0.5, 1.5], and the start pose offset by U(±0.03 m,
±0.03 m, ±0.05 rad) (the start-offset scenarios: U(±0.1 m, ±0.1 m, ±0.3 rad)). Dev episodes
use seeds 100, 101, ...; test episodes 1000, 1001, ... . The ``*-paper`` scenarios are the
registered ids exactly as the paper describes them, no randomisation, one episode (seed 0):
their rows have n = 1 and no interval.

**RL models.** ``ppo``, ``sac`` and ``td3`` run with the model trained on the registered id a
scenario derives from (its ``base``: the same path with or without obstacles; the smooth new
shapes derive from the lemniscate, the polyline from the square); ``ppo-random``,
``sac-random`` and ``td3-random`` everywhere with the model trained on
``gym_cnc/RandomTracking-v0``.

Every obstacle is a 0.2 m × 0.1 m rectangle like the paper's (turned across the path where it
runs along y). "±20 %" scales mass and inertia together (``RobotParams.scaled``); the nominal
robot the controllers are told stays the paper's. ``python -m baselines.compare
--list-scenarios`` prints the table.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, Literal

import gymnasium as gym

import gym_cnc  # noqa: F401  (registers the ids)
from gym_cnc.dynamics import RobotParams
from gym_cnc.geometry import rectangle
from gym_cnc.registration import PAPER_OBSTACLES

Split = Literal["dev", "test"]
SPLITS: tuple[str, ...] = ("dev", "test")
TRAIN_SPLIT: tuple[str, ...] = (
    "gym_cnc/Lemniscate-v0",
    "gym_cnc/LemniscateObstacle-v0",
    "gym_cnc/Square-v0",
    "gym_cnc/SquareObstacle-v0",
    "gym_cnc/RandomTracking-v0",
)
EPISODES = 10
FIRST_SEED: dict[str, int] = {"dev": 100, "test": 1000}
PAPER_EPISODE_SEED = 0

TRACKING_ID = "gym_cnc/Tracking-v0"
LEMNISCATE = "gym_cnc/Lemniscate-v0"
LEMNISCATE_OBSTACLE = "gym_cnc/LemniscateObstacle-v0"
SQUARE = "gym_cnc/Square-v0"
SQUARE_OBSTACLE = "gym_cnc/SquareObstacle-v0"
LEMNISCATE_START = (0.75, -0.25, math.pi / 2)
SQUARE_START = (0.0, -0.1, 0.0)

EPISODE_RANDOMIZATION: Mapping[str, Any] = {
    "disturbance_phase": True,
    "disturbance_scale": (0.5, 1.5),
    "start_offset": (0.03, 0.03, 0.05),
}
LARGE_START_OFFSET = (0.1, 0.1, 0.3)  # the start-offset scenarios' half-ranges [m, m, rad]


@dataclasses.dataclass(frozen=True)
class ComparisonScenario:
    """One scenario of the comparison.

    Attributes:
        name: short name used on the command line, in the tables and in ``episodes.csv``.
        split: ``"dev"`` or ``"test"``.
        base: the registered id it derives from; it picks the RL model (module docstring).
        description: what differs from ``base``, one line.
        kwargs: ``gym.make(env_id, ...)`` keywords besides the randomisation; empty for a
            registered id itself.
        randomize: the per-episode randomisation (``gym_cnc.randomization``), None for the
            exact paper episode.
        episodes: how many episodes score it.
    """

    name: str
    split: Split
    base: str
    description: str
    kwargs: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    randomize: Mapping[str, Any] | None = dataclasses.field(
        default_factory=lambda: dict(EPISODE_RANDOMIZATION)
    )
    episodes: int = EPISODES

    @property
    def paper(self) -> bool:
        """Whether this is one of the paper's four scenarios (randomised or exact)."""
        return not self.kwargs

    @property
    def exact(self) -> bool:
        """Whether this is the paper's deterministic episode (n = 1)."""
        return self.randomize is None

    @property
    def kind(self) -> str:
        """``paper``, ``paper (exact)`` or ``generalisation`` (dev's are ``dev``)."""
        if self.split == "dev":
            return "dev"
        if self.paper:
            return "paper (exact)" if self.exact else "paper"
        return "generalisation"

    @property
    def env_id(self) -> str:
        """The id the environment is made from."""
        return self.base if self.paper else TRACKING_ID

    @property
    def seeds(self) -> tuple[int, ...]:
        """The episode seeds, each the ``env.reset`` seed of one episode."""
        if self.exact:
            return (PAPER_EPISODE_SEED,)
        first = FIRST_SEED[self.split]
        return tuple(range(first, first + self.episodes))

    def env_kwargs(self) -> dict[str, Any]:
        """The keywords of ``gym.make(self.env_id, ...)``."""
        kwargs = dict(self.kwargs)
        if self.randomize is not None:
            kwargs["randomize"] = dict(self.randomize)
        return kwargs

    def make_env(self, action_mode: Any = None) -> gym.Env[Any, Any]:
        """The environment of this scenario; reset it with an episode seed.

        Args:
            action_mode: what the controller's actions mean (``gym_cnc.actions``); None for
                the env's default, wheel torques. The scenario is the same in every mode.
        """
        extra = {} if action_mode is None else {"action_mode": action_mode}
        return gym.make(self.env_id, **self.env_kwargs(), **extra)


def _obstacle(center: tuple[float, float], along_y: bool = False) -> Any:
    return rectangle(center, (0.1, 0.2) if along_y else (0.2, 0.1))


_ROBOT = RobotParams()
_LEMNISCATE: dict[str, Any] = {"trajectory": "lemniscate", "initial_pose": LEMNISCATE_START}
_SQUARE: dict[str, Any] = {"trajectory": "square", "initial_pose": SQUARE_START}
_LEMNISCATE_OBSTACLE = {**_LEMNISCATE, "obstacles": [PAPER_OBSTACLES["lemniscate"]]}
_SQUARE_OBSTACLE = {**_SQUARE, "obstacles": [PAPER_OBSTACLES["square"]]}


def _mismatch(factor: float) -> dict[str, Any]:
    return {"robot": _ROBOT.scaled(factor), "nominal_robot": _ROBOT}


def _disturbance(mode: str, amplitude: float) -> dict[str, Any]:
    return {"disturbance": {"mode": mode, "amplitude": (amplitude, amplitude), "frequency": 2.0}}


def _large_offset() -> dict[str, Any]:
    return {**EPISODE_RANDOMIZATION, "start_offset": LARGE_START_OFFSET}


def _paper(name: str, base: str, description: str) -> tuple[ComparisonScenario, ...]:
    """The paper scenario ``name``: randomised episodes, and the exact episode ``<name>-paper``."""
    return (
        ComparisonScenario(name, "test", base, f"{description}, randomised episodes"),
        ComparisonScenario(
            f"{name}-paper", "test", base, f"{description}, exactly as printed", randomize=None
        ),
    )


_DEV: tuple[ComparisonScenario, ...] = (
    ComparisonScenario(
        "dev-lemniscate-small",
        "dev",
        LEMNISCATE,
        "Lemniscate 0.8× in size, the same 50 s",
        {
            "trajectory": {"type": "lemniscate", "center": (0.6, 0.0), "amplitude": (0.6, 0.8)},
            "initial_pose": (0.6, -0.2, math.pi / 2),
        },
    ),
    ComparisonScenario(
        "dev-square-large",
        "dev",
        SQUARE,
        "Square of 1.2 m sides at 0.15 m/s",
        {
            "trajectory": {"type": "square", "side": 1.2, "speed": 0.15},
            "initial_pose": SQUARE_START,
        },
    ),
    ComparisonScenario(
        "dev-lemniscate-obstacle-bottom",
        "dev",
        LEMNISCATE_OBSTACLE,
        "Lemniscate, obstacle at (0.22, -1.0), the bottom of the left lobe",
        {**_LEMNISCATE, "obstacles": [_obstacle((0.22, -1.0))]},
    ),
    ComparisonScenario(
        "dev-square-obstacle-top",
        "dev",
        SQUARE_OBSTACLE,
        "Square, obstacle at (0.5, 1.0) on the third side (heading -x)",
        {**_SQUARE, "obstacles": [_obstacle((0.5, 1.0))]},
    ),
    ComparisonScenario(
        "dev-square-obstacle-early",
        "dev",
        SQUARE_OBSTACLE,
        "Square, obstacle at (0.35, 0.0), earlier on the first side",
        {**_SQUARE, "obstacles": [_obstacle((0.35, 0.0))]},
    ),
    ComparisonScenario(
        "dev-lemniscate-obstacle-heavier",
        "dev",
        LEMNISCATE_OBSTACLE,
        "True M and I +10 %, the controllers told the paper's",
        {**_LEMNISCATE_OBSTACLE, **_mismatch(1.1)},
    ),
    ComparisonScenario(
        "dev-square-obstacle-lighter",
        "dev",
        SQUARE_OBSTACLE,
        "True M and I -10 %, the controllers told the paper's",
        {**_SQUARE_OBSTACLE, **_mismatch(0.9)},
    ),
    ComparisonScenario(
        "dev-lemniscate-obstacle-disturbed",
        "dev",
        LEMNISCATE_OBSTACLE,
        "Velocity disturbance 0.02 sin 2t (2× the paper's)",
        {**_LEMNISCATE_OBSTACLE, **_disturbance("velocity", 0.02)},
    ),
    # Added after the others (LATER_DEV_SCENARIOS): the only dev scenario with a
    # disturbance that changes v, on which an estimate of it can be chosen.
    ComparisonScenario(
        "dev-square-obstacle-torque-disturbed",
        "dev",
        SQUARE_OBSTACLE,
        "Torque disturbance 0.005 sin 2t N·m on each wheel (half the test's)",
        {**_SQUARE_OBSTACLE, **_disturbance("torque", 0.005)},
    ),
)

_ZIGZAG = [[0.0, 0.0, 0.0], [8.0, 0.8, 0.6], [16.0, 1.6, 0.0], [24.0, 0.8, 0.3], [32.0, 0.0, 0.0]]

_TEST: tuple[ComparisonScenario, ...] = (
    *_paper("lemniscate", LEMNISCATE, "The paper's lemniscate (eq. 39)"),
    *_paper("lemniscate-obstacle", LEMNISCATE_OBSTACLE, "The paper's lemniscate with obstacle"),
    *_paper("square", SQUARE, "The paper's square"),
    *_paper("square-obstacle", SQUARE_OBSTACLE, "The paper's square with obstacle"),
    ComparisonScenario(
        "circle",
        "test",
        LEMNISCATE,
        "Circle r = 0.5 m in 25 s, start 0.1 m outside",
        {
            "trajectory": {"type": "circle", "radius": 0.5, "period": 25.0, "center": (0.0, 0.5)},
            "initial_pose": SQUARE_START,
        },
    ),
    ComparisonScenario(
        "figure-eight",
        "test",
        LEMNISCATE,
        "Bernoulli figure-eight a = 1 m in 60 s",
        {
            "trajectory": {"type": "figure_eight", "size": 1.0, "period": 60.0},
            "initial_pose": (1.0, -0.1, math.pi / 2),
        },
    ),
    ComparisonScenario(
        "spiral",
        "test",
        LEMNISCATE,
        "Spiral out from r = 0.2 m to 0.8 m, 2 turns in 60 s",
        {
            "trajectory": {"type": "spiral", "inner_radius": 0.2, "outer_radius": 0.8},
            "initial_pose": (0.0, -0.3, 0.0),
        },
    ),
    ComparisonScenario(
        "zigzag",
        "test",
        SQUARE,
        "Zig-zag polyline, 8 s a leg, turns of 74°, 164° and 41°",
        {"trajectory": {"type": "waypoints", "points": _ZIGZAG}, "initial_pose": SQUARE_START},
    ),
    ComparisonScenario(
        "square-obstacle-corner",
        "test",
        SQUARE_OBSTACLE,
        "Square, obstacle on the first corner (1.0, 0.0), where the path turns",
        {**_SQUARE, "obstacles": [_obstacle((1.0, 0.0))]},
    ),
    ComparisonScenario(
        "square-obstacle-side",
        "test",
        SQUARE_OBSTACLE,
        "Square, obstacle at (1.0, 0.5) on the second side, where the path runs along y",
        {**_SQUARE, "obstacles": [_obstacle((1.0, 0.5), along_y=True)]},
    ),
    ComparisonScenario(
        "lemniscate-obstacle-tip",
        "test",
        LEMNISCATE_OBSTACLE,
        "Lemniscate, obstacle on the right tip (1.5, 0.0): along y, turning",
        {**_LEMNISCATE, "obstacles": [_obstacle((1.5, 0.0), along_y=True)]},
    ),
    ComparisonScenario(
        "lemniscate-three-obstacles",
        "test",
        LEMNISCATE_OBSTACLE,
        "Lemniscate, obstacles at (1.28, -1.0), (0.22, 1.0) and the left tip (0.0, 0.0)",
        {
            **_LEMNISCATE,
            "obstacles": [
                _obstacle((1.28, -1.0)),
                _obstacle((0.22, 1.0)),
                _obstacle((0.0, 0.0), along_y=True),
            ],
        },
    ),
    ComparisonScenario(
        "square-two-obstacles",
        "test",
        SQUARE_OBSTACLE,
        "Square, the paper's obstacle and one at (0.0, 0.5) on the fourth side",
        {
            **_SQUARE,
            "obstacles": [PAPER_OBSTACLES["square"], _obstacle((0.0, 0.5), along_y=True)],
        },
    ),
    ComparisonScenario(
        "lemniscate-obstacle-heavy",
        "test",
        LEMNISCATE_OBSTACLE,
        "True M and I +20 %, the controllers told the paper's",
        {**_LEMNISCATE_OBSTACLE, **_mismatch(1.2)},
    ),
    ComparisonScenario(
        "lemniscate-obstacle-light",
        "test",
        LEMNISCATE_OBSTACLE,
        "True M and I -20 %, the controllers told the paper's",
        {**_LEMNISCATE_OBSTACLE, **_mismatch(0.8)},
    ),
    ComparisonScenario(
        "square-obstacle-heavy",
        "test",
        SQUARE_OBSTACLE,
        "True M and I +20 %, the controllers told the paper's",
        {**_SQUARE_OBSTACLE, **_mismatch(1.2)},
    ),
    ComparisonScenario(
        "square-obstacle-light",
        "test",
        SQUARE_OBSTACLE,
        "True M and I -20 %, the controllers told the paper's",
        {**_SQUARE_OBSTACLE, **_mismatch(0.8)},
    ),
    ComparisonScenario(
        "lemniscate-obstacle-disturbed",
        "test",
        LEMNISCATE_OBSTACLE,
        "Velocity disturbance 0.05 sin 2t (5× the paper's)",
        {**_LEMNISCATE_OBSTACLE, **_disturbance("velocity", 0.05)},
    ),
    ComparisonScenario(
        "square-obstacle-disturbed",
        "test",
        SQUARE_OBSTACLE,
        "Velocity disturbance 0.05 sin 2t (5× the paper's)",
        {**_SQUARE_OBSTACLE, **_disturbance("velocity", 0.05)},
    ),
    ComparisonScenario(
        "lemniscate-obstacle-torque-disturbed",
        "test",
        LEMNISCATE_OBSTACLE,
        "Torque disturbance 0.01 sin 2t N·m on each wheel",
        {**_LEMNISCATE_OBSTACLE, **_disturbance("torque", 0.01)},
    ),
    ComparisonScenario(
        "lemniscate-obstacle-start-offset",
        "test",
        LEMNISCATE_OBSTACLE,
        "Start pose offset by U(±0.1 m, ±0.1 m, ±0.3 rad)",
        dict(_LEMNISCATE_OBSTACLE),
        _large_offset(),
    ),
    ComparisonScenario(
        "square-obstacle-start-offset",
        "test",
        SQUARE_OBSTACLE,
        "Start pose offset by U(±0.1 m, ±0.1 m, ±0.3 rad)",
        dict(_SQUARE_OBSTACLE),
        _large_offset(),
    ),
)

SCENARIOS: dict[str, ComparisonScenario] = {s.name: s for s in (*_TEST, *_DEV)}
DEV_SCENARIOS: tuple[str, ...] = tuple(s.name for s in _DEV)
# Dev scenarios added after the first models and defaults were chosen (see below).
LATER_DEV_SCENARIOS: tuple[str, ...] = ("dev-square-obstacle-torque-disturbed",)
# The dev split before those: what every shipped RL model's ``keep: best`` evaluations and the
# cognitive tuner's defaults were chosen on. RL training keeps evaluating on these, so that a
# retrained seed is selected as the shipped ones were.
FIRST_DEV_SCENARIOS: tuple[str, ...] = tuple(
    name for name in DEV_SCENARIOS if name not in LATER_DEV_SCENARIOS
)
TEST_SCENARIOS: tuple[str, ...] = tuple(s.name for s in _TEST)
PAPER_SCENARIOS: tuple[str, ...] = tuple(s.name for s in _TEST if s.paper)
GENERALISATION_SCENARIOS: tuple[str, ...] = tuple(s.name for s in _TEST if not s.paper)
QUICK_SCENARIOS: tuple[str, ...] = (
    *PAPER_SCENARIOS,
    "circle",
    "square-obstacle-corner",
    "lemniscate-obstacle-heavy",
    "square-obstacle-start-offset",
)
QUICK_EPISODES = 3
SCENARIO_GROUPS: dict[str, tuple[str, ...]] = {
    "all": tuple(SCENARIOS),
    "dev": DEV_SCENARIOS,
    "test": TEST_SCENARIOS,
    "paper": PAPER_SCENARIOS,
    "generalisation": GENERALISATION_SCENARIOS,
    "quick": QUICK_SCENARIOS,
}


def select_scenarios(names: list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """Expand group names (:data:`SCENARIO_GROUPS`) and check the rest.

    Returns:
        The scenario names, in the order of :data:`SCENARIOS` (test first, then dev), each once.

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


def scenario(name: str) -> ComparisonScenario:
    """The scenario called ``name``.

    Raises:
        ValueError: an unknown name (the message lists the valid ones).
    """
    select_scenarios([name])
    return SCENARIOS[name]


def scenario_table() -> list[str]:
    """``--list-scenarios``: a Markdown table of every scenario, its split and what differs."""
    lines = [
        "| scenario | split | kind | episodes (seeds) | base id | what differs |",
        "|---|---|---|---|---|---|",
    ]
    for s in SCENARIOS.values():
        seeds = s.seeds
        span = f"{seeds[0]}" if len(seeds) == 1 else f"{seeds[0]}–{seeds[-1]}"
        lines.append(
            f"| {s.name} | {s.split} | {s.kind} | {len(seeds)} ({span}) | `{s.base}` |"
            f" {s.description} |"
        )
    return lines
