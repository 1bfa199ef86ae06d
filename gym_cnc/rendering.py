"""The live view of a :class:`gym_cnc.env.TrackingEnv`, drawn by ``render()``.

:class:`Renderer` draws a snapshot of the environment from its public state (``task``, ``path``,
``state``, ``step_index``): the reference as a dashed line, the driven path, the obstacles as
filled polygons, the robot as a disc of its footprint radius with a heading arrow, and the
current reference point. The axes are fixed to the task's arena, so every frame of an episode
has the same size and scale. ``"rgb_array"`` draws off-screen on a private Agg canvas (no pyplot
state) and blits only the moving artists; ``"human"`` updates a pyplot window in place.

The static layer and the colours come from :mod:`gym_cnc.figures` (the off-line figures of
recorded episodes), so a frame and a figure look alike. matplotlib is imported inside the
functions, as there: ``import gym_cnc`` never needs it, and without it :class:`Renderer` raises
an ``ImportError`` naming the extra (``pip install 'gym-cnc[render]'``).

>>> import gymnasium as gym, gym_cnc
>>> env = gym.make("gym_cnc/Lemniscate-v0", render_mode="rgb_array")
>>> _ = env.reset(seed=0)
>>> frame = env.render()
>>> frame.shape, frame.dtype
((480, 640, 3), dtype('uint8'))
>>> env.close()
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from gym_cnc.figures import (
    PATH_COLOR,
    ROBOT_COLLIDED_FACE,
    ROBOT_FACE,
    TARGET_COLOR,
    agg_figure,
    arrow_length,
    draw_task_layer,
    require_matplotlib,
    style_axes,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from gym_cnc.scenario import Scenario, Task

RENDER_MODES: tuple[str, ...] = ("rgb_array", "human")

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
        require_matplotlib()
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
        return agg_figure(self._figsize, self._dpi)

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
        style_axes(ax)
        draw_task_layer(ax, task, reference_zorder=2.0)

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
        self._arrow_length = arrow_length(task)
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
