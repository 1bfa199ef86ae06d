"""Compute time of the scripted controllers against one ``Pendulum-v1`` step in the same process.

Usage::

    python benchmarks/bench_controller.py [--quick] [--json FILE] [--no-identifier]

Prints three tables, every time also as a ratio to the median wall time of one ``Pendulum-v1``
``env.step`` (through ``gym.make``, timed one call at a time with ``time.perf_counter``):

(a) per control step: the median and 95th percentile of ``policy.predict`` for ``cognitive``,
    ``cognitive-literal`` and ``backstepping`` on the four paper ids, as recorded by
    ``gym_cnc.evaluation.rollout`` (a ``perf_counter`` pair around each call) over
    ``episodes`` episodes. The first call of each episode is left out: it resets the policy,
    which re-plans (table b). Episodes run to the end of the reference
    (``terminate_on_collision=False``), so a controller that touches an obstacle is timed over
    as many steps as the others. Target: median under 2 ms;
(b) the PSO re-plan at reset: ``planner.replan`` with the arguments ``CognitivePolicy.reset``
    gives it (the task's reference, obstacles and initial pose, the policy's planner
    settings) on the two obstacle ids, median and max over ``replans`` PSO seeds (one untimed
    call first). Target: median under 200 ms;
(d) the optimisation references: ``nmpc`` per control step as in (a) (the first call, which
    builds the solver, left out), targets median under 50 ms and 95th percentile under 250 ms
    (half the 0.5 s control period); and ``oracle``'s optimisation of a whole episode at reset
    (``OraclePolicy.solve_time_s``), with IPOPT's status. ``--no-references`` skips them (they
    need CasADi);
(c) the off-line identifier training: ``baselines.cognitive.train_identifier.main`` with its
    default arguments (``--quick``: 30 epochs), writing to a temporary file; the fit alone (as
    the script reports it) and the whole call (data, fit, evaluation, save). ``--no-identifier``
    skips it.

As ``python -m baselines.cognitive.train_identifier`` does, the script runs OpenBLAS on one
thread (unless ``OPENBLAS_NUM_THREADS`` is set). Other processes on the machine slow every run,
so the load average is printed; the ratios are the numbers to compare across machines.
"""

from __future__ import annotations

import os

if __name__ == "__main__":
    # As train_identifier's command line; one thread is also the fastest for these small
    # matrices. It has to be set before numpy is imported.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import contextlib
import dataclasses
import json
import platform
import sys
import tempfile
import time
from typing import Any

import gymnasium as gym
import numpy as np

import gym_cnc
from baselines.cognitive import train_identifier
from baselines.cognitive.planner import replan
from baselines.policies import make_policy
from gym_cnc import cli
from gym_cnc.evaluation import rollout
from gym_cnc.registration import PAPER_ENV_IDS

CONTROLLERS = ("cognitive", "cognitive-literal", "backstepping")
OBSTACLE_IDS = tuple(env_id for env_id in PAPER_ENV_IDS if "Obstacle" in env_id)
REFERENCE_ID = "Pendulum-v1"
STEP_TARGET_S = 2e-3
REPLAN_TARGET_S = 0.2
NMPC_MEDIAN_TARGET_S = 0.05
NMPC_P95_TARGET_S = 0.25


@dataclasses.dataclass
class Options:
    """The command line; :func:`parse_args` resolves the defaults that depend on ``--quick``."""

    quick: bool = False
    """fewer episodes, re-plans and Pendulum steps, 30 identifier epochs: a smoke check"""
    json: str | None = dataclasses.field(default=None, metadata={"cli": {"metavar": "FILE"}})
    """also write the results to this JSON file"""
    identifier: bool = True
    """time the off-line identifier training (table c)"""
    references: bool = True
    """time nmpc and oracle (table d)"""
    episodes: int | None = None
    """episodes per (controller, env) for the per-step times (default: 5, 1 with --quick)"""
    replans: int | None = None
    """PSO seeds per obstacle env for the re-plan times (default: 10, 3 with --quick)"""
    identifier_epochs: int | None = None
    """identifier epochs (default: train_identifier's, 30 with --quick)"""
    seed: int = 0
    """reset seed of the environments and first PSO seed"""


