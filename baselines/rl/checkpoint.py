"""Checkpoints of a ``train.py`` run, and resuming from one exactly.

Every ``checkpoint_freq`` steps, at the first boundary between two rollouts (where the
algorithm has learnt from every step it collected: for PPO after the update on the rollout, for
SAC/TD3 after the gradient steps of the step), and when training ends, the whole training state
goes into ``<run>/checkpoints/step_<N>/`` (:func:`save_checkpoint`): ``model.zip`` (weights,
optimiser states, step and update counters, SAC's entropy coefficient), ``obs_norm.npz`` (so
that :class:`~baselines.rl.policy.SB3Policy` can load the folder too), ``replay_buffer.pkl``
(SAC/TD3), ``best/`` (the best evaluation's model so far), ``state.pkl`` (the pickled
environments, ``VecNormalize`` and the ``DummyVecEnv`` of ``Monitor``-ed envs mid-episode; SB3's
``_last_obs``, ``_last_episode_starts``, ``_last_original_obs`` and episode-info buffers; the
torch, numpy, Python and action-space random states; the evaluation and checkpoint schedule,
the best score and step, the rows of ``evaluations.csv`` so far and the wall time: a
:class:`Progress`) and ``checkpoint.json`` (algorithm, env id, seed, settings, step). The folder
is written under a temporary name beside it and renamed, so a checkpoint is complete or absent.

``--resume <run>/checkpoints/step_<N>`` (:func:`checkpoint_folder`, :func:`check_checkpoint`,
:func:`load_checkpoint`) restores all of it (``evaluations.csv`` and ``best/`` as they were at
step N: rows a crashed run wrote after the checkpoint are dropped) and trains on to
``--timesteps``: the final model is the one an uninterrupted run of the same seed and settings
would have ended with, parameter for parameter (``tests/test_train.py``), and so are
``evaluations.csv`` (but for its wall-time column) and the metadata's metrics. That holds for
our settings: constant learning rates and clip ranges (a schedule over the training progress
would depend on ``--timesteps``) and no gSDE. A resumed run must have the checkpoint's
algorithm, env id, seed and settings (the hyperparameter file's content and ``--n-envs``; only
``--timesteps`` may differ), and goes on in the checkpoint's own run directory (whose
TensorBoard log then holds the steps after the checkpoint twice). Every checkpoint is kept, with
its replay buffer (~0.2 kB per slot of ``buffer_size``: 40 MB at 200 000).
"""

from __future__ import annotations

import dataclasses
import json
import pickle
import random
from pathlib import Path
from typing import Any

import numpy as np

from baselines import files
from baselines.rl.policy import MODEL_FILE, NORM_FILE, load_model, load_normalization, read_json
from baselines.rl.rundir import (
    BEST_DIR,
    CHECKPOINT_FILE,
    CHECKPOINT_PREFIX,
    CHECKPOINTS_DIR,
    copy_folder,
    save_norm,
)

STATE_FILE = "state.pkl"
REPLAY_FILE = "replay_buffer.pkl"


@dataclasses.dataclass
class Progress:
    """What the training callback carries from one part of a run to the next (checkpointed)."""

    next_eval: int
    """The step count at which the next evaluation is due."""
    next_checkpoint: int
    """The step count from which the next checkpoint is due (at a rollout boundary)."""
    rows: list[list[Any]] = dataclasses.field(default_factory=list)
    """The rows of ``evaluations.csv`` so far."""
    best: tuple[float, float] | None = None
    """The best :func:`eval_score` so far."""
    best_step: int | None = None
    """The step of that evaluation."""
    wall_s: float = 0.0
    """Wall time of training so far [s]."""


def save_checkpoint(
    run_dir: Path, model: Any, venv: Any, progress: Progress, info: dict[str, Any]
) -> Path:
    """Write the whole training state into ``<run>/checkpoints/step_<N>/`` (module docstring).

    Call it only between two rollouts (``BaseCallback._on_rollout_start``) or once training has
    ended: then the model has learnt from every step it collected.

    Returns:
        The checkpoint folder.
    """
    import torch
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
    from stable_baselines3.common.vec_env import VecNormalize

    step = int(model.num_timesteps)
    normalizer = venv if isinstance(venv, VecNormalize) else None
    state = {
        # VecNormalize pickles its statistics without the env it wraps: both go in.
        "vec_env": venv.venv if normalizer is not None else venv,
        "normalizer": normalizer,
        "last_obs": model._last_obs,
        "last_episode_starts": model._last_episode_starts,
        "last_original_obs": getattr(model, "_last_original_obs", None),
        "ep_info_buffer": model.ep_info_buffer,
        "ep_success_buffer": model.ep_success_buffer,
        "rng": {
            "torch": torch.get_rng_state(),
            "numpy": np.random.get_state(),  # noqa: NPY002 - SB3's buffers and noise draw here
            "python": random.getstate(),
            "action_space": model.action_space.np_random.bit_generator.state,
        },
        "progress": dataclasses.asdict(progress),
    }
    target = run_dir / CHECKPOINTS_DIR / f"{CHECKPOINT_PREFIX}{step}"
    with files.atomic_dir(target) as folder:
        model.save(folder / MODEL_FILE)
        save_norm(venv, folder / NORM_FILE)
        if isinstance(model, OffPolicyAlgorithm):
            model.save_replay_buffer(folder / REPLAY_FILE)
        if (run_dir / BEST_DIR).is_dir():
            copy_folder(run_dir / BEST_DIR, folder / BEST_DIR)
        with open(folder / STATE_FILE, "wb") as f:
            pickle.dump(state, f)
        text = json.dumps({**info, "step": step}, indent=2, allow_nan=True)
        (folder / CHECKPOINT_FILE).write_text(text + "\n")
    return target


