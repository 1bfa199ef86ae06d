"""Kanayama's kinematic tracking law, the paper's eq. 12: one function for every tracker.

Given the pose error in the robot frame (eq. 10), the reference's velocities and three gains,
the law gives the velocity command::

    v_c     = v_r cos e_theta + k_x e_x
    omega_c = omega_r + k_y v_r e_y + k_theta v_r sin e_theta

Both the demo's built-in tracker (:mod:`gym_cnc.demo`) and the controllers of ``baselines/``
(the cognitive controller and the back-stepping baseline, through
``baselines.cognitive.feedback``) call :func:`backstepping_command`; it lives in ``gym_cnc``
because the environment package imports nothing from ``baselines`` (docs/design.md, Layers).
The expression is evaluated in the order written above, term by term from the left, so that
every caller gets the same bits.
"""

from __future__ import annotations

import math


def backstepping_command(
    error: tuple[float, float, float],
    v_ref: float,
    omega_ref: float,
    gains: tuple[float, float, float],
) -> tuple[float, float]:
    """Eq. 12: the velocity command (v_c, omega_c) [m/s, rad/s].

    Args:
        error: (e_x, e_y, e_theta), the reference minus the pose in the robot frame (eq. 10)
            [m, m, rad].
        v_ref: v_r, the reference's forward speed [m/s].
        omega_ref: omega_r, the reference's turn rate [rad/s].
        gains: (k_x, k_y, k_theta) [1/s, 1/m², 1/m].

    Returns:
        (v_c, omega_c) [m/s, rad/s].

    >>> backstepping_command((0.1, 0.0, 0.0), 0.2, 0.5, (2.0, 20.0, 8.0))
    (0.4, 0.5)
    """
    e_x, e_y, e_th = error
    kx, ky, kth = gains
    return (
        v_ref * math.cos(e_th) + kx * e_x,
        omega_ref + ky * v_ref * e_y + kth * v_ref * math.sin(e_th),
    )