@dataclasses.dataclass
class Args:
    """What one run measures (:class:`Options` with every default resolved)."""

    quick: bool = False
    json: str | None = None
    identifier: bool = True
    references: bool = True
    episodes: int = 5
    replans: int = 10
    pendulum_steps: int = 20_000
    """Pendulum-v1 steps timed for the reference (2 000 with --quick)"""
    identifier_epochs: int | None = None
    seed: int = 0


def parse_args(argv: list[str] | None = None) -> Args:
    """Parse the command line into :class:`Args` (:func:`gym_cnc.cli.parse`)."""
    ns = cli.parse(Options, argv, prog="python benchmarks/bench_controller.py")
    quick = ns.quick
    return Args(
        quick=quick,
        json=ns.json,
        identifier=ns.identifier,
        references=ns.references,
        episodes=ns.episodes if ns.episodes is not None else (1 if quick else 5),
        replans=ns.replans if ns.replans is not None else (3 if quick else 10),
        pendulum_steps=2_000 if quick else 20_000,
        identifier_epochs=(
            ns.identifier_epochs if ns.identifier_epochs is not None else (30 if quick else None)
        ),
        seed=ns.seed,
    )


def progress(message: str) -> None:
    """A progress line on stderr (stdout holds only the tables)."""
    print(message, file=sys.stderr, flush=True)


def verdict(value: float, target: float) -> str:
    return "PASS" if value < target else "FAIL"


def pendulum_step_times(steps: int, seed: int) -> np.ndarray:
    """(steps,) wall times of single ``Pendulum-v1`` ``env.step`` calls [s], resets untimed."""
    env = gym.make(REFERENCE_ID)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(1024)]
    times = np.empty(steps)
    clock = time.perf_counter
    for i in range(steps):
        start = clock()
        _, _, terminated, truncated, _ = env.step(actions[i & 1023])
        times[i] = clock() - start
        if terminated or truncated:
            env.reset()
    env.close()
    return times


def controller_step_times(name: str, env_id: str, episodes: int, seed: int) -> dict[str, Any]:
    """Per-step ``predict`` times of one controller on one env, first call of each left out."""
    env = gym.make(env_id, terminate_on_collision=False)
    policy = make_policy(name, env)
    times: list[np.ndarray] = []
    collided = False
    for _ in range(episodes):
        episode = rollout(env, policy, seed=seed)
        times.append(episode.compute_time[1:])
        collided |= bool(np.any(episode.collided))
    env.close()
    pooled = np.concatenate(times)
    return {
        "controller": name,
        "env": env_id,
        "steps": len(pooled),
        "median_s": float(np.median(pooled)),
        "p95_s": float(np.percentile(pooled, 95)),
        "collided": collided,
    }


def replan_times(env_id: str, repeats: int, seed: int) -> dict[str, Any]:
    """Wall time of the policy's ``planner.replan`` call on one env, over PSO seeds."""
    env = gym.make(env_id)
    env.reset(seed=seed)
    task = env.unwrapped.task  # type: ignore[attr-defined]
    params = make_policy("cognitive", env).planner
    polygons = [np.asarray(p) for p in task.obstacles.polygons]

    def plan(pso_seed: int) -> bool:
        rng = np.random.default_rng(pso_seed)
        result = replan(task.reference, polygons, params, rng, origin=task.initial_pose)
        return bool(result.ok)

    plan(seed)  # warm-up
    times = np.empty(repeats)
    ok = 0
    for i in range(repeats):
        start = time.perf_counter()
        ok += plan(seed + i)
        times[i] = time.perf_counter() - start
    env.close()
    return {
        "env": env_id,
        "replans": repeats,
        "ok": ok,
        "median_s": float(np.median(times)),
        "max_s": float(np.max(times)),
    }


def oracle_times(env_id: str, episodes: int, seed: int) -> dict[str, Any]:
    """Wall time of the oracle's optimisation of one episode, over ``episodes`` reset seeds."""
    env = gym.make(env_id)
    policy = make_policy("oracle", env)
    times, statuses = [], []
    for i in range(episodes):
        env.reset(seed=seed + i)
        policy.reset()
        times.append(policy.solve_time_s)
        statuses.append(policy.status)
    env.close()
    return {
        "env": env_id,
        "episodes": episodes,
        "solved": sum(s in ("Solve_Succeeded", "Solved_To_Acceptable_Level") for s in statuses),
        "median_s": float(np.median(times)),
        "max_s": float(np.max(times)),
    }


