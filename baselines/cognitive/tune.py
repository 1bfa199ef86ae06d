"""``python -m baselines.cognitive.tune``: choose the cognitive controller's defaults on dev.

The tuned settings are the planner's ``inflate``, ``extend`` and ``smoothness``
(``planner.PlannerParams``) and the gain design's ``placement``, ``lateral_damping``,
``natural_frequency`` and k_y cap (``feedback.GainDesign``); everything else stays as shipped.
Only dev scenarios (``baselines.comparison.scenarios``) are used, and the tuner refuses any
other: the test split is scored by ``python -m baselines.compare`` and never looked at here.

**Search.** A block-coordinate search over a grid, in two blocks: the planner
(inflate × extend × smoothness, a full product) and the controller (placement × lateral
damping floor × natural frequency × k_y cap, a full product). It starts from the centre of the
grid (the middle value of each list, the later of two) and evaluates that first. Then it runs
the blocks in turn, each over the full product of its own lists with the other settings held at
the best candidate so far, until the best is unchanged by a pass over every block (a block-wise
optimum of the grid) or ``rounds`` passes over all blocks are done. Candidates are never
evaluated twice: with the default grid and rounds a run evaluates 62 candidates (27 + 36, less
the repeated centre) when the controller block keeps the best, at most 124 otherwise. A grid of
one value holds a setting fixed.

**Score.** Each candidate runs ``CognitivePolicy(env, law="corrected", seed=E, design=...,
planner=...)`` for the first ``episodes`` episode seeds E of every scenario (E is the
``env.reset`` seed and the PSO seed), scored by :func:`gym_cnc.evaluation.metrics` against the
environment's reference. Candidates are compared lexicographically by :func:`score`: the
episodes not completed (an episode is completed when it ran to its time limit: truncated and
not terminated, i.e. no collision and no leaving the arena), then the mean of MSE x + MSE y
over the completed episodes, then their mean MSE θ. Ties go to the candidate evaluated first,
so the search only moves for a strictly better score.

**Output.** ``baselines/cognitive/data/tuning.json``: the command, the scenarios and seeds,
the grid, every candidate's settings, score and per-scenario breakdown, and the chosen one; and
the Markdown block of ``docs/controller.md`` between :data:`DOC_BEGIN` and :data:`DOC_END`
(checked before any episode runs). Every episode is deterministic, so the same command writes
the same files whatever ``--workers``; run times go to the terminal only.

Examples::

    python -m baselines.cognitive.tune
    python -m baselines.cognitive.tune --workers 1 --episodes 1
    python -m baselines.cognitive.tune --scenarios dev-square-large --no-doc --out /tmp/t.json
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import json
import math
import multiprocessing
import os
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, NamedTuple

from tqdm import tqdm

from baselines import files
from baselines.cognitive.feedback import GainDesign, Placement
from baselines.cognitive.planner import PlannerParams
from baselines.cognitive.policy import CognitivePolicy
from baselines.comparison.scenarios import (
    DEV_SCENARIOS,
    FIRST_DEV_SCENARIOS,
    SCENARIOS,
    select_scenarios,
)
from gym_cnc import cli
from gym_cnc.evaluation import metrics, rollout

DEFAULT_OUT = "baselines/cognitive/data/tuning.json"
DEFAULT_DOC = "docs/controller.md"
DOC_BEGIN = "<!-- tune:begin -->"
DOC_END = "<!-- tune:end -->"
PROG = "python -m baselines.cognitive.tune"

TUNED = (
    "inflate",
    "extend",
    "smoothness",
    "placement",
    "lateral_damping",
    "natural_frequency",
    "k_y_max",
)
# The search's blocks: each is searched as the full product of its fields' lists.
BLOCKS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("planner", ("inflate", "extend", "smoothness")),
    ("controller", ("placement", "lateral_damping", "natural_frequency", "k_y_max")),
)


@dataclasses.dataclass(frozen=True)
class Candidate:
    """One setting of the tuned parameters (the rest as shipped).

    Attributes:
        inflate: ``PlannerParams.inflate``, the obstacle margin [m].
        extend: ``PlannerParams.extend``, samples added on each side of a detour window.
        smoothness: ``PlannerParams.smoothness``, weight of the detour's turning term [m/rad²].
        placement: ``GainDesign.placement``: ``"exact"``, ``"derived"`` or ``"printed"``.
        lateral_damping: ``GainDesign.lateral_damping``, the floor k_theta >= 2 xi sqrt(k_y).
        natural_frequency: ``GainDesign.natural_frequency``, omega_n of eq. 19 [rad/s].
        k_y_max: the upper limit of k_y, ``GainDesign.gain_max[1]`` (eq. 18).
    """

    inflate: float
    extend: int
    smoothness: float
    placement: Placement
    lateral_damping: bool
    natural_frequency: float
    k_y_max: float

    def __post_init__(self) -> None:
        # Fail on a bad grid value before any episode runs (both constructors validate).
        if not (math.isfinite(self.inflate) and self.inflate >= 0):
            raise ValueError(f"inflate must be a finite margin >= 0 [m], got {self.inflate!r}")
        self.planner()
        gain_min = GainDesign().gain_min
        if not self.k_y_max > gain_min:
            raise ValueError(f"k_y_max must be > gain_min = {gain_min}, got {self.k_y_max!r}")
        if not isinstance(self.lateral_damping, bool):
            raise ValueError(f"lateral_damping must be a bool, got {self.lateral_damping!r}")
        self.design(0.5)

    def planner(self) -> PlannerParams:
        """The shipped ``PlannerParams`` with this candidate's planner settings."""
        return dataclasses.replace(
            PlannerParams(),
            inflate=float(self.inflate),
            extend=int(self.extend),
            smoothness=float(self.smoothness),
        )

    def design(self, dt: float) -> GainDesign:
        """The shipped ``GainDesign(dt=dt)`` with this candidate's design settings."""
        base = GainDesign(dt=dt)
        k_x_max, _, k_theta_max = base.gain_max
        return dataclasses.replace(
            base,
            placement=self.placement,
            lateral_damping=bool(self.lateral_damping),
            natural_frequency=float(self.natural_frequency),
            gain_max=(k_x_max, float(self.k_y_max), k_theta_max),
        )

    def settings(self) -> dict[str, float | int | str | bool]:
        """The tuned values by name."""
        return {name: getattr(self, name) for name in TUNED}


