"""Scenarios: what one episode of the environment is made of, from keywords or a YAML file.

A :class:`Scenario` fixes the reference, the obstacles, the initial pose, the disturbance, the
true robot and the nominal robot a controller is told about, and the control period. The
:class:`Task` is the part of it that a scripted controller may be given as privileged knowledge
(``env.unwrapped.task``): everything but the true robot and the disturbance.

Scenario file (YAML; every key optional, unknown keys are errors)::

    control_dt: 0.5                 # Ts [s]
    trajectory:                     # a name, or a mapping with "type" and the shape's arguments
      type: lemniscate              # lemniscate, square, circle, figure_eight, waypoints, spiral
      duration: 50.0
    obstacles:                      # each: a list of [x, y] vertices, or a rectangle
      - [[1.2, 0.95], [1.35, 0.95], [1.35, 1.05], [1.2, 1.05]]
      - {type: rectangle, center: [0.5, 0.0], size: [0.15, 0.1], angle: 0.0}
    initial_pose: [0.75, -0.25, 1.5708]   # x [m], y [m], theta [rad]; default: the reference's
    disturbance: {mode: velocity, amplitude: [0.01, 0.01], frequency: 2.0, phase: 0.0}  # or none
    robot: {mass: 0.65, inertia: 0.36}    # any RobotParams field
    nominal_robot: {mass: 0.65}           # what the controller is told; default: robot
    action_mode: velocity                 # or torque (default), or {name: velocity, max_speed: 0.3}

``action_mode`` is the environment's (``gym_cnc.actions``), not part of the :class:`Scenario`;
:func:`load_scenario_file` returns it with the rest and ``TrackingEnv`` takes it out.

**Limits.** A scenario file may be at most :data:`MAX_SCENARIO_FILE_BYTES` (1 MB) of UTF-8 text
with no key twice in a mapping, and a scenario at most ``gym_cnc.obstacles.MAX_OBSTACLES``
(1000) obstacles: loading time grows with the file, and every step checks every obstacle. An
episode lasts at most ``gym_cnc.trajectories.MAX_EPISODE_STEPS`` control periods.

**Numbers in YAML.** PyYAML follows YAML 1.1, which reads ``1e-7`` (an exponent, no dot) as the
string ``'1e-7'``; write ``1.0e-7``. A string is refused wherever a number is expected (the
error says so), and so are ``yes``/``no``/``true``/``false``, which YAML reads as booleans.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

from gym_cnc.dynamics import DISTURBANCE_MODES, Disturbance, RobotParams
from gym_cnc.geometry import rectangle
from gym_cnc.obstacles import MAX_OBSTACLES, ObstacleMap
from gym_cnc.trajectories import Reference, make_reference
from gym_cnc.validation import is_real, real_number, real_numbers, string_hint

SCENARIO_KEYS: tuple[str, ...] = (
    "trajectory",
    "obstacles",
    "initial_pose",
    "disturbance",
    "robot",
    "nominal_robot",
    "control_dt",
)
FILE_KEYS: tuple[str, ...] = (*SCENARIO_KEYS, "action_mode")  # what a scenario file may hold
MAX_SCENARIO_FILE_BYTES = 1_000_000  # a hand-written scenario is a few kB


@dataclasses.dataclass(frozen=True, eq=False)
class Task:
    """Privileged knowledge about an episode, for scripted controllers.

    A learning agent sees only the observation; a scripted controller such as the paper's may
    also be given this, and the comparison states which controllers used it.

    Attributes:
        reference: the reference trajectory, sampled every ``control_dt``.
        obstacles: the static obstacles (``obstacles.polygons``: (N, 2) vertices [m]).
        robot: the *nominal* robot parameters (may differ from the simulated robot).
        initial_pose: (x, y, theta) at t = 0 [m, m, rad].
        control_dt: Ts [s].
        arena: (x_min, x_max, y_min, y_max) [m]; leaving it ends the episode.
    """

    reference: Reference
    obstacles: ObstacleMap
    robot: RobotParams
    initial_pose: tuple[float, float, float]
    control_dt: float
    arena: tuple[float, float, float, float]


@dataclasses.dataclass(frozen=True, eq=False)
class Scenario:
    """A complete episode specification (see the module docstring for each field)."""

    reference: Reference
    obstacles: ObstacleMap
    initial_pose: tuple[float, float, float]
    disturbance: Disturbance
    robot: RobotParams
    nominal_robot: RobotParams
    control_dt: float

    def task(self, arena_margin: float) -> Task:
        """The privileged view, with the arena the reference's bounds plus ``arena_margin``."""
        x0, x1, y0, y1 = self.reference.bounds()
        px, py, _ = self.initial_pose
        for poly in self.obstacles.polygons:
            x0, x1 = min(x0, poly[:, 0].min()), max(x1, poly[:, 0].max())
            y0, y1 = min(y0, poly[:, 1].min()), max(y1, poly[:, 1].max())
        x0, x1, y0, y1 = min(x0, px), max(x1, px), min(y0, py), max(y1, py)
        m = arena_margin
        return Task(
            reference=self.reference,
            obstacles=self.obstacles,
            robot=self.nominal_robot,
            initial_pose=self.initial_pose,
            control_dt=self.control_dt,
            arena=(float(x0 - m), float(x1 + m), float(y0 - m), float(y1 + m)),
        )


