"""Figures of recorded episodes, drawn off-line on their own Agg canvas (no pyplot state).

This module and :mod:`gym_cnc.rendering` (the live view of ``render()``, which draws its static
layer with the functions here) are the only modules of ``gym_cnc`` that import matplotlib (and
Pillow, which matplotlib installs), and they do so inside their functions, so ``import gym_cnc``
never needs them. Without them every entry point raises an ``ImportError`` naming the extra:
``pip install 'gym-cnc[render]'``.

* :func:`plot_task`, :func:`plot_episode` and :func:`plot_episodes` draw recorded episodes on a
  matplotlib ``Axes`` (several controllers on one task for comparison figures);
  :func:`new_axes` and :func:`save_figure` make and write such figures without pyplot.
* :func:`save_frames_gif` writes ``rgb_array`` frames as an animated GIF.
* The colours, :func:`draw_task_layer` (reference and obstacles), :func:`style_axes`,
  :func:`arrow_length` and :func:`agg_figure` are shared with the live view, so that a frame and
  a figure look alike; :func:`draw_collisions` (the red crosses) with the comparison's figures.

>>> import gymnasium as gym, gym_cnc
>>> env = gym.make("gym_cnc/Lemniscate-v0")
>>> _ = env.reset(seed=0)
>>> ax = plot_episode(env.unwrapped.task, env.unwrapped.path, label="at rest")
>>> env.close()
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    import os

    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from gym_cnc.scenario import Task

INSTALL_HINT = "pip install 'gym-cnc[render]'"

# Colours shared by the live view and the offline figures.
REFERENCE_COLOR = "0.35"
PATH_COLOR = "tab:blue"
OBSTACLE_FACE = "#d98880"
OBSTACLE_EDGE = "#922b21"
ROBOT_FACE = "#f5b041"
ROBOT_COLLIDED_FACE = "#e74c3c"
TARGET_COLOR = "tab:red"


def require_matplotlib() -> None:
    """Raise an ``ImportError`` naming the ``render`` extra when matplotlib is missing."""
    try:
        import matplotlib  # noqa: F401
    except ImportError as error:  # pragma: no cover - depends on the install
        raise ImportError(
            f"rendering needs matplotlib, which is not installed: {INSTALL_HINT}"
        ) from error


def agg_figure(figsize: tuple[float, float], dpi: float) -> Figure:
    """A figure on its own Agg canvas, outside pyplot's global figure list."""
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(figure)
    return figure


def style_axes(ax: Axes) -> None:
    """Axis labels [m] and a light grid behind the artists."""
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, color="0.9", linewidth=0.6)
    ax.set_axisbelow(True)


def arrow_length(task: Task) -> float:
    """Heading-arrow length [m]: visible at the arena's scale, never inside the disc."""
    x0, x1, y0, y1 = task.arena
    return max(2.5 * task.robot.footprint_radius, 0.05 * max(x1 - x0, y1 - y0))


def _as_poses(poses: ArrayLike) -> NDArray[np.float64]:
    array = np.asarray(poses, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] < 2 or len(array) < 1:
        raise ValueError(
            "poses must be (N, 2) positions (x, y) [m] or (N, 3) poses (x, y, theta), N >= 1; "
            f"got shape {array.shape}"
        )
    return array


def new_axes(figsize: tuple[float, float] = (6.0, 5.0), dpi: float = 100.0) -> Axes:
    """An ``Axes`` on a new figure with its own Agg canvas (no pyplot state).

    Args:
        figsize: (width, height) [inch].
        dpi: resolution [pixel/inch].

    Returns:
        The axes; ``ax.figure`` is the figure (see :func:`save_figure`).
    """
    return agg_figure(figsize, dpi).add_subplot()


def draw_task_layer(ax: Axes, task: Task, reference_zorder: float = 3.5) -> None:
    """Reference and obstacles. Offline the reference lies over the paths, to stay visible."""
    from matplotlib.patches import Polygon

    reference = task.reference
    ax.plot(
        reference.x,
        reference.y,
        color=REFERENCE_COLOR,
        linestyle="--",
        linewidth=1.0,
        label="reference",
        zorder=reference_zorder,
    )
    for i, vertices in enumerate(task.obstacles.polygons):
        ax.add_patch(
            Polygon(
                np.asarray(vertices),
                closed=True,
                facecolor=OBSTACLE_FACE,
                edgecolor=OBSTACLE_EDGE,
                linewidth=1.0,
                zorder=1,
                label="obstacle" if i == 0 else None,
            )
        )


def draw_collisions(ax: Axes, positions: ArrayLike, label: str | None = None) -> None:
    """Red crosses at ``positions``, (K, 2+) (x, y) [m] where the footprint touches an obstacle."""
    xy = np.asarray(positions, dtype=np.float64)
    ax.plot(
        xy[:, 0],
        xy[:, 1],
        linestyle="none",
        marker="x",
        markersize=6,
        color=TARGET_COLOR,
        zorder=6,
        label=label,
    )


def plot_task(task: Task, ax: Axes | None = None) -> Axes:
    """Draw a task's reference (dashed) and obstacles (filled) on equal-aspect axes.

    Args:
        task: the episode's task (``env.unwrapped.task``).
        ax: where to draw; a new one (:func:`new_axes`) when None.

    Returns:
        The axes.
    """
    if ax is None:
        ax = new_axes()
    draw_task_layer(ax, task)
    ax.set_aspect("equal", adjustable="datalim")
    style_axes(ax)
    return ax


