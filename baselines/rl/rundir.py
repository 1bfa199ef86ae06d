"""A ``train.py`` run directory: what it holds, whether train.py made it, and its files.

**The run directory is train.py's own.** ``<run>/run.json`` is written first (the arguments and
settings, ``"status": "running"``) and marked ``"finished"`` last, after every other file
(:func:`baselines.rl.training.main`). A directory holding anything else is never written into,
and ``--overwrite`` removes only a train.py run directory (one with that ``run.json``, or the
``metadata.json`` of a train.py from before it): :func:`run_status`, :func:`prepare_run_dir`.
An unfinished run (started, never finished: a crash, a kill) is refused, the message giving the
``--resume`` command that continues it (:func:`resume_command`), unless ``--overwrite``; so is
a finished one, unless ``--overwrite``. :class:`baselines.rl.policy.SB3Policy` refuses to load
an unfinished run.

**Files appear whole.** Checkpoints, ``best/`` and shipped seed folders (:func:`ship`) are
written as folders and renamed (:func:`baselines.files.atomic_dir`); ``model.zip``,
``obs_norm.npz`` (:func:`save_norm`), ``metadata.json``, ``evaluations.csv`` and ``run.json``
each to a temporary name and renamed (:func:`baselines.files.atomic_path`); the run directory's
final files belong together once ``run.json`` says ``"finished"``.

The metadata's provenance (:func:`versions`, :func:`git_commit`) comes from here too; what a
checkpoint holds is :mod:`baselines.rl.checkpoint`'s.
"""

from __future__ import annotations

import platform
import shlex
import shutil
import subprocess
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import gym_cnc
from baselines import files
from baselines.rl.policy import (
    METADATA_FILE,
    MODEL_FILE,
    NORM_FILE,
    RUN_FILE,
    load_normalization,
    read_json,
    read_metadata,
    save_normalization,
    shipped_model_dir,
)

EVALUATIONS_FILE = "evaluations.csv"
CURVE_FILE = "learning_curve.png"
BEST_DIR = "best"
CHECKPOINTS_DIR = "checkpoints"
CHECKPOINT_PREFIX = "step_"
CHECKPOINT_FILE = "checkpoint.json"
SHIPPED_FILES: tuple[str, ...] = (
    MODEL_FILE,
    NORM_FILE,
    METADATA_FILE,
    EVALUATIONS_FILE,
    CURVE_FILE,
)
WRITTEN_BY = "gym-cnc train.py"


def save_norm(venv: Any, path: Path) -> None:
    """Write ``venv``'s observation statistics (if it normalises) to ``path``, atomically."""
    if hasattr(venv, "obs_rms"):
        rms = venv.obs_rms
        with files.atomic_path(path) as temporary, open(temporary, "wb") as f:
            save_normalization(f, rms.mean, rms.var, venv.clip_obs, venv.epsilon)


def load_norm(venv: Any, folder: Path, meta: dict[str, Any], count: float | None = None) -> None:
    """Restore ``folder``'s observation statistics into ``venv``, if it normalises.

    ``count`` weighs them against new data. A folder whose metadata says its run did not
    normalise leaves the statistics as they are; otherwise its ``obs_norm.npz`` must exist and
    match ``venv``'s observations (:func:`baselines.rl.policy.load_normalization`).
    """
    if not hasattr(venv, "obs_rms") or meta.get("run", {}).get("normalize") is False:
        return
    stats = load_normalization(folder / NORM_FILE, venv.obs_rms.mean.shape)
    venv.obs_rms.mean = stats["mean"]
    venv.obs_rms.var = stats["var"]
    if count is not None:
        venv.obs_rms.count = float(count)


def copy_folder(source: Path, target: Path) -> None:
    """Copy the files of ``source`` into ``target`` (created if needed)."""
    target.mkdir(parents=True, exist_ok=True)
    for path in source.iterdir():
        if path.is_file():
            shutil.copy2(path, target / path.name)


