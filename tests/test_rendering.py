"""Tests of gym_cnc.rendering (live frames), gym_cnc.figures (figures, GIFs) and the demo."""

from __future__ import annotations

import itertools
import pickle
import sys
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("matplotlib")

import gym_cnc  # noqa: F401
from gym_cnc import demo, figures, rendering

ENV_ID = "gym_cnc/LemniscateObstacle-v0"
FORWARD = np.array([0.05, 0.05], dtype=np.float32)  # gentle straight acceleration
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def headless(monkeypatch: pytest.MonkeyPatch) -> None:
    """A machine without a display: matplotlib on its Agg backend."""
    import matplotlib.pyplot as plt

    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.delenv("DISPLAY", raising=False)
    plt.switch_backend("Agg")


def _rgb_env(**kwargs: Any) -> gym.Env:
    return gym.make(ENV_ID, render_mode="rgb_array", **kwargs)


def test_rgb_array_frames_have_constant_shape_and_follow_the_robot() -> None:
    env = _rgb_env()
    env.reset(seed=0)
    first = env.render()
    assert isinstance(first, np.ndarray)
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    assert first.shape == (480, 640, 3)
    assert first.flags["C_CONTIGUOUS"]
    frames = [first]
    for _ in range(4):
        env.step(FORWARD)
        frames.append(env.render())
    assert all(f.shape == first.shape and f.dtype == np.uint8 for f in frames)
    # The robot moved, so every frame differs from the one before it.
    for before, after in itertools.pairwise(frames):
        assert np.any(before != after)
    # Not a blank image: the reference, obstacle and robot colour many pixels.
    assert (first < 250).any(axis=2).mean() > 0.01
    env.close()


def test_reused_renderer_matches_a_fresh_one() -> None:
    """Updating artists in place (and blitting) gives the picture a fresh draw gives."""
    env = _rgb_env()
    env.reset(seed=0)
    env.render()
    for _ in range(6):
        env.step(FORWARD)
        env.render()
    reused = env.render()
    fresh = rendering.Renderer("rgb_array").draw(env.unwrapped)
    assert fresh is not None
    np.testing.assert_array_equal(reused, fresh)
    env.close()


def test_render_on_reset_to_a_new_task_rebuilds_the_scene() -> None:
    env = gym.make("gym_cnc/RandomTracking-v0", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    env.reset(seed=1)
    second = env.render()
    assert first.shape == second.shape
    fresh = rendering.Renderer("rgb_array").draw(env.unwrapped)
    np.testing.assert_array_equal(second, fresh)
    env.close()


def test_render_without_render_mode_warns_and_returns_none() -> None:
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
    env.close()


def test_close_releases_the_renderer_and_render_works_again() -> None:
    env = _rgb_env()
    env.reset(seed=0)
    before = env.render()
    env.close()
    assert env.unwrapped._renderer is None
    env.close()  # closing twice is harmless
    again = env.render()
    np.testing.assert_array_equal(before, again)
    env.close()


def test_env_pickles_after_rendering() -> None:
    env = _rgb_env()
    env.reset(seed=0)
    env.render()
    copy = pickle.loads(pickle.dumps(env.unwrapped))
    assert copy._renderer is None
    np.testing.assert_array_equal(copy.render(), env.render())
    env.close()


@pytest.mark.usefixtures("headless")
def test_human_mode_on_a_headless_machine_warns_and_keeps_running() -> None:
    import matplotlib.pyplot as plt

    open_figures = plt.get_fignums()
    env = gym.make(ENV_ID, render_mode="human")
    with pytest.warns(UserWarning, match="cannot show a window"):
        env.reset(seed=0)  # human mode renders on reset and on every step
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # it warns once, not on every frame
        for _ in range(3):
            env.step(FORWARD)
        assert env.render() is None
    env.close()
    assert plt.get_fignums() == open_figures  # no stray pyplot figure left behind


@pytest.mark.usefixtures("headless")
def test_human_mode_falls_back_when_no_window_can_open(monkeypatch: pytest.MonkeyPatch) -> None:
    import matplotlib.pyplot as plt

    def no_display(*args: Any, **kwargs: Any) -> None:
        raise RuntimeError("no display name and no $DISPLAY environment variable")

    monkeypatch.setattr(plt, "figure", no_display)
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="cannot open a window"):
        renderer = rendering.Renderer("human")
    assert renderer.draw(env) is None
    renderer.close()


@pytest.mark.usefixtures("headless")
def test_gymnasium_render_check_passes_for_every_render_mode() -> None:
    """Gymnasium's checker renders each declared mode; only the headless notice may warn."""
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=False)
    others = [str(w.message) for w in caught if "cannot show a window" not in str(w.message)]
    assert others == []
    env.close()


