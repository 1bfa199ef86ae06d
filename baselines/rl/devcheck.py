"""Score RL models on every dev scenario of their id: ``python -m baselines.rl.devcheck``.

Usage::

    python -m baselines.rl.devcheck --algo td3 --env gym_cnc/SquareObstacle-v0 \\
        [--root baselines/models] [--seeds 0 1 2 3 4] [--episodes 10] [--workers N] [--json FILE]

The check the hyperparameter files' recipe choices rest on (``baselines/hyperparams/*.yaml``):
each model ``<root>/<algo>/<EnvName>/seed<k>/`` (the layout of ``baselines/models/`` and of a
sweep's ``--runs-dir``) runs the comparison's episodes of every **dev** scenario whose base is
``--env`` (``baselines.comparison.scenarios``; the first ``--episodes`` seeds of each, all 10 by
default), exactly as ``python -m baselines.evaluate --policy ALGO --scenario S --seed E
--model DIR`` does. That includes dev scenarios a training run's own ``keep: best``
evaluations never see (``LATER_DEV_SCENARIOS``). It prints, per seed, the failed episodes
(collided or ended early) and the mean MSE (eq. 41) over the completed ones, and for the
family the rule's two figures: the failed episodes over every seed, then the median over the
seeds of the mean MSE x + y + θ. Only dev scenarios are run; nothing here looks at test.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import statistics
from pathlib import Path
from typing import Any

from baselines import evaluate, files
from baselines.cognitive.tune import completed
from baselines.comparison.scenarios import DEV_SCENARIOS, SCENARIOS, TRAIN_SPLIT
from baselines.parallel import map_episodes
from baselines.rl.hyperparams import ALGOS
from baselines.rl.policy import MODELS_DIR, SEED_PREFIX, env_name
from gym_cnc import cli

PROG = "python -m baselines.rl.devcheck"


@dataclasses.dataclass(frozen=True)
class Args:
    """Command-line arguments (see ``--help``)."""

    algo: str = dataclasses.field(default="ppo", metadata={"cli": {"choices": list(ALGOS)}})
    """the RL algorithm of the models"""
    env: str = "gym_cnc/SquareObstacle-v0"
    """the registered id the models were trained on; its dev scenarios are run"""
    root: str = str(MODELS_DIR)
    """folder holding <algo>/<EnvName>/seed<k>/ (baselines/models, or a sweep's --runs-dir)"""
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    """training seeds to score"""
    episodes: int = 10
    """episodes per dev scenario (its first episode seeds)"""
    workers: int | None = None
    """worker processes (default: os.cpu_count()); 1 runs everything in this process"""
    json: str | None = dataclasses.field(default=None, metadata={"cli": {"metavar": "FILE"}})
    """also write the per-episode results to this JSON file"""
    progress: bool = True
    """show a progress bar"""


def parse_args(argv: list[str] | None = None) -> Args:
    """Parse the command line into :class:`Args` (:func:`gym_cnc.cli.parse`)."""
    return cli.parse(Args, argv, prog=PROG)


def dev_scenarios_of(env_id: str) -> list[str]:
    """The dev scenarios whose base is ``env_id``, in the split's order; every dev scenario
    for a training id that is no scenario's base (``gym_cnc/RandomTracking-v0``, whose models
    the comparison runs everywhere), as training's own evaluations do.

    Raises:
        ValueError: ``env_id`` is neither a dev scenario's base nor a training id.
    """
    names = [name for name in DEV_SCENARIOS if SCENARIOS[name].base == env_id]
    if not names and env_id in TRAIN_SPLIT:
        return list(DEV_SCENARIOS)
    if not names:
        raise ValueError(
            f"no dev scenario derives from {env_id!r} and it is no training id; the training "
            "ids: " + ", ".join(TRAIN_SPLIT)
        )
    return names


def model_dir(root: str | Path, algo: str, env_id: str, seed: int) -> Path:
    """``<root>/<algo>/<EnvName>/seed<k>``."""
    return Path(root) / algo / env_name(env_id) / f"{SEED_PREFIX}{seed}"


def run_job(job: tuple[str, str, str, int]) -> list[dict[str, float]]:
    """One model on one dev scenario: ``evaluate``'s per-episode metrics (its table muted)."""
    algo, scenario, model, episodes = job
    args = evaluate.Args(
        policy=algo,
        scenario=scenario,
        episodes=episodes,
        seed=SCENARIOS[scenario].seeds[0],
        model=model,
    )
    with contextlib.redirect_stdout(io.StringIO()):
        result = evaluate.main(args)
    episodes_out: list[dict[str, float]] = result["episodes"]
    return episodes_out


def summary(episodes: list[dict[str, float]]) -> dict[str, float]:
    """Failed episodes and the mean MSE x, y, θ and their sum over the completed ones."""
    done = [e for e in episodes if completed(e)]
    out: dict[str, float] = {"episodes": len(episodes), "failed": len(episodes) - len(done)}
    for key in ("mse_x", "mse_y", "mse_theta"):
        out[key] = math.fsum(e[key] for e in done) / len(done) if done else math.nan
    out["mse_sum"] = out["mse_x"] + out["mse_y"] + out["mse_theta"]
    return out


def main(args: Args) -> dict[str, Any]:
    """Run the check; returns the record (also written to ``--json``).

    Raises:
        ValueError: an unknown algorithm, an id with no dev scenario, no seed, episodes < 1,
            or a missing model folder (named).
    """
    if args.algo not in ALGOS:
        raise ValueError(f"--algo must be one of {', '.join(ALGOS)}, got {args.algo!r}")
    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    if not args.seeds:
        raise ValueError("--seeds needs at least one training seed")
    scenarios = dev_scenarios_of(args.env)
    dirs = {k: model_dir(args.root, args.algo, args.env, k) for k in args.seeds}
    missing = [str(d) for d in dirs.values() if not (d / "model.zip").is_file()]
    if missing:
        raise ValueError("no model.zip in " + ", ".join(missing))
    jobs = [
        (args.algo, name, str(dirs[k]), min(args.episodes, SCENARIOS[name].episodes))
        for k in args.seeds
        for name in scenarios
    ]
    results = map_episodes(run_job, jobs, args.workers, "dev check", args.progress)
    per_seed: dict[str, dict[str, Any]] = {}  # str keys, as the JSON file has them
    for k in args.seeds:
        mine = [(job[1], r) for job, r in zip(jobs, results, strict=True) if job[2] == str(dirs[k])]
        episodes = [e for _, r in mine for e in r]
        per_seed[str(k)] = {
            "model": str(dirs[k]),
            **summary(episodes),
            "scenarios": {name: summary(r) for name, r in mine},
        }
    sums = [s["mse_sum"] for s in per_seed.values() if not math.isnan(s["mse_sum"])]
    record: dict[str, Any] = {
        "algo": args.algo,
        "env": args.env,
        "scenarios": scenarios,
        "episodes_per_scenario": args.episodes,
        "failed": sum(int(s["failed"]) for s in per_seed.values()),
        "episodes": sum(int(s["episodes"]) for s in per_seed.values()),
        "median_mse_sum": statistics.median(sums) if sums else math.nan,
        "seeds": per_seed,
    }
    print(table(record))
    if args.json:
        files.write_text(args.json, json.dumps(record, indent=2, allow_nan=True) + "\n")
    return record


def table(record: dict[str, Any]) -> str:
    """The record as a Markdown table, one row per seed, and the family's two figures."""
    lines = [
        f"{record['algo']} on the dev scenarios of {record['env']}: "
        f"{', '.join(record['scenarios'])} ({record['episodes_per_scenario']} episodes each)",
        "",
        "| seed | failed | MSE x [m²] | MSE y [m²] | MSE θ [rad²] | MSE x + y + θ | model |",
        "|---|---|---|---|---|---|---|",
    ]
    for k, s in record["seeds"].items():
        lines.append(
            f"| {k} | {int(s['failed'])} of {int(s['episodes'])} | {s['mse_x']:.3g} | "
            f"{s['mse_y']:.3g} | {s['mse_theta']:.3g} | {s['mse_sum']:.3g} | {s['model']} |"
        )
    lines += [
        "",
        f"failed {record['failed']} of {record['episodes']} dev episodes; median over the seeds "
        f"of the mean MSE x + y + θ (completed episodes): {record['median_mse_sum']:.3g}",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    from baselines.cli import run

    run(lambda: main(parse_args()), PROG)
