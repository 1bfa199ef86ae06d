"""Compare every controller on every scenario: ``python -m baselines.compare``.

Runs each (policy, scenario, training seed, episode seed) episode
(:mod:`baselines.comparison.jobs`) on the dev and test scenarios
(:mod:`baselines.comparison.scenarios`, where the splits, the randomised episodes and the rule
for which RL model runs where are given), in parallel over the machine's cores with a progress
bar, and writes into ``--out`` (default ``results/``; ``results/quick/`` with ``--quick``):

* ``table.md``: the protocol, what each controller is given, the aggregate over the test
  scenarios (IQM of the position RMSE and the share completed, with stratified bootstrap
  intervals), the paper's Table 1 beside ours, and per scenario a row per policy (MSE x, y, θ
  over the completed episodes with 95 % intervals, completed / collided / left-arena counts,
  clearance, RMS torque, smoothness), test first, then dev;
* ``episodes.csv``: one row per episode (policy, scenario, split, train_seed, episode_seed,
  the metrics); ``python -m baselines.evaluate --policy P --scenario S --seed E
  [--train-seed K]`` reruns any row alone and gives the same numbers;
* ``summary.json``: the rows, the aggregates and the ranking with their intervals;
* ``figures/aggregate.png`` and ``figures/<scenario>-paper.png`` for the exact paper episodes:
  every controller's path, error, velocities and torques;
* ``timing.md``: compute time per step and wall times (not reproducible, so not part of the
  committed results: ``.gitignore`` names it);
* ``cache/episodes.jsonl``: every finished episode's results (:mod:`baselines.comparison.cache`),
  not committed (the folder ignores itself).

**Reuse.** A rerun into the same folder reuses each finished episode whose inputs are unchanged: the
same job and the same fingerprint (the code an episode's numbers depend on, the library versions
and, for an RL policy, the model's files), and runs the others; the exact paper episodes of the
figures are reused with their recorded arrays (``cache/arrays/``). The files are byte for byte those
of a fresh run, but for ``timing.md``, whose times are those of the run that computed each episode;
``--no-reuse`` runs every episode (and rewrites the cache). The README's timing line is set only by
a run that reused nothing.

The same command gives byte-identical ``table.md``, ``episodes.csv``, ``summary.json`` and
figures (for the same library versions), whatever ``--workers``. The output directory is checked
for writability before any episode runs; every file is written to a temporary name and renamed.

Examples::

    python -m baselines.compare                      # every shipped controller, dev and test
    python -m baselines.compare --quick              # a few scenarios, 3 episodes, one RL seed,
                                                     # no ablations or variants
    python -m baselines.compare --policies cognitive backstepping --scenarios paper
    python -m baselines.compare --list-scenarios     # name, split and what differs
    python -m baselines.compare --readme README.md   # also refresh the README's results
    python -m baselines.compare --no-reuse           # run every episode afresh

With ``--readme FILE`` the block of ``FILE`` between the lines ``<!-- compare:begin -->`` and
``<!-- compare:end -->`` is replaced by the command, the protocol, the aggregate, Table 1
beside ours and the paper scenarios' rows; the rest of the file is left as it is. The default
run and ``--quick`` also set their line of the block between ``<!-- compare-timing:begin -->``
and ``<!-- compare-timing:end -->`` (episodes and wall time); ``--quick --readme`` changes
only that line, never the results.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Literal

from tqdm import tqdm

from baselines.comparison import cache, report, summary
from baselines.comparison.jobs import (
    SCRIPTED,
    Job,
    JobResult,
    known_policy,
    missing_models,
    policy_train_seeds,
    rl_algo,
    run_job,
    trained_on,
)
from baselines.comparison.scenarios import (
    QUICK_EPISODES,
    SCENARIO_GROUPS,
    SCENARIOS,
    scenario_table,
    select_scenarios,
)
from baselines.files import check_writable
from baselines.policies import POLICIES
from gym_cnc import cli

QUICK_OUT = "results/quick"
CHECKPOINT_S = 60.0  # rewrite the episode cache at most this often during a run [s]
# Left out of --quick unless named: variants of a policy the quick run has, which cost as much
# as it (each nmpc variant about 40 s) and add no new kind of controller.
QUICK_LEFT_OUT: tuple[str, ...] = (
    "cognitive-no-identifier",
    "cognitive-no-adaptation",
    "cognitive-no-replan",
    "cognitive-literal",
    "nmpc-no-observer",
    "nmpc-nominal",
)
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
    """Scenario names or groups (all, dev, test, paper, generalisation, quick); default: all
    (quick with --quick)."""
    episodes: int | None = None
    """At most this many episodes per scenario (its first seeds); default: every one (10, the
    exact paper episodes 1; 3 with --quick)."""
    quick: bool = False
    """A short run: the quick scenarios, 3 episodes each, each RL family's default training
    seed only, without the ablations and variants (unless --policies names them), into
    results/quick."""
    rl_seeds: Literal["all", "default"] | None = None
    """Training seeds each RL policy runs: all (every shipped seed) or default (the one
    make_policy loads, baselines.rl.policy.default_train_seed); default: all (default with
    --quick)."""
    workers: int | None = None
    """Worker processes; default os.cpu_count(); 1 runs everything in this process."""
    out: str | None = None
    """Output folder; default results (results/quick with --quick)."""
    figures: bool = True
    """Draw the aggregate figure and those of the exact paper episodes."""
    progress: bool = True
    """Show a progress bar."""
    readme: str | None = dataclasses.field(default=None, metadata={"cli": {"metavar": "FILE"}})
    """Also rewrite the generated results block of this Markdown file (e.g. README.md)."""
    list_scenarios: bool = False
    """Print every scenario (name, split, kind, episodes, what differs) and exit."""
    reuse: bool = True
    """Reuse the finished episodes of ``<out>/cache/`` whose inputs are unchanged; --no-reuse
    runs every episode (the cache is rewritten either way)."""


def parse_args(argv: list[str] | None = None) -> Args:
    """Parse the command line into :class:`Args` (:func:`gym_cnc.cli.parse`)."""
    return cli.parse(
        Args,
        argv,
        prog="python -m baselines.compare",
        epilog=(
            f"policies: {', '.join(POLICIES)} (groups: {', '.join(POLICY_GROUPS)})\n"
            f"scenarios: see --list-scenarios (groups: {', '.join(SCENARIO_GROUPS)})"
        ),
    )


def select_policies(
    names: tuple[str, ...], scenarios: tuple[str, ...], quick: bool = False
) -> tuple[tuple[str, ...], dict[str, list[str]]]:
    """The policies to run and the skipped ones (name -> the missing models' training ids).

    With no ``names``: every policy (without :data:`QUICK_LEFT_OUT` when ``quick``) but the RL
    ones whose models are missing.

    Raises:
        ValueError: an unknown name (listing the valid ones), or a policy asked for by name or
            group whose shipped model is missing for one of the scenarios.
    """
    if not names:
        skipped = {p: missing_models(p, scenarios) for p in POLICIES if rl_algo(p) is not None}
        skipped = {p: ids for p, ids in skipped.items() if ids}
        left_out = set(skipped) | (set(QUICK_LEFT_OUT) if quick else set())
        return tuple(p for p in POLICIES if p not in left_out), skipped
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


def command_line(args: Args) -> str:
    """The command that reproduces the tables (no --workers, --out: they change nothing)."""
    parts = ["python -m baselines.compare"]
    if args.quick:
        parts.append("--quick")
    if args.policies:
        parts.append("--policies " + " ".join(args.policies))
    if args.scenarios:
        parts.append("--scenarios " + " ".join(args.scenarios))
    if args.episodes is not None:
        parts.append(f"--episodes {args.episodes}")
    if args.rl_seeds is not None:
        parts.append(f"--rl-seeds {args.rl_seeds}")
    return " ".join(parts)


def make_jobs(
    policies: tuple[str, ...],
    scenarios: tuple[str, ...],
    episodes: int | None,
    figures: bool,
    default_seed_only: bool = False,
) -> list[Job]:
    """Every (policy, scenario, training seed, episode seed) of the run, scenario by scenario.

    The figures keep the exact paper episodes of each RL policy's default training seed (the
    one ``make_policy`` loads, ``baselines.rl.policy.default_train_seed``); with
    ``default_seed_only`` that seed is the only one that runs.
    """
    jobs = []
    for name in scenarios:
        spec = SCENARIOS[name]
        seeds = spec.seeds[:episodes] if episodes is not None else spec.seeds
        for policy in policies:
            model_id = trained_on(policy, spec)
            train_seeds = policy_train_seeds(policy, model_id)
            drawn = None
            if model_id is not None and train_seeds:
                from baselines.rl.policy import default_train_seed

                drawn = default_train_seed(policy.split("-")[0], model_id)
            if default_seed_only and drawn is not None:
                train_seeds = (drawn,)
            for train_seed in train_seeds:
                keep = figures and spec.exact and train_seed == drawn
                jobs += [Job(policy, name, e, train_seed, keep) for e in seeds]
    return jobs


def run_jobs(
    jobs: list[Job],
    workers: int,
    progress: bool = True,
    finished: Callable[[JobResult], None] | None = None,
) -> list[JobResult]:
    """Run the jobs (in parallel when ``workers > 1``); results in the order of ``jobs``.

    ``finished`` is called with each result as it comes (in this process).
    """
    bar = tqdm(total=len(jobs), desc="compare", unit="episode", disable=not progress)
    results: list[JobResult | None] = [None] * len(jobs)

    def done(i: int, result: JobResult) -> None:
        results[i] = result
        if finished is not None:
            finished(result)
        bar.update()

    if workers == 1:
        for i, job in enumerate(jobs):
            done(i, run_job(job))
    elif jobs:
        # spawn: fresh interpreters, no inherited torch threads, the same on every OS.
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {pool.submit(run_job, job): i for i, job in enumerate(jobs)}
            for future in as_completed(futures):
                done(futures[future], future.result())
    bar.close()
    assert all(r is not None for r in results)
    return [r for r in results if r is not None]


def reuse_or_run(
    jobs: list[Job], workers: int, progress: bool, kept: cache.EpisodeCache
) -> tuple[list[JobResult], int]:
    """The results of ``jobs`` (in their order) and how many came from ``kept``.

    A job whose key and fingerprint match an entry of ``kept`` is reused (one that keeps its episode
    for the figures only with its kept arrays); the others run (``workers`` at most, one per job)
    and are kept, the cache file being rewritten every :data:`CHECKPOINT_S` and at the end (also
    when a job fails or the run is interrupted).
    """
    fingerprint = cache.Fingerprints(kept.code)
    prints = {cache.key(job): fingerprint(job) for job in jobs}
    found = [kept.get(j, prints[cache.key(j)]) for j in jobs]
    todo = [job for job, result in zip(jobs, found, strict=True) if result is None]
    written = time.monotonic()

    def finished(result: JobResult) -> None:
        nonlocal written
        kept.put(result, prints[cache.key(result.job)])
        if time.monotonic() - written > CHECKPOINT_S:
            kept.write()
            written = time.monotonic()

    try:
        ran = iter(run_jobs(todo, max(1, min(workers, len(todo))), progress, finished))
    finally:  # an interrupted or failed run keeps the episodes it finished
        kept.write()
    results = [next(ran) if result is None else result for result in found]
    return results, len(jobs) - len(todo)


def _notes(results: list[JobResult], skipped: dict[str, list[str]]) -> list[str]:
    notes = [
        "- Episode seed E is the `env.reset(seed=E)` seed and the cognitive policies' PSO seed;"
        " `episodes.csv` has one row per episode, and `python -m baselines.evaluate --policy P"
        " --scenario S --seed E [--train-seed K]` reruns it.",
        "- RL models: `ppo`, `sac`, `td3` use the model trained on the registered id the"
        " scenario derives from (column *model*); `*-random` the one trained on"
        " `gym_cnc/RandomTracking-v0`. The count in brackets is the number of training seeds"
        " pooled in the row.",
        "- Min clearance is the worst over the episodes (negative: inside the obstacle);"
        " smoothness is Σ|τ(k) - τ(k-1)|².",
    ]
    for policy, ids in skipped.items():
        notes.append(f"- Skipped `{policy}`: no shipped model trained on {', '.join(ids)}.")
    failures: dict[tuple[str, str], list[JobResult]] = {}
    for r in results:
        if r.replan is not None and r.replan != "ok":
            failures.setdefault((r.job.policy, r.job.scenario), []).append(r)
    for (policy, name), runs in failures.items():
        which = ", ".join(str(r.job.episode_seed) for r in runs)
        notes.append(
            f"- Re-planning failed for `{policy}` on {name}, episode seed(s) {which}; it followed"
            f" its fallback, stopping short of the obstacle ({runs[0].replan})."
        )
    return notes


def _counts(ran: int, reused: int) -> str:
    return f"{ran} episode(s) ran, {reused} reused from {cache.CACHE_FILE.as_posix()}"


def _scenario_record(name: str) -> dict[str, Any]:
    spec = SCENARIOS[name]
    return {
        "name": name,
        "split": spec.split,
        "kind": spec.kind,
        "env_id": spec.env_id,
        "base": spec.base,
        "description": spec.description,
        "episode_seeds": list(spec.seeds),
        "randomize": spec.randomize,
    }


def main(args: Args) -> dict[str, Any]:
    """Run the comparison and write its files; returns the rows, aggregates and ranking.

    Raises:
        ValueError: unknown policy or scenario names (listing the valid ones), a policy asked for
            whose model is missing, episodes or workers < 1, an output directory that cannot be
            written, a README without the markers.
    """
    if args.list_scenarios:
        print("\n".join(scenario_table()))
        return {}
    start = time.perf_counter()
    episodes = (
        args.episodes if args.episodes is not None else QUICK_EPISODES if args.quick else None
    )
    if episodes is not None and episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    workers = args.workers if args.workers is not None else os.cpu_count() or 1
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    scenarios = select_scenarios(args.scenarios or (("quick",) if args.quick else ("all",)))
    policies, skipped = select_policies(args.policies, scenarios, args.quick)
    # Fail before the episodes, not after: the README's markers and the output folder.
    if args.readme is not None:
        report.readme_markers(Path(args.readme))
    out = check_writable(args.out or (QUICK_OUT if args.quick else "results"))
    rl_seeds = args.rl_seeds or ("default" if args.quick else "all")
    if rl_seeds not in ("all", "default"):
        raise ValueError(f"rl_seeds must be 'all' or 'default', got {rl_seeds!r}")
    jobs = make_jobs(policies, scenarios, episodes, args.figures, rl_seeds == "default")
    for policy, ids in skipped.items():
        print(f"skipping {policy}: no shipped model trained on {', '.join(ids)}", file=sys.stderr)
    kept = cache.EpisodeCache(out / cache.CACHE_FILE, cache.code_hash(), read=args.reuse)
    results, reused = reuse_or_run(jobs, workers, args.progress, kept)
    ran = len(jobs) - reused

    rows = summary.summarise(results, policies, scenarios)
    scored = tuple(s for s in scenarios if SCENARIOS[s].split == "test" and not SCENARIOS[s].exact)
    aggregates = summary.aggregate(results, policies, scored)
    ranking = summary.rank([r for r in rows if r["scenario"] in scored], policies)
    seeds = summary.seed_rows(results, policies, scenarios)
    command = command_line(args)
    figure_paths: list[Path] = []
    if args.figures:
        from baselines.comparison import figures

        if aggregates:
            title = f"{len(scored)} randomised test scenarios, 95 % stratified bootstrap intervals"
            figure_paths.append(
                figures.write_aggregate_figure(out / "figures" / "aggregate.png", aggregates, title)
            )
        figure_paths += figures.write_figures(out / "figures", results, policies)
    header = [
        "# Controller comparison",
        "",
        f"Generated by `{command}`: {len(policies)} policies × {len(scenarios)} scenarios,"
        f" {len(jobs)} episodes. The scenarios, their splits and which RL model runs where are"
        " defined in `baselines/comparison/scenarios.py`. Compute times are in timing.md (they"
        " differ from run to run); the same command reproduces every number of this file,"
        " episodes.csv and summary.json byte for byte.",
    ]
    if len(figure_paths) > 1:
        links = ", ".join(f"[{p.stem}](figures/{p.name})" for p in figure_paths[1:])
        header += ["", f"Figures of the exact paper episodes, every policy overlaid: {links}."]
    aggregate_link = "figures/aggregate.png" if aggregates and args.figures else None
    report.write_table(
        out / "table.md",
        header,
        rows,
        aggregates,
        ranking,
        policies,
        _notes(results, skipped),
        aggregate_link,
        seeds,
    )
    report.write_episodes(out / "episodes.csv", report.episode_rows(results))
    report.write_json(
        out / "summary.json",
        {
            "command": command,
            "policies": list(policies),
            "skipped": skipped,
            "scenarios": [_scenario_record(s) for s in scenarios],
            "aggregate_scenarios": list(scored),
            "paper_table1": report.PAPER_TABLE1,
            "statistics": {
                "confidence": summary.CONFIDENCE,
                "resamples": summary.RESAMPLES,
                "bootstrap_seed": summary.BOOTSTRAP_SEED,
                "failure_rmse": summary.FAILURE_RMSE,
            },
            "aggregates": aggregates,
            "ranking": ranking,
            "rows": rows,
            "seeds": seeds,
        },
    )
    elapsed = time.perf_counter() - start
    timing_header = [
        "# Compute time",
        "",
        f"`{command}` took {elapsed:.0f} s with {max(1, min(workers, ran))} worker(s) on"
        f" {os.cpu_count()} CPU(s). Wall-clock times: they differ from run to run.",
        "",
        f"{_counts(ran, reused)}."
        + (
            f" The times of the {reused} reused episode(s) are those of the run that computed"
            f" them (`{cache.CACHE_FILE.as_posix()}`)."
            if reused
            else ""
        ),
    ]
    report.write_timing(out / "timing.md", results, policies, timing_header)
    full, quick = "python -m baselines.compare", "python -m baselines.compare --quick"
    if args.readme is not None and command in (full, quick):
        if reused:
            print(
                f"kept the timing line of {args.readme}: {reused} episode(s) were reused"
                " (--no-reuse times a fresh run)",
                file=sys.stderr,
            )
        else:
            cost = f"{len(jobs)} episodes in {elapsed:.0f} s on {os.cpu_count()} CPU(s) (last run)"
            report.update_timing(Path(args.readme), command, cost)
    if args.readme is not None and command != quick:
        readme = Path(args.readme)
        here = readme.resolve().parent
        shown = [p for p in figure_paths if p.stem in ("aggregate", "lemniscate-obstacle-paper")]
        report.update_readme(
            readme,
            report.readme_lines(
                rows,
                aggregates,
                ranking,
                policies,
                command,
                Path(os.path.relpath(out.resolve() / "table.md", here)),
                [Path(os.path.relpath(p.resolve(), here)) for p in shown],
                seeds,
            ),
        )

    caught = sorted({w for r in results for w in r.warnings})
    if caught:
        print(f"{len(caught)} distinct warning(s) during the episodes:", file=sys.stderr)
        for w in caught:
            print(f"  {w}", file=sys.stderr)
    print("\n".join(report.aggregate_lines(aggregates, ranking, None)[2:]))
    written = f"table.md, episodes.csv, summary.json, timing.md, {cache.CACHE_FILE.as_posix()}"
    print(f"wrote {out}/: {written} and {len(figure_paths)} figure(s)")
    print(f"{len(jobs)} episodes in {elapsed:.1f} s: {_counts(ran, reused)}")
    return {
        "rows": rows,
        "aggregates": aggregates,
        "ranking": ranking,
        "skipped": skipped,
        "elapsed_s": elapsed,
        "ran": ran,
        "reused": reused,
    }


if __name__ == "__main__":
    from baselines.cli import run

    run(lambda: main(parse_args()), "python -m baselines.compare")