def parse_robot(value: RobotParams | Mapping[str, Any] | None, name: str) -> RobotParams:
    """A RobotParams from itself, a mapping of its fields, or None (the paper's robot)."""
    if value is None:
        return RobotParams()
    if isinstance(value, RobotParams):
        return value
    if not isinstance(value, Mapping):
        raise TypeError(f"{name} must be a RobotParams or a mapping of its fields, got {value!r}")
    allowed = [f.name for f in dataclasses.fields(RobotParams)]
    for key in value:
        if key not in allowed:
            raise ValueError(f"{name} has unknown field {key!r}; allowed: {allowed}")
    for key, item in value.items():
        # float(True) and float("0.65") used to be accepted; RobotParams checks the range.
        if not is_real(item):
            raise ValueError(f"{name}.{key} must be a number, got {item!r}{string_hint(item)}")
    return RobotParams(**value)


def parse_disturbance(value: Disturbance | Mapping[str, Any] | str | None) -> Disturbance:
    """A Disturbance from itself, a mode name, a mapping of its fields, or None (off)."""
    if value is None or value is False:
        return Disturbance.off()
    if isinstance(value, Disturbance):
        return value
    if isinstance(value, str):
        if value == "none":
            return Disturbance.off()
        if value not in DISTURBANCE_MODES:
            raise ValueError(f"disturbance must be one of {DISTURBANCE_MODES}, got {value!r}")
        return Disturbance(mode=value)  # type: ignore[arg-type]
    if not isinstance(value, Mapping):
        raise TypeError(
            f"disturbance must be a Disturbance, a mode name, a mapping or None, got {value!r}"
        )
    allowed = [f.name for f in dataclasses.fields(Disturbance)]
    for key in value:
        if key not in allowed:
            raise ValueError(f"disturbance has unknown field {key!r}; allowed: {allowed}")
    options = dict(value)
    if "amplitude" in options and is_real(options["amplitude"]):
        options["amplitude"] = (options["amplitude"], options["amplitude"])
    return Disturbance(**options)


def parse_obstacles(value: Sequence[Any] | ObstacleMap | None) -> ObstacleMap:
    """An ObstacleMap from a list of (N, 2) vertex arrays and/or rectangle mappings."""
    if value is None:
        return ObstacleMap()
    if isinstance(value, ObstacleMap):
        return value
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise TypeError(f"obstacles must be a list of (N, 2) vertex arrays, got {value!r}")
    if len(value) > MAX_OBSTACLES:  # before building any of them
        raise ValueError(
            f"obstacles: {len(value)} given, more than MAX_OBSTACLES = {MAX_OBSTACLES}"
        )
    polygons: list[Any] = []
    for i, item in enumerate(value):
        if isinstance(item, Mapping):
            options = dict(item)
            kind = options.pop("type", None)
            if kind != "rectangle":
                raise ValueError(f"obstacles[{i}]: type must be 'rectangle', got {kind!r}")
            unknown = set(options) - {"center", "size", "angle"}
            if unknown:
                raise ValueError(
                    f"obstacles[{i}] has unknown field(s) {sorted(unknown)}; "
                    "allowed: ['center', 'size', 'angle']"
                )
            # A missing key used to escape as a bare KeyError and a bad size as a ValueError
            # that did not say which obstacle: name the index in both.
            missing = {"center", "size"} - set(options)
            if missing:
                raise ValueError(
                    f"obstacles[{i}]: a rectangle needs {sorted(missing)}, got {item!r}"
                )
            # Each field checked by name: a 3-item center used to fail in numpy's broadcasting,
            # and YAML's `angle: yes` was read as 1 rad.
            center = real_numbers(f"obstacles[{i}].center", options["center"], 2, "x [m], y [m]")
            size = real_numbers(f"obstacles[{i}].size", options["size"], 2, "length, width [m]")
            angle = real_number(f"obstacles[{i}].angle", options.get("angle", 0.0), unit=" [rad]")
            try:
                polygons.append(rectangle(center, size, angle))
            except ValueError as error:
                raise ValueError(f"obstacles[{i}]: {error}") from error
        else:
            polygons.append(item)
    return ObstacleMap(polygons)


def _parse_pose(value: Sequence[float], name: str) -> tuple[float, float, float]:
    # A string is a sequence too: "123" used to be the pose (1, 2, 3).
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__"):
        raise TypeError(f"{name} must be (x, y, theta) numbers, got {value!r}")
    items = tuple(value)
    strings = [v for v in items if not is_real(v)]
    if strings:
        raise TypeError(
            f"{name} must be (x, y, theta) numbers, got {value!r}{string_hint(strings[0])}"
        )
    pose = tuple(float(v) for v in items)
    if len(pose) != 3 or not all(math.isfinite(p) for p in pose):
        raise ValueError(f"{name} must be three finite numbers (x, y, theta), got {value!r}")
    return pose[0], pose[1], pose[2]


