"""Evaluate a policy: ``python -m baselines.evaluate --policy NAME --env ID --episodes N``.

Prints the mean of :func:`gym_cnc.evaluation.metrics` over the episodes (eq. 41's MSE per
component against the environment's reference and, for re-planning policies, against the
re-planned path as planned), optionally writes them as JSON and the first episode's trajectory
as CSV.

``--scenario NAME`` runs a scenario of the comparison instead of a registered id
(``python -m baselines.compare --list-scenarios``), with its RL model rule and episode seed:
``--policy P --scenario S --seed E [--train-seed K] --json F`` reruns exactly the row
(P, S, K, E) of the comparison's ``episodes.csv`` and writes the same numbers.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import gym_cnc  # noqa: F401  (registers the ids)
from baselines import files
from baselines.cognitive.policy import CognitivePolicy
from baselines.comparison.jobs import (
    action_mode,
    build_policy,
    planned_reference,
    policy_options,
    rl_algo,
    shipped_action_mode,
)
from baselines.comparison.scenarios import ComparisonScenario, scenario
from baselines.policies import POLICIES, RANDOM_ENV_ID, make_policy
from baselines.rl.hyperparams import ALGOS
from gym_cnc import cli
from gym_cnc.evaluation import Episode, metrics, rollout
from gym_cnc.trajectories import Reference


@dataclasses.dataclass
class Args:
    """Command-line arguments."""

    policy: str = "cognitive"
    """Policy name (see ``baselines.policies.POLICIES``)."""
    env: str = "gym_cnc/LemniscateObstacle-v0"
    """Registered environment id."""
    episodes: int = 1
    """Number of episodes (reset seeds seed, seed + 1, ...; the cognitive policies' PSO seed
    follows the reset seed, so episodes of a deterministic scenario differ by the plan)."""
    seed: int = 0
    """First reset seed; also the policy's seed where it takes one."""
    json: str | None = None
    """Write the mean metrics (and the per-episode ones) to this JSON file."""
    trajectory: str | None = None
    """Write the first episode's per-step trajectory to this CSV file."""
    model: str | None = None
    """For ``ppo``, ``sac``, ``td3``: a model directory written by ``train.py`` (its
    ``--run-dir``) instead of the shipped model."""
    scenario: str | None = None
    """A comparison scenario (``baselines.comparison.scenarios``) instead of ``--env``."""
    train_seed: int | None = None
    """For the RL policies: the shipped model of this training seed (default: the default one)."""


def parse_args(argv: list[str] | None = None) -> Args:
    """Parse the command line into :class:`Args` (:func:`gym_cnc.cli.parse`)."""
    return cli.parse(
        Args,
        argv,
        prog="python -m baselines.evaluate",
        description=__doc__,
        epilog=f"policies: {', '.join(POLICIES)}",
    )


def write_trajectory(path: str | Path, episode: Episode, replanned: Reference | None) -> None:
    """The per-step CSV: time, pose, reference, re-planned reference, torques, wheel speeds."""
    header = ["time", "x", "y", "theta", "x_ref", "y_ref", "theta_ref"]
    if replanned is not None:
        header += ["x_replanned", "y_replanned", "theta_replanned"]
    header += ["tau_left", "tau_right", "v", "omega", "wheel_left", "wheel_right"]
    n = len(episode.time)
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for k in range(n):
            row: list[float] = [
                float(episode.time[k]),
                *episode.pose[k],
                *episode.reference_pose[k],
            ]
            if replanned is not None:
                j = min(k, replanned.num_samples - 1)
                row += [float(replanned.x[j]), float(replanned.y[j]), float(replanned.theta[j])]
            tau = episode.torque[k] if k < len(episode.torque) else (math.nan, math.nan)
            row += [*tau, *episode.velocity[k], *episode.wheel_speed[k]]
            writer.writerow(row)


def _table(mean: dict[str, float], args: Args) -> str:
    lines = [
        f"policy {args.policy} on {args.scenario or args.env}, {args.episodes} episode(s),"
        f" seed {args.seed}",
        f"{'metric':<24}{'mean':>14}",
    ]
    lines += [f"{key:<24}{value:>14.6g}" for key, value in mean.items()]
    return "\n".join(lines)


