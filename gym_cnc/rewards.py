"""Named reward terms and their weights.

The reward of one control step is the sum of six terms, each reported in ``info`` as
``reward_<name>``::

    position   =  w_p · exp(-d / s_p)                 d: distance to the reference point [m]
    heading    =  w_h · exp(-|e_theta| / s_h)          e_theta: wrapped heading error [rad]
    effort     = -w_e · (u_L² + u_R²) / 2              u: applied torque / limit, in [-1, 1]
    smoothness = -w_s · ((Δu_L)² + (Δu_R)²) / 8        Δu: change of u since last step
    collision  = -w_c · [the footprint touches an obstacle]
    proximity  = -w_q · min(1, max(0, 1 - c / s_q))²  c: clearance at the sample [m]

The two tracking terms are positive and bounded, so an agent never gains by ending an episode
early (leaving the arena or crashing forfeits every later step's reward). Their exponential shape
keeps a gradient at any distance. Spinning in place or circling away from the reference loses
the position term, which dominates, and so scores well below tracking (``tests/test_env.py``).
Each effort and smoothness term lies in [-w, 0]. u is the clipped action in the torque action
mode; in every mode it is the physics, not the agent's output (``gym_cnc.actions``).

The proximity term is off by default (w_q = 0, so the default reward is the five terms above,
to the bit). Turned on, it costs coming within s_q of an obstacle, growing quadratically to w_q
at contact and staying there inside, where the collision term adds its own: a gradient away
from an obstacle *before* the footprint touches it, which the collision term alone does not
give. c is the footprint's clearance at the sample (``info["clearance"]``, inf without
obstacles); 1 - c / s_q is clipped to [0, 1], so the term lies in [-w_q, 0].
"""

from __future__ import annotations

import dataclasses
import math
from types import ModuleType
from typing import Any

from gym_cnc.validation import real_number

REWARD_TERMS: tuple[str, ...] = (
    "position",
    "heading",
    "effort",
    "smoothness",
    "collision",
    "proximity",
)
# Their info keys, "reward_<term>", formatted once rather than on every step.
REWARD_INFO_KEYS: tuple[str, ...] = tuple(f"reward_{name}" for name in REWARD_TERMS)


@dataclasses.dataclass(frozen=True)
class RewardWeights:
    """Weights and length scales of the reward terms.

    Attributes:
        position: w_p, weight of the position term.
        position_scale: s_p [m].
        heading: w_h, weight of the heading term.
        heading_scale: s_h [rad].
        effort: w_e, weight of the torque-effort penalty.
        smoothness: w_s, weight of the torque-change penalty.
        collision: w_c, penalty for a step in collision.
        proximity: w_q, weight of the proximity penalty (0: off, the default).
        proximity_scale: s_q [m], the clearance below which the proximity term applies.

    Each must be a finite real number >= 0 (the scales > 0): a bool or a string is refused
    with ``ValueError`` naming the field, as every number of the package is
    (``gym_cnc.validation.real_number``).
    """

    position: float = 1.0
    position_scale: float = 0.2
    heading: float = 0.25
    heading_scale: float = 0.5
    effort: float = 0.05
    smoothness: float = 0.05
    collision: float = 10.0
    proximity: float = 0.0
    proximity_scale: float = 0.1

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            # A bool is not a weight (True is not 1.0), nor a string that spells a number.
            real_number(f"RewardWeights.{field.name}", getattr(self, field.name), ">= 0")
        for scale in ("position_scale", "heading_scale", "proximity_scale"):
            if getattr(self, scale) == 0:
                raise ValueError(f"RewardWeights.{scale} must be > 0, got 0")


def reward_terms(
    distance: Any,
    heading_error: Any,
    action: tuple[Any, Any],
    previous_action: tuple[Any, Any],
    collided: Any,
    clearance: Any,
    weights: RewardWeights,
    xp: ModuleType = math,
) -> tuple[Any, Any, Any, Any, Any, Any]:
    """The six terms, in the order of :data:`REWARD_TERMS`.

    Args:
        distance: position error [m] (floats, or arrays with ``xp=numpy``).
        heading_error: wrapped heading error [rad].
        action: the applied torques over the torque limit (u_L, u_R), in [-1, 1]; in the
            torque action mode, the clipped action (``gym_cnc.actions``).
        previous_action: last step's (zero at reset).
        collided: whether the footprint touches an obstacle (bool or bool array).
        clearance: footprint to nearest obstacle at the sample [m] (inf without obstacles).
        weights: the weights.
        xp: ``math`` or ``numpy``.
    """
    a_l, a_r = action
    da_l = a_l - previous_action[0]
    da_r = a_r - previous_action[1]
    # 1 - c / s_q clipped to [0, 1]: 0 from s_q out (and at c = inf), 1 at contact and inside.
    near = 1.0 - clearance / weights.proximity_scale
    near = min(max(near, 0.0), 1.0) if xp is math else xp.minimum(xp.maximum(near, 0.0), 1.0)
    return (
        weights.position * xp.exp(-distance / weights.position_scale),
        weights.heading * xp.exp(-abs(heading_error) / weights.heading_scale),
        -weights.effort * 0.5 * (a_l * a_l + a_r * a_r),
        -weights.smoothness * 0.125 * (da_l * da_l + da_r * da_r),
        -weights.collision * collided,
        -weights.proximity * (near * near),
    )
