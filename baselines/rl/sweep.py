"""Train every (algorithm, env, seed) of a grid: ``python -m baselines.rl.sweep``.

::

    python -m baselines.rl.sweep --algos ppo sac --envs gym_cnc/Lemniscate-v0 \\
        gym_cnc/Square-v0 --seeds 0 1 2 3 4 [--timesteps N] [--runs-dir runs] \\
        [--backend local|ray] [--address ADDR] [--workers K] [--hyperparams-dir DIR] \\
        [--ship] [--no-progress]

Each run is one task: a :func:`baselines.rl.training.main` call into
``<runs-dir>/<algo>/<EnvName>/seed<k>/``, with the hyperparameter file ``<DIR>/<algo>.yaml``
when ``--hyperparams-dir`` is given (the shipped ``baselines/hyperparams/<algo>.yaml``
otherwise); what the run prints goes to ``seed<k>.log`` beside its directory. The tasks run,
one CPU each, on a pool of ``--workers`` processes on this machine (``--backend local``; with
one worker, in this process) or as Ray tasks (``--backend ray``, ``pip install
'gym-cnc[cluster]'``: on a local Ray of ``--workers`` CPUs, or on the cluster at
``--address``, whose every node needs gym-cnc installed and the runs directory at the same
path). A run's files and results do not depend on the backend nor on the number of workers:
each run is seeded and runs torch on one thread (``baselines/rl/training.py``).

**Resumable.** A task does what its run directory calls for
(:func:`baselines.rl.rundir.run_status`):

* nothing there: train (status ``trained``);
* a finished run: skip it (``skipped``), provided it is this task's run (algorithm, env id,
  seed, hyperparameters, and ``--timesteps`` where given); otherwise the task fails, naming
  what differs, and the directory is left as it is;
* an unfinished run (a crash, a kill) with a checkpoint: resume from its latest checkpoint
  (``resumed``), which ends with the model an uninterrupted run would have;
* an unfinished run without a checkpoint: remove it and train afresh (``trained``);
* anything else: fail (train.py never writes into a directory it did not make).

So running an interrupted sweep's command again finishes it. A run that warm-starts
(``init_from``) from another run of the sweep waits for it (:func:`waves`). The runs
directory is checked for writability before any training starts. A failed run does not stop
the others: the table gives its error (the traceback is in its log) and the exit status is 1.

**Results.** A progress bar over the runs, a line per finished run, and at the end a table of
every run (algo, env, seed, status, steps, training wall time, the final dev MSE x, y, θ and
share of failed episodes from the run's ``metadata.json`` ``final_metrics``), also written to
``<runs-dir>/sweep.csv`` (rewritten, atomically, as each run finishes; runs not done yet are
``pending``; the rows of other sweeps into the same runs directory are kept). With
``--ship``, every finished run (a skipped one too) is copied into
``baselines/models/<algo>/<EnvName>/seed<k>/`` (:func:`baselines.rl.rundir.ship`) by this
process, so that on a cluster the models go into the checkout that started the sweep.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import functools
import io
import logging
import multiprocessing
import os
import time
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import gymnasium as gym
from tqdm import tqdm

from baselines import files
from baselines.rl import rundir, training
from baselines.rl.callbacks import eval_score
from baselines.rl.hyperparams import ALGOS, load_hyperparams
from baselines.rl.policy import METADATA_FILE, env_name, read_metadata
from gym_cnc.cli import parse as parse_options

BACKENDS: tuple[str, ...] = ("local", "ray")
SWEEP_FILE = "sweep.csv"
COLUMNS: tuple[str, ...] = (
    "algo",
    "env",
    "seed",
    "status",
    "steps",
    "wall_s",
    "mse_x",
    "mse_y",
    "mse_theta",
    "failed",
    "run_dir",
    "error",
)
INSTALL_HINT = "pip install 'gym-cnc[cluster]' (or pip install 'ray>=2.40')"


@dataclasses.dataclass
class Args:
    """Command-line arguments of ``python -m baselines.rl.sweep``."""

    algos: tuple[str, ...] = ("ppo",)
    """Algorithms: ppo, sac, td3."""
    envs: tuple[str, ...] = ("gym_cnc/Lemniscate-v0",)
    """Registered environment ids."""
    seeds: tuple[int, ...] = (0,)
    """Training seeds (>= 0)."""
    timesteps: int | None = None
    """Environment steps of every run; each hyperparameter file's if None."""
    runs_dir: str = "runs"
    """Root of the run directories, <runs-dir>/<algo>/<EnvName>/seed<k>/, and of sweep.csv."""
    backend: str = dataclasses.field(default="local", metadata={"cli": {"choices": list(BACKENDS)}})
    """local: a process pool on this machine; ray: Ray tasks."""
    address: str | None = None
    """Ray: the address of the cluster to join; a local Ray is started if None."""
    workers: int | None = None
    """Runs at once: worker processes (local; 1 runs them in this process) or the CPUs of the
    local Ray; os.cpu_count() if None. Not with --address: the cluster has its own CPUs."""
    hyperparams_dir: str | None = None
    """A folder holding <algo>.yaml for every algorithm, in the layout of
    baselines/hyperparams/; the shipped files if None."""
    ship: bool = False
    """Copy every finished run into baselines/models/<algo>/<EnvName>/seed<k>/."""
    progress: bool = True
    """Show a progress bar over the runs."""


