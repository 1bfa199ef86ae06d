"""Training throughput on our env against Gymnasium's ``Pendulum-v1``, same algorithm and settings.

Usage::

    python benchmarks/bench_train.py [--quick] [--algos ppo sac td3] [--n-envs N] [--json FILE]

For each algorithm, trains on ``gym_cnc/LemniscateObstacle-v0`` twice, once over ``n_envs``
single envs in SB3's ``DummyVecEnv`` (as ``train.py`` does) and once over the numpy vector env
in :class:`baselines.rl.vec_env.NumpyVecEnv` (``vec_env.make_vec_env``), and on ``Pendulum-v1``
in a ``DummyVecEnv``, all with exactly the same settings (our shipped hyperparameters for that
algorithm, the same ``n_envs`` copies, ``Monitor``/``VecMonitor`` + observation
``VecNormalize``, one torch thread, no evaluation or checkpoints; our env also gets the
hyperparameters' ``env_kwargs``, e.g. PPO's velocity action mode, so that its episodes last as
in training). The three alternate
``repeats`` times; it prints the best frames per second of each and their ratios to Pendulum's,
``fps(ours) / fps(Pendulum)`` (target for the numpy vector env: at least 0.95). Only the
network's input width differs (21 observations against 3). Frames are the environment steps
``learn`` took (PPO collects whole rollouts of ``n_steps`` x ``n_envs``); off-policy runs are
timed after ``learning_starts`` so that they measure gradient steps, as training does.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import time
from collections.abc import Callable
from typing import Any

import gym_cnc  # noqa: F401
from baselines.rl import training, vec_env
from baselines.rl.hyperparams import ALGOS, algorithm_class, load_hyperparams, split
from gym_cnc import cli

OUR_ID = "gym_cnc/LemniscateObstacle-v0"
REFERENCE_ID = "Pendulum-v1"
# (label, env id, VecEnv builder): what is timed, in this order, each repeat.
RUNS: tuple[tuple[str, str, Callable[..., Any]], ...] = (
    ("ours", OUR_ID, training.make_vec_env),
    ("ours_numpy", OUR_ID, vec_env.make_vec_env),
    ("pendulum", REFERENCE_ID, training.make_vec_env),
)


@dataclasses.dataclass
class Args:
    """The command line."""

    quick: bool = False
    """shorter runs, for a smoke check"""
    algos: tuple[str, ...] = dataclasses.field(
        default=ALGOS, metadata={"cli": {"choices": list(ALGOS)}}
    )
    """which algorithms to measure"""
    json: str | None = dataclasses.field(default=None, metadata={"cli": {"metavar": "FILE"}})
    """also write the results to this JSON file"""
    repeats: int = 2
    """timed runs per env (the best is kept)"""
    n_envs: int | None = None
    """environment copies for every run (default: the hyperparameter file's)"""


def parse_args(argv: list[str] | None = None) -> Args:
    """Parse the command line into :class:`Args` (:func:`gym_cnc.cli.parse`)."""
    return cli.parse(Args, argv, prog="python benchmarks/bench_train.py")


def frames_per_second(
    algo: str,
    env_id: str,
    steps: int,
    settings: dict[str, Any],
    make_vec_env: Callable[..., Any] = training.make_vec_env,
) -> float:
    """Environment steps per second of ``learn`` for at least ``steps`` steps after warm-up."""
    run, algo_kwargs = split(settings)
    # Our env with our training copies' keywords (PPO's velocity mode, no collision end):
    # the episodes a real run sees. Pendulum takes none of them.
    env_kwargs = run.get("env_kwargs") if env_id.startswith("gym_cnc/") else None
    venv = make_vec_env(
        env_id,
        run.get("n_envs", 1),
        seed=0,
        normalize=run.get("normalize", True),
        env_kwargs=env_kwargs,
    )
    model = algorithm_class(algo)("MlpPolicy", venv, seed=0, device="cpu", **algo_kwargs)
    warmup = int(algo_kwargs.get("learning_starts", 0)) + 1
    model.learn(warmup)
    before = model.num_timesteps
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    elapsed = time.perf_counter() - start
    venv.close()
    return (model.num_timesteps - before) / elapsed


def timed_steps(algo: str, settings: dict[str, Any], quick: bool) -> int:
    """Environment steps each timed ``learn`` runs: for PPO 8 whole rollouts of ``n_steps`` x
    ``n_envs`` (2 with ``quick``), so that the copies' episodes, which start together, end and
    reset several times within it; 1000 for SAC and TD3 (125 with ``quick``)."""
    if algo != "ppo":
        return 125 if quick else 1000
    rollout = int(settings.get("n_steps", 2048)) * int(settings.get("n_envs", 1))
    return rollout * (2 if quick else 8)


def main(args: Args) -> dict[str, Any]:
    """Run the measurements, print the table, return the results."""
    import torch

    torch.set_num_threads(1)
    results: dict[str, Any] = {
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
        "algos": {},
    }
    header = ("ours fps", "numpy fps", "Pendulum fps", "ours/Pend.", "numpy/Pend.")
    print(f"{'algo':<6}" + "".join(f"{h:>14}" for h in header))
    for algo in args.algos:
        settings = load_hyperparams(algo, OUR_ID)
        if args.n_envs is not None:
            settings["n_envs"] = args.n_envs
        steps = timed_steps(algo, settings, args.quick)
        best = dict.fromkeys((label for label, _, _ in RUNS), 0.0)
        for _ in range(args.repeats):
            for label, env_id, make in RUNS:
                fps = frames_per_second(algo, env_id, steps, settings, make)
                best[label] = max(best[label], fps)
        ratios = {
            "ours_ratio": best["ours"] / best["pendulum"],
            "ours_numpy_ratio": best["ours_numpy"] / best["pendulum"],
        }
        results["algos"][algo] = {
            "ours_fps": best["ours"],
            "ours_numpy_fps": best["ours_numpy"],
            "pendulum_fps": best["pendulum"],
            **ratios,
            "steps": steps,
            "n_envs": settings.get("n_envs", 1),
        }
        row = [best["ours"], best["ours_numpy"], best["pendulum"]]
        print(
            f"{algo:<6}"
            + "".join(f"{fps:>14.0f}" for fps in row)
            + "".join(f"{ratio:>14.2f}" for ratio in ratios.values())
        )
    results["load_average"] = [round(x, 2) for x in os.getloadavg()]
    print(f"load average {results['load_average']}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(results, handle, indent=2)
        print(f"wrote {args.json}")
    return results


if __name__ == "__main__":
    main(parse_args())
