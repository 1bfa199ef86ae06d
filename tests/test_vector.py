"""The numpy vector env: step-for-step equal to single envs, spaces, seeding and bad input."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

import gym_cnc  # noqa: F401 - registers the ids
from gym_cnc.env import TrackingEnv
from gym_cnc.geometry import rectangle
from gym_cnc.random_env import RandomTrackingEnv
from gym_cnc.registration import ENV_IDS
from gym_cnc.rewards import REWARD_TERMS
from gym_cnc.vector import RandomTrackingVectorEnv, TrackingVectorEnv

INFO_KEYS = (
    "pose",
    "reference_pose",
    "time",
    "torque",
    "velocity",
    "collided",
    "clearance",
    "tracking_error",
)
# Robot (0.75, -0.25) heading +y, 0.2 m below this 0.2 m x 0.1 m box: driving forward hits it.
BLOCKING_BOX = rectangle((0.75, 0.0), (0.2, 0.1))
BLOCKED: dict[str, Any] = {"obstacles": [BLOCKING_BOX], "initial_pose": (0.75, -0.25, np.pi / 2)}


def make_pair(
    env_id: str, n: int, autoreset_mode: AutoresetMode = AutoresetMode.NEXT_STEP, **kwargs: Any
) -> tuple[gym.vector.VectorEnv, ...]:
    """Our vector env and Gymnasium's SyncVectorEnv of n single envs, from the same id."""
    ours = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        autoreset_mode=autoreset_mode,
        **kwargs,
    )
    reference = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": autoreset_mode},
        **kwargs,
    )
    assert ours.metadata["autoreset_mode"] == reference.metadata["autoreset_mode"]
    return ours, reference


def assert_obs_equal(ours: np.ndarray, theirs: np.ndarray, what: str) -> None:
    assert ours.dtype == theirs.dtype == np.float32, what
    assert ours.shape == theirs.shape, what
    # float32: equal, or an ulp apart where numpy's sin/cos differ from math's in the last bit.
    np.testing.assert_allclose(ours, theirs, rtol=3e-7, atol=1e-7, err_msg=what)


def assert_info_equal(ours: dict[str, Any], theirs: dict[str, Any], what: str) -> None:
    assert set(ours) == set(theirs), f"{what}: keys differ by {set(ours) ^ set(theirs)}"
    for key, value in theirs.items():
        mine = ours[key]
        if isinstance(value, dict):  # SAME_STEP's final_info
            assert isinstance(mine, dict), f"{what}: info[{key!r}] is {type(mine)}"
            assert_info_equal(mine, value, f"{what}: info[{key!r}]")
            continue
        assert isinstance(mine, np.ndarray), f"{what}: info[{key!r}] is {type(mine)}"
        if value.dtype == object:  # SAME_STEP's final_obs: None or an observation per row
            assert mine.dtype == object and mine.shape == value.shape, f"{what}: {key!r}"
            for i, (row, ref) in enumerate(zip(mine, value, strict=True)):
                if ref is None:
                    assert row is None, f"{what}: info[{key!r}][{i}]"
                else:
                    assert_obs_equal(row, ref, f"{what}: info[{key!r}][{i}]")
            continue
        assert mine.shape == value.shape and mine.dtype == value.dtype, (
            f"{what}: info[{key!r}] {mine.shape} {mine.dtype} != {value.shape} {value.dtype}"
        )
        if value.dtype == np.bool_:
            np.testing.assert_array_equal(mine, value, err_msg=f"{what}: info[{key!r}]")
        else:
            np.testing.assert_allclose(
                mine, value, rtol=1e-9, atol=1e-12, err_msg=f"{what}: info[{key!r}]"
            )


