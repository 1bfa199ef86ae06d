"""Throughput of the environments against Gymnasium references measured in the same process.

Usage::

    python benchmarks/bench_env.py [--quick] [--json FILE] [--no-profile]

Prints three tables:

(a) single env steps/s: ``gym.make("gym_cnc/LemniscateObstacle-v0")`` against
    ``gym.make("Pendulum-v1")`` and their ratio (target >= 0.25);
(b) robot-steps/s of ``TrackingVectorEnv`` (``gym.make_vec(..., "vector_entry_point")``, in
    ``action_mode="velocity"``) at 1, 64, 1024 and 4096 robots, driven by a tracking law
    (:class:`TrackingLaw`), against Gymnasium's ``CartPoleVectorEnv`` at the same sizes
    (target >= 3 M robot-steps/s at 4096 for LemniscateObstacle-v0), with the mean episode
    length under that law;
(c) a few other ids at 1024 robots, under the same law, and our id on randomised episodes
    (``randomize``: each row its own disturbance phase and amplitude);

then a short cProfile of the 4096-robot vector env under the law: where its time goes, and the
time its numpy transcendental functions take (sin, cos, exp, ...: numpy evaluates float64 sin
and cos element by element, not with SIMD, even on a CPU with AVX-512, at the cost of tens of
additions each), which alone caps its robot-steps/s.

Each number is the best of ``repeats`` timed runs (``time.perf_counter``) of at least
``duration`` seconds. The single envs step with a fixed pre-generated array of uniform random
actions and are reset when an episode ends; so is ``CartPoleVectorEnv``. Our vector envs step
with the tracking law's actions on their last observations, so that episodes last as a policy
that tracks makes them last (random actions end them within a few steps), and reset themselves;
only the ``step`` calls are timed (the law costs a few vectorised numpy calls). A vector step
counts ``num_envs`` robot-steps, rows being auto-reset included, as for CartPole. Ratios are
taken between runs of the same process, so they are the numbers to compare across machines;
the load average is printed because other processes on the machine slow every run.
"""

from __future__ import annotations

import cProfile
import dataclasses
import io
import json
import math
import os
import platform
import pstats
import sys
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

import gym_cnc
from gym_cnc import cli
from gym_cnc.env import TrackingEnv

OUR_ID = "gym_cnc/LemniscateObstacle-v0"
SIZES = (1, 64, 1024, 4096)
# Table (c)'s randomised episodes: baselines/hyperparams/ppo.yaml's obstacle-id training draws.
RANDOMIZED = {
    "disturbance_phase": True,
    "disturbance_scale": [0.5, 1.5],
    "start_offset": [0.03, 0.03, 0.05],
}


@dataclasses.dataclass
class Options:
    """The command line; :func:`parse_args` resolves the defaults that depend on ``--quick``."""

    quick: bool = False
    """shorter runs (about 0.3 s each, 2 repeats) for a smoke check"""
    json: str | None = dataclasses.field(default=None, metadata={"cli": {"metavar": "FILE"}})
    """also write the results to this JSON file"""
    profile: bool = True
    """profile the 4096-robot vector env and print the functions that take the time"""
    duration: float | None = None
    """least seconds per timed run (default: 1, 0.3 with --quick)"""
    repeats: int | None = None
    """timed runs per measurement, the best one reported (default: 3, 2 with --quick)"""
    seed: int = 0
    """seed of the environments and of the action array"""


@dataclasses.dataclass
class Args:
    """What one run measures (:class:`Options` with every default resolved)."""

    quick: bool = False
    json: str | None = None
    profile: bool = True
    duration: float = 1.0
    repeats: int = 3
    seed: int = 0


def parse_args(argv: list[str] | None = None) -> Args:
    """Parse the command line into :class:`Args` (:func:`gym_cnc.cli.parse`)."""
    ns = cli.parse(Options, argv, prog="python benchmarks/bench_env.py")
    return Args(
        quick=ns.quick,
        json=ns.json,
        profile=ns.profile,
        duration=ns.duration if ns.duration is not None else (0.3 if ns.quick else 1.0),
        repeats=ns.repeats if ns.repeats is not None else (2 if ns.quick else 3),
        seed=ns.seed,
    )


