"""The files of the comparison: ``table.md``, ``episodes.csv``, ``summary.json`` and the timing.

Every value in ``table.md``, ``episodes.csv`` and ``summary.json`` is a deterministic function
of the per-episode metrics, which are deterministic functions of (policy, scenario, training
seed, episode seed): the same run gives the same files byte for byte, whatever the number of
workers or the output folder. Wall-clock compute times are not reproducible, so they go to
``timing.md`` only, which is not part of the committed results.

Markdown: 3 significant digits for means, 2 for interval ends, "—" where there is nothing to
show (no obstacle, no completed episode). CSV and JSON hold Python's shortest round-trip repr
of every float (JSON writes inf/nan as null). Every file is written atomically
(:mod:`baselines.files`).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from baselines import files
from baselines.comparison.jobs import JobResult, inputs
from baselines.comparison.scenarios import SCENARIOS
from baselines.comparison.summary import MSE_KEYS, Row

# The paper's Table 1 (docs/paper-notes.md §7): MSE (x, y, theta) [m², m², rad²], paths with
# obstacle.
PAPER_TABLE1: dict[str, dict[str, tuple[float, float, float]]] = {
    "lemniscate-obstacle": {
        "simulation": (0.023, 0.027, 0.0356),
        "experiment": (0.024, 0.029, 0.0399),
    },
    "square-obstacle": {
        "simulation": (0.039, 0.055, 0.0317),
        "experiment": (0.062, 0.090, 0.0339),
    },
}
EPISODE_METRICS: tuple[str, ...] = (
    "min_clearance",
    "collision_steps",
    "peak_torque",
    "rms_torque",
    "torque_smoothness",
    "mean_speed",
    "peak_angular_speed",
)
EPISODE_COLUMNS: tuple[str, ...] = (
    "policy",
    "scenario",
    "split",
    "train_seed",
    "episode_seed",
    "action_mode",
    *MSE_KEYS,
    "completed",
    "collided",
    "terminated",
    "steps",
    *EPISODE_METRICS,
    "replan",
)


# -- formatting ----------------------------------------------------------------------------


def fmt(value: float | None, digits: int = 3) -> str:
    """A number for the Markdown table: ``digits`` significant digits, "—" for none or NaN."""
    if value is None or math.isnan(value):
        return "—"
    if math.isinf(value):
        return "∞" if value > 0 else "-∞"
    text = f"{value:.{digits}g}"
    return "0" if text in ("-0", "0") else text


def fmt_interval(row: Row, key: str) -> str:
    """``mean [low, high]`` of ``key`` in ``row``; the mean alone for one episode; "—" if absent."""
    if f"{key}_mean" not in row:
        return "—"
    mean, interval = row[f"{key}_mean"], row.get(f"{key}_ci")
    if interval is None:
        return fmt(mean)
    low, high = interval
    if fmt(low, 2) == fmt(high, 2) == fmt(mean, 2):
        return fmt(mean)  # every episode the same: nothing varies
    return f"{fmt(mean)} [{fmt(low, 2)}, {fmt(high, 2)}]"


def _markdown(header: Sequence[str], body: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cells) + " |" for cells in body]
    return lines


def _short(env_id: str) -> str:
    return env_id.split("/")[-1]


def _model(row: Row) -> str:
    if row["model"] == "scripted":
        return "scripted"
    seeds = row["train_seeds"]
    return f"{_short(row['model'])} ({len(seeds)} seed{'s' if len(seeds) != 1 else ''})"


def _outcomes(row: Row) -> list[str]:
    n = row["episodes"]
    return [f"{row['completed']}/{n}", f"{row['collided']}/{n}", f"{row['left_arena']}/{n}"]


def _clearance(value: float) -> str:
    return fmt(value) if math.isfinite(value) else "—"  # inf: no obstacle


# -- sections ------------------------------------------------------------------------------

PROTOCOL = [
    "Protocol: every scenario is in one split. Defaults, `keep: best` checkpoints and",
    "hyperparameter checks use the **dev** scenarios only; **test** scenarios are scored and",
    "never tuned on (`python -m baselines.compare --list-scenarios` lists both). A test scenario",
    "is scored over 10 episodes whose seed draws the disturbance's phase and amplitude",
    "(×0.5–1.5) and a start offset of up to 3 cm and 0.05 rad; `*-paper` rows are the paper's",
    "exact, deterministic episode (n = 1). MSE (eq. 41, against the environment's reference)",
    "is the mean over the *completed* episodes with a 95 % bootstrap interval over training",
    "seeds × episodes; episodes that collided or left the arena are counted beside it, never",
    "averaged in. Obstacle positions and where the disturbance enters are our choices (the",
    "paper's are unknown), so Table 1 is a comparison of orders of magnitude, not of digits.",
]


def information_lines(rows: Sequence[Row], policies: Sequence[str]) -> list[str]:
    """What each controller is given, and its models' training seeds."""
    body = []
    for policy in policies:
        mine = [r for r in rows if r["policy"] == policy]
        if not mine:
            continue
        seeds = sorted({s for r in mine for s in r["train_seeds"]})
        models = sorted({_short(r["model"]) for r in mine if r["model"] != "scripted"})
        modes = sorted({m for r in mine for m in r.get("action_modes", ["torque"])})
        body.append(
            [
                policy,
                inputs(policy),
                ", ".join(modes),
                ", ".join(models) or "scripted",
                ", ".join(str(s) for s in seeds) or "—",
            ]
        )
    header = ["policy", "inputs", "actions", "models (trained on)", "training seeds"]
    return [
        "## What each controller is given",
        "",
        "The scripted controllers read `env.unwrapped.task` at each episode start (privileged:",
        "the reference, the obstacle vertices, which the cognitive policies and `nmpc` re-plan",
        "around, and the nominal robot); the RL policies see only the observation. Actions:",
        "`torque`, the wheel torques (the paper's input); `velocity`, a commanded (v, ω) that",
        "an inverse-dynamics servo on the nominal robot turns into torques (`gym_cnc.actions`).",
        "Every effort and smoothness figure is of the torque applied.",
        "",
        *_markdown(header, body),
        "",
    ]