def run_side_by_side(
    env_id: str,
    n: int,
    steps: int,
    seed: int,
    action_scale: np.ndarray,
    autoreset_mode: AutoresetMode = AutoresetMode.NEXT_STEP,
    **kwargs: Any,
) -> dict[str, int]:
    """Step both vector envs with the same actions; return how often each event happened."""
    ours, theirs = make_pair(env_id, n, autoreset_mode, **kwargs)
    rng = np.random.default_rng(seed)
    obs, info = ours.reset(seed=seed)
    obs_ref, info_ref = theirs.reset(seed=seed)
    assert_obs_equal(obs, obs_ref, "reset")
    assert_info_equal(info, info_ref, "reset")
    counts = {"terminated": 0, "truncated": 0, "ended": 0, "reset": 0, "collided": 0}
    done = np.zeros(n, dtype=bool)
    for t in range(steps):
        actions = (rng.uniform(-1.0, 1.0, (n, 2)) * action_scale[:, None]).astype(np.float32)
        obs, reward, terminated, truncated, info = ours.step(actions)
        obs_ref, reward_ref, terminated_ref, truncated_ref, info_ref = theirs.step(actions)
        what = f"{env_id} step {t}"
        assert_obs_equal(obs, obs_ref, what)
        assert reward.shape == (n,) and reward.dtype == np.float64
        np.testing.assert_allclose(reward, reward_ref, rtol=1e-9, atol=1e-12, err_msg=what)
        np.testing.assert_array_equal(terminated, terminated_ref, err_msg=what)
        np.testing.assert_array_equal(truncated, truncated_ref, err_msg=what)
        assert_info_equal(info, info_ref, what)
        assert ours.observation_space.contains(obs), what
        counts["reset"] += int(done.sum())
        counts["terminated"] += int(terminated.sum())
        counts["truncated"] += int(truncated.sum())
        counts["collided"] += int(info["collided"].sum())
        done = terminated | truncated
        counts["ended"] += int(done.sum())
    counts["pending"] = int(done.sum())  # ended on the last step, not reset yet
    ours.close()
    theirs.close()
    return counts


# Rows: at rest (run to the time limit), gentle, and wild with out-of-range (clipped) actions.
SCALES = np.array([0.0, 0.01, 1.3, 0.0, 0.3, 1.0])


@pytest.mark.parametrize(
    ("env_id", "steps"),
    [
        ("gym_cnc/LemniscateObstacle-v0", 230),
        ("gym_cnc/SquareObstacle-v0", 160),
        ("gym_cnc/RandomTracking-v0", 300),
    ],
)
def test_step_for_step_equal_to_single_envs(env_id: str, steps: int) -> None:
    counts = run_side_by_side(env_id, len(SCALES), steps, seed=3, action_scale=SCALES)
    # The comparison covered full episodes of both kinds and the auto-resets after them.
    assert counts["truncated"] >= 4, counts
    assert counts["terminated"] >= 4, counts
    assert counts["reset"] + counts["pending"] == counts["ended"], counts


# Every option on: rows differ in disturbance phase and amplitude and in their start.
RANDOMIZE: dict[str, Any] = {
    "disturbance_phase": True,
    "disturbance_scale": (0.5, 3.0),
    "start_offset": (0.05, 0.05, 0.3),
}


# In torque mode the default 0.01 N·m drives a robot at rest out of the arena before the time
# limit (its speed oscillates about a mean that the phase sets); a smaller one lets the rows at
# rest reach it, so both kinds of episode end are compared.
DISTURBANCES = {"velocity": "velocity", "torque": {"mode": "torque", "amplitude": 0.0005}}


@pytest.mark.parametrize("mode", list(DISTURBANCES))
@pytest.mark.parametrize(
    ("env_id", "steps"),
    [("gym_cnc/LemniscateObstacle-v0", 230), ("gym_cnc/RandomTracking-v0", 300)],
)
def test_randomized_step_for_step_equal_to_single_envs(env_id: str, steps: int, mode: str) -> None:
    counts = run_side_by_side(
        env_id,
        len(SCALES),
        steps,
        seed=3,
        action_scale=SCALES,
        randomize=RANDOMIZE,
        disturbance=DISTURBANCES[mode],
    )
    assert counts["truncated"] >= 4, counts
    assert counts["terminated"] >= 4, counts
    assert counts["reset"] + counts["pending"] == counts["ended"], counts