# run(steps) -> (units done, seconds they took)
Runner = Callable[[int], tuple[int, float]]


def best_rate(run: Runner, duration: float, repeats: int) -> float:
    """Best units/s over ``repeats`` runs of ``run(steps)`` timing >= duration s."""
    steps = 8
    while True:  # calibrate: grow the step count until one run lasts about a tenth of duration
        _, seconds = run(steps)
        if seconds > 0.1 * duration or steps > 1 << 24:
            break
        steps *= 2
    steps = max(steps, int(duration / max(seconds / steps, 1e-9)))
    best = 0.0
    for _ in range(repeats):
        units, seconds = run(steps)
        best = max(best, units / seconds)
    return best


def single_env_runner(env_id: str, seed: int) -> tuple[Runner, gym.Env]:
    env = gym.make(env_id)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(1024)]

    def run(steps: int) -> tuple[int, float]:
        start = time.perf_counter()
        for i in range(steps):
            _, _, terminated, truncated, _ = env.step(actions[i & 1023])
            if terminated or truncated:
                env.reset()
        return steps, time.perf_counter() - start

    return run, env


def random_vector_runner(env_id: str, n: int, seed: int) -> tuple[Runner, gym.vector.VectorEnv]:
    """A vector env stepped with pre-generated uniform random actions (CartPole)."""
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    envs.reset(seed=seed)
    envs.action_space.seed(seed)
    actions = [envs.action_space.sample() for _ in range(16)]

    def run(steps: int) -> tuple[int, float]:
        start = time.perf_counter()
        for i in range(steps):
            envs.step(actions[i & 15])
        return steps * n, time.perf_counter() - start

    return run, envs


@dataclasses.dataclass(frozen=True)
class TrackingLaw:
    """A proportional tracking law on the observation, for ``action_mode="velocity"``.

    v_c = (v_ref + k_x e_x) · min(1, front readings), omega_c = omega_ref + k_y e_y +
    k_theta sin e_theta, divided by the mode's ``max_speed`` and ``max_turn_rate`` and clipped
    to [-1, 1]: it follows the reference and slows down before an obstacle in front (the
    front readings are the range readings within 45° of the heading, 1 when clear), which
    keeps the robot off the obstacles on the shipped paths. Vectorised over rows.

    Attributes:
        max_speed, max_turn_rate: the env's velocity-mode scales [m/s, rad/s].
        front: the observation columns of the front range readings.
        k_x, k_y, k_theta: gains [1/s, rad/(s·m), rad/s].
    """

    max_speed: float
    max_turn_rate: float
    front: tuple[int, ...]
    k_x: float = 1.0
    k_y: float = 3.0
    k_theta: float = 2.0

    @classmethod
    def for_env(cls, env: TrackingEnv) -> TrackingLaw:
        """The law for an env's observation layout (``TrackingEnv`` docstring) and action mode."""
        angles = np.asarray(env.sensor_angles)
        first_range = 10 + 2 * len(env.preview_steps)  # the readings come last
        front = tuple(first_range + int(i) for i in np.flatnonzero(np.abs(angles) <= np.pi / 4))
        mode = env.action_mode
        return cls(mode.max_speed, mode.max_turn_rate, front)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """(N, 2) float32 actions for (N, D) observations."""
        e_x, e_y, sin_e_theta, v_ref, omega_ref = (
            obs[:, 0],
            obs[:, 1],
            obs[:, 2],
            obs[:, 4],
            obs[:, 5],
        )
        slow = np.minimum(obs[:, self.front].min(axis=1), 1.0) if self.front else 1.0
        actions = np.empty((len(obs), 2), dtype=np.float32)
        actions[:, 0] = (v_ref + self.k_x * e_x) * slow / self.max_speed
        actions[:, 1] = (
            omega_ref + self.k_y * e_y + self.k_theta * sin_e_theta
        ) / self.max_turn_rate
        return np.clip(actions, -1.0, 1.0, out=actions)


