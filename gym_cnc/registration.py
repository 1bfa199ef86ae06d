"""The registered environment ids.

| id                              | reference        | obstacles        | start pose          |
|---------------------------------|------------------|------------------|---------------------|
| gym_cnc/Lemniscate-v0           | eq. 39, 50 s     | none             | (0.75, -0.25, π/2)  |
| gym_cnc/LemniscateObstacle-v0   | eq. 39, 50 s     | one rectangle    | (0.75, -0.25, π/2)  |
| gym_cnc/Square-v0               | 1 m, 0.125 m/s   | none             | (0, -0.1, 0)        |
| gym_cnc/SquareObstacle-v0       | 1 m, 0.125 m/s   | one rectangle    | (0, -0.1, 0)        |
| gym_cnc/Tracking-v0             | keyword or YAML  | keyword or YAML  | keyword or YAML     |
| gym_cnc/RandomTracking-v0       | drawn per reset  | drawn per reset  | drawn per reset     |

All use Ts = 0.5 s and the paper's disturbance 0.01 sin 2t on the velocities.

**Obstacle placement.** The paper's Figs. 9 and 11 show one rectangular obstacle on each path,
but our copy of the paper has no figures and the text gives no coordinates. We place each where
the paper's planner, which spaces its via-points evenly in x and searches only y (eqs. 30–31),
can work: on a stretch where the path runs close to the x direction, away from the start and
from the lemniscate's self-crossing.

* Lemniscate: 0.2 m × 0.1 m centred at (1.28, 1.0), the top of the right lobe (t ≈ 6.25 s),
  where the path is horizontal; the reference runs through it for about 2.5 s (5 samples).
* Square: 0.2 m × 0.1 m centred at (0.5, 0.0), the middle of the first side; the reference
  runs through it for 1.6 s.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym

from gym_cnc.geometry import FloatArray, rectangle

PAPER_OBSTACLES: dict[str, FloatArray] = {
    "lemniscate": rectangle((1.28, 1.0), (0.2, 0.1)),
    "square": rectangle((0.5, 0.0), (0.2, 0.1)),
}

# Registered kwargs are plain JSON values (lists, not tuples or arrays), so that a spec survives
# ``EnvSpec.to_json``/``from_json`` unchanged and two specs compare with ``==``.
_PAPER: dict[str, dict[str, Any]] = {
    "Lemniscate": {"trajectory": "lemniscate", "initial_pose": [0.75, -0.25, math.pi / 2]},
    "Square": {"trajectory": "square", "initial_pose": [0.0, -0.1, 0.0]},
}
_STEPS = {"Lemniscate": 100, "Square": 64}

ENV_IDS: tuple[str, ...] = (
    "gym_cnc/Lemniscate-v0",
    "gym_cnc/LemniscateObstacle-v0",
    "gym_cnc/Square-v0",
    "gym_cnc/SquareObstacle-v0",
    "gym_cnc/Tracking-v0",
    "gym_cnc/RandomTracking-v0",
)
PAPER_ENV_IDS: tuple[str, ...] = ENV_IDS[:4]

_ENTRY = "gym_cnc.env:TrackingEnv"
_VECTOR_ENTRY = "gym_cnc.vector:TrackingVectorEnv"


def register_envs() -> None:
    """Register every id with Gymnasium (idempotent)."""
    for name, kwargs in _PAPER.items():
        for suffix, obstacles in (
            ("", None),
            ("Obstacle", [PAPER_OBSTACLES[kwargs["trajectory"]].tolist()]),
        ):
            env_id = f"gym_cnc/{name}{suffix}-v0"
            if env_id in gym.registry:
                continue
            gym.register(
                id=env_id,
                entry_point=_ENTRY,
                vector_entry_point=_VECTOR_ENTRY,
                max_episode_steps=_STEPS[name],
                kwargs={**kwargs, "obstacles": obstacles},
            )
    if "gym_cnc/Tracking-v0" not in gym.registry:
        gym.register(id="gym_cnc/Tracking-v0", entry_point=_ENTRY, vector_entry_point=_VECTOR_ENTRY)
    if "gym_cnc/RandomTracking-v0" not in gym.registry:
        gym.register(
            id="gym_cnc/RandomTracking-v0",
            entry_point="gym_cnc.random_env:RandomTrackingEnv",
            vector_entry_point="gym_cnc.vector:RandomTrackingVectorEnv",
        )
