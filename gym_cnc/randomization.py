"""Per-episode randomisation: what a real run would vary, drawn from the episode's seed.

An :class:`EpisodeRandomization` turns a scenario into the scenario of one episode. Given to an
environment (``randomize=...``), it is applied at every ``reset`` with the env's ``np_random``,
just after ``super().reset(seed=seed)``, so ``env.reset(seed=E)`` reproduces episode E exactly,
alone or in a sequence, and a vector env's row i draws what a single env reset with its seed
draws.

**What is drawn.** Each call of :meth:`EpisodeRandomization.apply` takes exactly five values
``u = rng.random(5)``, each uniform on [0, 1), in this order, *whatever the settings*, so that
turning one option on or off never shifts the draws of the others:

===== ==================== ==================================================================
u     option               effect on the scenario
===== ==================== ==================================================================
u[0]  disturbance_phase    phase phi = 2π u[0] ∈ [0, 2π) [rad] replaces the disturbance's phase
u[1]  disturbance_scale    both amplitude components multiplied by lo + (hi - lo) u[1] ∈ [lo, hi]
u[2]  start_offset[0]      x_0 += dx (2 u[2] - 1) ∈ [-dx, dx) [m]
u[3]  start_offset[1]      y_0 += dy (2 u[3] - 1) ∈ [-dy, dy) [m]
u[4]  start_offset[2]      theta_0 += dθ (2 u[4] - 1) ∈ [-dθ, dθ) [rad] (not wrapped)
===== ==================== ==================================================================

An option at its default (no phase, scale (1, 1), offset 0) leaves its part of the scenario as
it is, though its value is still drawn. The reference, the obstacles, the robots and the control
period are never changed, and the disturbance's mode and frequency neither. The environments
call ``apply`` only when :attr:`EpisodeRandomization.active`, so an env without randomisation
draws nothing more than before.

**The start.** A perturbed start is not checked against the obstacles at each draw. Instead
``TrackingEnv`` checks once, at construction (:meth:`EpisodeRandomization.check_start`), that no
start within the offsets' reach (:attr:`EpisodeRandomization.start_reach`) can put the footprint
inside an obstacle, and ``RandomTrackingEnv`` keeps the obstacles it draws that much farther
from its start.

>>> import gymnasium as gym, gym_cnc
>>> env = gym.make("gym_cnc/LemniscateObstacle-v0",
...                randomize={"disturbance_phase": True, "start_offset": (0.05, 0.05, 0.2)})
>>> _ = env.reset(seed=7)
>>> drawn = env.unwrapped.scenario
>>> 0.0 <= drawn.disturbance.phase < 2 * math.pi, drawn.initial_pose != (0.75, -0.25, math.pi / 2)
(True, True)
>>> _ = env.reset(seed=7)
>>> env.unwrapped.scenario.disturbance == drawn.disturbance
True
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np

from gym_cnc.scenario import Scenario

DRAWS_PER_EPISODE = 5  # u[0] phase, u[1] amplitude scale, u[2:5] start offset (dx, dy, dθ)


def _finite_numbers(name: str, value: Any, count: int, what: str) -> tuple[float, ...]:
    """``value`` as ``count`` plain floats, with an error naming ``name`` otherwise."""
    # A set or a mapping iterates in an order of its own (a set's start offset was shuffled).
    if isinstance(value, (str, bytes, set, frozenset, Mapping)) or not hasattr(value, "__iter__"):
        raise TypeError(
            f"EpisodeRandomization.{name} must be {count} numbers ({what}), got {value!r}"
        )
    items = tuple(value)
    if any(isinstance(v, bool) or not isinstance(v, numbers.Real) for v in items):
        raise TypeError(
            f"EpisodeRandomization.{name} must be {count} numbers ({what}), got {value!r}"
        )
    if len(items) != count or not all(math.isfinite(v) for v in items):
        raise ValueError(
            f"EpisodeRandomization.{name} must be {count} finite numbers ({what}), got {value!r}"
        )
    return tuple(float(v) for v in items)


@dataclasses.dataclass(frozen=True)
class EpisodeRandomization:
    """What to draw for each episode (see the module docstring for the order and ranges).

    Attributes:
        disturbance_phase: draw the disturbance's phase phi ~ U[0, 2π) [rad] each episode.
        disturbance_scale: (lo, hi), 0 <= lo <= hi: multiply the disturbance amplitude (both
            components) by U[lo, hi]; (1, 1) keeps it.
        start_offset: (dx [m], dy [m], dθ [rad]) >= 0: half-ranges of the uniform perturbation
            of the scenario's initial pose; zeros keep it.
    """

    disturbance_phase: bool = False
    disturbance_scale: tuple[float, float] = (1.0, 1.0)
    start_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not isinstance(self.disturbance_phase, (bool, np.bool_)):
            raise TypeError(
                "EpisodeRandomization.disturbance_phase must be a bool, "
                f"got {self.disturbance_phase!r}"
            )
        object.__setattr__(self, "disturbance_phase", bool(self.disturbance_phase))
        lo, hi = _finite_numbers("disturbance_scale", self.disturbance_scale, 2, "lo, hi")
        if not 0.0 <= lo <= hi:
            raise ValueError(
                f"EpisodeRandomization.disturbance_scale must satisfy 0 <= lo <= hi, "
                f"got {self.disturbance_scale!r}"
            )
        object.__setattr__(self, "disturbance_scale", (lo, hi))
        offset = _finite_numbers("start_offset", self.start_offset, 3, "dx [m], dy [m], dθ [rad]")
        if any(o < 0.0 for o in offset):
            raise ValueError(
                f"EpisodeRandomization.start_offset must be >= 0 (half-ranges), "
                f"got {self.start_offset!r}"
            )
        object.__setattr__(self, "start_offset", offset)

    @property
    def active(self) -> bool:
        """Whether any option changes the scenario (else the envs skip :meth:`apply`)."""
        return (
            self.disturbance_phase
            or self.disturbance_scale != (1.0, 1.0)
            or any(o > 0.0 for o in self.start_offset)
        )

    @property
    def start_reach(self) -> float:
        """The farthest a drawn start's position can lie from the scenario's, hypot(dx, dy) [m]."""
        return math.hypot(self.start_offset[0], self.start_offset[1])

    def apply(self, scenario: Scenario, rng: np.random.Generator) -> Scenario:
        """The scenario of one episode: ``scenario`` with a drawn disturbance and start.

        Args:
            scenario: the base scenario; it is not changed.
            rng: the episode's generator; exactly five values are drawn from it (module
                docstring), whatever the settings.

        Returns:
            A new Scenario (``dataclasses.replace``) sharing the reference, obstacles and
            robots of ``scenario``.
        """
        u = rng.random(DRAWS_PER_EPISODE).tolist()  # plain floats for the env's hot path
        disturbance = scenario.disturbance
        changes: dict[str, Any] = {}
        if self.disturbance_phase:
            changes["phase"] = 2.0 * math.pi * u[0]
        lo, hi = self.disturbance_scale
        if (lo, hi) != (1.0, 1.0):
            scale = lo + (hi - lo) * u[1]
            a1, a2 = disturbance.amplitude
            changes["amplitude"] = (a1 * scale, a2 * scale)
        if changes:
            disturbance = dataclasses.replace(disturbance, **changes)
        pose = tuple(
            p + h * (2.0 * v - 1.0) if h > 0.0 else p
            for p, h, v in zip(scenario.initial_pose, self.start_offset, u[2:], strict=True)
        )
        return dataclasses.replace(
            scenario, disturbance=disturbance, initial_pose=(pose[0], pose[1], pose[2])
        )

    def check_start(self, scenario: Scenario) -> None:
        """Raise ValueError if a drawn start could put the footprint inside an obstacle.

        Args:
            scenario: the base scenario whose initial pose is perturbed.
        """
        reach = self.start_reach
        if reach == 0.0 or not len(scenario.obstacles):
            return
        x, y, _ = scenario.initial_pose
        clearance = scenario.obstacles.clearance(x, y, scenario.robot.footprint_radius)
        if clearance <= reach:
            raise ValueError(
                f"randomize.start_offset {self.start_offset} moves the start by up to "
                f"{reach:.3f} m, but the footprint at initial_pose {scenario.initial_pose} is only "
                f"{clearance:.3f} m from an obstacle; use a smaller offset or another start"
            )


def parse_randomization(
    value: EpisodeRandomization | Mapping[str, Any] | None,
) -> EpisodeRandomization:
    """An EpisodeRandomization from itself, a mapping of its fields, or None (nothing drawn).

    Raises:
        ValueError: a mapping with an unknown key (the allowed ones are listed), or a field
            out of range.
        TypeError: another kind of value, or a field of the wrong type.
    """
    if value is None:
        return EpisodeRandomization()
    if isinstance(value, EpisodeRandomization):
        return value
    if not isinstance(value, Mapping):
        raise TypeError(
            "randomize must be None, an EpisodeRandomization or a mapping of its fields, "
            f"got {value!r}"
        )
    allowed = [f.name for f in dataclasses.fields(EpisodeRandomization)]
    unknown = [key for key in value if key not in allowed]
    if unknown:
        raise ValueError(f"randomize has unknown field(s) {unknown}; allowed: {allowed}")
    return EpisodeRandomization(**value)