def aggregate_lines(
    aggregates: Sequence[Row], ranking: Sequence[Row], figure: str | None
) -> list[str]:
    """The aggregate over the randomised test scenarios, with the ranking's columns."""
    if not aggregates:
        return []
    ranks = {r["policy"]: r for r in ranking}
    order = sorted(aggregates, key=lambda a: (a["iqm_position_rmse"], -a["success_rate"]))
    body = []
    for a in order:
        low, high = a["iqm_position_rmse_ci"]
        slow, shigh = a["success_rate_ci"]
        r = ranks.get(a["policy"])
        body.append(
            [
                a["policy"],
                f"{fmt(a['iqm_position_rmse'])} [{fmt(low, 2)}, {fmt(high, 2)}]",
                f"{a['success_rate']:.0%} [{slow:.0%}, {shigh:.0%}]",
                "—" if r is None else f"{r['mean_rank']:.2f}",
                "—" if r is None else f"{r['clean']}/{r['scenarios']}",
                str(a["episodes"]),
            ]
        )
    header = [
        "policy",
        "IQM position RMSE [m] [95 % CI]",
        "completed [95 % CI]",
        "mean rank",
        "clean scenarios",
        "episodes",
    ]
    n = aggregates[0]["scenarios"]
    lines = [
        "## Test split, all scenarios together",
        "",
        f"Over the {n} randomised test scenarios: the interquartile mean of the position RMSE",
        "√(MSE_x + MSE_y), a failed episode (collision, left the arena) scored 1 m, and the share",
        "of episodes completed, each with a 95 % stratified bootstrap interval (episodes",
        "resampled within each scenario). *Mean rank*: the place in each scenario (episodes",
        "completed, then mean position MSE), averaged; *clean*: scenarios where every episode",
        "completed.",
        "",
        *_markdown(header, body),
        "",
    ]
    if figure is not None:
        lines += [f"![aggregate over the test scenarios]({figure})", ""]
    return lines


SCENARIO_HEADER = [
    "policy",
    "model",
    "MSE x [m²]",
    "MSE y [m²]",
    "MSE θ [rad²]",
    "completed",
    "collided",
    "left arena",
    "min clearance [m]",
    "RMS torque [N·m]",
    "smoothness [N²·m²]",
]


