"""Compare every controller on every scenario: ``python -m baselines.compare``.

Runs each (policy, scenario, seed) episode (:mod:`baselines.comparison.jobs`) on the paper's
four scenarios and a generalisation set (:mod:`baselines.comparison.scenarios`, where the rule
for which RL model runs where is given), in parallel over the machine's cores, and writes into
``--out`` (default ``results/``):

* ``table.md``: the paper's Table 1 beside ours, a ranking, and per scenario a row per policy
  (MSE x, y, θ as mean ± std over seeds, completed and collided seeds, clearance, RMS torque,
  smoothness);
* ``results.csv`` (one line per scenario × policy) and ``results.json`` (the same, the ranking
  and every episode's metrics);
* ``timing.md`` and ``timing.csv``: compute time per step and wall times;
* ``figures/<scenario>.png`` for each paper scenario: every controller's path, error,
  velocities and torques for the first seed.

The same seeds give byte-identical ``table.md``, ``results.csv``, ``results.json`` and figures
(for the same library versions), whatever ``--workers`` and ``--out``; the timing files differ
from run to run. ``--quick`` runs 2 seeds on the paper scenarios and four generalisation ones.

Examples::

    python -m baselines.compare                      # everything shipped, 5 seeds
    python -m baselines.compare --quick
    python -m baselines.compare --policies cognitive backstepping --scenarios paper --seeds 3
    python -m baselines.compare --readme README.md   # also refresh the README's results

With ``--readme FILE`` the block of ``FILE`` between the lines ``<!-- compare:begin -->`` and
``<!-- compare:end -->`` is replaced by the command, Table 1 beside ours, the ranking, the paper
scenarios' rows and a figure; the rest of the file is left as it is.
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from tqdm import tqdm

from baselines.comparison import report, summary
from baselines.comparison.jobs import (
    SCRIPTED,
    Job,
    JobResult,
    known_policy,
    missing_models,
    rl_algo,
    run_job,
)
from baselines.comparison.scenarios import SCENARIO_GROUPS, SCENARIOS, select_scenarios
from baselines.policies import POLICIES

DEFAULT_SEEDS = 5
QUICK_SEEDS = 2
POLICY_GROUPS: dict[str, tuple[str, ...]] = {
    "all": tuple(POLICIES),
    "scripted": SCRIPTED,
    "rl": tuple(p for p in POLICIES if rl_algo(p) is not None),
}


@dataclasses.dataclass
class Args:
    """Command-line arguments."""

    policies: tuple[str, ...] = ()
    """Policy names or groups (all, scripted, rl); default: the scripted ones and every RL
    policy whose models are shipped (the others are skipped, and the table says so)."""
    scenarios: tuple[str, ...] = ()
    """Scenario names or groups (all, paper, generalisation, quick); default: all (quick with
    --quick)."""
    seeds: int | None = None
    """Number of seeds, first_seed, first_seed + 1, ...; default 5 (2 with --quick)."""
    first_seed: int = 0
    """The first seed."""
    quick: bool = False
    """A few minutes: 2 seeds, the paper scenarios and four generalisation ones."""
    workers: int | None = None
    """Worker processes; default os.cpu_count(); 1 runs everything in this process."""
    out: str = "results"
    """Output folder."""
    figures: bool = True
    """Draw the figures of the paper scenarios."""
    progress: bool = True
    """Show a progress bar."""
    readme: str | None = None
    """Also rewrite the results block of this Markdown file (between
    ``report.README_BEGIN`` and ``report.README_END``): Table 1 beside ours, the ranking, the
    paper scenarios' rows and a figure."""


def _names(values: list[str] | None) -> tuple[str, ...]:
    """Names given space- or comma-separated."""
    return tuple(n for v in values or () for n in v.split(",") if n)


def parse_args(argv: list[str] | None = None) -> Args:
    """Parse the command line into :class:`Args`."""
    parser = argparse.ArgumentParser(
        prog="python -m baselines.compare",
        description=(__doc__ or "").split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=(
            f"policies: {', '.join(POLICIES)} (groups: {', '.join(POLICY_GROUPS)})\n"
            f"scenarios: {', '.join(SCENARIOS)} (groups: {', '.join(SCENARIO_GROUPS)})"
        ),
    )
    docs = {
        "policies": "policy names or groups (space or comma separated)",
        "scenarios": "scenario names or groups (space or comma separated)",
        "seeds": f"number of seeds (default {DEFAULT_SEEDS}, {QUICK_SEEDS} with --quick)",
        "first_seed": "first seed (default 0)",
        "workers": "worker processes (default: os.cpu_count())",
        "out": "output folder (default results)",
    }
    parser.add_argument("--policies", nargs="+", help=docs["policies"])
    parser.add_argument("--scenarios", nargs="+", help=docs["scenarios"])
    parser.add_argument("--seeds", type=int, help=docs["seeds"])
    parser.add_argument("--first-seed", type=int, default=0, help=docs["first_seed"])
    parser.add_argument(
        "--quick", action="store_true", help="2 seeds; paper scenarios and 4 others"
    )
    parser.add_argument("--workers", type=int, help=docs["workers"])
    parser.add_argument("--out", default="results", help=docs["out"])
    parser.add_argument("--no-figures", dest="figures", action="store_false", help="no figures")
    parser.add_argument("--no-progress", dest="progress", action="store_false", help="no bar")
    parser.add_argument(
        "--readme",
        metavar="FILE",
        help="also rewrite the results block of this Markdown file (e.g. README.md)",
    )
    ns = parser.parse_args(argv)
    return Args(
        policies=_names(ns.policies),
        scenarios=_names(ns.scenarios),
        seeds=ns.seeds,
        first_seed=ns.first_seed,
        quick=ns.quick,
        workers=ns.workers,
        out=ns.out,
        figures=ns.figures,
        progress=ns.progress,
        readme=ns.readme,
    )