def reference_lines(results: dict[str, Any], args: Args, pendulum: float) -> None:
    """Table (d): nmpc per step, oracle per episode."""
    rows = []
    for env_id in PAPER_ENV_IDS:
        progress(f"timing nmpc on {env_id} ({args.episodes} episodes)")
        row = controller_step_times("nmpc", env_id, args.episodes, args.seed)
        row["ratio"] = row["median_s"] / pendulum
        row["pass"] = row["median_s"] < NMPC_MEDIAN_TARGET_S and row["p95_s"] < NMPC_P95_TARGET_S
        rows.append(row)
    results["nmpc"] = rows
    print(
        "(d) nmpc policy.predict per control step (the first left out); ratio = median / "
        f"{REFERENCE_ID} step"
    )
    print(
        f"| {'env':29} | {'steps':>5} | {'median ms':>9} | {'p95 ms':>7} | {'ratio':>6} | "
        f"{'median < 50 ms, p95 < 250 ms':28} |"
    )
    print(f"|{'-' * 31}|{'-' * 7}|{'-' * 11}|{'-' * 9}|{'-' * 8}|{'-' * 30}|")
    for row in rows:
        mark = "PASS" if row["pass"] else "FAIL"
        print(
            f"| {row['env']:29} | {row['steps']:5d} | {1e3 * row['median_s']:9.2f} | "
            f"{1e3 * row['p95_s']:7.2f} | {row['ratio']:6.0f} | {mark:28} |"
        )
    plans = []
    for env_id in PAPER_ENV_IDS:
        progress(f"timing the oracle on {env_id} ({args.episodes} episodes)")
        plan = oracle_times(env_id, args.episodes, args.seed)
        plan["ratio"] = plan["median_s"] / pendulum
        plans.append(plan)
    results["oracle"] = plans
    print(f"\n    oracle: one optimisation per episode; ratio = median / {REFERENCE_ID} step")
    print(
        f"| {'env':29} | {'episodes':>8} | {'solved':>6} | {'median s':>8} | {'max s':>6} | "
        f"{'ratio':>7} |"
    )
    print(f"|{'-' * 31}|{'-' * 10}|{'-' * 8}|{'-' * 10}|{'-' * 8}|{'-' * 9}|")
    for plan in plans:
        print(
            f"| {plan['env']:29} | {plan['episodes']:8d} | {plan['solved']:6d} | "
            f"{plan['median_s']:8.2f} | {plan['max_s']:6.2f} | {plan['ratio']:7.0f} |"
        )
    print()


def identifier_time(epochs: int | None) -> dict[str, Any]:
    """Run ``train_identifier.main`` into a temporary file; its output goes to stderr."""
    with tempfile.TemporaryDirectory() as folder:
        options = train_identifier.Args(out=os.path.join(folder, "identifier.npz"))
        if epochs is not None:
            options = dataclasses.replace(options, epochs=epochs)
        with contextlib.redirect_stdout(sys.stderr):
            start = time.perf_counter()
            out = train_identifier.main(options)
            total = time.perf_counter() - start
    return {
        "epochs": options.epochs,
        "epochs_run": len(out["history"]),
        "fit_s": float(out["seconds"]),
        "total_s": total,
        "train_J_physical": float(out["results"]["train"]["J_physical"]),
    }