def shipped() -> Candidate:
    """The code's current defaults as a :class:`Candidate`."""
    planner, design = PlannerParams(), GainDesign()
    return Candidate(
        inflate=planner.inflate,
        extend=planner.extend,
        smoothness=planner.smoothness,
        placement=design.placement,
        lateral_damping=design.lateral_damping,
        natural_frequency=design.natural_frequency,
        k_y_max=design.gain_max[1],
    )


class Score(NamedTuple):
    """The lexicographic score of a candidate; smaller is better (tuples compare in order).

    Attributes:
        failures: episodes not completed (terminated by a collision or by leaving the arena,
            or neither terminated nor truncated).
        mse_xy: mean of MSE x + MSE y over the completed episodes [m²] (inf if none).
        mse_theta: mean MSE θ over the completed episodes [rad²] (inf if none).
    """

    failures: int
    mse_xy: float
    mse_theta: float


def completed(episode: Mapping[str, float]) -> bool:
    """Whether an episode (a :func:`gym_cnc.evaluation.metrics` dict) ran to its time limit."""
    return bool(episode["truncated"]) and not bool(episode["terminated"])


def score(episodes: Sequence[Mapping[str, float]]) -> Score:
    """Score episodes given as :func:`gym_cnc.evaluation.metrics` dicts.

    Raises:
        ValueError: no episodes.
    """
    if not episodes:
        raise ValueError("score needs at least one episode, got none")
    done = [e for e in episodes if completed(e)]
    if not done:
        return Score(len(episodes), math.inf, math.inf)
    return Score(
        failures=len(episodes) - len(done),
        mse_xy=math.fsum(e["mse_x"] + e["mse_y"] for e in done) / len(done),
        mse_theta=math.fsum(e["mse_theta"] for e in done) / len(done),
    )


# -- episodes ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class EpisodeJob:
    """One episode of one candidate on one scenario (E: reset seed and PSO seed)."""

    candidate: Candidate
    scenario: str
    seed: int