def select_policies(
    names: tuple[str, ...], scenarios: tuple[str, ...]
) -> tuple[tuple[str, ...], dict[str, list[str]]]:
    """The policies to run and the skipped ones (name -> the missing models' training ids).

    Raises:
        ValueError: an unknown name (listing the valid ones), or a policy asked for by name or
            group whose shipped model is missing for one of the scenarios.
    """
    if not names:
        skipped = {p: missing_models(p, scenarios) for p in POLICIES if rl_algo(p) is not None}
        skipped = {p: ids for p, ids in skipped.items() if ids}
        return tuple(p for p in POLICIES if p not in skipped), skipped
    chosen: set[str] = set()
    for name in names:
        if name in POLICY_GROUPS:
            chosen.update(POLICY_GROUPS[name])
        elif name in POLICIES:
            chosen.add(name)
        else:
            known_policy(name)  # raises, listing the valid names
    for policy in (p for p in POLICIES if p in chosen and rl_algo(p) is not None):
        missing = missing_models(policy, scenarios)
        if missing:
            raise ValueError(
                f"policy {policy!r} needs the shipped model trained on {', '.join(missing)}, "
                "which is missing (train it with train.py, or leave the policy out: by default "
                "the comparison skips policies without models)"
            )
    return tuple(p for p in POLICIES if p in chosen), {}


def command_line(args: Args, seeds: int) -> str:
    """The command that reproduces the tables (no --workers, --out: they change nothing)."""
    parts = ["python -m baselines.compare"]
    if args.quick:
        parts.append("--quick")
    if args.policies:
        parts.append("--policies " + " ".join(args.policies))
    if args.scenarios:
        parts.append("--scenarios " + " ".join(args.scenarios))
    if args.seeds is not None:
        parts.append(f"--seeds {seeds}")
    if args.first_seed:
        parts.append(f"--first-seed {args.first_seed}")
    return " ".join(parts)


def run_jobs(jobs: list[Job], workers: int, progress: bool = True) -> list[JobResult]:
    """Run the jobs (in parallel when ``workers > 1``); results in the order of ``jobs``."""
    bar = tqdm(total=len(jobs), desc="compare", unit="episode", disable=not progress)
    results: list[JobResult | None] = [None] * len(jobs)
    if workers == 1:
        for i, job in enumerate(jobs):
            results[i] = run_job(job)
            bar.update()
    else:
        # spawn: fresh interpreters, no inherited torch threads, the same on every OS.
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {pool.submit(run_job, job): i for i, job in enumerate(jobs)}
            for future in as_completed(futures):
                results[futures[future]] = future.result()
                bar.update()
    bar.close()
    assert all(r is not None for r in results)
    return [r for r in results if r is not None]


def _notes(
    results: list[JobResult], skipped: dict[str, list[str]], seeds: tuple[int, ...]
) -> list[str]:
    notes = [
        f"- Seeds {seeds[0]}–{seeds[-1]}: each is the reset seed and the cognitive policies' PSO"
        " seed; std is the sample standard deviation over the seeds.",
        "- MSE is eq. 41 against the environment's reference, over the samples the episode ran:"
        " read it with *completed* (reached the end) and *collided*.",
        "- RL models: `ppo`, `sac`, `td3` use the model trained on the paper scenario (the one a"
        " generalisation scenario derives from, column *model*); `*-random` the one trained on"
        " `gym_cnc/RandomTracking-v0`.",
        "- Min clearance is the worst over the seeds; smoothness is Σ|τ(k) - τ(k-1)|².",
    ]
    for policy, ids in skipped.items():
        notes.append(f"- Skipped `{policy}`: no shipped model trained on {', '.join(ids)}.")
    failures: dict[tuple[str, str], list[JobResult]] = {}
    for r in results:
        if r.replan is not None and r.replan != "ok":
            failures.setdefault((r.job.policy, r.job.scenario), []).append(r)
    for (policy, scenario), runs in failures.items():
        which = ", ".join(str(r.job.seed) for r in runs)
        notes.append(
            f"- Re-planning failed for `{policy}` on {scenario}, seed(s) {which}; it followed its"
            f" fallback, stopping short of the obstacle ({runs[0].replan})."
        )
    return notes