def parse_args(argv: list[str] | None = None) -> Args:
    """Parse the command line into :class:`Args` (:func:`gym_cnc.cli.parse`)."""
    return parse_options(
        Args,
        argv,
        prog="python -m baselines.rl.sweep",
        description="Train every (algorithm, env, seed) run of a grid, resumably.",
    )


@dataclasses.dataclass(frozen=True)
class Task:
    """One training run of the sweep (paths absolute, so that any worker finds them)."""

    algo: str
    env: str
    seed: int
    run_dir: str
    """``<runs-dir>/<algo>/<EnvName>/seed<k>``."""
    timesteps: int | None = None
    hyperparams: str | None = None
    """The hyperparameter file; the shipped one if None."""

    @property
    def log_file(self) -> Path:
        """Where the run's printed output goes: ``seed<k>.log`` beside its directory."""
        return Path(self.run_dir).with_suffix(".log")

    def train_args(self, resume: Path | None = None, overwrite: bool = False) -> training.Args:
        """The arguments of :func:`baselines.rl.training.main` for this run."""
        return training.Args(
            algo=self.algo,
            env=self.env,
            timesteps=self.timesteps,
            seed=self.seed,
            hyperparams=self.hyperparams,
            run_dir=self.run_dir,
            resume=str(resume) if resume is not None else None,
            overwrite=overwrite,
            progress=False,
        )


@dataclasses.dataclass(frozen=True)
class RunResult:
    """What became of a task."""

    task: Task
    status: str
    """``trained``, ``resumed``, ``skipped`` or ``failed``."""
    metadata: dict[str, Any] | None = None
    """The run's ``metadata.json`` (None for a failed run)."""
    error: str | None = None
    """Why it failed (None otherwise)."""

    @property
    def ok(self) -> bool:
        """Whether the run is finished (trained, resumed or skipped)."""
        return self.status != "failed"

    def row(self) -> dict[str, Any]:
        """The run's row of ``sweep.csv`` (:data:`COLUMNS`); empty cells where unknown."""
        row: dict[str, Any] = dict.fromkeys(COLUMNS, "")
        row |= {"algo": self.task.algo, "env": self.task.env, "seed": self.task.seed}
        row |= {"status": self.status, "run_dir": self.task.run_dir, "error": self.error or ""}
        if self.metadata is not None:
            final = self.metadata["final_metrics"]
            row["steps"] = self.metadata["timesteps"]
            row["wall_s"] = self.metadata["wall_time_s"]
            row |= {key: final[key] for key in ("mse_x", "mse_y", "mse_theta")}
            row["failed"] = eval_score(final)[0]
        return row


def make_tasks(args: Args) -> list[Task]:
    """The runs of the grid, algorithm by algorithm, env by env, seed by seed.

    Raises:
        ValueError: an empty or repeated list entry, an unknown algorithm or env id, a negative
            seed, timesteps < 1, a missing or invalid hyperparameter file.
    """
    for name in ("algos", "envs", "seeds"):
        values = getattr(args, name)
        if not values:
            raise ValueError(f"--{name}: give at least one")
        if len(set(values)) != len(values):
            raise ValueError(f"--{name}: an entry given twice in {list(values)}")
    for algo in args.algos:
        if algo not in ALGOS:
            raise ValueError(f"unknown algorithm {algo!r}; valid: {', '.join(ALGOS)}")
    for env in args.envs:
        if env not in gym.registry:
            raise ValueError(f"unknown environment id {env!r}")
    if min(args.seeds) < 0:
        raise ValueError(f"seeds must be >= 0, got {min(args.seeds)}")
    if args.timesteps is not None and args.timesteps < 1:
        raise ValueError(f"timesteps must be >= 1, got {args.timesteps}")
    root = Path(args.runs_dir).resolve()
    tasks = []
    for algo in args.algos:
        hyperparams = None
        if args.hyperparams_dir is not None:
            hyperparams = str(Path(args.hyperparams_dir).resolve() / f"{algo}.yaml")
        for env in args.envs:
            load_hyperparams(algo, env, hyperparams)  # a bad file fails now, not in a worker
            for seed in args.seeds:
                run_dir = root / algo / env_name(env) / f"seed{seed}"
                tasks.append(Task(algo, env, seed, str(run_dir), args.timesteps, hyperparams))
    return tasks