def _action_mode(args: Args) -> dict[str, Any] | None:
    """The action mode of ``--model``'s or the shipped model's training (None: torques)."""
    if rl_algo(args.policy) is None:
        return None
    if args.model is not None:
        from baselines.rl import policy as rl

        folder = Path(args.model)
        if not (folder / rl.METADATA_FILE).is_file():
            return None  # loading the policy names what is missing
        return rl.model_action_mode(rl.read_metadata(folder)).to_dict()
    if args.scenario is not None:
        return action_mode(args.policy, scenario(args.scenario), args.train_seed).to_dict()
    model_id = RANDOM_ENV_ID if args.policy.endswith("-random") else args.env
    return shipped_action_mode(args.policy, model_id, args.train_seed).to_dict()


def _environment(args: Args) -> tuple[gym.Env[Any, Any], ComparisonScenario | None]:
    """The env (in the action mode of the policy's model) and the scenario, if one."""
    mode = _action_mode(args)
    if args.scenario is None:
        kwargs: dict[str, Any] = {} if mode is None else {"action_mode": mode}
        return gym.make(args.env, **kwargs), None
    spec = scenario(args.scenario)
    return spec.make_env(mode), spec


def main(args: Args) -> dict[str, Any]:
    """Run the evaluation; returns ``{"mean": ..., "episodes": [...]}``.

    Raises:
        ValueError: an unknown policy or scenario, episodes < 1, ``--model`` or
            ``--train-seed`` for a scripted policy, a missing model directory or seed.
    """
    if args.policy not in POLICIES:
        raise ValueError(
            f"unknown policy {args.policy!r}; valid names: {', '.join(sorted(POLICIES))}"
        )
    if args.episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {args.episodes}")
    rl = rl_algo(args.policy) is not None
    if args.model is not None and args.policy not in ALGOS:
        raise ValueError(
            f"--model is for the RL policies ({', '.join(ALGOS)}), not {args.policy!r}"
        )
    if args.train_seed is not None and not rl:
        raise ValueError(f"--train-seed is for the RL policies, not {args.policy!r}")
    if args.model is not None and not Path(args.model).is_dir():
        raise ValueError(f"--model {args.model!r} is not a directory (a train.py run directory)")
    env, spec = _environment(args)
    per_episode: list[dict[str, float]] = []
    policy: Any = None
    for i in range(args.episodes):
        seed = args.seed + i  # as in the comparison: episode i's PSO seed is its reset seed
        if spec is not None and args.model is None:
            policy = build_policy(args.policy, spec, env, seed, args.train_seed)
        elif policy is None or isinstance(policy, CognitivePolicy):
            options: dict[str, Any] = policy_options(args.policy, seed)
            if args.model is not None:
                options["path"] = args.model
            elif args.train_seed is not None:
                options["train_seed"] = args.train_seed
            policy = make_policy(args.policy, env, **options)
        episode = rollout(env, policy, seed=seed)
        original = env.unwrapped.task.reference  # type: ignore[attr-defined]
        planned = planned_reference(policy, original)
        values = metrics(episode, planned)
        values.pop("median_compute_s")  # wall clock: the comparison keeps it apart too
        per_episode.append(values)
        if i == 0 and args.trajectory:
            followed = getattr(policy, "reference", None)
            write_trajectory(args.trajectory, episode, None if followed is original else followed)
    env.close()
    keys = per_episode[0].keys()
    mean = {k: float(np.mean([m[k] for m in per_episode if k in m])) for k in keys}
    print(_table(mean, args))
    result = {"args": dataclasses.asdict(args), "mean": mean, "episodes": per_episode}
    if args.json:
        files.write_text(args.json, json.dumps(result, indent=2, allow_nan=True) + "\n")
    return result


if __name__ == "__main__":
    from baselines.cli import run

    run(lambda: main(parse_args()), "python -m baselines.evaluate")
