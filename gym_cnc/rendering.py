"""Drawing the environment: live frames for ``render()`` and recorded episodes for figures.

This is the only module of ``gym_cnc`` that imports matplotlib (and Pillow, which matplotlib
installs), and it does so inside its functions, so ``import gym_cnc`` never needs them. Without
them every entry point raises an ``ImportError`` naming the extra: ``pip install
'gym-cnc[render]'``.

* :class:`Renderer` draws a snapshot of a :class:`gym_cnc.env.TrackingEnv` from its public state
  (``task``, ``path``, ``state``, ``step_index``): the reference as a dashed line, the driven
  path, the obstacles as filled polygons, the robot as a disc of its footprint radius with a
  heading arrow, and the current reference point. The axes are fixed to the task's arena, so
  every frame of an episode has the same size and scale. ``"rgb_array"`` draws off-screen on a
  private Agg canvas (no pyplot state) and blits only the moving artists; ``"human"`` updates a
  pyplot window in place.
* :func:`plot_task`, :func:`plot_episode` and :func:`plot_episodes` draw recorded episodes on a
  matplotlib ``Axes`` (several controllers on one task for comparison figures);
  :func:`new_axes` and :func:`save_figure` make and write such figures without pyplot.
* :func:`save_frames_gif` writes ``rgb_array`` frames as an animated GIF.

>>> import gymnasium as gym, gym_cnc
>>> env = gym.make("gym_cnc/Lemniscate-v0", render_mode="rgb_array")
>>> _ = env.reset(seed=0)
>>> frame = env.render()
>>> frame.shape, frame.dtype
((480, 640, 3), dtype('uint8'))
>>> ax = plot_episode(env.unwrapped.task, env.unwrapped.path, label="at rest")
>>> env.close()
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    import os

    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from gym_cnc.scenario import Scenario, Task

RENDER_MODES: tuple[str, ...] = ("rgb_array", "human")
INSTALL_HINT = "pip install 'gym-cnc[render]'"

# Colours shared by the live view and the offline figures.
REFERENCE_COLOR = "0.35"
PATH_COLOR = "tab:blue"
OBSTACLE_FACE = "#d98880"
OBSTACLE_EDGE = "#922b21"
ROBOT_FACE = "#f5b041"
ROBOT_COLLIDED_FACE = "#e74c3c"
TARGET_COLOR = "tab:red"

# Backends that draw to files or memory only; a "human" window cannot appear on them.
_NON_INTERACTIVE = frozenset({"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"})


class RenderableEnv(Protocol):
    """What :meth:`Renderer.draw` reads from the environment (all public)."""

    @property
    def task(self) -> Task: ...

    @property
    def path(self) -> Sequence[tuple[float, float]]: ...

    @property
    def state(self) -> NDArray[np.float64]: ...

    @property
    def step_index(self) -> int: ...

    @property
    def scenario(self) -> Scenario: ...


def _require_matplotlib() -> None:
    try:
        import matplotlib  # noqa: F401
    except ImportError as error:  # pragma: no cover - depends on the install
        raise ImportError(
            f"rendering needs matplotlib, which is not installed: {INSTALL_HINT}"
        ) from error


def _agg_figure(figsize: tuple[float, float], dpi: float) -> Figure:
    """A figure on its own Agg canvas, outside pyplot's global figure list."""
    _require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(figure)
    return figure


def _style_axes(ax: Axes) -> None:
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, color="0.9", linewidth=0.6)
    ax.set_axisbelow(True)


def _arrow_length(task: Task) -> float:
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