def waves(tasks: list[Task], ship: bool) -> list[list[Task]]:
    """The tasks in waves: a run that warm-starts from a run of this sweep comes after it.

    A run whose hyperparameters say ``init_from: <id>`` starts from the shipped model of that
    id and of its own seed (``baselines.rl.warmstart.init_source``); when the sweep trains that
    model too, the run goes in a later wave, which starts once the earlier waves have finished
    and been shipped. Order of the grid within a wave.

    Raises:
        ValueError: such a run without ``--ship`` (it would start from whatever model was
            shipped before, not from this sweep's).
    """
    by_key = {(t.algo, t.env, t.seed): t for t in tasks}
    depth: dict[Task, int] = {}

    def level(task: Task, seen: tuple[Task, ...] = ()) -> int:
        if task in depth:
            return depth[task]
        source = load_hyperparams(task.algo, task.env, task.hyperparams).get("init_from")
        parent = by_key.get((task.algo, source, task.seed)) if source else None
        if parent is None or parent in seen:
            depth[task] = 0
            return 0
        if not ship:
            raise ValueError(
                f"{task.algo} {task.env} warm-starts from {source} (init_from), which this "
                "sweep trains too: pass --ship, so that it starts from this sweep's model"
            )
        depth[task] = 1 + level(parent, (*seen, task))
        return depth[task]

    for task in tasks:
        level(task)
    return [[t for t in tasks if depth[t] == d] for d in range(max(depth.values(), default=-1) + 1)]


def finished_result(task: Task) -> RunResult | None:
    """The ``skipped`` result of a task whose run directory holds its finished run, else None.

    Raises:
        ValueError: the directory holds a finished run of another algorithm, env id, seed,
            hyperparameters or number of timesteps (the message names them).
    """
    run_dir = Path(task.run_dir)
    if rundir.run_status(run_dir) != "finished":
        return None
    meta = read_metadata(run_dir)
    ran = meta.get("args", {})
    differ = [
        f"{key} {ran.get(key)!r} (this sweep: {getattr(task, key)!r})"
        for key in ("algo", "env", "seed")
        if ran.get(key) != getattr(task, key)
    ]
    settings = load_hyperparams(task.algo, task.env, task.hyperparams)
    if meta.get("hyperparams") != settings:
        then = meta.get("hyperparams") or {}
        keys = sorted(k for k in {*then, *settings} if then.get(k) != settings.get(k))
        differ.append(f"hyperparameters ({', '.join(keys)})")
    wanted = task.timesteps if task.timesteps is not None else settings.get("timesteps")
    done = meta.get("run", {}).get("timesteps")
    if wanted is not None and done != wanted:
        differ.append(f"timesteps {done!r} (this sweep: {wanted!r})")
    if differ:
        raise ValueError(
            f"{run_dir / METADATA_FILE}: a finished run of other settings: {'; '.join(differ)}."
            f" Remove {run_dir} to train it again, or choose another --runs-dir"
        )
    return RunResult(task, "skipped", meta)


def _train(task: Task) -> RunResult:
    """Train, resume or skip ``task`` as its run directory calls for (module docstring)."""
    skipped = finished_result(task)
    if skipped is not None:
        return skipped
    run_dir = Path(task.run_dir)
    resume, overwrite = None, False
    if rundir.run_status(run_dir) == "unfinished":
        found = rundir.checkpoints(run_dir)
        if found:
            resume = list(found.values())[-1]
        else:  # it died before its first checkpoint: nothing to resume, start again
            overwrite = True
    what = f"resuming from {resume}" if resume is not None else "training afresh"
    print(f"[sweep {time.strftime('%Y-%m-%d %H:%M:%S')}] {what}", flush=True)
    metadata = training.main(task.train_args(resume, overwrite))
    return RunResult(task, "resumed" if resume is not None else "trained", metadata)