def run_status(run_dir: Path) -> str:
    """What ``run_dir`` holds: ``"new"`` (nothing: absent or empty), ``"finished"`` or
    ``"unfinished"`` (a train.py run), or ``"foreign"`` (anything else)."""
    if not run_dir.exists():
        return "new"
    if not run_dir.is_dir():
        return "foreign"
    if not any(run_dir.iterdir()):
        return "new"
    try:
        marker = read_json(run_dir / RUN_FILE) if (run_dir / RUN_FILE).is_file() else None
        legacy = read_metadata(run_dir)  # a train.py run from before run.json
    except ValueError:
        return "foreign"
    if marker is not None and marker.get("written_by") == WRITTEN_BY:
        return "finished" if marker.get("status") == "finished" else "unfinished"
    if marker is None and {"args", "run", "versions", "final_metrics"} <= set(legacy):
        return "finished"
    return "foreign"


def checkpoints(run_dir: Path) -> dict[int, Path]:
    """The complete checkpoints of a run, by step, ascending."""
    out = {}
    for folder in (run_dir / CHECKPOINTS_DIR).glob(f"{CHECKPOINT_PREFIX}*"):
        digits = folder.name[len(CHECKPOINT_PREFIX) :]
        if digits.isdigit() and (folder / CHECKPOINT_FILE).is_file():
            out[int(digits)] = folder
    return dict(sorted(out.items()))


def resume_command(run_args: dict[str, Any], run_dir: Path, checkpoint: Path) -> str:
    """The ``train.py`` command line that resumes the run of ``run_args`` from ``checkpoint``."""
    words = ["python", "train.py", "--algo", run_args["algo"], "--env", run_args["env"]]
    words += ["--seed", str(run_args["seed"])]
    for flag, key in (("--timesteps", "timesteps"), ("--n-envs", "n_envs")):
        if run_args.get(key) is not None:
            words += [flag, str(run_args[key])]
    if run_args.get("hyperparams") is not None:
        words += ["--hyperparams", str(run_args["hyperparams"])]
    words += ["--run-dir", str(run_dir)]
    words += ["--ship"] if run_args.get("ship") else []
    words += [] if run_args.get("progress", True) else ["--no-progress"]
    return shlex.join([*words, "--resume", str(checkpoint)])


def prepare_run_dir(run_dir: Path, overwrite: bool) -> None:
    """Make sure a fresh run may write into ``run_dir``; with ``overwrite``, remove its run.

    Raises:
        ValueError: ``run_dir`` holds something train.py did not write (even with
            ``overwrite``), or a train.py run and no ``overwrite``: for an unfinished one the
            message gives the command that resumes it from its last checkpoint.
    """
    status = run_status(run_dir)
    if status == "new":
        return
    if status == "foreign":
        raise ValueError(
            f"{run_dir} exists and is not a train.py run directory (no {RUN_FILE} written by "
            "train.py); nothing was written or removed: choose another --run-dir"
        )
    if overwrite:
        shutil.rmtree(run_dir)
        return
    if status == "finished":
        raise ValueError(
            f"{run_dir} already holds a finished run; pass --overwrite to replace it, or choose "
            "another --run-dir"
        )
    found = checkpoints(run_dir)
    if not found:
        raise ValueError(
            f"{run_dir} holds an unfinished run with no checkpoint to resume from; pass "
            "--overwrite to start it again, or choose another --run-dir"
        )
    step, latest = list(found.items())[-1]
    started = read_json(run_dir / RUN_FILE).get("args", {})
    raise ValueError(
        f"{run_dir} holds an unfinished run (its last checkpoint is at step {step}); resume it "
        f"with\n  {resume_command(started, run_dir, latest)}\nor pass --overwrite to start it "
        "again"
    )


def ship(run_dir: Path, algo: str, env_id: str, seed: int) -> Path:
    """Copy a finished run's files into its seed's shipped folder, replacing that folder whole.

    Returns:
        ``baselines/models/<algo>/<EnvName>/seed<seed>/``.
    """
    target = shipped_model_dir(algo, env_id, seed)
    with files.atomic_dir(target) as folder:
        for name in SHIPPED_FILES:
            if (run_dir / name).is_file():
                shutil.copy2(run_dir / name, folder / name)
    return target


def versions() -> dict[str, str]:
    import stable_baselines3
    import torch

    return {
        "python": platform.python_version(),
        "gym_cnc": gym_cnc.__version__,
        "gymnasium": gym.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "numpy": np.__version__,
    }


def git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).resolve().parent,
        )
    except (OSError, subprocess.CalledProcessError):
        return None
    return out.stdout.strip() or None