def build_scenario(
    trajectory: str | Mapping[str, Any] | Reference = "lemniscate",
    obstacles: Sequence[Any] | ObstacleMap | None = None,
    initial_pose: Sequence[float] | None = None,
    disturbance: Disturbance | Mapping[str, Any] | str | None = "velocity",
    robot: RobotParams | Mapping[str, Any] | None = None,
    nominal_robot: RobotParams | Mapping[str, Any] | None = None,
    control_dt: float = 0.5,
) -> Scenario:
    """Validate keyword arguments into a :class:`Scenario` (see the module docstring).

    Raises:
        ValueError / TypeError: naming the field, the value and what is allowed; among them a
            non-positive control period and a start pose whose footprint touches an obstacle.
    """
    # Numpy scalars are periods too (np.float32 used to be rejected); a bool is not one.
    control_dt = real_number("control_dt", control_dt, "> 0", " [s]")
    reference = make_reference(trajectory, control_dt)
    obstacle_map = parse_obstacles(obstacles)
    true_robot = parse_robot(robot, "robot")
    told_robot = (
        true_robot if nominal_robot is None else parse_robot(nominal_robot, "nominal_robot")
    )
    pose = reference.pose(0) if initial_pose is None else _parse_pose(initial_pose, "initial_pose")
    clearance = obstacle_map.clearance(pose[0], pose[1], true_robot.footprint_radius)
    if clearance <= 0.0:
        raise ValueError(
            f"initial_pose {pose} puts the robot's footprint (radius "
            f"{true_robot.footprint_radius} m) inside one of the obstacles (clearance "
            f"{clearance:.3f} m); start it outside every obstacle"
        )
    return Scenario(
        reference=reference,
        obstacles=obstacle_map,
        initial_pose=pose,
        disturbance=parse_disturbance(disturbance),
        robot=true_robot,
        nominal_robot=told_robot,
        control_dt=control_dt,
    )


def load_scenario_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a scenario YAML file into keyword arguments for :func:`build_scenario`.

    The result may also hold ``action_mode``, which is ``TrackingEnv``'s, not
    :func:`build_scenario`'s.

    Raises:
        ValueError: the file is larger than :data:`MAX_SCENARIO_FILE_BYTES`, is not UTF-8 text,
            cannot be parsed or gives a key twice (with its line and column), is not a mapping,
            or has an unknown key; every message names the file.
        ImportError: PyYAML is not installed (``pip install gym-cnc[yaml]``).
    """
    try:
        import yaml
    except ImportError as error:  # pragma: no cover - depends on the install
        raise ImportError("scenario files need PyYAML: pip install 'gym-cnc[yaml]'") from error
    name = os.fspath(path)
    with open(path, "rb") as handle:
        raw = handle.read(MAX_SCENARIO_FILE_BYTES + 1)  # a stream need not have a size
    if len(raw) > MAX_SCENARIO_FILE_BYTES:
        raise ValueError(
            f"scenario file {name!r} is larger than MAX_SCENARIO_FILE_BYTES = "
            f"{MAX_SCENARIO_FILE_BYTES} bytes"
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ValueError(
            f"scenario file {name!r} is not UTF-8 text (byte {error.start}: {error.reason}); "
            "a scenario file is YAML"
        ) from None
    try:
        data = yaml.load(text, Loader=_loader_class())  # a SafeLoader subclass: safe
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "unknown position"
        raise ValueError(
            f"cannot parse scenario file {name!r} at {where}: {error.problem or error}"
        ) from error
    except yaml.YAMLError as error:
        raise ValueError(f"cannot parse scenario file {name!r}: {error}") from error
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ValueError(
            f"scenario file {name!r} must hold a mapping of {list(FILE_KEYS)}, "
            f"got {type(data).__name__}"
        )
    unknown = [k for k in data if k not in FILE_KEYS]
    if unknown:
        raise ValueError(
            f"scenario file {name!r} has unknown key(s) {unknown}; allowed: {list(FILE_KEYS)}"
        )
    return data


@functools.cache
def _loader_class() -> Any:
    """PyYAML's safe loader (its C parser where there is one) that refuses a repeated key.

    PyYAML keeps the last of two equal keys without a word, so ``control_dt`` given twice was
    silently the second value.
    """
    import yaml

    class Loader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
        def construct_mapping(self, node: Any, deep: bool = False) -> Any:
            if isinstance(node, yaml.MappingNode):
                first: dict[Any, Any] = {}  # key -> where it was first given
                for key_node, _ in node.value:
                    if key_node.tag == "tag:yaml.org,2002:merge":
                        continue  # a mapping merged in with << may be overridden
                    key = self.construct_object(key_node, deep=deep)
                    try:
                        given = first.get(key)
                    except TypeError:  # an unhashable key: the base class refuses it
                        continue
                    if given is not None:
                        raise yaml.constructor.ConstructorError(
                            "while constructing a mapping",
                            node.start_mark,
                            f"key {key!r} given twice (first on line {given.line + 1}); "
                            "give each key once",
                            key_node.start_mark,
                        )
                    first[key] = key_node.start_mark
            return super().construct_mapping(node, deep=deep)

    return Loader