def tracking_vector_runner(
    env_id: str,
    n: int,
    seed: int,
    lengths: list[int] | None = None,
    env_kwargs: dict[str, Any] | None = None,
) -> tuple[Runner, gym.vector.VectorEnv]:
    """Our vector env in velocity mode, stepped with :class:`TrackingLaw`'s actions.

    ``lengths``, when given, collects the length [steps] of every episode that ends;
    ``env_kwargs`` are further keywords of the id.
    """
    envs = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        action_mode="velocity",
        **(env_kwargs or {}),
    )
    obs, _ = envs.reset(seed=seed)
    law = TrackingLaw.for_env(envs.unwrapped.template)  # type: ignore[attr-defined]

    def run(steps: int) -> tuple[int, float]:
        nonlocal obs
        seconds = 0.0
        for _ in range(steps):
            actions = law(obs)
            start = time.perf_counter()
            obs, _, terminated, truncated, _ = envs.step(actions)
            seconds += time.perf_counter() - start
            if lengths is not None:
                done = terminated | truncated
                if done.any():  # the step index of an ended row is its episode's length
                    lengths.extend(envs.unwrapped.step_index[done].tolist())  # type: ignore[attr-defined]
        return steps * n, seconds

    return run, envs


def mean_length(lengths: list[int]) -> float:
    """Mean of the ended episodes' lengths (NaN if none ended)."""
    return float(np.mean(lengths)) if lengths else math.nan


def mean_episode_length(env_id: str, seed: int, episodes: int = 20) -> float:
    """Mean length of random-action episodes (short episodes mean many resets in a run)."""
    env = gym.make(env_id)
    env.action_space.seed(seed)
    total = 0
    for e in range(episodes):
        env.reset(seed=seed + e)
        while True:
            total += 1
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                break
    env.close()
    return total / episodes


def profile_vector(env_id: str, n: int, seed: int, steps: int, top: int = 12) -> dict[str, Any]:
    """cProfile of ``steps`` vector steps under the tracking law (its calls included): the
    functions with the most own time, and own time summed by source file (``<numpy>`` for
    numpy's C functions and Python wrappers)."""
    run, envs = tracking_vector_runner(env_id, n, seed)
    run(5)
    profiler = cProfile.Profile()
    profiler.enable()
    run(steps)
    profiler.disable()
    envs.close()
    stats = pstats.Stats(profiler, stream=io.StringIO()).stats  # type: ignore[attr-defined]
    total = sum(v[2] for v in stats.values()) or 1.0
    functions = []
    by_file: dict[str, float] = {}
    for (path, line, name), (_, calls, own, cumulative, _) in stats.items():
        file = os.path.basename(path) if line else "<numpy>"
        if "numpy" in path:
            file = "<numpy>"
        by_file[file] = by_file.get(file, 0.0) + own / total
        functions.append(
            {
                "function": f"{os.path.basename(path)}:{line}({name})" if line else name,
                "calls_per_step": calls / steps,
                "own_ms_per_step": 1e3 * own / steps,
                "cumulative_ms_per_step": 1e3 * cumulative / steps,
                "own_share": own / total,
            }
        )
    functions.sort(key=lambda r: -r["own_ms_per_step"])
    ranked = dict(sorted(by_file.items(), key=lambda kv: -kv[1])[:6])
    return {"ms_per_step": 1e3 * total / steps, "functions": functions[:top], "by_file": ranked}


TRANSCENDENTAL = ("cos", "sin", "exp", "hypot", "sqrt", "arctan2")


