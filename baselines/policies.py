"""``make_policy``: build any controller of the benchmark by name.

The registry maps a name to a factory ``(env, **options) -> policy``; every policy has SB3's
``predict(observation, state=None, episode_start=None, deterministic=False)``. RL baselines are
added by registering their loaders in :data:`POLICIES`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym

from baselines.cognitive.policy import BacksteppingPolicy, CognitivePolicy

PolicyFactory = Callable[..., Any]


def _cognitive(env: gym.Env[Any, Any], **options: Any) -> CognitivePolicy:
    """The cognitive controller with the corrected acceleration law (NOTES.md §4)."""
    return CognitivePolicy(env, **{"law": "corrected", **options})


def _cognitive_literal(env: gym.Env[Any, Any], **options: Any) -> CognitivePolicy:
    """The cognitive controller with eq. 13 as printed."""
    return CognitivePolicy(env, **{"law": "literal", **options})


def _backstepping(env: gym.Env[Any, Any], **options: Any) -> BacksteppingPolicy:
    """Eq. 12 with fixed gains on the true pose."""
    return BacksteppingPolicy(env, **options)


POLICIES: dict[str, PolicyFactory] = {
    "cognitive": _cognitive,
    "cognitive-literal": _cognitive_literal,
    "backstepping": _backstepping,
}


def make_policy(name: str, env: gym.Env[Any, Any], **options: Any) -> Any:
    """Build the policy called ``name`` for ``env``.

    Args:
        name: one of :data:`POLICIES`' keys.
        env: the environment it will act in.
        **options: keyword arguments of the policy's constructor.

    Raises:
        ValueError: an unknown name (the message lists the valid ones).
    """
    try:
        factory = POLICIES[name]
    except KeyError:
        raise ValueError(
            f"unknown policy {name!r}; valid names: {', '.join(sorted(POLICIES))}"
        ) from None
    return factory(env, **options)