def load_checkpoint(folder: Path, algo: str, tb_dir: str | None) -> tuple[Any, Any, Progress]:
    """The model, its environments and the callback's progress, as :func:`save_checkpoint` left
    them; the random generators are restored too, last.

    Raises:
        ValueError: an unreadable ``state.pkl`` or ``model.zip``, or normalisation statistics
            that do not match the model (the message names the file).
    """
    import torch
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    try:
        with open(folder / STATE_FILE, "rb") as f:
            state = pickle.load(f)
        venv = state["vec_env"]
    except (OSError, pickle.UnpicklingError, EOFError, KeyError, AttributeError) as error:
        raise ValueError(
            f"{folder / STATE_FILE}: not a train.py training state ({error})"
        ) from None
    if state["normalizer"] is not None:
        state["normalizer"].set_venv(venv)
        venv = state["normalizer"]
    # Loaded without the env, which SB3 would re-seed, then given the pickled one as it was.
    model = load_model(algo, folder / MODEL_FILE, device="cpu", tensorboard_log=tb_dir, verbose=0)
    model.set_env(venv, force_reset=False)
    if state["normalizer"] is not None:
        load_normalization(folder / NORM_FILE, model.observation_space.shape)
    model._last_obs = state["last_obs"]
    model._last_episode_starts = state["last_episode_starts"]
    if state["last_original_obs"] is not None:
        model._last_original_obs = state["last_original_obs"]
    model.ep_info_buffer = state["ep_info_buffer"]
    model.ep_success_buffer = state["ep_success_buffer"]
    if isinstance(model, OffPolicyAlgorithm):
        model.load_replay_buffer(folder / REPLAY_FILE)
    rng = state["rng"]
    torch.set_rng_state(rng["torch"])
    np.random.set_state(rng["numpy"])  # noqa: NPY002
    random.setstate(rng["python"])
    model.action_space.np_random.bit_generator.state = rng["action_space"]
    return model, venv, Progress(**state["progress"])


def checkpoint_folder(resume: str) -> Path:
    """The checkpoint folder ``--resume`` names (the folder, or the ``model.zip`` in it).

    Raises:
        ValueError: no checkpoint written by train.py there.
    """
    path = Path(resume)
    if path.name == MODEL_FILE and path.is_file():
        path = path.parent
    if not (path / CHECKPOINT_FILE).is_file() or path.parent.name != CHECKPOINTS_DIR:
        raise ValueError(
            f"checkpoint not found: {path} is no folder <run>/{CHECKPOINTS_DIR}/"
            f"{CHECKPOINT_PREFIX}<N> holding the {CHECKPOINT_FILE} train.py writes"
        )
    return path


def check_checkpoint(folder: Path, algo: str, info: dict[str, Any]) -> None:
    """Refuse to resume from ``folder`` what it was not: another run, or missing files.

    Args:
        folder: a checkpoint folder.
        algo: this run's algorithm.
        info: this run's ``checkpoint.json`` fields (algo, env, seed, hyperparams, run).

    Raises:
        ValueError: ``checkpoint.json`` names another algorithm, env id, seed or settings
            (besides ``timesteps``), or a file of the checkpoint is missing or unreadable; the
            message names the file.
    """
    where = folder / CHECKPOINT_FILE
    saved = read_json(where)
    for key in ("algo", "env", "seed"):
        if saved.get(key) != info[key]:
            raise ValueError(
                f"{where}: a checkpoint of {key} {saved.get(key)!r}, but this run asks for "
                f"{info[key]!r}"
            )
    for group in ("hyperparams", "run"):
        then, now = saved.get(group, {}), info[group]
        differ = sorted(k for k in {*then, *now} - {"timesteps"} if then.get(k) != now.get(k))
        if differ:
            raise ValueError(
                f"{where}: its run had other settings ({', '.join(differ)}) than this one; "
                "resume with the same hyperparameters and --n-envs (only --timesteps may differ)"
            )
    needed = [MODEL_FILE, STATE_FILE]
    needed += [REPLAY_FILE] if algo in ("sac", "td3") else []
    for name in needed:
        if not (folder / name).is_file():
            raise ValueError(f"{folder / name}: missing from the checkpoint")
    if info["run"]["normalize"]:
        load_normalization(folder / NORM_FILE)
