"""``python -m baselines.mpc.dominance``: can any torque sequence beat a policy in every MSE
component?

Eq. 41 scores a controller by three numbers, MSE x, MSE y and MSE θ. The oracle
(:mod:`baselines.mpc.oracle`) minimises their sum, so it can lose to a controller in one
component while winning the sum by far: on the square it trades a larger MSE y for a much
smaller MSE θ. Whether a target of the form "MSE ≤ policy P's in every component" is reachable
at all is a different question: it asks for a torque sequence that *dominates* P, which the
sum's optimum need not be.

This command answers it for each scenario by solving the oracle's problem again with weighted
components (``OracleOptions.weights`` = (w_x, w_y, w_θ)), for each of a list of weights, on
the same episodes as the comparison scored P on, and comparing the means over those episodes
component by component with P's (read from the comparison's ``results/episodes.csv``). A row
marked "yes" is an existence proof: an open-loop sequence, knowing the true robot and the
disturbance, that is at least as good as P in all three components. A scenario with no such row
proves nothing (the weights tried may be the wrong ones); the default weights were picked by
hand, and the command prints every one tried. These are floors, not controllers, so looking at
test episodes here chooses nothing that is scored.

Example::

    python -m baselines.mpc.dominance --against cognitive --doc docs/references.md
"""

from __future__ import annotations

import csv
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

from baselines import files
from baselines.comparison.scenarios import SCENARIOS, select_scenarios
from baselines.mpc.nmpc import SUCCESS
from baselines.mpc.oracle import OracleOptions, OraclePolicy
from baselines.mpc.tune import markers
from baselines.parallel import map_episodes
from gym_cnc import cli
from gym_cnc.evaluation import metrics, rollout

PROG = "python -m baselines.mpc.dominance"
COMPONENTS = ("mse_x", "mse_y", "mse_theta")
DOC_BLOCK = "oracle-dominance"
DEFAULT_SCENARIOS = ("lemniscate", "lemniscate-obstacle", "square", "square-obstacle")


@dataclasses.dataclass(frozen=True)
class Args:
    """Command-line arguments (see ``--help``)."""

    against: str = "cognitive"
    """the policy whose MSE components are to be dominated (its rows of --results, scripted
    policies only: one row per episode)"""
    scenarios: tuple[str, ...] = DEFAULT_SCENARIOS
    """the scenarios (or groups) to check"""
    weights: tuple[str, ...] = ("1:1:1", "1:1:0.1", "1:1:0.01", "3:1.5:0.05", "5:1:0.1")
    """the oracle's component weights to try, each "w_x:w_y:w_θ" (1:1:1: the comparison's
    oracle)"""
    results: str = "results/episodes.csv"
    """the comparison's episode table, where the policy's MSEs are read"""
    workers: int | None = None
    """worker processes (default: os.cpu_count()); 1 runs everything in this process"""
    doc: str | None = None
    """Markdown file whose block between <!-- oracle-dominance:begin --> and
    <!-- oracle-dominance:end --> is rewritten with the table"""
    progress: bool = True
    """show a progress bar"""


def parse_weights(text: str) -> tuple[float, float, float]:
    """``"w_x:w_y:w_θ"`` as three floats; the oracle's options validate their range."""
    parts = text.split(":")
    try:
        weights = tuple(float(p) for p in parts)
    except ValueError:
        weights = ()
    if len(weights) != 3:
        raise ValueError(f"--weights takes three numbers w_x:w_y:w_θ, got {text!r}")
    return weights[0], weights[1], weights[2]


def reference_means(
    path: str | os.PathLike[str], policy: str, scenario: str, seeds: tuple[int, ...]
) -> np.ndarray:
    """(3,) the mean MSE x, y, θ of ``policy`` on ``scenario`` over episode ``seeds``.

    Raises:
        ValueError: the file is missing, or lacks a row for one of the seeds.
    """
    table = Path(path)
    if not table.is_file():
        raise ValueError(
            f"{str(table)!r}: no such file; run `python -m baselines.compare` first, or pass "
            "--results"
        )
    with table.open(newline="", encoding="utf-8") as f:
        rows = {
            int(r["episode_seed"]): [float(r[c]) for c in COMPONENTS]
            for r in csv.DictReader(f)
            if r["policy"] == policy and r["scenario"] == scenario and not r["train_seed"]
        }
    missing = [s for s in seeds if s not in rows]
    if missing:
        raise ValueError(
            f"{table}: no row of policy {policy!r} on scenario {scenario!r} for episode seeds "
            f"{missing}"
        )
    return np.mean([rows[s] for s in seeds], axis=0)