@pytest.mark.parametrize("env_id", ["gym_cnc/LemniscateObstacle-v0", "gym_cnc/RandomTracking-v0"])
def test_vector_env_equals_single_envs_in_velocity_mode(env_id: str) -> None:
    counts = run_side_by_side(
        env_id,
        len(SCALES),
        240,
        seed=5,
        action_scale=SCALES,
        action_mode={"name": "velocity", "max_speed": 1.0, "max_turn_rate": 3.0},
        randomize={"disturbance_phase": True, "start_offset": (0.05, 0.05, 0.3)},
    )
    assert counts["truncated"] >= 4, counts
    assert counts["terminated"] >= 1, counts
    assert counts["reset"] + counts["pending"] == counts["ended"], counts


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("gym_cnc/LemniscateObstacle-v0", {}),
        ("gym_cnc/RandomTracking-v0", {}),
        ("gym_cnc/LemniscateObstacle-v0", {"randomize": RANDOMIZE}),
    ],
)
def test_same_step_autoreset_equal_to_single_envs(env_id: str, kwargs: dict[str, Any]) -> None:
    """AutoresetMode.SAME_STEP: final_obs, final_info and the reset values as SyncVectorEnv's."""
    counts = run_side_by_side(
        env_id,
        len(SCALES),
        200,
        seed=4,
        action_scale=SCALES,
        autoreset_mode=AutoresetMode.SAME_STEP,
        **kwargs,
    )
    assert counts["truncated"] >= 2, counts
    assert counts["terminated"] >= 4, counts


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("gym_cnc/LemniscateObstacle-v0", {}),
        ("gym_cnc/RandomTracking-v0", {"randomize": RANDOMIZE}),
        (
            "gym_cnc/LemniscateObstacle-v0",
            {"randomize": RANDOMIZE, "disturbance": DISTURBANCES["torque"]},
        ),
    ],
)
def test_array_plant_equal_to_single_envs(
    env_id: str, kwargs: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The plant on (N,) arrays, which more rows than scalar_plant_rows get (the tests above,
    with few rows, integrate row by row): rows in step at first, apart after the first end."""
    monkeypatch.setattr(TrackingVectorEnv, "scalar_plant_rows", 0)
    counts = run_side_by_side(env_id, len(SCALES), 230, seed=3, action_scale=SCALES, **kwargs)
    assert counts["truncated"] >= 4, counts
    assert counts["terminated"] >= 4, counts


def test_randomized_rows_draw_what_single_envs_draw() -> None:
    n, seed = 4, 20
    envs = TrackingVectorEnv(num_envs=n, randomize=RANDOMIZE, max_episode_steps=3)
    singles = [TrackingEnv(randomize=RANDOMIZE) for _ in range(n)]
    envs.reset(seed=seed)
    for i, env in enumerate(singles):
        env.reset(seed=seed + i)
    for episode in range(2):
        for i, env in enumerate(singles):
            drawn = envs.scenario(i)
            assert drawn.initial_pose == env.scenario.initial_pose, (episode, i)
            assert drawn.disturbance == env.scenario.disturbance, (episode, i)
            assert envs.task(i).initial_pose == env.task.initial_pose
        phases = {envs.scenario(i).disturbance.phase for i in range(n)}
        assert len(phases) == n  # the rows differ
        for _ in range(4):  # 3 steps to the time limit, then the auto-reset
            envs.step(np.zeros((n, 2), dtype=np.float32))
        for env in singles:
            env.reset()


@pytest.mark.parametrize("terminate", [True, False])
def test_collisions_equal_to_single_envs(terminate: bool) -> None:
    """Driving straight into an obstacle: collision flag, penalty and (optional) termination."""
    scales = np.array([0.0, 0.2, 0.2, 1.0])
    ours, theirs = make_pair(
        "gym_cnc/Tracking-v0",
        4,
        terminate_on_collision=terminate,
        max_episode_steps=30,
        **BLOCKED,
    )
    ours.reset(seed=0)
    theirs.reset(seed=0)
    forward = np.tile(np.array([[0.02, 0.02]], dtype=np.float32), (4, 1)) * scales[:, None] * 5
    hits = 0
    for t in range(70):
        out, ref = ours.step(forward), theirs.step(forward)
        assert_obs_equal(out[0], ref[0], f"step {t}")
        np.testing.assert_allclose(out[1], ref[1], rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(out[2], ref[2])
        np.testing.assert_array_equal(out[3], ref[3])
        assert_info_equal(out[4], ref[4], f"step {t}")
        collided = out[4]["collided"] & out[4]["_reward_collision"]  # on steps, not resets
        np.testing.assert_array_equal(out[4]["reward_collision"] < 0, collided)
        np.testing.assert_array_equal(collided & ~out[2], collided & (not terminate))
        hits += int(collided.sum())
    assert hits > 0


def test_random_rows_follow_their_own_generators() -> None:
    """Row i of RandomTracking = a RandomTrackingEnv reset with seed s + i, later episodes too."""
    n, seed = 3, 11
    envs = RandomTrackingVectorEnv(num_envs=n)
    singles = [RandomTrackingEnv() for _ in range(n)]
    obs, _ = envs.reset(seed=seed)
    single_obs = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    done = np.zeros(n, dtype=bool)
    rng = np.random.default_rng(0)
    episodes = 0
    for _ in range(120):
        actions = rng.uniform(-1.0, 1.0, (n, 2)).astype(np.float32)
        obs, reward, terminated, truncated, _ = envs.step(actions)
        for i, env in enumerate(singles):
            if done[i]:
                single_obs[i], _ = env.reset()  # keeps drawing from its own generator
                assert reward[i] == 0.0 and not terminated[i] and not truncated[i]
                episodes += 1
                np.testing.assert_allclose(envs.task(i).reference.x, env.task.reference.x)
            else:
                single_obs[i], r, term, trunc, _ = env.step(actions[i])
                assert (term, trunc) == (terminated[i], truncated[i])
                np.testing.assert_allclose(reward[i], r, rtol=1e-9, atol=1e-12)
            assert_obs_equal(obs[i], single_obs[i], f"row {i}")
        done = terminated | truncated
    assert episodes >= n


def test_seed_list_int_and_none() -> None:
    a = RandomTrackingVectorEnv(num_envs=3)
    b = RandomTrackingVectorEnv(num_envs=3)
    obs_a, _ = a.reset(seed=5)
    obs_b, _ = b.reset(seed=[5, 6, 7])
    np.testing.assert_array_equal(obs_a, obs_b)
    # None keeps the generator: the next draw differs from the first one and matches a second
    # reset of a single env.
    single = RandomTrackingEnv()
    single.reset(seed=6)
    second, _ = single.reset()
    obs_c, _ = b.reset(seed=[5, None, 7])
    np.testing.assert_array_equal(obs_c[0], obs_a[0])
    assert_obs_equal(obs_c[1], second, "row 1 after reset(seed=None)")
    with pytest.raises(ValueError, match="num_envs=3"):
        a.reset(seed=[1, 2])
    with pytest.raises(TypeError, match=r"seed\[1\]"):
        a.reset(seed=[1, 2.5, 3])  # type: ignore[list-item]


def test_reset_mask_resets_only_those_rows() -> None:
    envs = TrackingVectorEnv(num_envs=3, obstacles=None)
    first, _ = envs.reset(seed=0)
    moved, *_ = envs.step(np.full((3, 2), 0.5, dtype=np.float32))
    mask = np.array([False, True, False])
    obs, info = envs.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(obs[1], first[1])
    np.testing.assert_array_equal(obs[[0, 2]], moved[[0, 2]])
    np.testing.assert_array_equal(info["_pose"], mask)
    np.testing.assert_array_equal(envs.step_index, [1, 0, 1])
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": np.zeros(3, dtype=bool)})


def test_time_limit_truncates_and_resets_next_step() -> None:
    counts = run_side_by_side(
        "gym_cnc/Tracking-v0", 2, 13, seed=0, action_scale=np.zeros(2), max_episode_steps=5
    )
    # Episodes of 5 steps, each followed by one reset step: 13 steps hold two of each per row.
    assert counts["truncated"] == 4 and counts["reset"] == 4 and counts["terminated"] == 0


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_make_vec_every_id(env_id: str) -> None:
    n = 3
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, TrackingVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.num_envs == n
    single = gym.make(env_id)
    assert envs.single_observation_space == single.observation_space
    assert envs.single_action_space == single.action_space
    assert envs.observation_space == batch_space(envs.single_observation_space, n)
    assert envs.action_space == batch_space(envs.single_action_space, n)
    assert envs.unwrapped.max_episode_steps == single.spec.max_episode_steps
    obs, info = envs.reset(seed=0)
    assert obs in envs.observation_space
    assert set(INFO_KEYS) <= set(info)
    envs.action_space.seed(0)
    obs2, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert obs2 in envs.observation_space
    assert obs2 is not obs and not np.shares_memory(obs2, obs)
    assert reward.shape == terminated.shape == truncated.shape == (n,)
    assert {f"reward_{t}" for t in REWARD_TERMS} <= set(info)
    envs.close()
    single.close()


def test_vector_wrappers_accept_it() -> None:
    envs = gym.wrappers.vector.RecordEpisodeStatistics(
        gym.make_vec("gym_cnc/Square-v0", num_envs=2, vectorization_mode="vector_entry_point")
    )
    envs.reset(seed=0)
    for _ in range(70):
        *_, info = envs.step(np.zeros((2, 2), dtype=np.float32))
        if "episode" in info:
            break
    assert info["episode"]["l"].tolist() == [64, 64]


def test_bad_actions() -> None:
    envs = TrackingVectorEnv(num_envs=2, **BLOCKED)
    with pytest.raises(gym.error.ResetNeeded):
        envs.step(np.zeros((2, 2)))
    envs.reset(seed=0)
    for bad in (np.nan, np.inf, -np.inf):
        actions = np.zeros((2, 2), dtype=np.float32)
        actions[1, 0] = bad
        with pytest.raises(ValueError, match=r"finite.*rows \[1\]"):
            envs.step(actions)
    for shape in ((2,), (2, 3), (3, 2), (1, 2, 2)):
        with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
            envs.step(np.zeros(shape))
    with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
        envs.step([["a", "b"], ["c", "d"]])
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": [True, False]})


def test_out_of_range_actions_are_clipped() -> None:
    a = TrackingVectorEnv(num_envs=2)
    b = TrackingVectorEnv(num_envs=2)
    a.reset(seed=0)
    b.reset(seed=0)
    big = np.array([[5.0, -7.0], [1.5, 0.3]])
    out_a = a.step(big)
    out_b = b.step(np.clip(big, -1.0, 1.0))
    np.testing.assert_array_equal(out_a[0], out_b[0])
    np.testing.assert_array_equal(out_a[1], out_b[1])
    np.testing.assert_array_equal(out_a[4]["torque"], np.clip(big, -1, 1) * 0.25)


def test_bad_constructor_arguments() -> None:
    with pytest.raises(ValueError, match="num_envs"):
        TrackingVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="render_mode"):
        TrackingVectorEnv(render_mode="human")
    with pytest.raises(ValueError, match="max_episode_steps"):
        TrackingVectorEnv(max_episode_steps=0)
    with pytest.raises(ValueError, match="control_dt"):
        TrackingVectorEnv(control_dt=-1.0)  # validated by the template single env
    with pytest.raises(ValueError, match="draws 'trajectory'"):
        RandomTrackingVectorEnv(trajectory="square")
    with pytest.raises(ValueError, match="autoreset_mode"):
        TrackingVectorEnv(autoreset_mode=AutoresetMode.DISABLED)
    assert TrackingVectorEnv(autoreset_mode="SameStep").autoreset_mode is AutoresetMode.SAME_STEP


def test_proximity_reward_equal_to_single_envs() -> None:
    """With the proximity term on, rows and single envs agree, and it fires before contact."""
    scales = np.array([0.0, 0.2, 0.5, 1.0])
    ours, theirs = make_pair(
        "gym_cnc/Tracking-v0",
        4,
        terminate_on_collision=False,
        max_episode_steps=30,
        reward_weights={"proximity": 1.5, "proximity_scale": 0.2},
        **BLOCKED,
    )
    ours.reset(seed=0)
    theirs.reset(seed=0)
    forward = np.tile(np.array([[0.1, 0.1]], dtype=np.float32), (4, 1)) * scales[:, None]
    near_only = 0
    for t in range(40):
        out, ref = ours.step(forward), theirs.step(forward)
        np.testing.assert_allclose(out[1], ref[1], rtol=1e-9, atol=1e-12, err_msg=f"step {t}")
        assert_info_equal(out[4], ref[4], f"step {t}")
        info = out[4]
        near_only += int(np.sum((info["reward_proximity"] < 0) & ~info["collided"]))
    assert near_only > 0