def table1_lines(rows: Sequence[Row]) -> list[str]:
    """The paper's Table 1 beside our MSE on the same two scenarios (empty if neither ran)."""
    body: list[list[str]] = []
    keys = ("mse_x", "mse_y", "mse_theta")
    replanned = ("replanned_mse_x", "replanned_mse_y", "replanned_mse_theta")
    for scenario, paper in PAPER_TABLE1.items():
        ours = [r for r in rows if r["scenario"] in (scenario, f"{scenario}-paper")]
        if not ours:
            continue
        path = scenario.replace("-obstacle", ", with obstacle")
        for source, values in paper.items():
            body.append([path, f"paper, {source}", *(fmt(v) for v in values), "", "", ""])
            path = ""
        for r in ours:
            episode = "exact paper episode" if r["kind"] == "paper (exact)" else "randomised"
            body.append(
                [
                    "",
                    f"{r['policy']}, {episode}",
                    *(fmt_interval(r, k) for k in keys),
                    *_outcomes(r),
                ]
            )
            if "replanned_mse_x_mean" in r:
                cells = (fmt_interval(r, k) for k in replanned)
                body.append(["", "↳ vs its re-planned path", *cells, "", "", ""])
    if not body:
        return []
    header = ["path", "source", *SCENARIO_HEADER[2:8]]  # the MSEs and the outcomes
    return [
        "## The paper's Table 1 beside ours",
        "",
        "The paper does not say whether its MSE (eq. 41) is against the original or the",
        "re-planned reference. Ours is against the environment's (original) reference; for the",
        "policies that re-plan (the cognitive ones and `nmpc`) a second line (↳) scores the same",
        "episodes against the path they re-planned, as planned (its first sample the original",
        "reference's, not the robot's start). An MSE is over the completed episodes only: read",
        "it with the counts beside it.",
        "",
        *_markdown(header, body),
        "",
    ]


def _target(scenario: str) -> tuple[str, tuple[float, float, float]] | None:
    """The issue's per-family target on a paper scenario: Table 1 (simulation) with the
    obstacle, a quarter of it on the same path without."""
    if scenario in PAPER_TABLE1:
        return "Table 1", PAPER_TABLE1[scenario]["simulation"]
    with_obstacle = f"{scenario}-obstacle"
    if with_obstacle in PAPER_TABLE1:
        values = PAPER_TABLE1[with_obstacle]["simulation"]
        return "¼ Table 1", (values[0] / 4, values[1] / 4, values[2] / 4)
    return None


def seed_lines(seeds: Sequence[Row]) -> list[str]:
    """The RL families' median MSE over training seeds on the randomised paper scenarios."""
    body = []
    for r in seeds:
        spec = SCENARIOS[r["scenario"]]
        target = _target(r["scenario"])
        if r["split"] != "test" or not spec.paper or spec.exact or target is None:
            continue
        # NaN (no seed completed an episode) comes back from summary.json as None.
        medians = [r[f"{k}_median"] for k in ("mse_x", "mse_y", "mse_theta")]
        medians = [math.nan if m is None else m for m in medians]
        name, bound = target
        met = all(m <= b for m, b in zip(medians, bound, strict=True))  # False for NaN
        n = len(r["train_seeds"])
        worst = max((e["episodes"] - e["completed"] for e in r["per_seed"]), default=0)
        body.append(
            [
                r["scenario"],
                r["policy"],
                str(n),
                *(fmt(m) for m in medians),
                f"{name}: " + ", ".join(fmt(b) for b in bound),
                "yes" if met else "no",
                f"{r['seeds_clean']}/{n}",
                str(worst),
            ]
        )
    if not body:
        return []
    header = [
        "scenario",
        "policy",
        "seeds",
        "MSE x [m²]",
        "MSE y [m²]",
        "MSE θ [rad²]",
        "target",
        "MSE ≤ target",
        "seeds clean",
        "most failures of a seed",
    ]
    return [
        "## Training seeds",
        "",
        "Each RL family's MSE as the *median over its training seeds* of each seed's mean over",
        "its completed randomised test episodes, against the targets the RL baselines are held",
        "to: the paper's Table 1 (simulation) where the path has its obstacle, a quarter of the",
        "same path's row where it has none. *MSE ≤ target* is about the MSE only; a family meets",
        "its target when, also, every seed is clean (*seeds clean*: seeds that completed every",
        "episode; *most failures of a seed*: the worst seed's failed episodes).",
        "",
        *_markdown(header, body),
        "",
    ]