def _message(error: BaseException) -> str:
    text = str(error).strip() or "(no message)"
    return f"{type(error).__name__}: {text}"


def run_task(task: Task) -> RunResult:
    """Run ``task`` (the work of one worker), its printed output going to its log file.

    Never raises: an error becomes a ``failed`` result, its traceback written to the log.
    """
    try:
        task.log_file.parent.mkdir(parents=True, exist_ok=True)
        with (
            open(task.log_file, "a", encoding="utf-8") as log,
            contextlib.redirect_stdout(log),
            contextlib.redirect_stderr(log),
        ):
            try:
                return _train(task)
            except Exception as error:
                traceback.print_exc()
                return RunResult(task, "failed", error=f"{_message(error)} (traceback: {log.name})")
    except OSError as error:  # the log file itself
        return RunResult(task, "failed", error=_message(error))


def _collected(task: Task, get: Callable[[], RunResult]) -> RunResult:
    """The result a backend returns for ``task``, or a failure where the worker itself died."""
    try:
        return get()
    except Exception as error:
        return RunResult(task, "failed", error=f"the worker failed: {_message(error)}")


def run_local(tasks: list[Task], workers: int) -> Iterator[RunResult]:
    """The results of ``tasks`` run on ``workers`` processes, as they finish."""
    if workers == 1:
        yield from map(run_task, tasks)
        return
    # spawn: fresh interpreters, which inherit no torch threads or state from this one.
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = {pool.submit(run_task, task): task for task in tasks}
        try:
            for future in as_completed(futures):
                yield _collected(futures[future], future.result)
        except BaseException:  # interrupted: do not start the runs still queued
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def import_ray() -> Any:
    """The ``ray`` module.

    Raises:
        ImportError: Ray is not installed (the message names the extra to install).
    """
    try:
        import ray
    except ImportError as error:
        raise ImportError(f"--backend ray needs Ray, which is not installed: {INSTALL_HINT}") from (
            error
        )
    return ray


def run_ray(tasks: list[Task], workers: int, address: str | None) -> Iterator[RunResult]:
    """The results of ``tasks`` run as Ray tasks (one CPU each), as they finish.

    On a new local Ray of ``workers`` CPUs if ``address`` is None, else on the cluster at
    ``address``; disconnected (a local Ray stopped) at the end.
    """
    ray = import_ray()
    if address is None:
        # address "local": a new Ray even where RAY_ADDRESS names a running one.
        ray.init(
            address="local",
            num_cpus=workers,
            include_dashboard=False,
            logging_level=logging.WARNING,
        )
    else:
        ray.init(address=address, logging_level=logging.WARNING)
    try:
        remote = ray.remote(num_cpus=1)(run_task)
        pending = {remote.remote(task): task for task in tasks}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                yield _collected(pending.pop(ref), functools.partial(ray.get, ref))
    finally:
        ray.shutdown()


def _workers(args: Args) -> int:
    if args.backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {args.backend!r}")
    if args.address is not None and args.backend != "ray":
        raise ValueError("--address is the Ray cluster to join: it goes with --backend ray")
    if args.address is not None and args.workers is not None:
        raise ValueError(
            "--workers sets the CPUs of a local Ray; the cluster at --address has its own"
        )
    workers = args.workers if args.workers is not None else os.cpu_count() or 1
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    return workers


def _shipped(result: RunResult, ship: bool) -> RunResult:
    """``result``, its run copied into ``baselines/models/`` if ``ship`` and it finished."""
    if not ship or not result.ok:
        return result
    task = result.task
    try:
        rundir.ship(Path(task.run_dir), task.algo, task.env, task.seed)
    except Exception as error:
        return dataclasses.replace(
            result, status="failed", error=f"finished, but not shipped: {_message(error)}"
        )
    return result


def read_csv(path: Path) -> list[dict[str, str]]:
    """The rows of an existing ``sweep.csv`` (none if there is no file).

    Raises:
        ValueError: the file is not a sweep table (its header is not :data:`COLUMNS`), naming it.
    """
    if not path.is_file():
        return []
    with path.open(newline="", encoding="utf-8") as stream:
        reader = csv.DictReader(stream)
        if tuple(reader.fieldnames or ()) != COLUMNS:
            raise ValueError(
                f"{path} is not a sweep table (header {reader.fieldnames}, expected "
                f"{list(COLUMNS)}); move it away or choose another --runs-dir"
            )
        return list(reader)


