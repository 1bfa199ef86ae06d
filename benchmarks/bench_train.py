"""Training throughput on our env against Gymnasium's ``Pendulum-v1``, same algorithm and settings.

Usage::

    python benchmarks/bench_train.py [--quick] [--algos ppo sac td3] [--json FILE]

For each algorithm, trains one model on ``gym_cnc/LemniscateObstacle-v0`` and one on
``Pendulum-v1`` with exactly the same settings (our shipped hyperparameters for that algorithm,
the same ``n_envs`` copies, ``DummyVecEnv`` + ``Monitor`` + observation ``VecNormalize``, one
torch thread, no evaluation or checkpoints), alternating the two ``repeats`` times, and prints the
best frames per second of each and the cost of our env relative to Pendulum:
``fps(Pendulum) / fps(ours) - 1`` (target: under 20 %). Only the network's input width differs
(21 observations against 3). Off-policy runs are timed after ``learning_starts`` so that they
measure gradient steps, as training does.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import time
from typing import Any

import gym_cnc  # noqa: F401
from baselines.rl.hyperparams import ALGOS, algorithm_class, load_hyperparams, split
from baselines.rl.training import make_vec_env

OUR_ID = "gym_cnc/LemniscateObstacle-v0"
REFERENCE_ID = "Pendulum-v1"


@dataclasses.dataclass
class Args:
    quick: bool = False
    """shorter runs for a smoke check"""
    algos: tuple[str, ...] = ALGOS
    """which algorithms to measure"""
    json: str | None = None
    """also write the results to this JSON file"""
    repeats: int = 2
    """timed runs per env (the best is kept)"""


def parse_args(argv: list[str] | None = None) -> Args:
    """Parse the command line into :class:`Args`."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="short runs")
    parser.add_argument("--algos", nargs="+", choices=ALGOS, default=list(ALGOS))
    parser.add_argument("--json", metavar="FILE", default=None, help="write results as JSON")
    parser.add_argument("--repeats", type=int, default=2)
    ns = parser.parse_args(argv)
    return Args(quick=ns.quick, algos=tuple(ns.algos), json=ns.json, repeats=ns.repeats)


def frames_per_second(algo: str, env_id: str, steps: int, settings: dict[str, Any]) -> float:
    """Environment steps per second of ``learn`` for ``steps`` steps after warm-up."""
    run, algo_kwargs = split(settings)
    venv = make_vec_env(env_id, run.get("n_envs", 1), seed=0, normalize=run.get("normalize", True))
    model = algorithm_class(algo)("MlpPolicy", venv, seed=0, device="cpu", **algo_kwargs)
    warmup = int(algo_kwargs.get("learning_starts", 0)) + 1
    model.learn(warmup)
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    elapsed = time.perf_counter() - start
    venv.close()
    return steps / elapsed


def main(args: Args) -> dict[str, Any]:
    """Run the measurements, print the table, return the results."""
    import torch

    torch.set_num_threads(1)
    results: dict[str, Any] = {
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
        "algos": {},
    }
    print(f"{'algo':<6}{'ours fps':>12}{'Pendulum fps':>15}{'extra cost':>13}")
    for algo in args.algos:
        settings = load_hyperparams(algo, OUR_ID)
        steps = 4096 if algo == "ppo" else 1000
        if args.quick:
            steps //= 8
        best = {OUR_ID: 0.0, REFERENCE_ID: 0.0}
        for _ in range(args.repeats):
            for env_id in best:
                best[env_id] = max(best[env_id], frames_per_second(algo, env_id, steps, settings))
        cost = best[REFERENCE_ID] / best[OUR_ID] - 1.0
        results["algos"][algo] = {
            "ours_fps": best[OUR_ID],
            "pendulum_fps": best[REFERENCE_ID],
            "extra_cost": cost,
            "steps": steps,
        }
        print(f"{algo:<6}{best[OUR_ID]:>12.0f}{best[REFERENCE_ID]:>15.0f}{cost:>12.1%}")
    results["load_average"] = [round(x, 2) for x in os.getloadavg()]
    print(f"load average {results['load_average']}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(results, handle, indent=2)
        print(f"wrote {args.json}")
    return results


if __name__ == "__main__":
    main(parse_args())