def transcendental_share(env_id: str, n: int, seed: int, steps: int) -> dict[str, Any]:
    """Time in numpy's transcendental functions (:data:`TRANSCENDENTAL`) per vector step.

    Runs ``steps`` steps under the tracking law with each of those numpy functions wrapped
    by a timer, then restores them. Numpy evaluates float64 sin and cos element by element
    (not with SIMD, even on a CPU with AVX-512), so their count per robot-step bounds the
    robot-steps per second however fast the rest of the step is: ``cap`` = robots / (their
    time per step).
    """
    run, envs = tracking_vector_runner(env_id, n, seed)
    run(5)
    spent = {"seconds": 0.0, "calls": 0, "elements": 0}
    originals = {name: getattr(np, name) for name in TRANSCENDENTAL}

    def timed(function: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            out = function(*args, **kwargs)
            spent["seconds"] += time.perf_counter() - start
            spent["calls"] += 1
            spent["elements"] += int(np.size(out))
            return out

        return call

    try:
        for name, function in originals.items():
            setattr(np, name, timed(function))
        _, seconds = run(steps)
    finally:
        for name, function in originals.items():
            setattr(np, name, function)
        envs.close()
    per_step = spent["seconds"] / steps
    return {
        "calls_per_step": spent["calls"] / steps,
        "per_robot_step": spent["elements"] / (steps * n),
        "ms_per_step": 1e3 * per_step,
        "share": spent["seconds"] / seconds,
        "cap_robot_steps_per_s": n / per_step if per_step > 0 else math.inf,
    }


def main(args: Args) -> dict[str, Any]:
    results: dict[str, Any] = {
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "gymnasium": gym.__version__,
        "gym_cnc": gym_cnc.__version__,
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "load_average_start": os.getloadavg()[0],
        "duration": args.duration,
        "repeats": args.repeats,
    }
    print(
        f"python {results['python']}, numpy {results['numpy']}, gymnasium "
        f"{results['gymnasium']}, {results['cpus']} CPUs, load average "
        f"{results['load_average_start']:.2f}; best of {args.repeats} runs of >= "
        f"{args.duration} s\n"
    )

    # (a) one env through gym.make, wrappers included.
    rates = {}
    for env_id in (OUR_ID, "Pendulum-v1"):
        run, env = single_env_runner(env_id, args.seed)
        rates[env_id] = best_rate(run, args.duration, args.repeats)
        env.close()
    ratio = rates[OUR_ID] / rates["Pendulum-v1"]
    episode = mean_episode_length(OUR_ID, args.seed)
    results["single"] = {
        "ours": rates[OUR_ID],
        "pendulum": rates["Pendulum-v1"],
        "ratio": ratio,
        "target_ratio": 0.25,
        "mean_random_episode_length": episode,
    }
    print("(a) single env, gym.make, steps/s")
    print(f"| {'env':32} | {'steps/s':>10} |")
    print(f"|{'-' * 34}|{'-' * 12}|")
    print(f"| {OUR_ID:32} | {rates[OUR_ID]:10.0f} |")
    print(f"| {'Pendulum-v1':32} | {rates['Pendulum-v1']:10.0f} |")
    print(
        f"ratio {ratio:.2f} (target >= 0.25); random-action episodes of {OUR_ID} last "
        f"{episode:.1f} steps (resets included in the timing)\n"
    )

    # (b) vector envs: ours under the tracking law, CartPole under random actions.
    rows: list[dict[str, Any]] = []
    for n in SIZES:
        lengths: list[int] = []
        run, envs = tracking_vector_runner(OUR_ID, n, args.seed, lengths)
        ours = best_rate(run, args.duration, args.repeats)
        envs.close()
        run, envs = random_vector_runner("CartPole-v1", n, args.seed)
        cartpole = best_rate(run, args.duration, args.repeats)
        envs.close()
        rows.append(
            {
                "num_envs": n,
                "ours": ours,
                "cartpole": cartpole,
                "ratio": ours / cartpole,
                "mean_episode_length": mean_length(lengths),
            }
        )
    results["vector"] = rows
    results["vector_target"] = 3e6
    print(
        f"(b) vector envs, make_vec(vector_entry_point), robot-steps/s ({OUR_ID}, velocity "
        "mode, tracking law, vs CartPoleVectorEnv, random actions)"
    )
    print(f"| {'robots':>6} | {'ours':>12} | {'CartPole':>12} | {'ratio':>6} | {'episode':>7} |")
    print(f"|{'-' * 8}|{'-' * 14}|{'-' * 14}|{'-' * 8}|{'-' * 9}|")
    for row in rows:
        print(
            f"| {row['num_envs']:6d} | {row['ours']:12.0f} | {row['cartpole']:12.0f} | "
            f"{row['ratio']:6.3f} | {row['mean_episode_length']:7.1f} |"
        )
    at_4096 = rows[-1]["ours"]
    print(
        f"at 4096 robots: {at_4096 / 1e6:.2f} M robot-steps/s (target >= 3 M); episode: mean "
        "length [steps] of the episodes that ended under the law (nan: none did)\n"
    )

    # (c) other ids: no obstacle (no range queries), drawn scenarios (per-row Python resets),
    # and randomised episodes (each row its own disturbance phase and amplitude, as PPO trains
    # on the obstacle ids: the disturbance is evaluated per row).
    others: list[dict[str, Any]] = []
    for label, env_id, env_kwargs in (
        ("gym_cnc/Lemniscate-v0", "gym_cnc/Lemniscate-v0", None),
        ("gym_cnc/SquareObstacle-v0", "gym_cnc/SquareObstacle-v0", None),
        ("gym_cnc/RandomTracking-v0", "gym_cnc/RandomTracking-v0", None),
        (f"{OUR_ID}, randomize", OUR_ID, {"randomize": RANDOMIZED}),
    ):
        lengths = []
        run, envs = tracking_vector_runner(env_id, 1024, args.seed, lengths, env_kwargs)
        others.append(
            {
                "env": label,
                "num_envs": 1024,
                "ours": best_rate(run, args.duration, args.repeats),
                "mean_episode_length": mean_length(lengths),
            }
        )
        envs.close()
    results["other_ids"] = others
    print("(c) other ids at 1024 robots under the tracking law, robot-steps/s")
    for other in others:
        print(
            f"| {other['env']:42} | {other['ours']:12.0f} | episode "
            f"{other['mean_episode_length']:6.1f} |"
        )
    print()

    if args.profile:
        steps = 50 if args.quick else 200
        prof = profile_vector(OUR_ID, 4096, args.seed, steps)
        results["profile_4096"] = prof
        print(f"profile of {OUR_ID} at 4096 robots ({steps} steps, tracking law), by own time:")
        print(f"| {'function':58} | {'calls/step':>10} | {'own ms/step':>11} | {'share':>6} |")
        print(f"|{'-' * 60}|{'-' * 12}|{'-' * 13}|{'-' * 8}|")
        for entry in prof["functions"]:
            print(
                f"| {entry['function'][:58]:58} | {entry['calls_per_step']:10.1f} | "
                f"{entry['own_ms_per_step']:11.3f} | {entry['own_share']:6.1%} |"
            )
        shares = ", ".join(f"{name} {share:.0%}" for name, share in prof["by_file"].items())
        print(f"own time by file: {shares}\n")
        trig = transcendental_share(OUR_ID, 4096, args.seed, steps)
        results["transcendental_4096"] = trig
        print(
            f"numpy {'/'.join(TRANSCENDENTAL)} at 4096 robots: {trig['per_robot_step']:.1f} "
            f"evaluations per robot-step in {trig['calls_per_step']:.0f} calls, "
            f"{trig['ms_per_step']:.2f} ms per step ({trig['share']:.0%} of it): alone they "
            f"cap the env at {trig['cap_robot_steps_per_s'] / 1e6:.2f} M robot-steps/s\n"
        )

    results["load_average_end"] = os.getloadavg()[0]
    print(f"load average at the end: {results['load_average_end']:.2f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(results, handle, indent=2)
        print(f"wrote {args.json}")
    return results


if __name__ == "__main__":
    main(parse_args())
