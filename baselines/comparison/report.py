"""The files of the comparison: the Markdown table, CSV and JSON, and the timing files.

Every value in ``table.md``, ``results.csv`` and ``results.json`` is a deterministic function of
the per-episode metrics, which are deterministic functions of (policy, scenario, seed): the same
seeds give the same files byte for byte, whatever the number of workers or the output folder.
Wall-clock compute times are not reproducible, so they go to ``timing.md`` and ``timing.csv``
only.

The summaries are :mod:`baselines.comparison.summary`'s. Markdown: the worst clearance is "—"
without obstacles; numbers have 3 significant digits (std 2); CSV and JSON hold Python's shortest
round-trip repr of every float (JSON writes ``inf``/``nan`` as null).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.comparison.jobs import JobResult
from baselines.comparison.scenarios import SCENARIOS
from baselines.comparison.summary import Row

# The paper's Table 1 (NOTES.md §7): MSE (x, y, theta) [m², m², rad²] on the paths with obstacle.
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


# -- formatting ----------------------------------------------------------------------------


def fmt(value: float | None, digits: int = 3) -> str:
    """A number for the Markdown table: ``digits`` significant digits, "—" for none or NaN."""
    if value is None or math.isnan(value):
        return "—"
    if math.isinf(value):
        return "∞" if value > 0 else "-∞"
    text = f"{value:.{digits}g}"
    return "0" if text in ("-0", "0") else text


def fmt_mean_std(row: Row, key: str) -> str:
    """``mean ± std`` of ``key`` in ``row`` ("—" when absent)."""
    if f"{key}_mean" not in row:
        return "—"
    mean, std = row[f"{key}_mean"], row[f"{key}_std"]
    if std is not None and mean is not None and abs(std) <= 1e-12 * max(abs(mean), 1e-300):
        std = 0.0  # equal values over the seeds: the std is rounding noise of the mean
    return fmt(mean) if row["seeds"] == 1 else f"{fmt(mean)} ± {fmt(std, 2)}"


def _count(rate: float, seeds: int) -> str:
    return f"{round(rate * seeds)}/{seeds}"


def _clearance(value: float) -> str:
    return fmt(value) if math.isfinite(value) else "—"  # inf: no obstacle


def _markdown(header: Sequence[str], body: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cells) + " |" for cells in body]
    return lines


def _short(env_id: str) -> str:
    return env_id.split("/")[-1]


def table1_lines(rows: Sequence[Row]) -> list[str]:
    """The paper's Table 1 beside our MSE on the same two scenarios (empty if neither ran)."""
    body: list[list[str]] = []
    for scenario, paper in PAPER_TABLE1.items():
        ours = [r for r in rows if r["scenario"] == scenario]
        if not ours:
            continue
        path = scenario.replace("-obstacle", ", with obstacle")
        for source, values in paper.items():
            body.append([path, f"paper, {source}", *(fmt(v) for v in values)])
            path = ""
        for r in ours:
            keys = ("mse_x", "mse_y", "mse_theta")
            body.append([path, f"{r['policy']}", *(fmt_mean_std(r, k) for k in keys)])
            if "replanned_mse_x_mean" in r:
                replanned = ("replanned_mse_x", "replanned_mse_y", "replanned_mse_theta")
                cells = (fmt_mean_std(r, k) for k in replanned)
                body.append(["", f"{r['policy']}, vs its re-planned reference", *cells])
    if not body:
        return []
    header = ["path", "source", "MSE x [m²]", "MSE y [m²]", "MSE θ [rad²]"]
    return [
        "## The paper's Table 1 beside ours",
        "",
        "The paper does not say whether its MSE (eq. 41) is taken against the original or the",
        "re-planned reference, so the cognitive policies show both. Our numbers: mean ± std over",
        "the seeds, against the environment's (original) reference unless marked.",
        "",
        *_markdown(header, body),
        "",
    ]


def scenario_lines(rows: Sequence[Row]) -> list[str]:
    """One section per scenario: a row per policy."""
    header = [
        "policy",
        "model",
        "MSE x [m²]",
        "MSE y [m²]",
        "MSE θ [rad²]",
        "completed",
        "collided",
        "min clearance [m]",
        "RMS torque [N·m]",
        "smoothness [N²·m²]",
    ]
    lines: list[str] = []
    for scenario in dict.fromkeys(r["scenario"] for r in rows):
        spec = SCENARIOS[scenario]
        group = [r for r in rows if r["scenario"] == scenario]
        kind = f"paper, `{spec.base}`" if spec.paper else f"generalisation of `{_short(spec.base)}`"
        lines += [f"### {scenario} ({kind})", "", f"{spec.description}.", ""]
        body = [
            [
                r["policy"],
                r["model"] if r["model"] == "scripted" else _short(r["model"]),
                fmt_mean_std(r, "mse_x"),
                fmt_mean_std(r, "mse_y"),
                fmt_mean_std(r, "mse_theta"),
                _count(r["completed_rate"], r["seeds"]),
                _count(r["collided_rate"], r["seeds"]),
                _clearance(r["min_clearance_worst"]),
                fmt_mean_std(r, "rms_torque"),
                fmt_mean_std(r, "torque_smoothness"),
            ]
            for r in group
        ]
        lines += [*_markdown(header, body), ""]
    return lines


def ranking_table(ranking: Sequence[Row]) -> list[str]:
    """The ranking as Markdown table lines."""
    header = ["rank", "policy", "mean rank", "clean scenarios", "median position MSE [m²]"]
    body = [
        [
            str(i + 1),
            r["policy"],
            f"{r['mean_rank']:.2f}",
            f"{r['clean']}/{r['scenarios']}",
            fmt(r["median_position_mse"]),
        ]
        for i, r in enumerate(ranking)
    ]
    return _markdown(header, body)


