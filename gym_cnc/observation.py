"""What both environments report about a state: the observation, the episode's end, the info.

Pure functions, written once for :class:`gym_cnc.env.TrackingEnv` (plain Python floats,
``xp=math``) and :class:`gym_cnc.vector.TrackingVectorEnv` (one (n,) numpy array per quantity,
a robot per element, ``xp=numpy``), as :func:`gym_cnc.dynamics.step` is for the plant. The two
envs differ only in how they look up the reference samples and the range readings; what they
make of them is computed here, by the same operations in the same order, so a vector row and a
single env agree to the bit wherever ``math`` and numpy round alike (``tests/test_vector.py``).
The entries are documented in ``TrackingEnv``'s docstring (Observation space, Episode end,
Info).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from types import ModuleType
from typing import Any

from gym_cnc.geometry import robot_frame, wrap_angle


def observation(
    state: Sequence[Any],
    reference: Sequence[Any],
    previews: Iterable[Sequence[Any]],
    action: Sequence[Any],
    ranges: Sequence[Any],
    xp: ModuleType = math,
) -> list[Any]:
    """The observation's entries, in order (``TrackingEnv``'s table): floats or (n,) arrays.

    Positions enter in the robot frame (eq. 10's rotation, :func:`gym_cnc.geometry.robot_frame`).

    Args:
        state: (x, y, theta, v, omega) [m, m, rad, m/s, rad/s].
        reference: the current sample (x_r, y_r, theta_r, v_r, omega_r) (eqs. 7–8).
        previews: each preview sample, in the order of ``preview_steps``: its entries 0 and 1
            are (x, y) [m] (a reference row, or a pair of arrays).
        action: the previous clipped action (two entries).
        ranges: the range readings divided by the sensor range.
        xp: ``math`` or ``numpy``.

    Returns:
        The 10 + 2 len(previews) + len(ranges) entries (to be cast to float32).
    """
    x, y, theta, v, omega = state
    xr, yr, thr, vr, wr = reference
    c, s = xp.cos(theta), xp.sin(theta)
    e_theta = thr - theta
    forward, left = robot_frame(xr - x, yr - y, c, s)
    entries = [
        forward,
        left,
        xp.sin(e_theta),
        xp.cos(e_theta),
        vr,
        wr,
        v,
        omega,
        action[0],
        action[1],
    ]
    for point in previews:
        entries += robot_frame(point[0] - x, point[1] - y, c, s)
    entries += ranges
    return entries


def episode_end(
    position: tuple[Any, Any],
    arena: Any,
    collided: Any,
    terminate_on_collision: bool,
    step: Any,
    last_step: Any,
) -> tuple[Any, Any]:
    """(terminated, truncated): bools, or bool arrays for arrays.

    ``terminated``: the robot left the arena, or it collided and ``terminate_on_collision``.
    ``truncated``: step ``step`` reached the reference's last sample ``last_step`` and the
    episode did not terminate. A NaN position is outside.

    Args:
        position: (x, y) [m].
        arena: (x_min, x_max, y_min, y_max) [m]: four floats, or a (4, n) array.
        collided: whether the footprint touches an obstacle.
        terminate_on_collision: the env's setting.
        step, last_step: k and K - 1.
    """
    x, y = position
    x0, x1, y0, y1 = arena
    inside = (x0 <= x) & (x <= x1) & (y0 <= y) & (y <= y1)
    # "^ True" is "not" for a bool and for a bool array alike.
    terminated = (inside ^ True) | (collided & terminate_on_collision)
    truncated = (step >= last_step) & (terminated ^ True)
    return terminated, truncated


def info(
    state: Sequence[Any],
    reference_position: tuple[Any, Any],
    reference_heading: Any,
    time: Any,
    torque: Any,
    collided: Any,
    clearance: Any,
    distance: Any,
    stack: Callable[..., Any],
) -> dict[str, Any]:
    """The info of ``INFO_KEYS`` (``TrackingEnv``'s table), without the reward terms.

    Args:
        state: (x, y, theta, v, omega); theta is reported wrapped to [-pi, pi).
        reference_position: (x_r, y_r) [m].
        reference_heading: theta_r already wrapped [rad] (the envs wrap their reference once).
        time: t = k Ts [s].
        torque: the applied (tau_L, tau_R) as the array to report [N·m].
        collided, clearance, distance: as reported.
        stack: makes one reported array of a tuple: ``np.array``, (3,) of three floats; for
            three (n,) arrays, an (n, 3) array of them as columns.
    """
    x, y, theta, v, omega = state
    return {
        "pose": stack((x, y, wrap_angle(theta))),
        "reference_pose": stack((reference_position[0], reference_position[1], reference_heading)),
        "time": time,
        "torque": torque,
        "velocity": stack((v, omega)),
        "collided": collided,
        "clearance": clearance,
        "tracking_error": distance,
    }
