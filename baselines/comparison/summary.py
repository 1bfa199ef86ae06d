"""Statistics of the comparison: per-row means with bootstrap intervals, the aggregate, the ranking.

**Outcomes.** An episode *completed* when it reached the last reference sample (truncated, not
terminated); it *collided* when the footprint touched an obstacle (which ends the episode); it
*left the arena* when it ended early without a collision. An episode that did not complete is a
failure: it counts in the ``completed``/``collided`` columns and the ranking, and never in an
MSE mean, which is over the completed episodes only (the row says how many).

**Rows** (one per scenario and policy): the mean of each metric over the completed episodes,
pooled over training seeds × episode seeds, with a 95 % percentile bootstrap interval
(``scipy.stats.bootstrap``, 2000 resamples, generator seeded 0, so the same episodes give the
same interval). A row of one episode (the exact paper episodes) has no interval; a metric equal
in every episode has the interval [mean, mean].

**Aggregate** (per policy, over the randomised test scenarios): the interquartile mean (IQM) of
the position RMSE √(MSE_x + MSE_y) [m], every failed episode scored :data:`FAILURE_RMSE`, and
the success rate (completed episodes), each with a 95 % stratified bootstrap interval: the
episodes are resampled within each scenario (Agarwal et al. 2021, "Deep RL at the edge of the
statistical precipice"; ``scipy.stats.bootstrap`` with one sample per scenario). The IQM
discards the best and the worst quarter of the episodes, so a policy failing fewer than a
quarter of them is not set by the failure score; more, and the failure score shows.

**Training seeds** (:func:`seed_rows`): for an RL policy, each training seed's mean MSE over
its own completed episodes, and the median of those over the seeds, the statistic the
per-family targets are stated in; a seed that completed no episode has no MSE and is counted
as not clean.

**Ranking** (test split): in each scenario the policies are ordered by completed episodes,
then by the mean position MSE of those; ties share the best rank. *mean rank* averages the
place over the scenarios; *clean* counts the scenarios where every episode completed.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats

from baselines.comparison.jobs import JobResult, inputs, trained_on
from baselines.comparison.scenarios import SCENARIOS

CONFIDENCE = 0.95
RESAMPLES = 2000
BOOTSTRAP_SEED = 0
FAILURE_RMSE = 1.0  # [m] the position RMSE a failed episode is scored with in the aggregate
MSE_KEYS: tuple[str, ...] = (
    "mse_x",
    "mse_y",
    "mse_theta",
    "replanned_mse_x",
    "replanned_mse_y",
    "replanned_mse_theta",
)
MEAN_KEYS: tuple[str, ...] = (
    *MSE_KEYS,
    "min_clearance",
    "peak_torque",
    "rms_torque",
    "torque_smoothness",
    "mean_speed",
    "peak_angular_speed",
)
Row = dict[str, Any]
Interval = tuple[float, float]


def completed(values: Mapping[str, float]) -> bool:
    """The episode ran to the last reference sample."""
    return bool(values["truncated"]) and not bool(values["terminated"])


def outcome(values: Mapping[str, float]) -> str:
    """``completed``, ``collided`` or ``left arena`` (ended early without a collision)."""
    if completed(values):
        return "completed"
    return "collided" if values["collided"] else "left arena"


def position_rmse(values: Mapping[str, float]) -> float:
    """√(MSE_x + MSE_y) [m] of a completed episode, :data:`FAILURE_RMSE` of a failed one."""
    if not completed(values):
        return FAILURE_RMSE
    return math.sqrt(values["mse_x"] + values["mse_y"])


def _bootstrap(
    samples: Sequence[np.ndarray], statistic: Callable[..., Any]
) -> tuple[float, Interval]:
    """The statistic and its percentile bootstrap interval, samples resampled independently."""
    point = float(statistic(*samples, axis=-1))
    if all(len(s) < 2 or np.ptp(s) == 0 for s in samples):
        return point, (point, point)  # nothing to resample
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # inf - inf in a percentile
        result = stats.bootstrap(
            tuple(samples),
            statistic,
            n_resamples=RESAMPLES,
            confidence_level=CONFIDENCE,
            method="percentile",
            vectorized=True,
            rng=np.random.default_rng(BOOTSTRAP_SEED),
        )
    low, high = result.confidence_interval
    return point, (float(low), float(high))


def _mean(*samples: np.ndarray, axis: int = -1) -> Any:
    return np.mean(samples[0], axis=axis)


def _iqm(*samples: np.ndarray, axis: int = -1) -> Any:
    return stats.trim_mean(np.concatenate(samples, axis=axis), 0.25, axis=axis)


def _rate(*samples: np.ndarray, axis: int = -1) -> Any:
    return np.mean(np.concatenate(samples, axis=axis), axis=axis)


def mean_interval(values: Sequence[float]) -> tuple[float, Interval | None]:
    """Mean and 95 % bootstrap interval of ``values`` (None for a single value).

    Raises:
        ValueError: no values.
    """
    array = np.asarray(values, dtype=np.float64)
    if array.size == 0:
        raise ValueError("no values to average")
    if array.size == 1:
        return float(array[0]), None
    if not np.all(np.isfinite(array)):  # inf clearance without obstacles
        mean = float(np.mean(array)) if np.all(array == array[0]) else math.nan
        return mean, (mean, mean)
    return _bootstrap([array], _mean)


def _by_pair(results: Iterable[JobResult]) -> dict[tuple[str, str], list[JobResult]]:
    out: dict[tuple[str, str], list[JobResult]] = {}
    for r in results:
        out.setdefault((r.job.scenario, r.job.policy), []).append(r)
    for runs in out.values():
        runs.sort(key=lambda r: (r.job.train_seed or 0, r.job.episode_seed))
    return out


def summarise(
    results: Iterable[JobResult], policies: Sequence[str], scenarios: Sequence[str]
) -> list[Row]:
    """One row per (scenario, policy), scenarios then policies in the given order.

    Each row holds ``scenario``, ``split``, ``kind``, ``policy``, ``model`` (the RL model's
    training id, or ``scripted``), ``inputs``, ``action_modes`` (what its actions meant, see
    ``gym_cnc.actions``), ``train_seeds``, ``episodes``, ``completed``,
    ``collided``, ``left_arena`` (counts), ``<metric>_mean`` and ``<metric>_ci`` ([low, high],
    or None for one episode) over the completed episodes for :data:`MEAN_KEYS` present in them,
    ``min_clearance_worst`` (over every episode) and ``replan_failures``.
    """
    by_pair = _by_pair(results)
    rows: list[Row] = []
    for scenario in scenarios:
        spec = SCENARIOS[scenario]
        for policy in policies:
            runs = by_pair.get((scenario, policy), [])
            if not runs:
                continue
            episodes = [r.metrics for r in runs]
            outcomes = [outcome(m) for m in episodes]
            done = [m for m in episodes if completed(m)]
            row: Row = {
                "scenario": scenario,
                "split": spec.split,
                "kind": spec.kind,
                "policy": policy,
                "model": trained_on(policy, spec) or "scripted",
                "inputs": inputs(policy),
                "action_modes": sorted({r.action_mode for r in runs}),
                "train_seeds": sorted(
                    {r.job.train_seed for r in runs if r.job.train_seed is not None}
                ),
                "episodes": len(runs),
                "completed": outcomes.count("completed"),
                "collided": outcomes.count("collided"),
                "left_arena": outcomes.count("left arena"),
            }
            for key in MEAN_KEYS:
                if done and all(key in m for m in done):
                    mean, interval = mean_interval([m[key] for m in done])
                    row[f"{key}_mean"] = mean
                    row[f"{key}_ci"] = None if interval is None else list(interval)
            row["min_clearance_worst"] = float(min(m["min_clearance"] for m in episodes))
            row["replan_failures"] = sum(
                1 for r in runs if r.replan is not None and r.replan != "ok"
            )
            rows.append(row)
    return rows


def aggregate(
    results: Iterable[JobResult], policies: Sequence[str], scenarios: Sequence[str]
) -> list[Row]:
    """Per policy: IQM of the position RMSE and success rate over ``scenarios``, with intervals.

    Returns:
        One row per policy that ran every scenario: ``policy``, ``scenarios``, ``episodes``,
        ``iqm_position_rmse``, ``iqm_position_rmse_ci``, ``success_rate``,
        ``success_rate_ci`` (see the module docstring).
    """
    by_pair = _by_pair(results)
    rows: list[Row] = []
    for policy in policies:
        strata = [by_pair.get((s, policy), []) for s in scenarios]
        if not scenarios or any(not runs for runs in strata):
            continue
        rmse = [np.array([position_rmse(r.metrics) for r in runs]) for runs in strata]
        success = [np.array([float(completed(r.metrics)) for r in runs]) for runs in strata]
        iqm, iqm_ci = _bootstrap(rmse, _iqm)
        rate, rate_ci = _bootstrap(success, _rate)
        rows.append(
            {
                "policy": policy,
                "scenarios": len(scenarios),
                "episodes": int(sum(len(runs) for runs in strata)),
                "iqm_position_rmse": iqm,
                "iqm_position_rmse_ci": list(iqm_ci),
                "success_rate": rate,
                "success_rate_ci": list(rate_ci),
            }
        )
    return rows


def _position_mse(row: Row) -> float:
    if "mse_x_mean" not in row:
        return math.inf  # no episode completed
    return float(row["mse_x_mean"] + row["mse_y_mean"])


NOT_RANKED: tuple[str, ...] = ("oracle",)


def rank(rows: Sequence[Row], policies: Sequence[str]) -> list[Row]:
    """Rank the policies in each scenario of ``rows``, then by their mean rank.

    Within a scenario the order is: more episodes completed (as a share), then the smaller mean
    position MSE (mse_x + mse_y) over them; ties share the best rank (1, 2, 2, 4). The
    ``oracle`` (:data:`NOT_RANKED`) is left out: it is the floor, not a controller.

    Returns:
        One row per policy: ``policy``, ``mean_rank``, ``clean`` (scenarios where every episode
        completed), ``scenarios`` and ``median_position_mse`` (over the scenarios, inf where none
        completed); best first.
    """
    policies = [p for p in policies if p not in NOT_RANKED]
    rows = [r for r in rows if r["policy"] in policies]
    ranks: dict[str, list[int]] = {p: [] for p in policies}
    position: dict[str, list[float]] = {p: [] for p in policies}
    clean: dict[str, int] = dict.fromkeys(policies, 0)
    for scenario in dict.fromkeys(r["scenario"] for r in rows):
        group = [r for r in rows if r["scenario"] == scenario]
        keys = {r["policy"]: (-r["completed"] / r["episodes"], _position_mse(r)) for r in group}
        for r in group:
            name = r["policy"]
            ranks[name].append(1 + sum(1 for k in keys.values() if k < keys[name]))
            position[name].append(_position_mse(r))
            clean[name] += int(r["completed"] == r["episodes"])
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


SEED_KEYS: tuple[str, ...] = ("mse_x", "mse_y", "mse_theta")


def seed_rows(
    results: Iterable[JobResult], policies: Sequence[str], scenarios: Sequence[str]
) -> list[Row]:
    """Per (scenario, RL policy): every training seed's MSE and the median over the seeds.

    Each row holds ``scenario``, ``split``, ``policy``, ``train_seeds``, ``per_seed`` (one
    mapping per seed: ``train_seed``, ``episodes``, ``completed``, ``collided`` and the mean of
    each :data:`SEED_KEYS` over that seed's completed episodes, NaN if none), ``<key>_median``
    (over the seeds with a mean) and ``seeds_clean`` (seeds that completed every episode).
    Scripted policies (no training seed) have no row.
    """
    by_pair = _by_pair(results)
    rows: list[Row] = []
    for scenario in scenarios:
        for policy in policies:
            runs = [r for r in by_pair.get((scenario, policy), []) if r.job.train_seed is not None]
            seeds = sorted({r.job.train_seed for r in runs if r.job.train_seed is not None})
            if not seeds:
                continue
            per_seed = []
            for seed in seeds:
                episodes = [r.metrics for r in runs if r.job.train_seed == seed]
                done = [m for m in episodes if completed(m)]
                entry: Row = {
                    "train_seed": seed,
                    "episodes": len(episodes),
                    "completed": len(done),
                    "collided": sum(bool(m["collided"]) for m in episodes),
                }
                for key in SEED_KEYS:
                    entry[key] = float(np.mean([m[key] for m in done])) if done else math.nan
                per_seed.append(entry)
            row: Row = {
                "scenario": scenario,
                "split": SCENARIOS[scenario].split,
                "policy": policy,
                "train_seeds": seeds,
                "per_seed": per_seed,
                "seeds_clean": sum(e["completed"] == e["episodes"] for e in per_seed),
            }
            for key in SEED_KEYS:
                values = [e[key] for e in per_seed if math.isfinite(e[key])]
                row[f"{key}_median"] = float(np.median(values)) if values else math.nan
            rows.append(row)
    return rows
