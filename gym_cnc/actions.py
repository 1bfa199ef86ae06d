"""What an action means: wheel torques (the paper's input) or a commanded (v, omega).

The plant is always torque-driven (eqs. 2–3, ``gym_cnc.dynamics``); an :class:`ActionMode`
only says how the normalised action a = (a_0, a_1) in [-1, 1]² becomes the two wheel torques
held over the next control period.

``"torque"`` (default, the paper's input)
    tau_L = a_0 · torque_limit, tau_R = a_1 · torque_limit [N·m].

``"velocity"`` (a commanded body velocity, for learning agents)
    The action commands v_c = a_0 · max_speed [m/s] and omega_c = a_1 · max_turn_rate
    [rad/s]. An inverse-dynamics servo inside the period picks the torques that would reach the
    command at the end of one period Ts on the *nominal* robot (the one ``env.unwrapped.task``
    reports), from the measured v, omega::

        S = (v_c - v) / (Ts · g_v),            g_v = 1 / (M r)       (tau_L + tau_R)
        D = (omega_c - omega) / (Ts · g_w),    g_w = L / (2 I r)     (tau_R - tau_L)

    saturated at the true robot's torque limit with priority to turning: D is clipped to
    ±2 · torque_limit first, then S to what is left, ±(2 · torque_limit - |D|), so that no
    wheel exceeds the limit (|tau_L,R| = |S ∓ D| / 2 ≤ (|S| + |D|) / 2) and a turn the robot
    needs is never traded for speed. tau_L = (S - D) / 2, tau_R = (S + D) / 2.

    The servo knows neither the disturbance nor a model mismatch, so the command is reached
    exactly only without them and below saturation. Why the mode exists: with the paper's
    robot a full torque on both wheels is 23 m/s² of linear acceleration against reference
    speeds below 0.3 m/s, and the turning axis has a tenth of that authority; uniformly random
    torque actions leave the arena within a few steps, while a random velocity command keeps
    the robot within 0.4 m/s.

Whatever the mode, ``info["torque"]`` is the torque applied, and the reward's effort and
smoothness terms are functions of the applied torque divided by the limit (in torque mode
exactly the clipped action), so two modes that apply the same torques get the same reward.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from types import ModuleType
from typing import Any, Literal

from gym_cnc.dynamics import RobotParams, _require_positive

ActionModeName = Literal["torque", "velocity"]
ACTION_MODES: tuple[str, ...] = ("torque", "velocity")


def _clip(value: Any, bound: Any, xp: ModuleType) -> Any:
    """``value`` clipped to [-bound, bound], for floats (``xp=math``) or arrays (numpy)."""
    if xp is math:
        return min(max(value, -bound), bound)
    return xp.minimum(xp.maximum(value, -bound), bound)


@dataclasses.dataclass(frozen=True)
class ActionMode:
    """How a normalised action becomes wheel torques (see the module docstring).

    Attributes:
        name: ``"torque"`` or ``"velocity"``.
        max_speed: v_c at a_0 = 1 in velocity mode [m/s]; default 0.4, above every shipped
            reference's peak speed (the lemniscate's 0.30 m/s).
        max_turn_rate: omega_c at a_1 = 1 in velocity mode [rad/s]; default 1.5, above the
            lemniscate's peak turn rate (0.95 rad/s).
    """

    name: ActionModeName = "torque"
    max_speed: float = 0.4
    max_turn_rate: float = 1.5

    def __post_init__(self) -> None:
        if self.name not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {self.name!r}")
        for name in ("max_speed", "max_turn_rate"):
            value = _require_positive("ActionMode", name, getattr(self, name))
            object.__setattr__(self, name, value)

    @property
    def labels(self) -> tuple[str, str]:
        """Names of the two action entries (also the observation's previous-action entries)."""
        if self.name == "torque":
            return "action_left", "action_right"
        return "command_v", "command_omega"

    def to_dict(self) -> dict[str, Any]:
        """Plain values: what :func:`parse_action_mode` reads back (metadata, scenario files)."""
        return dataclasses.asdict(self)

    def torques(
        self,
        action: tuple[Any, Any],
        velocity: tuple[Any, Any],
        robot: RobotParams,
        nominal: RobotParams,
        control_dt: float,
        xp: ModuleType = math,
    ) -> tuple[tuple[Any, Any], tuple[Any, Any]]:
        """The torques for a clipped action, and the same divided by the torque limit.

        Args:
            action: (a_0, a_1), already clipped to [-1, 1] (floats, or (N,) arrays with
                ``xp=numpy``).
            velocity: the measured (v, omega) at the start of the period [m/s, rad/s].
            robot: the true robot (its ``torque_limit`` is the actuators').
            nominal: the robot the servo is designed for (velocity mode).
            control_dt: Ts [s].
            xp: ``math`` or ``numpy``.

        Returns:
            ((tau_L, tau_R) [N·m], (tau_L, tau_R) / torque_limit). In torque mode the second
            pair is ``action`` itself (no rounding through the limit).
        """
        limit = robot.torque_limit
        a0, a1 = action
        if self.name == "torque":
            return (a0 * limit, a1 * limit), (a0, a1)
        v, omega = velocity
        total = 2.0 * limit
        s = (a0 * self.max_speed - v) / (control_dt * nominal.linear_gain)
        d = (a1 * self.max_turn_rate - omega) / (control_dt * nominal.angular_gain)
        d = _clip(d, total, xp)
        s = _clip(s, total - abs(d), xp)
        tau_left, tau_right = 0.5 * (s - d), 0.5 * (s + d)
        return (tau_left, tau_right), (tau_left / limit, tau_right / limit)


def parse_action_mode(value: ActionMode | Mapping[str, Any] | str | None) -> ActionMode:
    """An :class:`ActionMode` from itself, a mode name, a mapping of its fields, or None.

    A mapping may name the mode under ``"name"`` or ``"mode"``; None is torque mode.

    Raises:
        ValueError: an unknown mode or field, or a limit that is not a positive number.
        TypeError: any other type.
    """
    if value is None:
        return ActionMode()
    if isinstance(value, ActionMode):
        return value
    if isinstance(value, str):
        return ActionMode(name=value)  # type: ignore[arg-type]
    if not isinstance(value, Mapping):
        raise TypeError(
            f"action_mode must be a mode name {ACTION_MODES}, a mapping or an ActionMode, "
            f"got {value!r}"
        )
    options = dict(value)
    if "mode" in options:
        if "name" in options:
            raise ValueError(f"action_mode gives both 'mode' and 'name': {value!r}")
        options["name"] = options.pop("mode")
    allowed = [f.name for f in dataclasses.fields(ActionMode)]
    unknown = [k for k in options if k not in allowed]
    if unknown:
        raise ValueError(f"action_mode has unknown field(s) {unknown}; allowed: {allowed}")
    return ActionMode(**options)
