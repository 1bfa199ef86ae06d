"""The comparison's figures: the aggregate, and one PNG per exact paper episode.

``aggregate.png`` draws, per policy, the IQM of the position RMSE and the share of episodes
completed over the randomised test scenarios, with their 95 % stratified bootstrap intervals
(:func:`baselines.comparison.summary.aggregate`).

Each scenario figure shows one episode of every policy (an RL family's first training seed) as
small multiples: one path panel per policy over the reference and the obstacles (with the
re-planned reference dotted), all with the same limits, the reference's bounds plus a margin; a
path that leaves them is clipped, marked by a triangle where it crosses the edge and named in the
panel's title. Below, the tracking error |p_r - p| of every policy over time on a log axis. A
policy keeps its colour (tab20 without its greys) in every figure. The PNGs
carry no software or date metadata and Agg draws the same pixels for the same data, so the same
seeds give the same bytes with the same matplotlib and fonts.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines import files
from baselines.comparison.jobs import JobResult
from baselines.comparison.scenarios import SCENARIOS
from baselines.comparison.summary import Row
from baselines.policies import POLICIES

# tab20 without its greys (the reference's colour): the nine dark hues, then their light pairs,
# so that the first nine policies differ in hue and every policy keeps its own colour.
_PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#bcbd22",
    "#17becf", "#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2",
    "#dbdb8d", "#9edae5",
)  # fmt: skip
MARGIN = 0.4  # [m] shown around the reference's bounds in every path panel
COLUMNS = 4  # path panels per row
COLORS: dict[str, str] = {name: _PALETTE[i % len(_PALETTE)] for i, name in enumerate(POLICIES)}


def _figure(width: float = 15.0, height: float = 9.5) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=100, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def view_limits(task: Any) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) [m] of every path panel: the reference's bounds plus :data:`MARGIN`."""
    x0, x1, y0, y1 = task.reference.bounds()
    return x0 - MARGIN, x1 + MARGIN, y0 - MARGIN, y1 + MARGIN


def _outside(xy: np.ndarray, limits: tuple[float, float, float, float]) -> np.ndarray:
    x0, x1, y0, y1 = limits
    return (xy[:, 0] < x0) | (xy[:, 0] > x1) | (xy[:, 1] < y0) | (xy[:, 1] > y1)


def _notes(task: Any, result: JobResult, limits: tuple[float, float, float, float]) -> list[str]:
    """The notes of a panel's title: collided, left arena, stopped early (else), left the view."""
    episode = result.episode
    assert episode is not None, result.job
    notes = []
    if bool(np.any(episode.collided)):
        notes.append("collided")
    ax0, ax1, ay0, ay1 = task.arena
    x, y = episode.pose[-1, :2]
    if not (ax0 <= x <= ax1 and ay0 <= y <= ay1):
        notes.append("left arena")
    elif episode.terminated and not notes:
        notes.append("stopped early")
    if bool(np.any(_outside(episode.pose[:, :2], limits))):
        notes.append("left the view")
    return notes


def _path_panel(
    ax: Any, task: Any, result: JobResult, limits: tuple[float, float, float, float]
) -> None:
    """One policy's path over the reference, clipped to ``limits``; exits marked at the edge."""
    from matplotlib.patches import Circle

    from gym_cnc.figures import draw_collisions, draw_task_layer, style_axes

    episode = result.episode
    assert episode is not None, result.job
    name = result.job.policy
    color = COLORS[name]
    draw_task_layer(ax, task)
    if result.followed is not None:
        xy = result.followed
        ax.plot(xy[:, 0], xy[:, 1], color="k", linestyle=":", linewidth=1.1, zorder=3.6)
    pose = episode.pose
    ax.plot(pose[:, 0], pose[:, 1], color=color, linewidth=1.6, zorder=3)
    ax.plot(pose[0, 0], pose[0, 1], marker="o", markersize=5, color=color, zorder=4)
    radius = task.robot.footprint_radius
    ax.add_patch(
        Circle(
            tuple(pose[-1, :2]),
            radius,
            facecolor=color,
            edgecolor="k",
            alpha=0.6,
            linewidth=0.8,
            zorder=4,
        )
    )
    hit = np.asarray(episode.collided, dtype=bool)
    if hit.any():
        draw_collisions(ax, pose[hit])
    x0, x1, y0, y1 = limits
    outside = _outside(pose[:, :2], limits)
    if outside.any():
        # Where the path first leaves the view: a triangle on the edge, pointing outwards.
        k = int(np.argmax(outside))
        x, y = pose[k, :2]
        cx, cy = float(np.clip(x, x0, x1)), float(np.clip(y, y0, y1))
        marker = ">" if x > x1 else "<" if x < x0 else "^" if y > y1 else "v"
        ax.plot(
            cx,
            cy,
            marker=marker,
            markersize=10,
            color=color,
            markeredgecolor="k",
            clip_on=False,
            zorder=7,
        )
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    style_axes(ax)
    notes = _notes(task, result, limits)
    ax.set_title(
        "\n".join([name, *([", ".join(notes)] if notes else [])]), fontsize=10, color=color
    )