def run_episode(job: tuple[tuple[float, float, float], str, int]) -> tuple[list[float], str]:
    """The weighted oracle's MSE x, y, θ on one episode, and IPOPT's status."""
    weights, scenario, seed = job
    env = SCENARIOS[scenario].make_env()
    agent = OraclePolicy(env, {"weights": weights})
    episode = rollout(env, agent, seed=seed)
    env.close()
    values = metrics(episode)
    return [float(values[c]) for c in COMPONENTS], agent.status


def table_lines(args: Args, rows: list[dict[str, object]]) -> list[str]:
    """The Markdown table of every (scenario, weights) tried."""
    lines = [
        f"Generated by `{command_line(args)}`: the oracle with component weights (w_x, w_y, w_θ)"
        f" against `{args.against}`, means over the same episodes (the policy's from"
        f" `{args.results}`). Bold: the component is at or below the policy's.",
        "",
        "| scenario | weights | episodes | oracle MSE x [m²] | MSE y [m²] | MSE θ [rad²] | "
        f"`{args.against}` x | y | θ | dominates |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        ours = row["oracle"]
        theirs = row["against"]
        assert isinstance(ours, np.ndarray) and isinstance(theirs, np.ndarray)
        cells = [
            f"**{o:.3g}**" if o <= t else f"{o:.3g}" for o, t in zip(ours, theirs, strict=True)
        ]
        weights = ", ".join(f"{w:g}" for w in row["weights"])  # type: ignore[attr-defined]
        lines.append(
            f"| {row['scenario']} | ({weights}) | {row['episodes']} | {' | '.join(cells)} | "
            + " | ".join(f"{t:.3g}" for t in theirs)
            + f" | {'yes' if row['dominates'] else 'no'} |"
        )
    return lines


def command_line(args: Args) -> str:
    """The command that prints this table (the options that differ from the defaults)."""
    default = Args()
    parts = [PROG]
    if args.against != default.against:
        parts.append(f"--against {args.against}")
    for name in ("scenarios", "weights"):
        if getattr(args, name) != getattr(default, name):
            parts.append(f"--{name} " + " ".join(getattr(args, name)))
    if args.results != default.results:
        parts.append(f"--results {args.results}")
    return " ".join(parts)


def main(args: Args) -> list[dict[str, object]]:
    """Solve every (weights, scenario, episode), print the table; returns its rows."""
    weights = [parse_weights(w) for w in args.weights]
    for w in weights:
        OracleOptions(weights=w)  # a bad weight fails here, before any solve
    names = list(select_scenarios(args.scenarios))
    seeds = {name: SCENARIOS[name].seeds for name in names}
    against = {
        name: reference_means(args.results, args.against, name, seeds[name]) for name in names
    }
    begin, end = markers(DOC_BLOCK)
    if args.doc is not None:
        files.marked_block(args.doc, begin, end)  # fail before the solves, not after
    jobs = [(w, name, seed) for name in names for w in weights for seed in seeds[name]]
    start = time.perf_counter()
    results = map_episodes(run_episode, jobs, args.workers, "weighted oracle", args.progress)
    rows: list[dict[str, object]] = []
    for name in names:
        for w in weights:
            mine = [r for job, r in zip(jobs, results, strict=True) if job[:2] == (w, name)]
            failed = sum(status not in SUCCESS for _, status in mine)
            if failed:
                print(f"warning: {name} {w}: IPOPT failed in {failed} episodes", file=sys.stderr)
            ours = np.mean([m for m, _ in mine], axis=0)
            rows.append(
                {
                    "scenario": name,
                    "weights": w,
                    "episodes": len(mine),
                    "oracle": ours,
                    "against": against[name],
                    "dominates": bool(np.all(ours <= against[name])),
                }
            )
    lines = table_lines(args, rows)
    if args.doc is not None:
        files.replace_block(args.doc, begin, end, lines)
    print("\n".join(lines))
    print(f"{len(jobs)} episodes in {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return rows


def parse_args(argv: list[str] | None = None) -> Args:
    """Parse the command line into :class:`Args` (:func:`gym_cnc.cli.parse`)."""
    return cli.parse(Args, argv, prog=PROG)


if __name__ == "__main__":
    from baselines.cli import run

    run(lambda: main(parse_args()), PROG)