def test_renderer_rejects_an_unknown_mode() -> None:
    with pytest.raises(ValueError, match="render_mode"):
        rendering.Renderer("ansi")


def test_missing_matplotlib_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(ImportError, match=r"gym-cnc\[render\]"):
        rendering.Renderer("rgb_array")
    with pytest.raises(ImportError, match=r"gym-cnc\[render\]"):
        figures.new_axes()


# -- offline figures -----------------------------------------------------------------------


def _episode(steps: int) -> tuple[Any, np.ndarray]:
    env = gym.make(ENV_ID, terminate_on_collision=False)
    _, info = env.reset(seed=0)
    task = env.unwrapped.task
    poses = [info["pose"]]
    for _ in range(steps):
        action = demo._tracking_action(
            info["pose"], info["velocity"], task.reference, env.unwrapped.step_index, task.robot
        )
        _, _, _, _, info = env.step(action)
        poses.append(info["pose"])
    env.close()
    return task, np.array(poses)


def test_plot_episode_draws_reference_obstacle_path_and_collisions(tmp_path: Path) -> None:
    task, poses = _episode(14)  # the demo tracker drives through the obstacle at t ≈ 4.5 s
    ax = figures.plot_episode(task, poses, label="tracker")
    labels = ax.get_legend_handles_labels()[1]
    assert labels == ["reference", "obstacle", "tracker", "collision"]
    path_line = next(line for line in ax.get_lines() if line.get_label() == "tracker")
    np.testing.assert_allclose(np.asarray(path_line.get_xydata()), poses[:, :2])
    out = tmp_path / "episode.png"
    figures.save_figure(ax, out)
    assert out.read_bytes()[:8] == PNG_MAGIC


def test_plot_episodes_overlays_runs_on_one_task(tmp_path: Path) -> None:
    task, poses = _episode(6)
    ax = figures.plot_episodes(task, {"tracker": poses, "positions only": poses[:, :2] + 0.05})
    labels = ax.get_legend_handles_labels()[1]
    assert labels.count("reference") == 1 and labels.count("obstacle") == 1
    assert "tracker" in labels and "positions only" in labels
    figures.save_figure(ax.figure, tmp_path / "overlay.png")
    assert (tmp_path / "overlay.png").read_bytes()[:8] == PNG_MAGIC


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((4, 1)), np.zeros((0, 2))])
def test_plot_episode_rejects_bad_poses(bad: np.ndarray) -> None:
    task, _ = _episode(1)
    with pytest.raises(ValueError, match="poses"):
        figures.plot_episode(task, bad)


def test_save_frames_gif_writes_every_frame(tmp_path: Path) -> None:
    from PIL import Image

    env = _rgb_env()
    env.reset(seed=0)
    frames = [env.render()]
    for _ in range(3):
        env.step(FORWARD)
        frames.append(env.render())
    env.close()
    out = tmp_path / "episode.gif"
    figures.save_frames_gif(frames, out, fps=10)
    with Image.open(out) as gif:
        assert gif.n_frames == 4
        assert gif.size == (frames[0].shape[1], frames[0].shape[0])
    with pytest.raises(ValueError, match="shape"):
        figures.save_frames_gif([frames[0], frames[0][:-1]], out)
    with pytest.raises(ValueError, match="uint8"):
        figures.save_frames_gif([frames[0].astype(np.float32)], out)
    with pytest.raises(ValueError, match="empty"):
        figures.save_frames_gif([], out)
    with pytest.raises(ValueError, match="fps"):
        figures.save_frames_gif(frames, out, fps=0)


# -- the demo ------------------------------------------------------------------------------


