"""Tests for gym_cnc.scenario: keyword validation, disturbance parsing and scenario files."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from gym_cnc.dynamics import Disturbance, RobotParams
from gym_cnc.obstacles import ObstacleMap
from gym_cnc.scenario import (
    SCENARIO_KEYS,
    build_scenario,
    load_scenario_file,
    parse_disturbance,
    parse_obstacles,
    parse_robot,
)
from gym_cnc.trajectories import square


def write(tmp_path: Path, text: str, name: str = "scenario.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------------
# build_scenario


def test_defaults_are_the_papers_lemniscate_with_velocity_disturbance() -> None:
    s = build_scenario()
    assert s.reference.name == "lemniscate"
    assert s.reference.num_samples == 101
    assert s.control_dt == 0.5
    assert len(s.obstacles) == 0
    assert s.disturbance == Disturbance()
    assert s.disturbance.mode == "velocity"
    assert s.robot == RobotParams()
    assert s.nominal_robot is s.robot
    # Without an initial pose the robot starts on the reference's first pose.
    assert s.initial_pose == s.reference.pose(0)


def test_build_scenario_with_every_field() -> None:
    s = build_scenario(
        trajectory={"type": "circle", "radius": 0.4},
        obstacles=[
            [[1.2, 0.95], [1.35, 0.95], [1.35, 1.05], [1.2, 1.05]],
            {"type": "rectangle", "center": [0.5, 0.0], "size": [0.15, 0.1], "angle": 0.2},
        ],
        initial_pose=[0.0, -0.1, 0.0],
        disturbance={"mode": "torque", "amplitude": 0.02},
        robot={"mass": 0.7},
        nominal_robot={"mass": 0.65},
        control_dt=0.25,
    )
    assert s.control_dt == 0.25
    assert s.reference.dt == 0.25
    assert len(s.obstacles) == 2
    assert s.initial_pose == (0.0, -0.1, 0.0)
    assert s.disturbance == Disturbance("torque", (0.02, 0.02))
    assert s.robot.mass == 0.7
    assert s.nominal_robot.mass == 0.65
    assert s.robot.inertia == s.nominal_robot.inertia == 0.36


def test_task_reports_the_nominal_robot_and_an_arena_around_everything() -> None:
    s = build_scenario(
        trajectory="square",
        obstacles=[{"type": "rectangle", "center": [2.0, 0.5], "size": [0.2, 0.2]}],
        initial_pose=(0.0, -0.3, 0.0),
        robot={"mass": 1.0},
        nominal_robot={"mass": 0.5},
    )
    task = s.task(arena_margin=0.5)
    assert task.robot.mass == 0.5
    assert task.reference is s.reference
    assert task.obstacles is s.obstacles
    assert task.initial_pose == (0.0, -0.3, 0.0)
    assert task.control_dt == 0.5
    # Square 0..1 × 0..1, obstacle up to x = 2.1, start at y = -0.3; plus 0.5 m.
    assert task.arena == pytest.approx((-0.5, 2.6, -0.8, 1.5))


@pytest.mark.parametrize("control_dt", [0.0, -0.5, math.nan, math.inf, "0.5", None, True])
def test_non_positive_control_dt_is_rejected(control_dt: object) -> None:
    with pytest.raises(ValueError, match="control_dt"):
        build_scenario(control_dt=control_dt)  # type: ignore[arg-type]


def test_numpy_control_dt_is_accepted_as_a_float() -> None:
    s = build_scenario(trajectory="square", control_dt=np.float32(0.5))  # type: ignore[arg-type]
    assert type(s.control_dt) is float and s.control_dt == 0.5
    assert s.reference.num_samples == 65


def test_start_pose_inside_an_obstacle_names_initial_pose() -> None:
    obstacle = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    with pytest.raises(ValueError, match="initial_pose"):
        build_scenario(trajectory="square", obstacles=[obstacle], initial_pose=(0.5, 0.5, 0.0))
    # Outside, but closer than the footprint radius (0.06 m): still a collision.
    with pytest.raises(ValueError, match=r"initial_pose.*radius 0\.06"):
        build_scenario(trajectory="square", obstacles=[obstacle], initial_pose=(1.05, 0.5, 0.0))
    # The default start, the reference's first pose, is checked too.
    with pytest.raises(ValueError, match="initial_pose"):
        build_scenario(
            trajectory="lemniscate",
            obstacles=[{"type": "rectangle", "center": [0.75, 0.0], "size": [0.1, 0.1]}],
        )
    ok = build_scenario(trajectory="square", obstacles=[obstacle], initial_pose=(1.07, 0.5, 0.0))
    assert ok.initial_pose == (1.07, 0.5, 0.0)


@pytest.mark.parametrize("pose", [(0.0, 0.0), (0.0, 0.0, 0.0, 0.0), (0.0, math.nan, 0.0)])
def test_bad_initial_pose_shape_or_values(pose: tuple[float, ...]) -> None:
    with pytest.raises(ValueError, match="initial_pose"):
        build_scenario(initial_pose=pose)


def test_non_numeric_initial_pose_is_a_type_error() -> None:
    with pytest.raises(TypeError, match="initial_pose"):
        build_scenario(initial_pose=("a", 0.0, 0.0))  # type: ignore[arg-type]


def test_unknown_robot_field_is_named() -> None:
    with pytest.raises(ValueError, match=r"robot has unknown field 'masss'.*'mass'"):
        build_scenario(robot={"masss": 1.0})
    with pytest.raises(ValueError, match="nominal_robot has unknown field 'size'"):
        build_scenario(nominal_robot={"size": 1.0})
    with pytest.raises(ValueError, match=r"RobotParams\.inertia"):
        build_scenario(robot={"inertia": -1.0})
    with pytest.raises(TypeError, match="robot"):
        build_scenario(robot=[0.65])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"robot\.mass must be a number, got 'heavy'"):
        build_scenario(robot={"mass": "heavy"})
    with pytest.raises(ValueError, match=r"nominal_robot\.inertia.*None"):
        build_scenario(nominal_robot={"inertia": None})


def test_parse_robot_variants() -> None:
    assert parse_robot(None, "robot") == RobotParams()
    params = RobotParams(mass=2.0)
    assert parse_robot(params, "robot") is params
    assert parse_robot({"wheel_radius": 0.05}, "robot") == RobotParams(wheel_radius=0.05)


@pytest.mark.parametrize(
    ("obstacles", "match"),
    [
        ([[[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 0], [1, 0]]], r"obstacles\[1\]"),
        ([[[3, 3], [4, 3], [4, 4]], [[0, 0], [2, 0], [1, 0.5], [2, 2], [0, 2]]], r"obstacles\[1\]"),
        ([{"type": "circle", "center": [0, 0]}], r"obstacles\[0\].*'rectangle'"),
        ([{"center": [0, 0], "size": [1, 1]}], r"obstacles\[0\].*type"),
        ([[[3, 3], [4, 3], [4, 4]], {"type": "rectangle", "size": [1, 1]}], r"obstacles\[1\]"),
        ([{"type": "rectangle", "center": [5, 5]}], r"obstacles\[0\].*size"),
        ([{"type": "rectangle", "center": [5, 5], "size": [1, -1]}], r"obstacles\[0\].*size"),
        ([{"type": "rectangle", "center": [5, 5], "size": [1, 1], "colour": 1}], r"obstacles\[0\]"),
        ([5.0], r"obstacles\[0\]"),
    ],
)
def test_bad_obstacles_name_the_index(obstacles: list, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        build_scenario(obstacles=obstacles)


def test_obstacles_must_be_a_list() -> None:
    with pytest.raises(TypeError, match="obstacles"):
        parse_obstacles("square")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="obstacles"):
        parse_obstacles(3)  # type: ignore[arg-type]
    m = ObstacleMap([[[5, 5], [6, 5], [6, 6]]])
    assert parse_obstacles(m) is m
    assert len(parse_obstacles(None)) == 0


def test_rectangle_obstacle_matches_geometry_rectangle() -> None:
    m = parse_obstacles([{"type": "rectangle", "center": [1, 2], "size": [0.4, 0.2]}])
    np.testing.assert_allclose(m.polygons[0], [[0.8, 1.9], [1.2, 1.9], [1.2, 2.1], [0.8, 2.1]])


def test_a_ready_reference_must_use_the_control_period() -> None:
    ref = square(dt=0.5)
    assert build_scenario(trajectory=ref).reference is ref
    with pytest.raises(ValueError, match="control_dt"):
        build_scenario(trajectory=ref, control_dt=0.25)


# ---------------------------------------------------------------------------------------------
# parse_disturbance


@pytest.mark.parametrize("value", [None, False, "none", Disturbance.off()])
def test_parse_disturbance_off(value: object) -> None:
    d = parse_disturbance(value)  # type: ignore[arg-type]
    assert not d.active


def test_parse_disturbance_variants() -> None:
    assert parse_disturbance("velocity") == Disturbance("velocity")
    assert parse_disturbance("torque") == Disturbance("torque")
    d = Disturbance("torque", (0.1, 0.2), 3.0)
    assert parse_disturbance(d) is d
    assert parse_disturbance({"mode": "torque", "amplitude": [0.1, 0.2], "frequency": 3.0}) == d
    assert parse_disturbance({"amplitude": 0.05}) == Disturbance("velocity", (0.05, 0.05))
    assert parse_disturbance({}) == Disturbance()
    assert not parse_disturbance({"mode": "none"}).active
    assert parse_disturbance({"phase": 1}) == Disturbance(phase=1.0)


def test_disturbance_phase_in_a_file(tmp_path: Path) -> None:
    path = write(tmp_path, "disturbance: {mode: torque, amplitude: 0.02, phase: 1.5}\n")
    s = build_scenario(**load_scenario_file(path))
    assert s.disturbance == Disturbance("torque", (0.02, 0.02), phase=1.5)


def test_parse_disturbance_errors() -> None:
    with pytest.raises(ValueError, match=r"'velocity', 'torque', 'none'.*'wind'"):
        parse_disturbance("wind")
    with pytest.raises(ValueError, match="wind"):
        parse_disturbance({"mode": "wind"})
    with pytest.raises(ValueError, match=r"unknown field 'offset'.*'phase'"):
        parse_disturbance({"offset": 1.0})
    with pytest.raises(ValueError, match=r"Disturbance\.phase.*'late'"):
        parse_disturbance({"phase": "late"})
    with pytest.raises(TypeError, match="disturbance"):
        parse_disturbance(0.01)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="amplitude"):
        parse_disturbance({"amplitude": [0.1, 0.2, 0.3]})


# ---------------------------------------------------------------------------------------------
# load_scenario_file


def test_valid_file_gives_keyword_arguments(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        """\
        control_dt: 0.5
        trajectory:
          type: lemniscate
          duration: 50.0
        obstacles:
          - [[1.2, 0.95], [1.35, 0.95], [1.35, 1.05], [1.2, 1.05]]
          - {type: rectangle, center: [0.5, 0.0], size: [0.15, 0.1], angle: 0.0}
        initial_pose: [0.75, -0.25, 1.5708]
        disturbance: {mode: velocity, amplitude: [0.01, 0.01], frequency: 2.0}
        robot: {mass: 0.65, inertia: 0.36}
        nominal_robot: {mass: 0.7}
        """,
    )
    kwargs = load_scenario_file(path)
    assert set(kwargs) == set(SCENARIO_KEYS)
    assert kwargs["control_dt"] == 0.5
    assert kwargs["trajectory"] == {"type": "lemniscate", "duration": 50.0}
    assert kwargs["initial_pose"] == [0.75, -0.25, 1.5708]
    s = build_scenario(**kwargs)
    assert s.reference.num_samples == 101
    assert len(s.obstacles) == 2
    assert s.initial_pose == (0.75, -0.25, 1.5708)
    assert s.disturbance == Disturbance()
    assert s.nominal_robot.mass == 0.7
    # A str path works as well as a Path.
    assert load_scenario_file(str(path)) == kwargs


def test_empty_file_is_an_empty_mapping(tmp_path: Path) -> None:
    assert load_scenario_file(write(tmp_path, "# nothing here\n")) == {}


def test_disturbance_none_in_a_file_turns_it_off(tmp_path: Path) -> None:
    for text in ("disturbance: none\n", "disturbance: null\n", "disturbance: off\n"):
        kwargs = load_scenario_file(write(tmp_path, text))
        assert not build_scenario(**kwargs).disturbance.active


def test_unknown_key_names_the_key_and_the_file(tmp_path: Path) -> None:
    path = write(tmp_path, "control_dt: 0.5\ntrajectroy: square\n", name="typo.yaml")
    with pytest.raises(ValueError, match="trajectroy") as info:
        load_scenario_file(path)
    assert "typo.yaml" in str(info.value)
    assert "trajectory" in str(info.value)  # the allowed keys are listed


def test_yaml_syntax_error_names_the_file_and_the_line(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        """\
        control_dt: 0.5
        trajectory: square
        obstacles: [[[0, 0], [1, 0], [1, 1]]
        initial_pose: [0, 0, 0]
        """,
        name="broken.yaml",
    )
    with pytest.raises(ValueError, match=r"broken\.yaml") as info:
        load_scenario_file(path)
    message = str(info.value)
    line = int(message.split("line ")[1].split(",")[0])
    assert line in (3, 4)  # where the unclosed bracket is noticed


def test_bad_indentation_names_the_line(tmp_path: Path) -> None:
    path = write(tmp_path, "control_dt: 0.5\n  trajectory: square\n", name="indent.yaml")
    with pytest.raises(ValueError, match=r"indent\.yaml.*line 2"):
        load_scenario_file(path)


@pytest.mark.parametrize(("text", "kind"), [("- a\n- b\n", "list"), ("just text\n", "str")])
def test_non_mapping_file_is_rejected(tmp_path: Path, text: str, kind: str) -> None:
    path = write(tmp_path, text, name="list.yaml")
    with pytest.raises(ValueError, match=rf"list\.yaml.*mapping.*got {kind}"):
        load_scenario_file(path)


def test_missing_file_raises_file_not_found(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        load_scenario_file(tmp_path / "absent.yaml")
