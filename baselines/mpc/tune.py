"""``python -m baselines.mpc.tune``: choose ``nmpc``'s defaults on the dev split.

A full grid over the horizon N, the heading weight w_θ, the velocity weight w_v, the
obstacle inflation, the two on-line estimates, of the gain ratios and of a sinusoidal
disturbance, and the reference tracked (the environment's or the PSO-re-planned one)
(``NMPCOptions``); the other fields keep their defaults. Every candidate runs
``NMPCPolicy`` for the first ``--episodes`` episode seeds of every dev scenario, the PSO
seed being the episode seed as in the comparison
(``baselines.comparison.scenarios``; the tuner refuses any other split). Candidates are
ranked as the cognitive tuner ranks them (``baselines.cognitive.tune.score``): episodes not
completed first, then the mean MSE x + MSE y over the completed ones, then their mean MSE θ;
ties go to the earlier candidate of the grid.

The chosen candidate's settings are what ``NMPCOptions`` defaults to; the test
``tests/mpc/test_nmpc_tune.py`` checks that the shipped record and the defaults agree. Output:
``baselines/mpc/data/tuning.json`` (every candidate's score and per-scenario breakdown) and the
Markdown block of ``docs/references.md`` between :data:`DOC_BEGIN` and :data:`DOC_END`. Every
episode is deterministic, so the same command writes the same files whatever ``--workers``.

The default grid fixes both estimates on, as an earlier, wider grid over them chose
(:data:`ESTIMATES_GRID`; :data:`ESTIMATES_COMMAND` rewrites its record,
``baselines/mpc/data/tuning-estimates.json``, and its block of ``docs/references.md``).

Examples::

    python -m baselines.mpc.tune
    python -m baselines.mpc.tune --episodes 1 --horizon 10 --no-doc --out /tmp/t.json
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines import files
from baselines.cognitive.tune import Score, dev_scenarios, score
from baselines.comparison.scenarios import DEV_SCENARIOS, EPISODES, SCENARIOS
from baselines.mpc.nmpc import NMPCOptions, NMPCPolicy
from baselines.parallel import map_episodes
from gym_cnc import cli
from gym_cnc.evaluation import metrics, rollout

DEFAULT_OUT = "baselines/mpc/data/tuning.json"
DEFAULT_DOC = "docs/references.md"
DOC_BLOCK = "nmpc-tune"


def markers(block: str) -> tuple[str, str]:
    """The begin and end markers of the Markdown block named ``block``."""
    return f"<!-- {block}:begin -->", f"<!-- {block}:end -->"


DOC_BEGIN, DOC_END = markers(DOC_BLOCK)
PROG = "python -m baselines.mpc.tune"
TUNED = (
    "horizon",
    "heading_weight",
    "velocity_weight",
    "inflation",
    "gain_adaptation",
    "disturbance_estimate",
    "reference",
)
KEPT = ("mse_x", "mse_y", "mse_theta", "min_clearance", "terminated", "truncated")
# The earlier grid, which chose the two on-line estimates (both on) that the default grid
# keeps; :data:`ESTIMATES_COMMAND` rewrites its record and its block of docs/references.md.
ESTIMATES_GRID: dict[str, tuple[Any, ...]] = {
    "horizon": (6, 10),
    "heading_weight": (0.1,),
    "velocity_weight": (0.1, 1.0),
    "inflation": (0.02, 0.04),
    "gain_adaptation": (False, True),
    "disturbance_estimate": (False, True),
    "reference": ("task",),
}
ESTIMATES_OUT = "baselines/mpc/data/tuning-estimates.json"
ESTIMATES_BLOCK = "nmpc-tune-estimates"


@dataclasses.dataclass(frozen=True)
class Args:
    """Command-line arguments (see ``--help``)."""

    horizon: tuple[int, ...] = (6,)
    """horizons N to try [control periods]"""
    heading_weight: tuple[float, ...] = (0.03, 0.1)
    """heading weights w_θ to try"""
    velocity_weight: tuple[float, ...] = (0.001, 0.003, 0.01, 0.03)
    """velocity weights w_v to try"""
    inflation: tuple[float, ...] = (0.01, 0.02)
    """obstacle inflations to try [m]"""
    gain_adaptation: tuple[bool, ...] = (True,)
    """the on-line gain ratio estimate (NMPCOptions.gain_adaptation): on, as the estimates'
    grid (:data:`ESTIMATES_GRID`) chose"""
    disturbance_estimate: tuple[bool, ...] = (True,)
    """the on-line sinusoidal disturbance estimate (NMPCOptions.disturbance_estimate): on, as
    the estimates' grid chose"""
    reference: tuple[str, ...] = ("task", "replanned")
    """the references to try (NMPCOptions.reference): the environment's, and the one
    re-planned by PSO as cognitive does"""
    scenarios: tuple[str, ...] = DEV_SCENARIOS
    """dev scenarios; any other split is refused"""
    episodes: int = EPISODES
    """episodes per scenario (its first episode seeds); the default is every episode the
    comparison scores a dev scenario on"""
    workers: int | None = None
    """worker processes (default: os.cpu_count()); 1 runs everything in this process"""
    out: str = DEFAULT_OUT
    """JSON file to write"""
    doc: str | None = DEFAULT_DOC
    """Markdown file whose block between the tune markers is rewritten (--no-doc: none)"""
    block: str = DOC_BLOCK
    """name of that block: its markers are <!-- NAME:begin --> and <!-- NAME:end -->"""
    progress: bool = True
    """show a progress bar"""