def test_demo_runs_a_few_steps_and_writes_a_png(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "demo.png"
    gif = tmp_path / "demo.gif"
    summary = demo.main(demo.Args(steps=5, out=str(out), gif=str(gif)))
    assert summary["steps"] == 5
    assert not summary["terminated"] and not summary["truncated"]
    assert out.read_bytes()[:8] == PNG_MAGIC
    assert gif.read_bytes()[:6] == b"GIF89a"
    printed = capsys.readouterr().out
    assert "Summary" in printed and "tracking RMS" in printed and str(out) in printed


def test_demo_tracker_follows_the_lemniscate(tmp_path: Path) -> None:
    """A floor for the demo's tracker: the whole obstacle-free lemniscate, closely."""
    summary = demo.main(demo.Args(env="gym_cnc/Lemniscate-v0", out=str(tmp_path / "d.png")))
    assert summary["truncated"] and summary["steps"] == 100
    assert summary["rms_error"] < 0.05
    assert summary["collision_steps"] == 0
    assert summary["return"] > 100.0


def test_demo_counts_collisions_and_can_stop_at_the_first(tmp_path: Path) -> None:
    through = demo.main(demo.Args(steps=20, out=str(tmp_path / "a.png")))
    assert through["collision_steps"] > 1 and through["steps"] == 20
    stopped = demo.main(demo.Args(stop_on_collision=True, out=str(tmp_path / "b.png")))
    assert stopped["terminated"] and stopped["collision_steps"] == 1
    assert stopped["first_collision_time"] == through["first_collision_time"]


def test_demo_command_line() -> None:
    args = demo.parse_args(
        [
            "--env",
            "gym_cnc/Square-v0",
            "--steps",
            "7",
            "--seed",
            "3",
            "--out",
            "x.png",
            "--stop-on-collision",
        ]
    )
    assert args == demo.Args(
        env="gym_cnc/Square-v0", steps=7, seed=3, out="x.png", stop_on_collision=True
    )
    assert demo.parse_args([]) == demo.Args()


def test_demo_help_shows_the_field_docstrings(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        demo.parse_args(["--help"])
    assert "PNG file for the picture of the episode" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"steps": 0}, "steps must be >= 1"), ({"env": "CartPole-v1"}, "env must be one of")],
)
def test_demo_rejects_bad_arguments(
    kwargs: dict[str, Any], match: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(ValueError, match=match):
        demo.Args(**kwargs)
    flag, value = next(iter(kwargs.items()))
    with pytest.raises(SystemExit) as exit_info:
        demo.parse_args([f"--{flag}", str(value)])
    assert exit_info.value.code == 2
    assert match in capsys.readouterr().err


def _pixel(renderer: rendering.Renderer, frame: np.ndarray, x: float, y: float) -> np.ndarray:
    """The RGB value of ``frame`` at world point (x, y) [m], through the renderer's axes."""
    px, py = renderer._ax.transData.transform((x, y))
    return frame[round(float(frame.shape[0] - py)), round(float(px))].astype(int)


def _rgb(hex_colour: str) -> np.ndarray:
    return np.array([int(hex_colour[i : i + 2], 16) for i in (1, 3, 5)])


def test_robot_and_obstacle_are_drawn_where_they_are_in_their_colours() -> None:
    """Known pixels: the robot's disc at its pose, the obstacle's face at its centre, and the
    disc's colour switching to the collision colour while the robot overlaps the obstacle."""
    env = gym.make(ENV_ID, terminate_on_collision=False).unwrapped
    _, info = env.reset(seed=0)
    renderer = rendering.Renderer("rgb_array")
    radius = env.task.robot.footprint_radius

    def disc_side(pose: np.ndarray) -> tuple[float, float]:
        """A point inside the disc, off the heading arrow drawn through its centre."""
        x, y, theta = pose
        return x - 0.5 * radius * np.sin(theta), y + 0.5 * radius * np.cos(theta)

    frame = renderer.draw(env)
    assert frame is not None
    np.testing.assert_allclose(
        _pixel(renderer, frame, *disc_side(info["pose"])), _rgb(figures.ROBOT_FACE), atol=2
    )
    # A 7 × 7 grid inside the obstacle (a 0.2 m × 0.1 m rectangle, ~20 × 10 pixels): its edge
    # and the reference line that crosses it cover part of it, the face colour most of the rest.
    low, high = (
        env.task.obstacles.polygons[0].min(axis=0),
        env.task.obstacles.polygons[0].max(axis=0),
    )
    grid = [
        (x, y)
        for x in np.linspace(low[0], high[0], 9)[1:-1]
        for y in np.linspace(low[1], high[1], 9)[1:-1]
    ]
    face = [
        np.allclose(_pixel(renderer, frame, *p), _rgb(figures.OBSTACLE_FACE), atol=2) for p in grid
    ]
    assert sum(face) > 0.4 * len(face)
    # Drive the demo's tracker until the robot touches the obstacle (t ≈ 4.5 s).
    for _ in range(40):
        action = demo._tracking_action(
            info["pose"], info["velocity"], env.task.reference, env.step_index, env.task.robot
        )
        _, _, _, _, info = env.step(action)
        if info["collided"]:
            break
    assert info["collided"]
    frame = renderer.draw(env)
    assert frame is not None
    # The disc now shows the collision colour (blended a little with what lies under it): it is
    # nearer that colour than the disc's normal one or the obstacle's.
    colour = _pixel(renderer, frame, *disc_side(info["pose"]))
    distance = {
        name: np.abs(colour - _rgb(getattr(figures, name))).sum()
        for name in ("ROBOT_COLLIDED_FACE", "ROBOT_FACE", "OBSTACLE_FACE")
    }
    assert min(distance, key=distance.__getitem__) == "ROBOT_COLLIDED_FACE", distance
    renderer.close()
