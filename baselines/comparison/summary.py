"""Per-(scenario, policy) summaries of the episodes' metrics, and the ranking.

* mean ± std over the seeds, std the sample standard deviation (ddof = 1; 0 for one seed);
* ``completed``: the episode reached the last reference sample (truncated, not terminated by a
  collision or by leaving the arena); ``collided``: the footprint touched an obstacle. An episode
  that ends early has its MSE over the samples it ran, so read the MSE with these two;
* ``min_clearance_worst``: the smallest over the seeds (inf without obstacles).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from baselines.comparison.jobs import JobResult, trained_on
from baselines.comparison.scenarios import SCENARIOS

MEAN_KEYS: tuple[str, ...] = (
    "mse_x",
    "mse_y",
    "mse_theta",
    "replanned_mse_x",
    "replanned_mse_y",
    "replanned_mse_theta",
    "collision_steps",
    "min_clearance",
    "peak_torque",
    "rms_torque",
    "torque_smoothness",
    "mean_speed",
    "peak_angular_speed",
    "steps",
)
Row = dict[str, Any]


def mean_std(values: Sequence[float]) -> tuple[float, float]:
    """Mean and sample std (ddof = 1, 0 for one value); equal infinities give (inf, 0)."""
    array = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(array)):
        if np.all(array == array[0]):
            return float(array[0]), 0.0
        return math.nan, math.nan
    std = float(np.std(array, ddof=1)) if array.size > 1 else 0.0
    return float(np.mean(array)), std


def completed(values: Mapping[str, float]) -> bool:
    """The episode ran to the last reference sample."""
    return bool(values["truncated"]) and not bool(values["terminated"])


def summarise(
    results: Iterable[JobResult], policies: Sequence[str], scenarios: Sequence[str]
) -> list[Row]:
    """One row per (scenario, policy), scenarios then policies in the given order.

    Each row holds ``scenario``, ``group`` (paper / generalisation), ``policy``, ``model`` (the
    RL model's training id, or ``scripted``), ``seeds``, ``<metric>_mean``/``_std`` for
    :data:`MEAN_KEYS` present in every episode, ``completed_rate``, ``collided_rate``,
    ``min_clearance_worst`` and ``replan_failures``.
    """
    by_pair: dict[tuple[str, str], list[JobResult]] = {}
    for result in results:
        by_pair.setdefault((result.job.scenario, result.job.policy), []).append(result)
    rows: list[Row] = []
    for scenario in scenarios:
        spec = SCENARIOS[scenario]
        for policy in policies:
            runs = sorted(by_pair.get((scenario, policy), []), key=lambda r: r.job.seed)
            if not runs:
                continue
            episodes = [r.metrics for r in runs]
            row: Row = {
                "scenario": scenario,
                "group": "paper" if spec.paper else "generalisation",
                "policy": policy,
                "model": trained_on(policy, spec) or "scripted",
                "seeds": len(runs),
            }
            for key in MEAN_KEYS:
                if all(key in m for m in episodes):
                    row[f"{key}_mean"], row[f"{key}_std"] = mean_std([m[key] for m in episodes])
            row["completed_rate"] = float(np.mean([completed(m) for m in episodes]))
            row["collided_rate"] = float(np.mean([m["collided"] for m in episodes]))
            row["min_clearance_worst"] = float(min(m["min_clearance"] for m in episodes))
            row["replan_failures"] = sum(
                1 for r in runs if r.replan is not None and r.replan != "ok"
            )
            rows.append(row)
    return rows


def rank(rows: Sequence[Row], policies: Sequence[str]) -> list[Row]:
    """Rank the policies in each scenario, then by their mean rank over the scenarios.

    Within a scenario the order is: more seeds completed, then fewer collided, then the smaller
    position MSE (mse_x + mse_y, mean over seeds); ties share the best rank (1, 2, 2, 4).

    Returns:
        One row per policy: ``policy``, ``mean_rank``, ``clean`` (scenarios where every seed
        completed without collision), ``scenarios`` and ``median_position_mse``; best first.
    """
    ranks: dict[str, list[int]] = {p: [] for p in policies}
    position: dict[str, list[float]] = {p: [] for p in policies}
    clean: dict[str, int] = dict.fromkeys(policies, 0)
    for scenario in dict.fromkeys(r["scenario"] for r in rows):
        group = [r for r in rows if r["scenario"] == scenario]
        keys = {
            r["policy"]: (
                -r["completed_rate"],
                r["collided_rate"],
                r["mse_x_mean"] + r["mse_y_mean"],
            )
            for r in group
        }
        for r in group:
            name = r["policy"]
            ranks[name].append(1 + sum(1 for k in keys.values() if k < keys[name]))
            position[name].append(r["mse_x_mean"] + r["mse_y_mean"])
            clean[name] += int(r["completed_rate"] == 1.0 and r["collided_rate"] == 0.0)
    table = [
        {
            "policy": p,
            "mean_rank": float(np.mean(ranks[p])),
            "clean": clean[p],
            "scenarios": len(ranks[p]),
            "median_position_mse": float(np.median(position[p])),
        }
        for p in policies
        if ranks[p]
    ]
    order = {p: i for i, p in enumerate(policies)}
    return sorted(table, key=lambda r: (r["mean_rank"], order[r["policy"]]))
