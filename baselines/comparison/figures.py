"""The comparison's figures: the aggregate, and one PNG per exact paper episode.

``aggregate.png`` draws, per policy, the IQM of the position RMSE and the share of episodes
completed over the randomised test scenarios, with their 95 % stratified bootstrap intervals
(:func:`baselines.comparison.summary.aggregate`).

Each scenario figure shows one episode of every policy (an RL family's first training seed): the
paths over the reference and the obstacles (with the re-planned references dotted), the tracking
error |p_r - p| over time, the linear and angular velocities, and the left and right wheel
torques (held over each control period). A policy keeps its colour in every figure. The PNGs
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
from gym_cnc.figures import plot_episode, plot_task

# tab10 without its grey (C7), which is the reference's colour.
_PALETTE = ("C0", "C1", "C2", "C3", "C4", "C5", "C6", "C8", "C9")
_MARGIN = 0.4  # [m] shown around the reference in the path panel
COLORS: dict[str, str] = {name: _PALETTE[i % len(_PALETTE)] for i, name in enumerate(POLICIES)}


def _figure() -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(15.0, 9.5), dpi=100, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def scenario_figure(scenario: str, results: Sequence[JobResult]) -> Any:
    """The figure of ``scenario`` from jobs that kept their episode (one per policy).

    Args:
        scenario: a scenario name.
        results: the kept episodes, in the policy order of the legend.

    Returns:
        A matplotlib ``Figure`` on an Agg canvas (no pyplot state).
    """
    spec = SCENARIOS[scenario]
    seed = results[0].job.episode_seed
    env = spec.make_env()
    env.reset(seed=seed)
    task = env.unwrapped.task  # type: ignore[attr-defined]
    env.close()

    figure = _figure()
    grid = figure.add_gridspec(3, 3)
    path_ax = figure.add_subplot(grid[0:2, 0:2])
    error_ax = figure.add_subplot(grid[0, 2])
    speed_ax = figure.add_subplot(grid[1, 2], sharex=error_ax)
    turn_ax = figure.add_subplot(grid[2, 2], sharex=error_ax)
    left_ax = figure.add_subplot(grid[2, 0], sharex=error_ax)
    right_ax = figure.add_subplot(grid[2, 1], sharex=error_ax, sharey=left_ax)

    plot_task(task, path_ax)
    # Policies with the same PSO seed usually re-plan the same detour: draw each one once.
    replanned: list[tuple[np.ndarray, list[str]]] = []
    for result in results:
        if result.followed is None:
            continue
        for xy, names in replanned:
            if np.array_equal(xy, result.followed):
                names.append(result.job.policy)
                break
        else:
            replanned.append((result.followed, [result.job.policy]))
    for xy, names in replanned:
        path_ax.plot(
            xy[:, 0],
            xy[:, 1],
            color=COLORS[names[0]],
            linestyle=":",
            linewidth=1.2,
            label=f"re-planned ({', '.join(names)})",
            zorder=3.6,
        )
    errors: list[np.ndarray] = []
    speeds: list[np.ndarray] = []
    turns: list[np.ndarray] = []
    for result in results:
        episode = result.episode
        assert episode is not None, result.job
        name = result.job.policy
        color = COLORS[name]
        plot_episode(task, episode.pose, path_ax, label=name, color=color, draw_task=False)
        t = episode.time
        error = np.hypot(*(episode.reference_pose[:, :2] - episode.pose[:, :2]).T)
        errors.append(error)
        speeds.append(episode.velocity[:, 0])
        turns.append(episode.velocity[:, 1])
        error_ax.plot(t, error, color=color, linewidth=1.2)
        speed_ax.plot(t, episode.velocity[:, 0], color=color, linewidth=1.2)
        turn_ax.plot(t, episode.velocity[:, 1], color=color, linewidth=1.2)
        if len(episode.torque):
            for ax, column in ((left_ax, 0), (right_ax, 1)):
                ax.step(t[:-1], episode.torque[:, column], where="post", color=color, lw=1.0)

    legend = path_ax.get_legend()
    if legend is not None:
        legend.remove()
    handles, labels = path_ax.get_legend_handles_labels()
    figure.legend(handles, labels, loc="outside upper center", ncols=7, fontsize=9, frameon=False)
    path_ax.set_title(f"{scenario}: paths (seed {seed}; o start, disc end, x collision)")
    # A policy that leaves the arena would shrink everyone else's path and curves to a dot:
    # show the task's surroundings, and clip the curves to what the tracking policies reach.
    x0, x1, y0, y1 = task.reference.bounds()
    path_ax.set_xlim(x0 - _MARGIN, x1 + _MARGIN)
    path_ax.set_ylim(y0 - _MARGIN, y1 + _MARGIN)
    path_ax.set_aspect("equal", adjustable="box")
    for ax, curves in ((error_ax, errors), (speed_ax, speeds), (turn_ax, turns)):
        values = np.abs(np.concatenate(curves)) if curves else np.zeros(1)
        bound = 1.2 * max(float(np.quantile(values, 0.98)), 1e-3)
        ax.set_ylim(0.0 if ax is error_ax else -bound, bound)
    for ax, title, unit in (
        (error_ax, "tracking error |p_r - p|", "[m]"),
        (speed_ax, "linear velocity v", "[m/s]"),
        (turn_ax, "angular velocity ω", "[rad/s]"),
        (left_ax, "left wheel torque τ_L", "[N·m]"),
        (right_ax, "right wheel torque τ_R", "[N·m]"),
    ):
        ax.set_title(title, fontsize=10)
        ax.set_ylabel(unit)
        ax.grid(True, color="0.9", linewidth=0.6)
    for ax in (turn_ax, left_ax, right_ax):
        ax.set_xlabel("t [s]")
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