def scenario_figure(scenario: str, results: Sequence[JobResult]) -> Any:
    """The figure of ``scenario`` from jobs that kept their episode (one per policy).

    One path panel per policy, :data:`COLUMNS` to a row, all with the same limits
    (:func:`view_limits`), then the tracking error of every policy on a log axis.

    Args:
        scenario: a scenario name.
        results: the kept episodes, in the policy order of the legend.

    Returns:
        A matplotlib ``Figure`` on an Agg canvas (no pyplot state); its first ``len(results)``
        axes are the path panels, in the order of ``results``, the last the tracking error.
    """
    spec = SCENARIOS[scenario]
    seed = results[0].job.episode_seed
    env = spec.make_env()
    env.reset(seed=seed)
    task = env.unwrapped.task  # type: ignore[attr-defined]
    env.close()

    limits = view_limits(task)
    rows = -(-len(results) // COLUMNS)
    aspect = (limits[3] - limits[2]) / (limits[1] - limits[0])
    panel_height = 15.0 / COLUMNS * min(max(aspect, 0.35), 1.0) + 0.45
    figure = _figure(15.0, rows * panel_height + 3.6)
    grid = figure.add_gridspec(rows + 1, COLUMNS, height_ratios=[panel_height] * rows + [3.0])
    for i, result in enumerate(results):
        ax = figure.add_subplot(grid[i // COLUMNS, i % COLUMNS])
        _path_panel(ax, task, result, limits)
    error_ax = figure.add_subplot(grid[rows, :])
    for result in results:
        episode = result.episode
        assert episode is not None, result.job
        error = np.hypot(*(episode.reference_pose[:, :2] - episode.pose[:, :2]).T)
        name = result.job.policy
        # An exact zero has no place on a log axis: leave it out rather than clip it.
        error_ax.plot(
            episode.time, np.where(error > 0, error, np.nan), color=COLORS[name], lw=1.3, label=name
        )
    error_ax.set_yscale("log")
    error_ax.set_title("tracking error |p_r - p|", fontsize=10)
    error_ax.set_ylabel("[m]")
    error_ax.set_xlabel("t [s]")
    error_ax.grid(True, which="both", color="0.9", linewidth=0.6)
    figure.legend(
        *error_ax.get_legend_handles_labels(),
        loc="outside lower center",
        ncols=-(-len(results) // -(-len(results) // 8)),  # rows of at most 8, balanced
        fontsize=9,
        frameon=False,
    )
    figure.suptitle(
        f"{scenario} (seed {seed}): reference grey dashed, re-planned path black dotted, "
        "o start, disc end, x collision, triangle where the path leaves the view",
        fontsize=11,
    )
    return figure


def aggregate_figure(aggregates: Sequence[Row], title: str) -> Any:
    """Two interval plots, IQM position RMSE and completed share, one row per policy."""
    figure = _figure()
    figure.set_size_inches(11.0, 0.45 * len(aggregates) + 1.6)
    order = sorted(aggregates, key=lambda a: (-a["iqm_position_rmse"], a["success_rate"]))
    rmse_ax, rate_ax = figure.subplots(1, 2, sharey=True)
    y = np.arange(len(order))
    for ax, key, scale, label in (
        (rmse_ax, "iqm_position_rmse", 1.0, "IQM of the position RMSE [m] (failure = 1 m)"),
        (rate_ax, "success_rate", 100.0, "episodes completed [%]"),
    ):
        for i, a in enumerate(order):
            low, high = (v * scale for v in a[f"{key}_ci"])
            color = COLORS.get(a["policy"], "C7")
            ax.plot(
                [low, high], [i, i], color=color, linewidth=6, alpha=0.45, solid_capstyle="butt"
            )
            ax.plot([a[key] * scale], [i], "|", color=color, markersize=14, markeredgewidth=2)
        ax.set_xlabel(label)
        ax.grid(True, axis="x", color="0.9", linewidth=0.6)
    from matplotlib.ticker import FuncFormatter, NullFormatter

    rmse_ax.set_xscale("log")
    rmse_ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    rmse_ax.xaxis.set_minor_formatter(NullFormatter())
    low = min(a["iqm_position_rmse_ci"][0] for a in order)
    ticks = [t for t in (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0) if t >= 0.5 * low]
    rmse_ax.set_xticks(ticks)
    rate_ax.set_xlim(-2, 102)
    rmse_ax.set_yticks(y, [a["policy"] for a in order])
    figure.suptitle(title, fontsize=10)
    return figure


def _save(figure: Any, path: Path) -> None:
    # No "Software" entry (the matplotlib version): the bytes depend on the data only.
    with files.atomic_path(path) as temporary:
        figure.savefig(temporary, format="png", dpi=100, metadata={"Software": None})


def write_aggregate_figure(path: Path, aggregates: Sequence[Row], title: str) -> Path:
    """Write :func:`aggregate_figure` to ``path``; returns it."""
    _save(aggregate_figure(aggregates, title), path)
    return path


def write_figures(
    directory: Path, results: Sequence[JobResult], policies: Sequence[str]
) -> list[Path]:
    """Write ``<scenario>.png`` for every scenario with kept episodes; returns the paths."""
    order = {p: i for i, p in enumerate(policies)}
    kept: dict[str, list[JobResult]] = {}
    for result in results:
        if result.episode is not None:
            kept.setdefault(result.job.scenario, []).append(result)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for scenario in (s for s in SCENARIOS if s in kept):
        runs = sorted(kept[scenario], key=lambda r: order[r.job.policy])
        figure = scenario_figure(scenario, runs)
        path = directory / f"{scenario}.png"
        _save(figure, path)
        written.append(path)
    return written