def scenario_lines(rows: Sequence[Row], level: str = "###") -> list[str]:
    """One section per scenario: a row per policy."""
    lines: list[str] = []
    for scenario in dict.fromkeys(r["scenario"] for r in rows):
        spec = SCENARIOS[scenario]
        group = [r for r in rows if r["scenario"] == scenario]
        lines += [
            f"{level} {scenario} ({spec.split}, {spec.kind}, `{_short(spec.base)}`)",
            "",
            f"{spec.description}; {group[0]['episodes'] // max(len(group[0]['train_seeds']), 1)}"
            " episode(s).",
            "",
        ]
        body = [
            [
                r["policy"],
                _model(r),
                fmt_interval(r, "mse_x"),
                fmt_interval(r, "mse_y"),
                fmt_interval(r, "mse_theta"),
                *_outcomes(r),
                _clearance(r["min_clearance_worst"]),
                fmt_interval(r, "rms_torque"),
                fmt_interval(r, "torque_smoothness"),
            ]
            for r in group
        ]
        lines += [*_markdown(SCENARIO_HEADER, body), ""]
    return lines


def write_table(
    path: Path,
    header: Sequence[str],
    rows: Sequence[Row],
    aggregates: Sequence[Row],
    ranking: Sequence[Row],
    policies: Sequence[str],
    notes: Sequence[str],
    figure: str | None,
    seeds: Sequence[Row] = (),
) -> None:
    """Write ``table.md``: header, protocol, inputs, aggregate, Table 1, seeds, every scenario,
    notes."""
    test = [r for r in rows if r["split"] == "test"]
    dev = [r for r in rows if r["split"] == "dev"]
    lines = [*header, "", *PROTOCOL, "", *information_lines(rows, policies)]
    lines += aggregate_lines(aggregates, ranking, figure)
    lines += table1_lines(test)
    lines += seed_lines(seeds)
    if test:
        lines += ["## Every test scenario", "", *scenario_lines(test)]
    if dev:
        lines += [
            "## Dev scenarios (used for tuning and selection: not a result)",
            "",
            *scenario_lines(dev),
        ]
    if notes:
        lines += ["## Notes", "", *notes, ""]
    files.write_text(path, "\n".join(lines).rstrip("\n") + "\n")


# -- README --------------------------------------------------------------------------------

README_BEGIN = "<!-- compare:begin -->"
README_END = "<!-- compare:end -->"


def _demote(lines: Sequence[str]) -> list[str]:
    """Headings one level down (``## x`` -> ``### x``), for a block inside a README section."""
    return [f"#{line}" if line.startswith("#") else line for line in lines]


def readme_lines(
    rows: Sequence[Row],
    aggregates: Sequence[Row],
    ranking: Sequence[Row],
    policies: Sequence[str],
    command: str,
    table: Path,
    figures: Sequence[Path],
    seeds: Sequence[Row] = (),
) -> list[str]:
    """The README's results block: protocol, inputs, aggregate, Table 1, seeds, paper scenarios.

    Args:
        rows: the summary rows.
        aggregates: the aggregate rows.
        ranking: the ranking rows.
        policies: the policies, in table order.
        command: the command that reproduces the numbers.
        table: the full ``table.md`` (linked, relative to the README).
        figures: the aggregate figure, then a scenario figure (relative to the README).
        seeds: the training-seed rows (``summary.seed_rows``).
    """
    test = [r for r in rows if r["split"] == "test"]
    paper = [r for r in test if SCENARIOS[r["scenario"]].paper]
    aggregate_figure = figures[0].as_posix() if figures else None
    lines = [
        f"Generated by `{command} --readme README.md`; every scenario, dev included, is in"
        f" [`{table.as_posix()}`]({table.as_posix()}).",
        "",
        *PROTOCOL,
        "",
        *_demote(information_lines(rows, policies)),
        *_demote(aggregate_lines(aggregates, ranking, aggregate_figure)),
        *_demote(table1_lines(test)),
        *_demote(seed_lines(seeds)),
    ]
    if paper:
        lines += ["### The paper's scenarios", "", *scenario_lines(paper, "####")]
    for figure in figures[1:]:
        lines += [
            f"![{figure.stem}: every controller's path in its own panel, and the tracking errors]"
            f"({figure.as_posix()})",
            "",
        ]
    return lines