def parse_args(argv: list[str] | None = None) -> Args:
    """Parse the command line into :class:`Args` (:func:`gym_cnc.cli.parse`)."""
    return cli.parse(Args, argv, prog=PROG)


def candidates(args: Args) -> list[NMPCOptions]:
    """The grid, in order (horizon slowest); each validated by ``NMPCOptions``."""
    values = [getattr(args, name) for name in TUNED]
    return [NMPCOptions(**dict(zip(TUNED, c, strict=True))) for c in itertools.product(*values)]


def run_episode(job: tuple[NMPCOptions, str, int]) -> dict[str, Any]:
    """One episode of one candidate; the metrics kept, the fallbacks and the compute times."""
    options, scenario, seed = job
    env = SCENARIOS[scenario].make_env()
    # The PSO seed is the episode seed, as in the comparison (baselines.comparison.jobs).
    policy = NMPCPolicy(env, dataclasses.replace(options, replan_seed=seed))
    episode = rollout(env, policy, seed=seed)
    env.close()
    values = metrics(episode)
    out: dict[str, Any] = {key: float(values[key]) for key in KEPT}
    out["fallbacks"] = policy.fallbacks
    out["compute_s"] = [float(t) for t in episode.compute_time]
    return out


def _settings(options: NMPCOptions) -> dict[str, Any]:
    return {name: getattr(options, name) for name in TUNED}


def _on_off(value: bool) -> str:
    return "on" if value else "off"