class Renderer:
    """Draws :class:`gym_cnc.env.TrackingEnv` snapshots; created by the env's first ``render()``.

    Args:
        render_mode: ``"rgb_array"``: :meth:`draw` returns an (H, W, 3) uint8 image, the same
            shape for every frame; ``"human"``: :meth:`draw` updates a matplotlib window and
            returns None. Where no window can be opened (no display, a non-interactive
            backend), human mode warns once and draws off-screen instead.
        figsize: figure size (width, height) [inch].
        dpi: resolution [pixel/inch]; the image is ``figsize * dpi`` pixels, 640 × 480 by
            default (multiples of 16, as video encoders want).

    Raises:
        ValueError: an unknown ``render_mode``.
        ImportError: matplotlib is missing (``pip install 'gym-cnc[render]'``).
    """

    def __init__(
        self,
        render_mode: str,
        figsize: tuple[float, float] = (6.4, 4.8),
        dpi: float = 100.0,
    ) -> None:
        if render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES}, got {render_mode!r}")
        _require_matplotlib()
        self.render_mode = render_mode
        self._figsize = figsize
        self._dpi = dpi
        self._window = False  # a pyplot window that is shown and updated
        self._shown = False
        self._task: Task | None = None
        self._background: Any = None
        self._dynamic: list[Any] = []
        self._figure = self._open_window() if render_mode == "human" else self._offscreen()
        # Blitting redraws only the moving artists over a saved picture of the static ones.
        self._blit = render_mode == "rgb_array"

    # -- figure set-up ---------------------------------------------------------------------

    def _offscreen(self) -> Figure:
        return _agg_figure(self._figsize, self._dpi)

    def _open_window(self) -> Figure:
        import matplotlib
        import matplotlib.pyplot as plt

        try:
            figure = plt.figure(figsize=self._figsize, dpi=self._dpi)
        except Exception as error:  # any GUI failure (no display, no toolkit): draw off-screen
            warnings.warn(
                f"render_mode='human' cannot open a window ({error}); drawing off-screen. "
                "Use render_mode='rgb_array' to record frames.",
                UserWarning,
                stacklevel=3,
            )
            return self._offscreen()
        backend = str(matplotlib.get_backend()).lower()
        if backend in _NON_INTERACTIVE:
            plt.close(figure)
            warnings.warn(
                f"render_mode='human' cannot show a window with matplotlib's {backend!r} "
                "backend (no display?); drawing off-screen. Use render_mode='rgb_array' to "
                "record frames, or set MPLBACKEND to a GUI backend.",
                UserWarning,
                stacklevel=3,
            )
            return self._offscreen()
        self._window = True
        return figure

    def _window_closed(self) -> bool:
        import matplotlib.pyplot as plt

        return not plt.fignum_exists(self._figure.number)

    def _build(self, task: Task) -> None:
        """Draw the task's static layer and create the moving artists."""
        from matplotlib.patches import Circle, FancyArrowPatch

        figure = self._figure
        figure.clear()
        ax = figure.add_subplot()
        figure.subplots_adjust(left=0.1, right=0.74, bottom=0.1, top=0.92)  # legend at right
        self._ax = ax
        animated = self._blit
        x0, x1, y0, y1 = task.arena
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal", adjustable="box")
        ax.set_autoscale_on(False)
        _style_axes(ax)
        _draw_task_layer(ax, task, reference_zorder=2.0)

        radius = task.robot.footprint_radius
        (self._path_line,) = ax.plot(
            [], [], color=PATH_COLOR, linewidth=1.6, label="path", animated=animated, zorder=3
        )
        (self._error_line,) = ax.plot(
            [], [], color=TARGET_COLOR, linewidth=0.8, linestyle=":", animated=animated, zorder=3
        )
        (self._target,) = ax.plot(
            [],
            [],
            linestyle="none",
            marker="x",
            markersize=7,
            markeredgewidth=2,
            color=TARGET_COLOR,
            label="reference point",
            animated=animated,
            zorder=6,
        )
        self._robot = Circle(
            (0.0, 0.0),
            radius,
            facecolor=ROBOT_FACE,
            edgecolor="k",
            linewidth=1.0,
            animated=animated,
            zorder=4,
            label="robot",
        )
        ax.add_patch(self._robot)
        self._heading = FancyArrowPatch(
            (0.0, 0.0),
            (1.0, 0.0),
            arrowstyle="-|>",
            mutation_scale=10,
            color="k",
            linewidth=1.2,
            shrinkA=0.0,
            shrinkB=0.0,
            animated=animated,
            zorder=5,
        )
        ax.add_patch(self._heading)
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
        self._title = ax.set_title(" ", fontsize=10)
        self._title.set_animated(animated)
        self._arrow_length = _arrow_length(task)
        self._dynamic = [
            self._path_line,
            self._error_line,
            self._robot,
            self._heading,
            self._target,
            self._title,
        ]
        self._task = task
        self._background = None
        if self._blit:
            canvas = self._figure.canvas
            canvas.draw()  # the static layer only: animated artists are skipped
            self._background = canvas.copy_from_bbox(figure.bbox)  # type: ignore[attr-defined]

    # -- drawing ---------------------------------------------------------------------------

    def _update(self, env: RenderableEnv) -> None:
        task = env.task
        x, y, theta = (float(s) for s in env.state[:3])
        k = min(int(env.step_index), task.reference.num_samples - 1)
        xr, yr = float(task.reference.x[k]), float(task.reference.y[k])
        path = np.asarray(env.path, dtype=np.float64).reshape(-1, 2)
        self._path_line.set_data(path[:, 0], path[:, 1])
        self._error_line.set_data([x, xr], [y, yr])
        self._target.set_data([xr], [yr])
        self._robot.center = (x, y)
        # The simulated robot's footprint, which may differ from the nominal one in the task.
        radius = env.scenario.robot.footprint_radius
        self._robot.set_radius(radius)
        collided = len(task.obstacles) > 0 and task.obstacles.clearance(x, y, radius) <= 0.0
        self._robot.set_facecolor(ROBOT_COLLIDED_FACE if collided else ROBOT_FACE)
        length = self._arrow_length
        self._heading.set_positions(
            (x, y), (x + length * math.cos(theta), y + length * math.sin(theta))
        )
        t = env.step_index * task.control_dt
        self._title.set_text(
            f"{task.reference.name}   t = {t:5.1f} s   error {math.hypot(xr - x, yr - y):.3f} m"
            + ("   COLLISION" if collided else "")
        )

    def draw(self, env: RenderableEnv) -> NDArray[np.uint8] | None:
        """Draw the environment's current state.

        Args:
            env: the (unwrapped) environment.

        Returns:
            ``"rgb_array"``: the frame, (H, W, 3) uint8; ``"human"``: None.
        """
        if self._window and self._window_closed():
            self._figure = self._open_window()  # the user closed it: open a new one
            self._task = None
            self._shown = False
        if env.task is not self._task:
            self._build(env.task)
        self._update(env)
        if self.render_mode == "human":
            self._show(env)
            return None
        return self._frame()

    def _frame(self) -> NDArray[np.uint8]:
        figure = self._figure
        canvas: Any = figure.canvas
        if self._blit and self._background is not None:
            canvas.restore_region(self._background)
            for artist in self._dynamic:
                figure.draw_artist(artist)
        else:
            canvas.draw()
        return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()

    def _show(self, env: RenderableEnv) -> None:
        if not self._window:
            return
        import matplotlib.pyplot as plt

        fps = getattr(env, "metadata", {}).get("render_fps") or 10
        interval = 1.0 / float(fps)
        if not self._shown:
            plt.figure(self._figure.number)  # make ours the figure plt.pause shows
            plt.pause(interval)
            self._shown = True
        else:
            # Like plt.pause, without re-showing (and raising) the window on every frame.
            self._figure.canvas.draw_idle()
            self._figure.canvas.start_event_loop(interval)

    def close(self) -> None:
        """Close the window (human mode) and release the figure."""
        if self._window:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._window = False
        self._figure.clear()
        self._task = None
        self._background = None
        self._dynamic = []


# -- offline figures -----------------------------------------------------------------------


def new_axes(figsize: tuple[float, float] = (6.0, 5.0), dpi: float = 100.0) -> Axes:
    """An ``Axes`` on a new figure with its own Agg canvas (no pyplot state).

    Args:
        figsize: (width, height) [inch].
        dpi: resolution [pixel/inch].

    Returns:
        The axes; ``ax.figure`` is the figure (see :func:`save_figure`).
    """
    return _agg_figure(figsize, dpi).add_subplot()


def _draw_task_layer(ax: Axes, task: Task, reference_zorder: float = 3.5) -> None:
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
    _draw_task_layer(ax, task)
    ax.set_aspect("equal", adjustable="datalim")
    _style_axes(ax)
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
        theta, length = array[-1, 2], _arrow_length(task)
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
            ax.plot(
                array[hit, 0],
                array[hit, 1],
                linestyle="none",
                marker="x",
                markersize=6,
                color=TARGET_COLOR,
                zorder=6,
                label=None if "collision" in labels else "collision",
            )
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