def ranking_lines(ranking: Sequence[Row]) -> list[str]:
    """The ranking section."""
    return [
        "## Ranking",
        "",
        "In each scenario the policies are ordered by seeds completed, then seeds without",
        "collision, then position MSE (x + y, mean over seeds); *mean rank* averages that place",
        "over the scenarios; *clean* counts the scenarios every seed of which completed without",
        "collision.",
        "",
        *ranking_table(ranking),
        "",
    ]


def write_table(
    path: Path,
    rows: Sequence[Row],
    ranking: Sequence[Row],
    header: Sequence[str],
    notes: Sequence[str],
) -> None:
    """Write ``table.md``: header lines, Table 1, ranking, the per-scenario tables, notes."""
    lines = [*header, "", *table1_lines(rows), *ranking_lines(ranking)]
    lines += ["## Every scenario", "", *scenario_lines(rows)]
    if notes:
        lines += ["## Notes", "", *notes, ""]
    path.write_text("\n".join(lines).rstrip("\n") + "\n", encoding="utf-8")


README_BEGIN = "<!-- compare:begin -->"
README_END = "<!-- compare:end -->"


def _demote(lines: Sequence[str]) -> list[str]:
    """Headings one level down (``## x`` -> ``### x``), for a block inside a README section."""
    return [f"#{line}" if line.startswith("#") else line for line in lines]


def readme_lines(
    rows: Sequence[Row],
    ranking: Sequence[Row],
    command: str,
    table: Path,
    figure: Path | None,
) -> list[str]:
    """The README's results block: Table 1 beside ours, ranking, paper scenarios, a figure.

    Args:
        rows: the summary rows.
        ranking: the ranking rows.
        command: the command that reproduces the numbers.
        table: the full ``table.md`` (linked, relative to the working directory).
        figure: a figure to show, or None.
    """
    paper = [r for r in rows if SCENARIOS[r["scenario"]].paper]
    lines = [
        f"Generated by `{command} --readme README.md`; every scenario, generalisation included,"
        f" is in [`{table.as_posix()}`]({table.as_posix()}).",
        "",
        *_demote(table1_lines(rows)),
        *_demote(ranking_lines(ranking)),
    ]
    if paper:
        lines += ["### The paper's scenarios", "", *_demote(scenario_lines(paper))]
    if figure is not None:
        name = figure.stem
        lines += [
            f"![{name}: every controller's path, error, velocities and wheel torques]"
            f"({figure.as_posix()})",
            "",
        ]
    return lines


def readme_markers(path: Path) -> tuple[list[str], int, int]:
    """The lines of ``path`` and the indices of its :data:`README_BEGIN`, :data:`README_END`.

    Raises:
        ValueError: the file is missing, lacks either marker line, or has them out of order.
    """
    if not path.is_file():
        raise ValueError(f"--readme {str(path)!r}: no such file")
    text = path.read_text(encoding="utf-8").split("\n")
    try:
        begin, end = text.index(README_BEGIN), text.index(README_END)
    except ValueError:
        raise ValueError(
            f"{path} needs the lines {README_BEGIN!r} and {README_END!r} around the block"
            " that --readme rewrites"
        ) from None
    if end < begin:
        raise ValueError(f"{path}: {README_END!r} comes before {README_BEGIN!r}")
    return text, begin, end


def update_readme(path: Path, lines: Sequence[str]) -> None:
    """Replace the lines between :data:`README_BEGIN` and :data:`README_END` of ``path``.

    Raises:
        ValueError: as :func:`readme_markers`.
    """
    text, begin, end = readme_markers(path)
    block = [README_BEGIN, "", *lines]
    while block[-1] == "":
        block.pop()
    text[begin : end + 1] = [*block, "", README_END]
    path.write_text("\n".join(text), encoding="utf-8")


# -- CSV and JSON --------------------------------------------------------------------------


def _csv_value(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)


def write_csv(path: Path, rows: Sequence[Row]) -> None:
    """One line per (scenario, policy); a metric absent for a policy is an empty cell."""
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_csv_value(row[c]) if c in row else "" for c in columns])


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
    """Deterministic JSON (keys in insertion order, floats as Python's repr)."""
    text = json.dumps(_finite(content), indent=1, ensure_ascii=False, allow_nan=False)
    path.write_text(text + "\n", encoding="utf-8")


def episode_records(results: Iterable[JobResult]) -> list[Row]:
    """Every episode's metrics (no timing), sorted by scenario, policy, seed order given."""
    return [
        {
            "scenario": r.job.scenario,
            "policy": r.job.policy,
            "seed": r.job.seed,
            "replan": r.replan,
            "metrics": r.metrics,
        }
        for r in results
    ]


# -- timing --------------------------------------------------------------------------------


def write_timing(
    directory: Path,
    results: Sequence[JobResult],
    policies: Sequence[str],
    scenarios: Sequence[str],
    header: Sequence[str],
) -> None:
    """``timing.csv`` (per scenario and policy) and ``timing.md`` (per policy)."""
    per: dict[tuple[str, str], list[JobResult]] = {}
    for r in results:
        per.setdefault((r.job.scenario, r.job.policy), []).append(r)
    with open(directory / "timing.csv", "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(["scenario", "policy", "seeds", "median_compute_ms", "wall_s_total"])
        for scenario in scenarios:
            for policy in policies:
                runs = per.get((scenario, policy), [])
                if runs:
                    compute = np.median([r.timing["median_compute_s"] for r in runs]) * 1e3
                    wall = sum(r.timing["wall_s"] for r in runs)
                    writer.writerow([scenario, policy, len(runs), f"{compute:.4g}", f"{wall:.3g}"])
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
    lines = [*header, "", *_markdown(columns, body)]
    (directory / "timing.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