def main(args: Args) -> dict[str, Any]:
    """Run the comparison and write its files; returns the summary rows and the ranking.

    Raises:
        ValueError: unknown policy or scenario names (listing the valid ones), a policy asked for
            whose model is missing, seeds or workers < 1.
    """
    start = time.perf_counter()
    n_seeds = args.seeds if args.seeds is not None else QUICK_SEEDS if args.quick else DEFAULT_SEEDS
    if n_seeds < 1:
        raise ValueError(f"seeds must be >= 1, got {n_seeds}")
    workers = args.workers if args.workers is not None else os.cpu_count() or 1
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if args.readme is not None:
        report.readme_markers(Path(args.readme))  # fail before the episodes, not after
    scenarios = select_scenarios(args.scenarios or (("quick",) if args.quick else ("all",)))
    policies, skipped = select_policies(args.policies, scenarios)
    seeds = tuple(range(args.first_seed, args.first_seed + n_seeds))
    jobs = [
        Job(p, s, seed, keep_episode=args.figures and SCENARIOS[s].paper and seed == seeds[0])
        for s in scenarios
        for p in policies
        for seed in seeds
    ]
    for policy, ids in skipped.items():
        print(f"skipping {policy}: no shipped model trained on {', '.join(ids)}", file=sys.stderr)
    results = run_jobs(jobs, min(workers, len(jobs)), args.progress)

    rows = summary.summarise(results, policies, scenarios)
    ranking = summary.rank(rows, policies)
    command = command_line(args, n_seeds)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    header = [
        "# Controller comparison",
        "",
        f"Generated by `{command}`: {len(policies)} policies × {len(scenarios)} scenarios ×"
        f" {len(seeds)} seeds. The scenarios, and which RL model runs where, are defined in"
        " `baselines/comparison/scenarios.py`. Compute time per step is wall-clock time, which"
        " no two runs repeat, so it is in [timing.md](timing.md); the same command reproduces"
        " every number of this file, results.csv and results.json byte for byte.",
    ]
    drawn = [s for s in scenarios if SCENARIOS[s].paper] if args.figures else []
    if drawn:
        links = ", ".join(f"[{s}](figures/{s}.png)" for s in drawn)
        header += ["", f"Figures (seed {seeds[0]}, every policy overlaid): {links}."]
    report.write_table(out / "table.md", rows, ranking, header, _notes(results, skipped, seeds))
    report.write_csv(out / "results.csv", rows)
    report.write_json(
        out / "results.json",
        {
            "command": command,
            "seeds": list(seeds),
            "policies": list(policies),
            "skipped": skipped,
            "scenarios": [
                {
                    "name": s,
                    "group": "paper" if SCENARIOS[s].paper else "generalisation",
                    "env_id": SCENARIOS[s].env_id,
                    "base": SCENARIOS[s].base,
                    "description": SCENARIOS[s].description,
                }
                for s in scenarios
            ],
            "paper_table1": report.PAPER_TABLE1,
            "summary": rows,
            "ranking": ranking,
            "episodes": report.episode_records(results),
        },
    )
    figures = []
    if args.figures:
        from baselines.comparison.figures import write_figures

        figures = write_figures(out / "figures", results, policies)
    elapsed = time.perf_counter() - start
    timing_header = [
        "# Compute time",
        "",
        f"`{command}` took {elapsed:.0f} s with {min(workers, len(jobs))} worker(s) on"
        f" {os.cpu_count()} CPU(s). Wall-clock times: they differ from run to run.",
    ]
    report.write_timing(out, results, policies, scenarios, timing_header)
    if args.readme is not None:
        readme = Path(args.readme)
        here = readme.resolve().parent
        figure = next((out / "figures" / f"{s}.png" for s in drawn if "obstacle" in s), None)
        report.update_readme(
            readme,
            report.readme_lines(
                rows,
                ranking,
                command,
                Path(os.path.relpath(out.resolve() / "table.md", here)),
                None if figure is None else Path(os.path.relpath(figure.resolve(), here)),
            ),
        )

    print("\n".join(report.ranking_table(ranking)))
    caught = sorted({w for r in results for w in r.warnings})
    if caught:
        print(f"{len(caught)} distinct warning(s) during the episodes:", file=sys.stderr)
        for w in caught:
            print(f"  {w}", file=sys.stderr)
    print(f"wrote {out}/table.md, results.csv, results.json, timing.md, {len(figures)} figure(s)")
    print(f"{len(jobs)} episodes in {elapsed:.1f} s")
    return {"rows": rows, "ranking": ranking, "skipped": skipped, "elapsed_s": elapsed}


if __name__ == "__main__":
    main(parse_args())