def write_csv(path: Path, tasks: list[Task], results: dict[Task, RunResult]) -> None:
    """Write ``sweep.csv``: a row per task, ``pending`` where it has no result yet.

    The rows of other sweeps into the same runs directory (a run directory that none of
    ``tasks`` has) are kept, first and in their order, so that two sweeps sharing a runs
    directory, one after the other or side by side, both stay in the table.
    """
    rows = [results.get(task, RunResult(task, "pending")).row() for task in tasks]
    ours = {str(row["run_dir"]) for row in rows}
    kept = [row for row in read_csv(path) if row["run_dir"] not in ours]
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(kept + rows)
    files.write_text(path, text.getvalue())


def _number(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def run_line(result: RunResult) -> str:
    """One line on a finished run."""
    task = result.task
    head = f"{task.algo} {task.env} seed {task.seed}: {result.status}"
    if not result.ok:
        return f"{head}: {result.error}"
    row = result.row()
    mse = ", ".join(_number(row[k]) for k in ("mse_x", "mse_y", "mse_theta"))
    return f"{head}, {row['steps']} steps, {row['wall_s']} s, MSE x/y/θ {mse}"


def summary_table(results: list[RunResult]) -> str:
    """A Markdown table of the results (the columns of ``sweep.csv`` less the run directory)."""
    header = ["algo", "env", "seed", "status", "steps", "wall s", "MSE x", "MSE y", "MSE θ"]
    header += ["failed", "error"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for result in results:
        row = result.row()
        cells = [_number(row[k]) for k in COLUMNS if k not in ("failed", "run_dir", "error")]
        cells.append(f"{row['failed']:.0%}" if row["failed"] != "" else "")
        cells.append(str(row["error"]).replace("|", "\\|").replace("\n", " "))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(args: Args) -> list[RunResult]:
    """Run the sweep (module docstring), print its table and write ``sweep.csv``.

    Returns:
        A result per run, in the order of the grid (:func:`make_tasks`).

    Raises:
        ValueError: bad arguments (see :func:`make_tasks`), or a runs directory that cannot
            be written.
        ImportError: ``--backend ray`` without Ray installed.
    """
    start = time.perf_counter()
    tasks = make_tasks(args)
    ordered_waves = waves(tasks, args.ship)
    workers = _workers(args)
    if args.backend == "ray":
        import_ray()
    csv_path = files.check_writable(Path(args.runs_dir).resolve()) / SWEEP_FILE
    results: dict[Task, RunResult] = {}
    write_csv(csv_path, tasks, results)
    bar = tqdm(total=len(tasks), desc="sweep", unit="run", disable=not args.progress)
    for wave in ordered_waves:
        todo = []
        for task in wave:  # the finished runs need no worker
            try:
                done = finished_result(task)
            except ValueError as error:
                done = RunResult(task, "failed", error=_message(error))
            if done is None:
                todo.append(task)
            else:
                results[task] = _shipped(done, args.ship)
                bar.update()
                tqdm.write(run_line(results[task]))
        write_csv(csv_path, tasks, results)
        if not todo:
            continue
        if args.backend == "ray":
            finished = run_ray(todo, workers, args.address)
        else:
            finished = run_local(todo, min(workers, len(todo)))
        for result in finished:
            results[result.task] = _shipped(result, args.ship)
            write_csv(csv_path, tasks, results)
            bar.update()
            tqdm.write(run_line(results[result.task]))
    bar.close()
    ordered = [results[task] for task in tasks]
    failed = sum(not r.ok for r in ordered)
    print(summary_table(ordered))
    print(
        f"{len(ordered)} runs ({failed} failed) in {time.perf_counter() - start:.0f} s; "
        f"table: {csv_path}",
        flush=True,
    )
    return ordered


def exit_status(results: list[RunResult]) -> int:
    """The command's exit status: 1 if a run failed, else 0."""
    return 0 if all(r.ok for r in results) else 1


def cli(argv: list[str] | None = None) -> int:
    """``python -m baselines.rl.sweep``: parse, run, and return the exit status."""
    # The functions of the importable module, not those of this one when it runs as __main__:
    # the workers (spawned processes, Ray) import them by name.
    from baselines.rl import sweep

    return sweep.exit_status(sweep.main(sweep.parse_args(argv)))


if __name__ == "__main__":
    from baselines.cli import run

    def _entry() -> None:
        raise SystemExit(cli())

    run(_entry, "python -m baselines.rl.sweep")