def plot_episode(
    task: Task,
    poses: ArrayLike,
    ax: Axes | None = None,
    *,
    label: str | None = "robot",
    color: Any = None,
    draw_task: bool = True,
    mark_collisions: bool = True,
) -> Axes:
    """Draw one recorded episode: the driven path, its start, and the robot at the end.

    Call it once per controller with ``draw_task=False`` after the first (or use
    :func:`plot_episodes`) to overlay several runs of the same task.

    Args:
        task: the episode's task (reference, obstacles, robot footprint).
        poses: (N, 2) positions (x, y) [m], e.g. ``env.path``, or (N, 3) poses
            (x, y, theta) [m, m, rad], e.g. the stacked ``info["pose"]``; with theta the final
            robot is drawn with its heading.
        ax: where to draw; a new one (:func:`new_axes`) when None.
        label: legend entry of the path (None: no entry).
        color: the path's colour (None: the next in matplotlib's cycle).
        draw_task: also draw the reference and obstacles.
        mark_collisions: mark the poses whose footprint touches an obstacle with red crosses.

    Returns:
        The axes.

    Raises:
        ValueError: ``poses`` is not (N, 2) or (N, 3+).
    """
    from matplotlib.patches import Circle, FancyArrowPatch

    array = _as_poses(poses)
    if ax is None:
        ax = new_axes()
    if draw_task:
        plot_task(task, ax)
    (line,) = ax.plot(array[:, 0], array[:, 1], color=color, linewidth=1.6, label=label, zorder=3)
    color = line.get_color()
    ax.plot(array[0, 0], array[0, 1], marker="o", markersize=5, color=color, zorder=4)
    x, y = array[-1, 0], array[-1, 1]
    radius = task.robot.footprint_radius
    ax.add_patch(
        Circle((x, y), radius, facecolor=color, edgecolor="k", alpha=0.6, linewidth=0.8, zorder=4)
    )
    if array.shape[1] >= 3:
        theta, length = array[-1, 2], arrow_length(task)
        ax.add_patch(
            FancyArrowPatch(
                (x, y),
                (x + length * math.cos(theta), y + length * math.sin(theta)),
                arrowstyle="-|>",
                mutation_scale=8,
                color="k",
                linewidth=1.0,
                shrinkA=0.0,
                shrinkB=0.0,
                zorder=5,
            )
        )
    if mark_collisions and len(task.obstacles):
        hit = task.obstacles.contains(array[:, :2], margin=radius)
        if hit.any():
            labels = ax.get_legend_handles_labels()[1]
            draw_collisions(ax, array[hit], None if "collision" in labels else "collision")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    return ax


def plot_episodes(task: Task, episodes: Mapping[str, ArrayLike], ax: Axes | None = None) -> Axes:
    """Overlay several recorded episodes of one task (e.g. one per controller).

    Args:
        task: the common task.
        episodes: label -> (N, 2) or (N, 3) poses, as for :func:`plot_episode`.
        ax: where to draw; a new one when None.

    Returns:
        The axes.
    """
    ax = plot_task(task, ax)
    for label, poses in episodes.items():
        plot_episode(task, poses, ax, label=label, draw_task=False)
    return ax


def save_figure(figure: Figure | Axes, path: str | os.PathLike[str], dpi: float = 150.0) -> None:
    """Write a figure (or the figure of an ``Axes``) to a file; the format follows the suffix.

    Args:
        figure: the figure, or one of its axes.
        path: output file, e.g. ``"episode.png"``.
        dpi: resolution [pixel/inch].
    """
    # An Axes' .figure is its (sub)figure; a SubFigure's .figure is the root; a root
    # Figure's .figure is itself. savefig lives on the root.
    root: Any = figure.figure.figure
    root.savefig(path, dpi=dpi, bbox_inches="tight")


def save_frames_gif(
    frames: Sequence[ArrayLike], path: str | os.PathLike[str], fps: float = 10.0
) -> None:
    """Write ``rgb_array`` frames as a looping animated GIF (with Pillow, which matplotlib needs).

    Args:
        frames: (H, W, 3) uint8 images, all the same shape.
        path: output file, e.g. ``"episode.gif"``.
        fps: frames per second [1/s].

    Raises:
        ValueError: no frames, frames of different shapes or not (H, W, 3) uint8, fps <= 0.
    """
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite number > 0 [1/s], got {fps!r}")
    if len(frames) == 0:
        raise ValueError("frames is empty; pass at least one (H, W, 3) uint8 image")
    try:
        from PIL import Image
    except ImportError as error:  # pragma: no cover - Pillow comes with matplotlib
        raise ImportError(f"writing GIFs needs Pillow: {INSTALL_HINT}") from error
    arrays = [np.asarray(frame) for frame in frames]
    shape = arrays[0].shape
    for i, array in enumerate(arrays):
        if array.dtype != np.uint8 or array.ndim != 3 or array.shape[2] != 3:
            raise ValueError(
                f"frames[{i}] must be an (H, W, 3) uint8 image, got {array.dtype} {array.shape}"
            )
        if array.shape != shape:
            raise ValueError(f"frames[{i}] has shape {array.shape}, frames[0] has {shape}")
    images = [Image.fromarray(array) for array in arrays]
    images[0].save(
        path, save_all=True, append_images=images[1:], duration=round(1000.0 / fps), loop=0
    )
