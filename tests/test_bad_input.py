"""Every input that used to be accepted wrongly, or refused with an unclear error (issue #12).

Each test is one reproducer: the input, and the error that now names the field and what was
expected (or, for a value that is valid, the behaviour it must keep).
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import gym_cnc
from gym_cnc.env import MAX_OBSERVATION_BOUND, TrackingEnv
from gym_cnc.obstacles import MAX_OBSTACLES, ObstacleMap
from gym_cnc.random_env import RandomTrackingEnv
from gym_cnc.rewards import RewardWeights
from gym_cnc.scenario import MAX_SCENARIO_FILE_BYTES, load_scenario_file
from gym_cnc.trajectories import MAX_EPISODE_STEPS
from gym_cnc.vector import TrackingVectorEnv

OBSTACLE = gym_cnc.PAPER_OBSTACLES["lemniscate"].tolist()
YAML_HINT = "YAML 1.1 reads a number with an exponent but no dot"


def scenario_file(tmp_path: Path, text: str | bytes, name: str = "scenario.yaml") -> str:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return str(path)


# -- inputs that were accepted and gave wrong behaviour --------------------------------------


def test_infinite_sensor_range_is_refused() -> None:
    # It gave NaN range readings, outside observation_space.
    with pytest.raises(
        ValueError, match=r"sensor_range must be a finite number > 0 \[m\], got inf"
    ):
        TrackingEnv(obstacles=[OBSTACLE], sensor_range=math.inf)
    with pytest.raises(ValueError, match="sensor_range"):
        TrackingEnv(sensor_range=5e-324)  # 1 / range is inf
    with pytest.raises(ValueError, match=r"sensor_range.*True"):
        TrackingEnv(sensor_range=True)


@pytest.mark.parametrize("angle", [math.nan, math.inf, -math.inf, "0.5", True, None])
def test_non_finite_or_non_numeric_sensor_angles_are_refused(angle: Any) -> None:
    # NaN read 0.0 everywhere; inf failed at reset with "math domain error".
    with pytest.raises(ValueError, match=r"sensor_angles\[0\] must be a finite number"):
        TrackingEnv(obstacles=[OBSTACLE], sensor_angles=[angle] * 5)


def test_sensor_angles_must_be_a_list() -> None:
    with pytest.raises(TypeError, match="sensor_angles must be a list"):
        TrackingEnv(sensor_angles="0.5")  # type: ignore[arg-type]


@pytest.mark.parametrize("value", ["false", "true", 0, 1, None, np.float64(1.0)])
def test_terminate_on_collision_must_be_a_bool(value: Any) -> None:
    # "false" was a non-empty string, hence True.
    with pytest.raises(ValueError, match=r"terminate_on_collision must be True or False"):
        TrackingEnv(terminate_on_collision=value)
    assert TrackingEnv(terminate_on_collision=np.bool_(False)).terminate_on_collision is False


@pytest.mark.parametrize("field", ["mass", "inertia", "torque_limit"])
@pytest.mark.parametrize("value", [True, False, "0.65"])
def test_robot_fields_refuse_bools_and_strings(field: str, value: Any) -> None:
    # {"mass": True} was a 1 kg robot, {"mass": "0.65"} a 0.65 kg one.
    with pytest.raises(ValueError, match=rf"robot\.{field} must be a number, got {value!r}"):
        TrackingEnv(robot={field: value})
    with pytest.raises(ValueError, match=rf"nominal_robot\.{field}"):
        TrackingEnv(nominal_robot={field: value})


def test_yaml_yes_is_not_an_angle(tmp_path: Path) -> None:
    path = scenario_file(
        tmp_path,
        "obstacles:\n  - {type: rectangle, center: [3, 3], size: [0.1, 0.1], angle: yes}\n",
    )
    with pytest.raises(ValueError, match=r"obstacles\[0\]\.angle must be a finite number.*True"):
        TrackingEnv(scenario=path)


def test_yaml_yes_is_not_a_vertex(tmp_path: Path) -> None:
    path = scenario_file(tmp_path, "obstacles:\n  - [[3, 3], [4, yes], [3, 4]]\n")
    with pytest.raises(TypeError, match=r"obstacles\[0\] must be an \(N, 2\) array of numbers"):
        TrackingEnv(scenario=path)


def test_duplicate_yaml_keys_are_refused_with_key_and_line(tmp_path: Path) -> None:
    # The last one used to win silently.
    path = scenario_file(tmp_path, "control_dt: 0.5\ntrajectory: square\ncontrol_dt: 0.25\n")
    with pytest.raises(
        ValueError, match=r"scenario\.yaml.*line 3.*'control_dt' given twice \(first on line 1\)"
    ):
        TrackingEnv(scenario=path)
    nested = scenario_file(tmp_path, "trajectory: {type: circle, radius: 0.5, radius: 0.6}\n")
    with pytest.raises(ValueError, match="'radius' given twice"):
        load_scenario_file(nested)


def test_yaml_merge_keys_may_still_be_overridden(tmp_path: Path) -> None:
    path = scenario_file(
        tmp_path,
        "robot: &r {mass: 0.65, inertia: 0.36}\nnominal_robot: {<<: *r, mass: 0.7}\n",
    )
    assert load_scenario_file(path)["nominal_robot"] == {"mass": 0.7, "inertia": 0.36}


@pytest.mark.parametrize(
    "action",
    ["01", b"\x01\x02", {0.5, 0.2}, np.array([1 + 1j, 0.0]), [1 + 2j, 0.0], [True, False],
     np.array(["1", "0"]), np.zeros(3), np.zeros((1, 2)), None, 0.5],
)  # fmt: skip
def test_actions_must_be_two_real_numbers(action: Any) -> None:
    # "01" was (0, 1), bytes their codes, a set its iteration order, complex its real part.
    env = TrackingEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be two numbers .*real numbers of shape"):
        env.step(action)


@pytest.mark.parametrize("action", [(0.25, -0.5), [0.25, -0.5], np.array([0.25, -0.5])])
def test_valid_actions_of_any_real_dtype_are_the_same_action(action: Any) -> None:
    reference = TrackingEnv()
    reference.reset(seed=0)
    expected = reference.step(np.array([0.25, -0.5], dtype=np.float32))[0]
    env = TrackingEnv()
    env.reset(seed=0)
    np.testing.assert_array_equal(env.step(action)[0], expected)
    ints = TrackingEnv()
    ints.reset(seed=0)
    assert ints.step(np.array([1, -1]))[0][8:10].tolist() == [1.0, -1.0]


@pytest.mark.parametrize(
    "actions",
    [np.array([["1", "0"], ["0", "1"]]), np.full((2, 2), 1j), [[True, False], [False, True]],
     np.zeros((2, 2), dtype=object), "0101"],
)  # fmt: skip
def test_vector_actions_must_be_real_numbers(actions: Any) -> None:
    envs = TrackingVectorEnv(num_envs=2)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must be an array of shape \(2, 2\)"):
        envs.step(actions)


@pytest.mark.parametrize("pose", ["123", b"123", {"x": 1, "y": 2, "theta": 3}, (1.0, "2", 3.0)])
def test_initial_pose_must_be_three_numbers(pose: Any) -> None:
    # "123" was the pose (1, 2, 3).
    with pytest.raises(TypeError, match=r"initial_pose must be \(x, y, theta\) numbers"):
        TrackingEnv(initial_pose=pose)


def test_unordered_collections_are_not_number_pairs() -> None:
    # A set's iteration order would decide which number is which.
    with pytest.raises(TypeError, match=r"Disturbance\.amplitude must be two numbers"):
        TrackingEnv(disturbance={"amplitude": {0.01, 0.02}})
    with pytest.raises(TypeError, match=r"EpisodeRandomization\.start_offset"):
        TrackingEnv(randomize={"start_offset": {0.0, 0.1, 0.2}})
    with pytest.raises(ValueError, match=r"obstacles\[0\]\.center"):
        TrackingEnv(obstacles=[{"type": "rectangle", "center": {3.0, 4.0}, "size": [0.1, 0.1]}])


def test_integer_arguments_are_not_truncated() -> None:
    with pytest.raises(ValueError, match=r"preview_steps\[0\] must be an integer >= 1, got 1\.5"):
        TrackingEnv(preview_steps=[1.5])
    with pytest.raises(ValueError, match=r"preview_steps\[1\].*True"):
        TrackingEnv(preview_steps=[1, True])
    with pytest.raises(TypeError, match="preview_steps must be a list"):
        TrackingEnv(preview_steps=3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"quadrature_panels must be an integer in \[1, 1000\]"):
        TrackingEnv(quadrature_panels=1.7)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="quadrature_panels"):
        TrackingEnv(quadrature_panels=10**9)
    with pytest.raises(ValueError, match="max_obstacles"):
        RandomTrackingEnv(max_obstacles=True)
    assert TrackingEnv(
        preview_steps=np.array([1, 3]), quadrature_panels=np.int64(2)
    ).preview_steps == (
        1,
        3,
    )


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"robot": {"mass": 1e-300}}, "robot.mass"),
        ({"robot": {"torque_limit": 1e300}}, "robot.torque_limit"),
        ({"robot": {"inertia": 1e-300}}, "robot.inertia"),
        ({"robot": {"mass": 1e-3, "torque_limit": 1e3}}, "robot.mass"),
        ({"disturbance": {"amplitude": 1e300}}, "disturbance"),
        ({"disturbance": {"mode": "torque", "amplitude": 1e300}}, "disturbance"),
        ({"arena_margin": 1e300}, "arena_margin"),
        ({"initial_pose": (1e300, 0.0, 0.0)}, "initial_pose"),
        ({"trajectory": {"type": "circle", "radius": 1e12}}, "trajectory"),
    ],
)
def test_parameters_implying_a_huge_bound_are_refused(kwargs: dict[str, Any], field: str) -> None:
    # The observations, and observation_space's bound, used to become inf.
    with pytest.raises(ValueError, match="MAX_OBSERVATION_BOUND") as info:
        TrackingEnv(**kwargs)
    assert field in str(info.value)


def test_robot_whose_gains_overflow_is_refused() -> None:
    with pytest.raises(ValueError, match=r"RobotParams: 1 / \(mass · wheel_radius\)"):
        TrackingEnv(robot={"mass": 1e-200, "wheel_radius": 1e-200})


def test_disturbance_frequency_that_overflows_is_refused() -> None:
    with pytest.raises(ValueError, match=r"disturbance\.frequency"):
        TrackingEnv(disturbance={"frequency": 1e308})


def test_the_bound_counts_a_torque_disturbance() -> None:
    # The speed reachable at full torque grows with the disturbance's torque.
    plain = TrackingEnv(disturbance="none").observation_space.high[6]
    disturbed = TrackingEnv(disturbance={"mode": "torque", "amplitude": 0.25}).observation_space
    assert disturbed.high[6] == pytest.approx(2 * plain, rel=1e-3)
    assert MAX_OBSERVATION_BOUND == 1e9


def test_a_trajectory_whose_speed_overflows_is_named() -> None:
    with pytest.raises(ValueError, match=r"trajectory 'circle': its speed v_r .* not finite"):
        TrackingEnv(trajectory={"type": "circle", "radius": 1e300})


def test_an_episode_too_long_to_allocate_is_refused_before_allocating() -> None:
    # control_dt = 1e-9 used to fail with MemoryError (373 GiB).
    with pytest.raises(ValueError, match=r"MAX_EPISODE_STEPS = 100000") as info:
        TrackingEnv(control_dt=1e-9)
    assert "control_dt" in str(info.value) and "duration" in str(info.value)
    with pytest.raises(ValueError, match="MAX_EPISODE_STEPS"):
        TrackingEnv(control_dt=1e-320)  # duration / dt overflows
    steps = TrackingEnv(
        trajectory={"type": "lemniscate", "duration": MAX_EPISODE_STEPS * 0.5}
    ).scenario.reference.num_samples
    assert steps == MAX_EPISODE_STEPS + 1


def test_scenario_file_size_is_limited(tmp_path: Path) -> None:
    # The limit bounds the parsing time, which grows with the file's size.
    path = scenario_file(tmp_path, "# " + "x" * MAX_SCENARIO_FILE_BYTES + "\n", name="big.yaml")
    with pytest.raises(ValueError, match=r"big\.yaml.*larger than MAX_SCENARIO_FILE_BYTES"):
        TrackingEnv(scenario=path)


def test_obstacle_count_is_limited(tmp_path: Path) -> None:
    # 200 000 obstacles ran for more than 300 s.
    many = [
        [[10.0 * i, 5.0], [10.0 * i + 1, 5.0], [10.0 * i, 6.0]] for i in range(MAX_OBSTACLES + 1)
    ]
    with pytest.raises(ValueError, match=r"obstacles: 1001 given, more than MAX_OBSTACLES = 1000"):
        TrackingEnv(obstacles=many)
    with pytest.raises(ValueError, match="MAX_OBSTACLES"):
        ObstacleMap(many)
    with pytest.raises(ValueError, match="MAX_OBSTACLE_VERTICES"):
        ObstacleMap([[[math.cos(t), math.sin(t)] for t in np.linspace(0, 6.28, 10_002)[:-1]]])
    text = "obstacles:\n" + "".join(
        f"  - [[{10 * i}, 5], [{10 * i + 1}, 5], [{10 * i}, 6]]\n" for i in range(MAX_OBSTACLES + 1)
    )
    with pytest.raises(ValueError, match="MAX_OBSTACLES"):
        TrackingEnv(scenario=scenario_file(tmp_path, text))


# -- errors that did not say what was wrong --------------------------------------------------


@pytest.mark.parametrize("env_id", ["gym_cnc/Tracking-v0", "gym_cnc/Square-v0"])
def test_stepping_after_truncation_says_to_reset(env_id: str) -> None:
    # It raised IndexError: list index out of range.
    env = gym.make(env_id, disable_env_checker=True)
    env.reset(seed=0)
    truncated = False
    while not truncated:
        *_, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
        assert not terminated
    with pytest.raises(RuntimeError, match=r"episode has ended.*call reset\(\)"):
        env.unwrapped.step(np.zeros(2, dtype=np.float32))
    env.reset(seed=0)
    env.step(np.zeros(2, dtype=np.float32))  # and reset() makes it steppable again


def test_stepping_before_reset_is_refused_by_gym_make() -> None:
    env = gym.make("gym_cnc/Lemniscate-v0")
    with pytest.raises(gym.error.ResetNeeded, match="reset"):
        env.step(np.zeros(2, dtype=np.float32))


@pytest.mark.parametrize("env_class", [TrackingEnv, RandomTrackingEnv])
def test_stepping_a_bare_env_before_reset_says_to_reset(env_class: type[TrackingEnv]) -> None:
    # Without gym.make's OrderEnforcing it stepped from the initial pose, with a step index
    # and an episode that reset() had never started (issue #12).
    env = env_class()
    with pytest.raises(RuntimeError, match=r"before the first reset\(\): call reset\(\)"):
        env.step(np.zeros(2, dtype=np.float32))
    env.reset(seed=0)
    *_, info = env.step(np.zeros(2, dtype=np.float32))
    assert info["time"] == env.scenario.control_dt
    env.reset(seed=1)  # and later resets keep it steppable
    env.step(np.zeros(2, dtype=np.float32))


@pytest.mark.parametrize("field", list(RewardWeights.__dataclass_fields__))
@pytest.mark.parametrize("flag", [True, False, np.True_])
def test_a_bool_reward_weight_is_refused(field: str, flag: Any) -> None:
    # True was read as the weight 1.0 and False as 0, unlike every other number of the
    # package (gym_cnc.validation).
    with pytest.raises(ValueError, match=rf"RewardWeights\.{field} must be a finite number"):
        RewardWeights(**{field: flag})
    with pytest.raises(ValueError, match=rf"reward_weights\.{field}"):
        TrackingEnv(reward_weights={field: flag})
    assert getattr(RewardWeights(**{field: 1}), field) == 1  # an int is still a number


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("control_dt: 1e-7\n", "control_dt"),
        ("trajectory: {type: lemniscate, duration: 1e400}\n", "lemniscate: duration"),
        ("robot: {mass: 1e-1}\n", r"robot\.mass"),
        ("disturbance: {amplitude: [1e-2, 1e-2]}\n", r"Disturbance\.amplitude"),
    ],
)
def test_yaml_numbers_read_as_strings_say_why(tmp_path: Path, text: str, field: str) -> None:
    with pytest.raises((ValueError, TypeError), match=rf"{field}.*{YAML_HINT}.*1\.0e-7"):
        TrackingEnv(scenario=scenario_file(tmp_path, text))


def test_yaml_numbers_with_a_dot_are_numbers(tmp_path: Path) -> None:
    path = scenario_file(tmp_path, "control_dt: 2.5e-1\ntrajectory: square\n")
    assert TrackingEnv(scenario=path).scenario.control_dt == 0.25


@pytest.mark.parametrize(
    ("trajectory", "match"),
    [
        ({"type": "circle", "radius": "0.5"}, r"circle: radius must be a finite number.*'0\.5'"),
        ({"type": "circle", "laps": True}, "circle: laps"),
        ({"type": "circle", "center": [0, 0, 0]}, r"circle: center must be 2 finite numbers"),
        ({"type": "square", "side": "1"}, "square: side"),
        ({"type": "lemniscate", "amplitude": [1, "a"]}, "lemniscate: amplitude"),
        ({"type": "figure_eight", "size": None}, "figure_eight: size"),
        ({"type": "spiral", "turns": "2"}, "spiral: turns"),
        ({"type": "spiral", "duration": True}, "spiral: duration"),
    ],
)
def test_trajectory_arguments_are_named(trajectory: dict[str, Any], match: str) -> None:
    # A string radius failed with "'>' not supported between 'str' and 'int'".
    with pytest.raises(ValueError, match=match):
        TrackingEnv(trajectory=trajectory)


def test_waypoints_refuse_strings() -> None:
    with pytest.raises(ValueError, match="waypoints must be"):
        TrackingEnv(trajectory={"type": "waypoints", "points": [["0", 0, 0], [1, 1, 0]]})


@pytest.mark.parametrize(
    ("rectangle", "match"),
    [
        ({"center": [1, 2, 3], "size": [0.1, 0.1]}, r"obstacles\[0\]\.center must be 2 finite"),
        ({"center": "12", "size": [0.1, 0.1]}, r"obstacles\[0\]\.center"),
        ({"center": [3, 3], "size": [0.1]}, r"obstacles\[0\]\.size must be 2 finite"),
        ({"center": [3, 3], "size": [0.1, "0.1"]}, r"obstacles\[0\]\.size"),
        ({"center": [3, 3], "size": [0.1, 0.1], "angle": "0"}, r"obstacles\[0\]\.angle"),
    ],
)
def test_rectangle_fields_are_named(rectangle: dict[str, Any], match: str) -> None:
    # A 3-item center failed with a numpy broadcast error.
    with pytest.raises(ValueError, match=match):
        TrackingEnv(obstacles=[{"type": "rectangle", **rectangle}])


@pytest.mark.parametrize(
    "content", [b"\xff\xfe\x00\x01\x02", "control_dt: 0.5 # \xe9\n".encode("latin-1")]
)
def test_a_scenario_file_that_is_not_utf8_is_named(tmp_path: Path, content: bytes) -> None:
    # It raised UnicodeDecodeError without the path.
    path = scenario_file(tmp_path, content, name="binary.yaml")
    with pytest.raises(ValueError, match=r"binary\.yaml.*not UTF-8 text"):
        TrackingEnv(scenario=path)


def test_gym_make_with_the_module_prefix_imports_the_package() -> None:
    # "gym_cnc:gym_cnc/Lemniscate-v0" imports gym_cnc itself, so it works without the import
    # (in a fresh interpreter: this one has imported gym_cnc already).
    import subprocess
    import sys

    code = (
        "import gymnasium as gym, sys\n"
        "env = gym.make('gym_cnc:gym_cnc/Lemniscate-v0')\n"
        "assert 'gym_cnc' in sys.modules and env.reset(seed=0)[0].shape == (21,)\n"
        "print(env.spec.id)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "gym_cnc/Lemniscate-v0"


# -- trained-model artefacts that are corrupt ------------------------------------------------

needs_sb3 = pytest.mark.skipif(
    importlib.util.find_spec("stable_baselines3") is None, reason="needs gym-cnc[baselines]"
)
SHIPPED = Path(__file__).resolve().parent.parent / "baselines/models/ppo/Lemniscate-v0/seed0"
SHIPPED_SAC = Path(__file__).resolve().parent.parent / "baselines/models/sac/Lemniscate-v0/seed0"


def model_copy(tmp_path: Path, source: Path = SHIPPED) -> Path:
    import shutil

    target = tmp_path / "model"
    shutil.copytree(source, target)
    return target


def load(model_dir: Path, algo: str = "ppo") -> Any:
    from baselines.rl.policy import SB3Policy

    env = gym.make("gym_cnc/Lemniscate-v0")
    return SB3Policy(model_dir, algo=algo, observation_space=env.observation_space)


@needs_sb3
@pytest.mark.parametrize(
    "corrupt",
    [
        lambda raw: raw[: len(raw) // 2],  # BadZipFile
        lambda raw: b"",  # EOFError
        lambda raw: raw[:10],
    ],
)
def test_a_truncated_obs_norm_names_the_file(tmp_path: Path, corrupt: Any) -> None:
    model = model_copy(tmp_path)
    path = model / "obs_norm.npz"
    path.write_bytes(corrupt(path.read_bytes()))
    with pytest.raises(ValueError, match=r"obs_norm\.npz: not normalisation statistics"):
        load(model)


@needs_sb3
@pytest.mark.parametrize(
    ("arrays", "match"),
    [
        ({"mean": np.zeros(21), "var": np.ones(21)}, "not normalisation statistics"),  # KeyError
        ({"mean": np.zeros(21), "var": -np.ones(21), "clip": 10.0, "epsilon": 1e-8}, "var >= 0"),
        ({"mean": np.zeros(21), "var": np.ones(21), "clip": np.nan, "epsilon": 1e-8}, "clip > 0"),
        ({"mean": np.full(21, np.nan), "var": np.ones(21), "clip": 1.0, "epsilon": 0.0}, "finite"),
        ({"mean": np.zeros(21), "var": np.ones(21), "clip": [1.0, 2.0], "epsilon": 0.0}, "single"),
    ],
)
def test_wrong_obs_norm_statistics_name_the_file(
    tmp_path: Path, arrays: dict[str, Any], match: str
) -> None:
    model = model_copy(tmp_path)
    np.savez(model / "obs_norm.npz", **arrays)
    with pytest.raises(ValueError, match=rf"obs_norm\.npz: .*{match}"):
        load(model)


@needs_sb3
@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"{not json", "not valid JSON"),  # JSONDecodeError
        (b"\xff\xfe{}", "not valid JSON"),  # UnicodeDecodeError
        (b"[1, 2]", "expected a JSON object"),
        (b'{"args": [1]}', "'args' must be a JSON object"),
        (b'{"run": [1]}', "'run' must be a JSON object"),
        (b'{"run": {"env_kwargs": 3}}', "'run.env_kwargs' must be a JSON object"),
        (b'{"run": {"env_kwargs": {"action_mode": 3}}}', "'run.env_kwargs.action_mode'"),
    ],
)
def test_an_invalid_metadata_json_names_the_file(
    tmp_path: Path, content: bytes, match: str
) -> None:
    model = model_copy(tmp_path)
    (model / "metadata.json").write_bytes(content)
    with pytest.raises(ValueError, match=rf"metadata\.json: {match}"):
        load(model)


@needs_sb3
@pytest.mark.parametrize(
    ("source", "saved", "asked"),
    [("ppo", "ppo", "sac"), ("ppo", "ppo", "td3"), ("sac", "sac", "ppo")],
)
def test_a_model_of_another_algorithm_is_named(
    tmp_path: Path, source: str, saved: str, asked: str
) -> None:
    # A PPO zip where SAC was expected failed with "'ActorCriticPolicy' object has no
    # attribute 'actor'" (the metadata, which would say so, removed or wrong).
    model = model_copy(tmp_path, SHIPPED if source == "ppo" else SHIPPED_SAC)
    (model / "metadata.json").unlink()
    with pytest.raises(ValueError, match=rf"model\.zip: a {saved} model .*not a {asked} model"):
        load(model, algo=asked)


def test_an_rl_policy_without_stable_baselines3_names_the_extra(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import sys

    from baselines.policies import make_policy

    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # as on a core install
    env = gym.make("gym_cnc/Lemniscate-v0")
    with pytest.raises(ModuleNotFoundError, match=r'sac policy needs .*"gym-cnc\[baselines\]"'):
        make_policy("sac", env)