def readme_markers(path: Path) -> tuple[list[str], int, int]:
    """The lines of ``path`` and the indices of its :data:`README_BEGIN`, :data:`README_END`.

    Raises:
        ValueError: the file is missing, lacks either marker line, or has them out of order.
    """
    return files.marked_block(path, README_BEGIN, README_END)


def update_readme(path: Path, lines: Sequence[str]) -> None:
    """Replace the lines between :data:`README_BEGIN` and :data:`README_END` of ``path``.

    Raises:
        ValueError: as :func:`readme_markers`.
    """
    block = ["", *lines]
    while block and block[-1] == "":
        block.pop()
    files.replace_block(path, README_BEGIN, README_END, [*block, ""])


TIMING_BEGIN = "<!-- compare-timing:begin -->"
TIMING_END = "<!-- compare-timing:end -->"


def update_timing(path: Path, command: str, line: str) -> bool:
    """Set the line of ``command`` in the block between :data:`TIMING_BEGIN` and :data:`TIMING_END`.

    The block holds one line per command, ``- `command`: ...``; the other lines are kept.

    Returns:
        Whether ``path`` has the block (nothing is written otherwise).
    """
    try:
        text, begin, end = files.marked_block(path, TIMING_BEGIN, TIMING_END)
    except ValueError:
        return False
    key = f"- `{command}`:"
    kept = [x for x in text[begin + 1 : end] if x.startswith("- `") and not x.startswith(key)]
    files.replace_block(path, TIMING_BEGIN, TIMING_END, sorted([*kept, f"{key} {line}"]))
    return True


# -- CSV and JSON --------------------------------------------------------------------------


def _csv_value(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, float):
        return repr(value)
    return str(value)


def episode_rows(results: Iterable[JobResult]) -> list[Row]:
    """One row per episode (:data:`EPISODE_COLUMNS`), in the order of ``results``."""
    rows = []
    for r in results:
        m = r.metrics
        rows.append(
            {
                "policy": r.job.policy,
                "scenario": r.job.scenario,
                "split": SCENARIOS[r.job.scenario].split,
                "train_seed": r.job.train_seed,
                "episode_seed": r.job.episode_seed,
                "action_mode": r.action_mode,
                **{k: m.get(k) for k in MSE_KEYS},
                "completed": bool(m["truncated"]) and not bool(m["terminated"]),
                "collided": bool(m["collided"]),
                "terminated": bool(m["terminated"]),
                "steps": int(m["steps"]),
                **{k: m[k] for k in EPISODE_METRICS},
                "replan": r.replan,
            }
        )
    return rows


def write_episodes(path: Path, rows: Sequence[Row]) -> None:
    """``episodes.csv``: :data:`EPISODE_COLUMNS`, an empty cell where a metric does not apply."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(EPISODE_COLUMNS)
    for row in rows:
        writer.writerow([_csv_value(row[c]) for c in EPISODE_COLUMNS])
    files.write_text(path, buffer.getvalue())


def read_episodes(path: Path) -> list[dict[str, str]]:
    """The rows of an ``episodes.csv`` as strings (for tests and reruns)."""
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def _finite(value: Any) -> Any:
    """JSON has no inf/nan: null; nested containers converted."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Mapping):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def write_json(path: Path, content: Mapping[str, Any]) -> None:
    """Deterministic JSON (keys in insertion order, floats as Python's repr), atomically."""
    text = json.dumps(_finite(content), indent=1, ensure_ascii=False, allow_nan=False)
    files.write_text(path, text + "\n")


# -- timing --------------------------------------------------------------------------------


def write_timing(
    path: Path, results: Sequence[JobResult], policies: Sequence[str], header: Sequence[str]
) -> None:
    """``timing.md``: per policy, the compute per ``predict`` and the jobs' wall time."""
    import numpy as np

    body = []
    for policy in policies:
        runs = [r for r in results if r.job.policy == policy]
        if not runs:
            continue
        medians = np.array([r.timing["median_compute_s"] for r in runs]) * 1e3
        body.append(
            [
                policy,
                f"{np.median(medians):.3g}",
                f"{np.max(medians):.3g}",
                f"{sum(r.timing['wall_s'] for r in runs):.3g}",
            ]
        )
    columns = [
        "policy",
        "compute per step [ms], median",
        "worst episode's median [ms]",
        "jobs' wall time, model loading included [s]",
    ]
    files.write_text(path, "\n".join([*header, "", *_markdown(columns, body)]) + "\n")