def main(args: Args) -> dict[str, Any]:
    """Run the measurements, print the tables, return the results."""
    results: dict[str, Any] = {
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "gymnasium": gym.__version__,
        "gym_cnc": gym_cnc.__version__,
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
        "load_average_start": os.getloadavg()[0],
        "episodes": args.episodes,
        "replans": args.replans,
    }
    print(
        f"python {results['python']}, numpy {results['numpy']}, gymnasium "
        f"{results['gymnasium']}, {results['cpus']} CPUs, OPENBLAS_NUM_THREADS="
        f"{results['openblas_threads']}, load average {results['load_average_start']:.2f}\n"
    )

    progress(f"timing {args.pendulum_steps} {REFERENCE_ID} steps")
    pendulum = float(np.median(pendulum_step_times(args.pendulum_steps, args.seed)))
    results["pendulum_step_s"] = pendulum
    print(
        f"reference: one {REFERENCE_ID} env.step, median {1e6 * pendulum:.1f} µs over "
        f"{args.pendulum_steps} steps\n"
    )

    rows: list[dict[str, Any]] = []
    for name in CONTROLLERS:
        for env_id in PAPER_ENV_IDS:
            progress(f"timing {name} on {env_id} ({args.episodes} episodes)")
            row = controller_step_times(name, env_id, args.episodes, args.seed)
            row["ratio"] = row["median_s"] / pendulum
            row["pass"] = row["median_s"] < STEP_TARGET_S
            rows.append(row)
    results["steps"] = rows
    print(
        "(a) policy.predict per control step (the first, which resets, left out); ratio = "
        f"median / {REFERENCE_ID} step"
    )
    print(
        f"| {'controller':17} | {'env':29} | {'steps':>5} | {'median ms':>9} | {'p95 ms':>7} | "
        f"{'ratio':>6} | {'median < 2 ms':13} |"
    )
    print(f"|{'-' * 19}|{'-' * 31}|{'-' * 7}|{'-' * 11}|{'-' * 9}|{'-' * 8}|{'-' * 15}|")
    for row in rows:
        mark = verdict(row["median_s"], STEP_TARGET_S)
        print(
            f"| {row['controller']:17} | {row['env']:29} | {row['steps']:5d} | "
            f"{1e3 * row['median_s']:9.3f} | {1e3 * row['p95_s']:7.3f} | {row['ratio']:6.1f} | "
            f"{mark:13} |"
        )
    print()

    plans: list[dict[str, Any]] = []
    for env_id in OBSTACLE_IDS:
        progress(f"timing planner.replan on {env_id} ({args.replans} PSO seeds)")
        plan = replan_times(env_id, args.replans, args.seed)
        plan["ratio"] = plan["median_s"] / pendulum
        plan["pass"] = plan["median_s"] < REPLAN_TARGET_S
        plans.append(plan)
    results["replan"] = plans
    print(f"(b) PSO re-plan at reset, planner.replan; ratio = median / {REFERENCE_ID} step")
    print(
        f"| {'env':29} | {'seeds':>5} | {'ok':>3} | {'median ms':>9} | {'max ms':>7} | "
        f"{'ratio':>7} | {'median < 200 ms':15} |"
    )
    print(f"|{'-' * 31}|{'-' * 7}|{'-' * 5}|{'-' * 11}|{'-' * 9}|{'-' * 9}|{'-' * 17}|")
    for plan in plans:
        mark = verdict(plan["median_s"], REPLAN_TARGET_S)
        print(
            f"| {plan['env']:29} | {plan['replans']:5d} | {plan['ok']:3d} | "
            f"{1e3 * plan['median_s']:9.1f} | {1e3 * plan['max_s']:7.1f} | "
            f"{plan['ratio']:7.0f} | {mark:15} |"
        )
    print()

    if args.references:
        reference_lines(results, args, pendulum)
    else:
        print("(d) nmpc and oracle: skipped (--no-references)\n")

    if args.identifier:
        progress("training the identifier (train_identifier.main)")
        ident = identifier_time(args.identifier_epochs)
        ident["ratio"] = ident["fit_s"] / pendulum
        results["identifier"] = ident
        print(
            f"(c) identifier training: {ident['epochs_run']} of {ident['epochs']} epochs, fit "
            f"{ident['fit_s']:.2f} s (ratio {ident['ratio']:.3g}), whole run "
            f"{ident['total_s']:.2f} s, training J {ident['train_J_physical']:.3g}\n"
        )
    else:
        print("(c) identifier training: skipped (--no-identifier)\n")

    results["load_average_end"] = os.getloadavg()[0]
    print(f"load average at the end: {results['load_average_end']:.2f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(results, handle, indent=2)
        print(f"wrote {args.json}")
    return results


if __name__ == "__main__":
    main(parse_args())