EPISODE_KEYS = ("mse_x", "mse_y", "mse_theta", "min_clearance", "terminated", "truncated")


def run_episode(job: EpisodeJob) -> dict[str, Any]:
    """Roll the candidate out once; the metrics the tuner keeps, and ``replan_failed``.

    Module level so that worker processes can call it. The design needs the task's Ts, read
    after a reset with the episode seed; ``rollout`` resets again with the same seed.
    """
    env = SCENARIOS[job.scenario].make_env()
    env.reset(seed=job.seed)
    dt = float(env.unwrapped.task.control_dt)  # type: ignore[attr-defined]
    policy = CognitivePolicy(
        env,
        law="corrected",
        seed=job.seed,
        design=job.candidate.design(dt),
        planner=job.candidate.planner(),
    )
    with warnings.catch_warnings():
        # A failed re-planning warns; it is recorded below instead.
        warnings.simplefilter("ignore", RuntimeWarning)
        episode = rollout(env, policy, seed=job.seed)
    env.close()
    values = metrics(episode)
    out: dict[str, Any] = {key: float(values[key]) for key in EPISODE_KEYS}
    result = policy.replan_result
    out["replan_failed"] = result is not None and not result.ok
    return out


def _run_all(jobs: list[EpisodeJob], pool: Executor | None, bar: tqdm[Any]) -> list[dict[str, Any]]:
    """Run ``jobs`` (in ``pool`` if given); results in the order of ``jobs``."""
    results: list[dict[str, Any] | None] = [None] * len(jobs)
    bar.total = (bar.total or 0) + len(jobs)
    bar.refresh()
    if pool is None:
        for i, job in enumerate(jobs):
            results[i] = run_episode(job)
            bar.update()
    else:
        futures = {pool.submit(run_episode, job): i for i, job in enumerate(jobs)}
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            bar.update()
    assert all(r is not None for r in results)
    return [r for r in results if r is not None]


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """A candidate's score and its per-scenario breakdown.

    Attributes:
        candidate: the settings.
        score: over every episode of every scenario.
        scenarios: per scenario: ``failures``, ``mse_xy`` and ``mse_theta`` (as :class:`Score`),
            ``min_clearance`` (the worst over its episodes [m]; inf without obstacles) and
            ``replan_failed`` (episodes whose re-planning fell back to ``stop_short``).
    """

    candidate: Candidate
    score: Score
    scenarios: dict[str, dict[str, float]]


def evaluate(
    candidates: Sequence[Candidate],
    scenarios: Mapping[str, Sequence[int]],
    pool: Executor | None,
    bar: tqdm[Any],
) -> list[Evaluation]:
    """Score ``candidates`` on ``scenarios`` (name -> episode seeds); in the given order."""
    jobs = [
        EpisodeJob(c, name, seed)
        for c in candidates
        for name, ss in scenarios.items()
        for seed in ss
    ]
    results = iter(_run_all(jobs, pool, bar))
    out = []
    for candidate in candidates:
        per: dict[str, list[dict[str, Any]]] = {
            name: [next(results) for _ in seeds] for name, seeds in scenarios.items()
        }
        breakdown = {
            name: {
                **score(eps)._asdict(),
                "min_clearance": min(e["min_clearance"] for e in eps),
                "replan_failed": sum(bool(e["replan_failed"]) for e in eps),
            }
            for name, eps in per.items()
        }
        every = [e for eps in per.values() for e in eps]
        out.append(Evaluation(candidate, score(every), breakdown))
    return out


# -- search --------------------------------------------------------------------------------


def block_candidates(
    grid: Mapping[str, Sequence[Any]], fields: Sequence[str], best: Candidate
) -> list[Candidate]:
    """The full product of ``fields``' lists, the other settings those of ``best``."""
    values = itertools.product(*(grid[f] for f in fields))
    return [dataclasses.replace(best, **dict(zip(fields, v, strict=True))) for v in values]