def _shown(value: Any) -> str:
    """One option value as the command line takes it."""
    if isinstance(value, bool):
        return _on_off(value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def doc_lines(record: dict[str, Any]) -> list[str]:
    """The Markdown block: the grid, every candidate's score, the choice."""
    lines = [
        f"Generated by `{record['command']}` on {', '.join(record['scenarios'])}, episode seeds"
        f" {record['seeds_note']}. Ranked by failures, then mean MSE x + y [m²], then mean MSE θ"
        " [rad²] over the completed episodes.",
        "",
        "| rank | horizon N | w_θ | w_v | inflation [m] | gain adaptation | disturbance estimate"
        " | reference | failures | MSE x + y | MSE θ | fallbacks | median compute [ms] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    ranked = sorted(record["candidates"], key=lambda c: (tuple(c["score"]), c["index"]))
    for rank, c in enumerate(ranked, 1):
        s = c["settings"]
        f, xy, th = c["score"]
        lines.append(
            f"| {rank} | {s['horizon']} | {s['heading_weight']:g} | {s['velocity_weight']:g} | "
            f"{s['inflation']:g} | {_on_off(s['gain_adaptation'])} | "
            f"{_on_off(s['disturbance_estimate'])} | {s['reference']} | {f} | "
            f"{xy:.3g} | {th:.3g} | {c['fallbacks']} | {1e3 * c['median_compute_s']:.0f} |"
        )
    chosen = record["chosen"]
    lines += [
        "",
        "Chosen (the `NMPCOptions` defaults): "
        + ", ".join(f"{k} = {_shown(v)}" for k, v in chosen.items())
        + ".",
    ]
    return lines


def main(args: Args) -> dict[str, Any]:
    """Evaluate the grid, write the record (and the doc block); returns the record."""
    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    seeds = dev_scenarios(args.scenarios, args.episodes)
    doc = Path(args.doc) if args.doc is not None else None
    begin, end = markers(args.block)
    if doc is not None:
        files.marked_block(doc, begin, end)  # fail before the episodes, not after
    grid = candidates(args)
    jobs = [(c, name, seed) for c in grid for name, ss in seeds.items() for seed in ss]
    start = time.perf_counter()
    results = map_episodes(run_episode, jobs, args.workers, "nmpc tuning", args.progress)
    records = []
    for index, options in enumerate(grid):
        mine = [(job[1], e) for job, e in zip(jobs, results, strict=True) if job[0] is options]
        episodes = [e for _, e in mine]
        compute = sorted(t for e in episodes for t in e["compute_s"][1:])
        records.append(
            {
                "index": index,
                "settings": _settings(options),
                "score": list(score(episodes)),
                "fallbacks": sum(e["fallbacks"] for e in episodes),
                "median_compute_s": compute[len(compute) // 2],
                "scenarios": {
                    name: list(score([e for n, e in mine if n == name])) for name in seeds
                },
            }
        )
    best = min(records, key=lambda c: (Score(*c["score"]), c["index"]))
    record = {
        "command": command_line(args),
        "scenarios": list(seeds),
        "seeds": {name: list(ss) for name, ss in seeds.items()},
        "seeds_note": f"the first {args.episodes} of each",
        "grid": {name: list(getattr(args, name)) for name in TUNED},
        "candidates": records,
        "chosen": best["settings"],
    }
    files.write_text(args.out, json.dumps(record, indent=2, allow_nan=True) + "\n")
    if doc is not None:
        files.replace_block(doc, begin, end, doc_lines(record))
    print("\n".join(doc_lines(record)))
    print(f"wrote {args.out} in {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return record


def command_line(args: Args, every_grid_flag: bool = False) -> str:
    """The command that reproduces ``args``' files (``--out`` and ``--block`` where not the
    defaults; ``--doc``, ``--workers`` and ``--progress`` change no file's content).

    With ``every_grid_flag`` every grid dimension is spelt out, so that the command stays the
    same when the default grid changes (an earlier grid's record keeps its command)."""
    default = Args()
    parts = [PROG]
    for name in (*TUNED, "scenarios"):
        value: Sequence[Any] = getattr(args, name)
        spell = every_grid_flag and name in TUNED
        if spell or tuple(value) != tuple(getattr(default, name)):
            shown = " ".join(_shown(v) for v in value)
            parts.append(f"--{name.replace('_', '-')} {shown}")
    for name in ("episodes", "out", "block"):
        if getattr(args, name) != getattr(default, name):
            parts.append(f"--{name} {getattr(args, name)}")
    return " ".join(parts)


ESTIMATES_COMMAND = command_line(
    Args(**ESTIMATES_GRID, out=ESTIMATES_OUT, block=ESTIMATES_BLOCK),  # type: ignore[arg-type]
    every_grid_flag=True,
)


if __name__ == "__main__":
    from baselines.cli import run

    run(lambda: main(parse_args()), "python -m baselines.mpc.tune")