def search(
    grid: Mapping[str, Sequence[Any]],
    rounds: int,
    run: Callable[[list[Candidate]], list[Evaluation]],
) -> tuple[list[Evaluation], list[dict[str, Any]]]:
    """The block-coordinate search of the module docstring.

    Args:
        grid: each tuned field's values (:data:`TUNED`), in order.
        rounds: the most passes over every block.
        run: scores a list of new candidates, in order.

    Returns:
        (every evaluation in the order evaluated, the first being the grid's centre; one record
        per block pass: its name, how many candidates it evaluated and the best's index).
    """
    centre = Candidate(**{name: grid[name][len(grid[name]) // 2] for name in TUNED})
    evaluated = run([centre])
    seen = {centre}
    best = 0
    passes: list[dict[str, Any]] = []
    optimal_blocks = 0  # blocks over which the current best is known to be optimal
    for _, (block, fields) in itertools.product(range(rounds), BLOCKS):
        new = [
            c for c in block_candidates(grid, fields, evaluated[best].candidate) if c not in seen
        ]
        seen.update(new)
        evaluated += run(new)
        previous = best
        best = min(range(len(evaluated)), key=lambda i: (evaluated[i].score, i))
        optimal_blocks = optimal_blocks + 1 if best == previous else 1
        passes.append({"block": block, "evaluated": len(new), "best": best})
        if optimal_blocks == len(BLOCKS):
            break
    return evaluated, passes


# -- command line --------------------------------------------------------------------------


@dataclasses.dataclass
class Args:
    """Command-line arguments."""

    scenarios: tuple[str, ...] = FIRST_DEV_SCENARIOS
    """Dev scenario names (or the group ``dev``, every one); any other split is refused. The
    default is the dev split the shipped defaults were chosen on, before
    dev-square-obstacle-torque-disturbed was added."""
    episodes: int = 3
    """Episodes per scenario: its first episode seeds."""
    inflate: tuple[float, ...] = (0.08, 0.10, 0.12)
    """Grid of ``PlannerParams.inflate`` [m]."""
    extend: tuple[int, ...] = (4, 8, 12)
    """Grid of ``PlannerParams.extend`` [samples]."""
    smoothness: tuple[float, ...] = (0.1, 0.3, 1.0)
    """Grid of ``PlannerParams.smoothness`` [m/rad²]."""
    placement: tuple[Placement, ...] = ("derived", "exact")
    """Grid of ``GainDesign.placement``."""
    lateral_damping: tuple[bool, ...] = (True, False)
    """Grid of ``GainDesign.lateral_damping`` (on, off)."""
    natural_frequency: tuple[float, ...] = (0.6, 0.8, 1.0)
    """Grid of the pole placement's omega_n [rad/s]."""
    k_y_max: tuple[float, ...] = (30.0, 60.0, 120.0)
    """Grid of the k_y cap."""
    rounds: int = 2
    """At most this many passes over every block of the search."""
    top: int = 8
    """Candidates listed in the Markdown block (the chosen one first)."""
    workers: int | None = None
    """Worker processes; default os.cpu_count(); 1 runs everything in this process."""
    out: str = DEFAULT_OUT
    """The JSON file written."""
    doc: str | None = DEFAULT_DOC
    """Markdown file whose block between the tune markers is rewritten (--no-doc: none)."""
    progress: bool = True
    """Show a progress bar."""


# The fields that change the result (the others are left out of the recorded command).
RESULT_FIELDS = ("scenarios", "episodes", *TUNED, "rounds")


def parse_args(argv: list[str] | None = None) -> Args:
    """Parse the command line into :class:`Args` (:func:`gym_cnc.cli.parse`)."""
    return cli.parse(Args, argv, prog=PROG)


def _format(value: Any) -> str:
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, tuple):
        return " ".join(_format(v) for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def command_line(args: Args) -> str:
    """The command that reproduces the results (workers, output and doc change nothing)."""
    default = Args()
    parts = [PROG]
    for name in RESULT_FIELDS:
        value = getattr(args, name)
        if value != getattr(default, name):
            parts.append(f"--{name.replace('_', '-')} {_format(value)}")
    return " ".join(parts)


def dev_scenarios(names: Sequence[str], episodes: int) -> dict[str, tuple[int, ...]]:
    """The scenarios (groups expanded) and their first ``episodes`` seeds.

    Raises:
        ValueError: an unknown name, a scenario that is not in the dev split, or too few seeds.
    """
    chosen = select_scenarios(tuple(names))
    out: dict[str, tuple[int, ...]] = {}
    for name in chosen:
        spec = SCENARIOS[name]
        if spec.split != "dev":
            raise ValueError(
                f"scenario {name!r} is in the {spec.split!r} split; the tuner uses only dev "
                f"scenarios: {', '.join(DEV_SCENARIOS)}"
            )
        if not 1 <= episodes <= len(spec.seeds):
            raise ValueError(
                f"episodes must be in [1, {len(spec.seeds)}] for {name!r}, got {episodes}"
            )
        out[name] = spec.seeds[:episodes]
    return out


def _number(value: float) -> str:
    return "—" if not math.isfinite(value) else f"{value:.3g}"


def _worst_clearance(e: Evaluation) -> float:
    return min(cell["min_clearance"] for cell in e.scenarios.values())


def _settings_cells(c: Candidate) -> str:
    return (
        f"{c.inflate:g} | {c.extend} | {c.smoothness:g} | {c.placement} | "
        f"{_format(c.lateral_damping)} | {c.natural_frequency:g} | {c.k_y_max:g}"
    )


def _score_cells(s: Score) -> str:
    return f"{s.failures} | {_number(s.mse_xy)} | {_number(s.mse_theta)}"


def doc_lines(
    record: Mapping[str, Any], evaluated: Sequence[Evaluation], chosen: int, top: int
) -> list[str]:
    """The Markdown block: how it was made, the best candidates, the chosen one per scenario."""
    ranked = sorted(range(len(evaluated)), key=lambda i: (evaluated[i].score, i))
    shown = ranked[:top] if 0 in ranked[:top] else [*ranked[: max(top - 1, 1)], 0]
    seeds = {tuple(s["episode_seeds"]) for s in record["scenarios"]}
    seed_text = (
        f"episode seeds {', '.join(map(str, next(iter(seeds))))} each"
        if len(seeds) == 1
        else "episode seeds as in the JSON file"
    )
    names = ", ".join(f"`{s['name']}`" for s in record["scenarios"])
    lines = [
        f"Generated by `{record['command']}`; every candidate is in "
        f"`{DEFAULT_OUT}`. Chosen on the dev scenarios {names}, {seed_text} (reset seed = PSO "
        f"seed). {len(evaluated)} candidates, block-coordinate search from the grid's centre. "
        "Score, compared in this order (lower is better): episodes not completed (a collision "
        "or leaving the arena), mean MSE x + MSE y over the completed episodes [m²], their mean "
        "MSE θ [rad²], all against the environment's reference.",
        "",
        "| rank | inflate [m] | extend | smoothness [m/rad²] | placement | lateral floor "
        "| ω_n [rad/s] | k_y cap | not completed | MSE x + y | MSE θ | min clearance [m] | |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for i in shown:
        e = evaluated[i]
        note = ", ".join(
            n for n, hit in (("**chosen**", i == chosen), ("grid centre", i == 0)) if hit
        )
        lines.append(
            f"| {ranked.index(i) + 1} | {_settings_cells(e.candidate)} | {_score_cells(e.score)} "
            f"| {_number(_worst_clearance(e))} | {note} |"
        )
    failed = sum(e.score.failures > 0 for e in evaluated)
    grid = record["grid"]
    edges = [  # a two-value list has only edges
        n
        for n in TUNED
        if len(grid[n]) > 2 and getattr(evaluated[chosen].candidate, n) in (grid[n][0], grid[n][-1])
    ]
    lines += [
        "",
        f"{failed} of the {len(evaluated)} candidates left at least one dev episode not "
        "completed. Min clearance is the worst over every dev episode (the score does not use "
        "it). "
        + (
            f"The chosen value is at the edge of its grid for {', '.join(edges)}."
            if edges
            else "No chosen value is at the edge of its grid."
        ),
        "",
        "Per dev scenario, the chosen candidate and the grid's centre (min clearance: the "
        "worst over the scenario's episodes [m]; — without obstacles):",
        "",
        "| scenario | candidate | not completed | MSE x + y | MSE θ | min clearance |",
        "|---|---|---|---|---|---|",
    ]
    for name in (s["name"] for s in record["scenarios"]):
        for label, i in (("chosen", chosen), ("grid centre", 0)):
            if label == "grid centre" and chosen == 0:
                continue
            cell = evaluated[i].scenarios[name]
            lines.append(
                f"| {name} | {label} | {int(cell['failures'])} | {_number(cell['mse_xy'])} | "
                f"{_number(cell['mse_theta'])} | {_number(cell['min_clearance'])} |"
            )
    return lines


def _finite(value: Any) -> Any:
    """JSON has no inf: write None instead (recursively)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def _evaluation_record(index: int, e: Evaluation) -> dict[str, Any]:
    return {
        "index": index,
        "settings": e.candidate.settings(),
        "score": e.score._asdict(),
        "scenarios": e.scenarios,
    }


@contextlib.contextmanager
def _pool(workers: int) -> Iterator[Executor | None]:
    """A spawn process pool of ``workers`` (None for 1: everything runs in this process)."""
    if workers == 1:
        yield None
        return
    # spawn: fresh interpreters, the same on every OS (as baselines.compare).
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        yield pool


def main(args: Args) -> dict[str, Any]:
    """Run the search, write the JSON file and the doc's block; returns the JSON record.

    Raises:
        ValueError: a scenario outside the dev split or an unknown one, episodes, rounds, top
            or workers out of range, an empty grid or a bad value in it, a doc without the
            markers.
    """
    start = time.perf_counter()
    scenarios = dev_scenarios(args.scenarios, args.episodes)
    grid: dict[str, tuple[Any, ...]] = {name: tuple(getattr(args, name)) for name in TUNED}
    for name, values in grid.items():
        if not values:
            raise ValueError(f"the grid of {name} is empty")
    for name in TUNED:  # each value validated once, before any episode
        centre = {n: grid[n][0] for n in TUNED}
        for value in grid[name]:
            Candidate(**{**centre, name: value})
    for name in ("rounds", "top"):
        if getattr(args, name) < 1:
            raise ValueError(f"{name} must be >= 1, got {getattr(args, name)}")
    workers = args.workers if args.workers is not None else os.cpu_count() or 1
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    doc = Path(args.doc) if args.doc is not None else None
    if doc is not None:
        files.marked_block(doc, DOC_BEGIN, DOC_END)
    out = Path(args.out)
    files.check_writable(out.parent)

    bar = tqdm(total=0, desc="tune", unit="episode", disable=not args.progress)
    with _pool(workers) as pool:
        evaluated, passes = search(grid, args.rounds, lambda cs: evaluate(cs, scenarios, pool, bar))
    bar.close()
    chosen = passes[-1]["best"] if passes else 0
    record: dict[str, Any] = {
        "command": command_line(args),
        "scenarios": [
            {"name": n, "split": SCENARIOS[n].split, "episode_seeds": list(s)}
            for n, s in scenarios.items()
        ],
        "grid": {name: list(values) for name, values in grid.items()},
        "blocks": [{"name": b, "fields": list(f)} for b, f in BLOCKS],
        "rounds": args.rounds,
        "score": (
            "lexicographic: episodes not completed (completed: truncated and not terminated), "
            "mean mse_x + mse_y over the completed episodes [m^2], their mean mse_theta [rad^2]"
        ),
        "passes": passes,
        "candidates": [_evaluation_record(i, e) for i, e in enumerate(evaluated)],
        "chosen": _evaluation_record(chosen, evaluated[chosen]),
    }
    files.write_text(out, json.dumps(_finite(record), indent=1) + "\n")
    if doc is not None:
        block = doc_lines(record, evaluated, chosen, args.top)
        files.replace_block(doc, DOC_BEGIN, DOC_END, ["", *block, ""])
    elapsed = time.perf_counter() - start
    best = evaluated[chosen]
    print(f"chosen: {best.candidate.settings()} score {tuple(best.score)}")
    print(f"centre: {evaluated[0].candidate.settings()} score {tuple(evaluated[0].score)}")
    print(
        f"{len(evaluated)} candidates in {elapsed:.0f} s with {workers} worker(s); wrote {out}"
        + (f" and the block of {doc}" if doc is not None else "")
    )
    return record


if __name__ == "__main__":
    from baselines.cli import run

    run(lambda: main(parse_args()), "python -m baselines.cognitive.tune")
