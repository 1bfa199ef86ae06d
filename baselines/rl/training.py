"""Train a Stable-Baselines3 baseline (PPO, SAC or TD3) on a gym-cnc environment.

``python train.py --algo sac --env gym_cnc/Lemniscate-v0 --seed 0`` (see :class:`Args`) does:

1. read the hyperparameters (``baselines/hyperparams/<algo>.yaml``, or ``--hyperparams FILE``);
2. build ``n_envs`` copies of the env (SB3 ``DummyVecEnv``, each in a ``Monitor``), seeded
   ``seed, seed + 1, ...``, wrapped in ``VecNormalize`` for the observations when ``normalize``;
3. train with a progress bar (with ``--no-progress``, a printed line per evaluation instead),
   logging SB3's statistics and, every ``eval_freq`` steps, the tracking MSE (eq. 41) of the
   deterministic policy on the evaluation episodes (:func:`evaluation_episodes`: by default the
   comparison's dev scenarios, never a test one) to TensorBoard (``<run>/tb``) and to
   ``<run>/evaluations.csv``; the best evaluation's model so far goes to ``<run>/best/``;
4. write the run directory: ``model.zip``, ``obs_norm.npz``, ``metadata.json`` (arguments,
   hyperparameters, seed, package versions, git commit, wall time, final metrics),
   ``evaluations.csv`` and ``learning_curve.png``; with ``--ship``, copy them into
   ``baselines/models/<algo>/<EnvName>/seed<seed>/`` (that seed's folder replaced whole), where
   ``baselines.make_policy`` finds them; and print a summary.

**The run directory is train.py's own.** ``<run>/run.json`` is written first (the arguments and
settings, ``"status": "running"``) and marked ``"finished"`` last, after every other file.
A directory holding anything else is never written into, and ``--overwrite`` removes only a
train.py run directory (one with that ``run.json``, or the ``metadata.json`` of a train.py from
before it). An unfinished run (started, never finished: a crash, a kill) is refused, the
message giving the ``--resume`` command that continues it, unless ``--overwrite``; so is a
finished one, unless ``--overwrite``. :class:`baselines.rl.policy.SB3Policy` refuses to load an
unfinished run.

**Checkpoints and exact resumption.** Every ``checkpoint_freq`` steps, at the first boundary
between two rollouts (where the algorithm has learnt from every step it collected: for PPO
after the update on the rollout, for SAC/TD3 after the gradient steps of the step), and when
training ends, the whole training state goes into ``<run>/checkpoints/step_<N>/``:
``model.zip`` (weights, optimiser states, step and update counters, SAC's entropy coefficient),
``obs_norm.npz`` (so that :class:`~baselines.rl.policy.SB3Policy` can load the folder too),
``replay_buffer.pkl`` (SAC/TD3), ``best/`` (the best evaluation's model so far),
``state.pkl`` (the pickled environments, ``VecNormalize`` and the ``DummyVecEnv`` of
``Monitor``-ed envs mid-episode; SB3's ``_last_obs``, ``_last_episode_starts``,
``_last_original_obs`` and episode-info buffers; the torch, numpy, Python and action-space
random states; the evaluation and checkpoint schedule, the best score and step, the rows of
``evaluations.csv`` so far and the wall time) and ``checkpoint.json`` (algorithm, env id,
seed, settings, step). The folder is written under a temporary name beside it and renamed, so a
checkpoint is complete or absent. ``--resume <run>/checkpoints/step_<N>`` restores all of it
(``evaluations.csv`` and ``best/`` as they were at step N: rows a crashed run wrote after the
checkpoint are dropped) and trains on to ``--timesteps``: the final model is the one an
uninterrupted run of the same seed and settings would have ended with, parameter for
parameter (``tests/test_train.py``), and so are ``evaluations.csv`` (but for its wall-time
column) and the metadata's metrics. That holds for our settings: constant learning rates and
clip ranges (a schedule over the training progress would depend on ``--timesteps``) and no gSDE.
A resumed run must have the checkpoint's algorithm, env id, seed and settings (the
hyperparameter file's content and ``--n-envs``; only ``--timesteps`` may differ), and goes on
in the checkpoint's own run directory (whose TensorBoard log then holds the steps after the
checkpoint twice). Every checkpoint is kept, with its replay buffer (~0.2 kB per slot of
``buffer_size``: 40 MB at 200 000).

**Files appear whole.** Checkpoints, ``best/`` and shipped seed folders are written as folders
and renamed (:func:`baselines.files.atomic_dir`); ``model.zip``, ``obs_norm.npz``,
``metadata.json``, ``evaluations.csv`` and ``run.json`` each to a temporary name and renamed
(:func:`baselines.files.atomic_path`); the run directory's final files belong together once
``run.json`` says ``"finished"``.

Training is deterministic for a given seed on one machine: torch runs on one CPU thread
(``torch.set_num_threads(1)``, which ``docs/performance.md`` records as never slower here) and
every random draw comes from the seeded algorithm and environments.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import pickle
import platform
import random
import shlex
import shutil
import subprocess
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import gym_cnc
from baselines import files
from baselines.rl.curves import plot_learning_curve
from baselines.rl.hyperparams import ALGOS, algorithm_class, load_hyperparams, split
from baselines.rl.policy import (
    METADATA_FILE,
    MODEL_FILE,
    NORM_FILE,
    RUN_FILE,
    check_metadata,
    env_name,
    load_model,
    load_normalization,
    model_action_mode,
    read_json,
    read_metadata,
    save_normalization,
    shipped_model_dir,
)
from gym_cnc.actions import parse_action_mode
from gym_cnc.evaluation import metrics, rollout
from gym_cnc.registration import ENV_IDS

VEC_ENVS: tuple[str, ...] = ("dummy", "numpy")  # the vec_env run key
EVAL_KEYS: tuple[str, ...] = (
    "mse_x",
    "mse_y",
    "mse_theta",
    "collided",
    "min_clearance",
    "terminated",
)
_RUN_DEFAULTS: dict[str, Any] = {
    "timesteps": 100_000,
    "n_envs": 1,
    "normalize": True,
    "eval_freq": 10_000,
    "eval_episodes": 1,
    "checkpoint_freq": 50_000,
    "keep": "last",
    "eval_on": "dev",
}
EVAL_ON: tuple[str, ...] = ("dev", "train")
EVALUATIONS_FILE = "evaluations.csv"
CURVE_FILE = "learning_curve.png"
BEST_DIR = "best"
CHECKPOINTS_DIR = "checkpoints"
CHECKPOINT_PREFIX = "step_"
CHECKPOINT_FILE = "checkpoint.json"
STATE_FILE = "state.pkl"
REPLAY_FILE = "replay_buffer.pkl"
SHIPPED_FILES: tuple[str, ...] = (
    MODEL_FILE,
    NORM_FILE,
    METADATA_FILE,
    EVALUATIONS_FILE,
    CURVE_FILE,
)
WRITTEN_BY = "gym-cnc train.py"


@dataclasses.dataclass
class Args:
    """Command-line arguments of ``train.py``."""

    algo: str = "ppo"
    """Algorithm: ppo, sac or td3."""
    env: str = "gym_cnc/Lemniscate-v0"
    """Registered environment id."""
    timesteps: int | None = None
    """Total environment steps (summed over the copies); the hyperparameter file's if None."""
    seed: int = 0
    """Seed of the algorithm and of the environments (copy i gets seed + i)."""
    n_envs: int | None = None
    """Number of environment copies; the hyperparameter file's if None."""
    hyperparams: str | None = None
    """A YAML file of the same layout as baselines/hyperparams/<algo>.yaml."""
    run_dir: str | None = None
    """Output directory; runs/<algo>-<EnvName>-s<seed> if None (with --resume: the
    checkpoint's)."""
    resume: str | None = None
    """A checkpoint folder (<run>/checkpoints/step_<N>, or its model.zip) to continue from, up to
    --timesteps."""
    ship: bool = False
    """Also copy the result into baselines/models/<algo>/<EnvName>/seed<seed>/."""
    overwrite: bool = False
    """Remove the train.py run (finished or not) in the run directory and start afresh."""
    progress: bool = True
    """Show a progress bar; without it, print a line at each evaluation."""


def parse_args(argv: list[str] | None = None) -> Args:
    """Parse the command line into :class:`Args`."""
    parser = argparse.ArgumentParser(
        prog="train.py", description="Train an SB3 baseline on a gym-cnc environment."
    )
    parser.add_argument("--algo", choices=ALGOS, default="ppo", help="algorithm")
    parser.add_argument("--env", default=Args.env, help="registered environment id")
    parser.add_argument("--timesteps", type=int, default=None, help="total environment steps")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument("--n-envs", type=int, default=None, help="environment copies")
    parser.add_argument("--hyperparams", default=None, help="hyperparameter YAML file")
    parser.add_argument("--run-dir", default=None, help="output directory")
    parser.add_argument("--resume", default=None, help="checkpoint folder to resume from")
    parser.add_argument("--ship", action="store_true", help="copy into baselines/models/")
    parser.add_argument("--overwrite", action="store_true", help="replace a train.py run")
    parser.add_argument("--no-progress", dest="progress", action="store_false")
    return Args(**vars(parser.parse_args(argv)))


def _check_args(args: Args) -> None:
    if args.algo not in ALGOS:
        raise ValueError(f"unknown algorithm {args.algo!r}; valid: {', '.join(ALGOS)}")
    if args.env not in gym.registry:
        ours = ", ".join(ENV_IDS)
        raise ValueError(f"unknown environment id {args.env!r}; gym-cnc's ids: {ours}")
    for name in ("timesteps", "n_envs"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise ValueError(f"{name} must be >= 1, got {value}")
    if args.resume is not None and args.overwrite:
        raise ValueError("--overwrite starts a run afresh; it does not go with --resume")


def make_vec_env(
    env_id: str,
    n_envs: int,
    seed: int,
    normalize: bool,
    env_kwargs: dict[str, Any] | None = None,
    vec_env: str = "dummy",
) -> Any:
    """``n_envs`` Monitor-wrapped copies in a DummyVecEnv, optionally VecNormalize-d.

    With ``vec_env="numpy"`` the copies are the rows of the id's numpy vector env instead
    (:func:`baselines.rl.vec_env.make_vec_env`), step for step the same environments, so the
    same seed trains the same model; it pays off with many copies, not with our 4 (the
    ``vec_env`` run key; ``benchmarks/bench_train.py`` measures both).
    """
    if vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env must be one of {VEC_ENVS}, got {vec_env!r}")
    if vec_env == "numpy":
        from baselines.rl import vec_env as numpy_vec_env

        return numpy_vec_env.make_vec_env(env_id, n_envs, seed, normalize, env_kwargs)
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = sb3_make_vec_env(
        env_id, n_envs=n_envs, seed=seed, vec_env_cls=DummyVecEnv, env_kwargs=env_kwargs
    )
    if normalize:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=10.0)
    return venv


class _LivePolicy:
    """The model being trained, with the current normalisation, behind ``predict``."""

    def __init__(self, model: Any, venv: Any) -> None:
        self.model = model
        self.venv = venv

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        obs = np.asarray(observation, dtype=np.float32)
        if hasattr(self.venv, "normalize_obs"):
            obs = self.venv.normalize_obs(obs)
        action, _ = self.model.predict(obs, deterministic=True)
        return action, state


@dataclasses.dataclass(frozen=True)
class EvalEpisode:
    """One evaluation episode of a run: where it comes from, its env and its reset seed."""

    scenario: str
    env: gym.Env[Any, Any]
    seed: int


def evaluation_episodes(
    env_id: str, eval_on: str, episodes: int, action_mode: Any = None
) -> list[EvalEpisode]:
    """The episodes a run is evaluated on (and, with ``keep: best``, selected on).

    Args:
        env_id: the training id.
        eval_on: ``"dev"``: the first ``episodes`` seeds of every dev scenario of the comparison
            whose ``base`` is ``env_id`` (every dev scenario for an id that is no scenario's
            base, such as ``gym_cnc/RandomTracking-v0``); ``"train"``: reset seeds
            0 … ``episodes`` - 1 of ``env_id`` itself.
        episodes: episodes per scenario.
        action_mode: the training copies' ``env_kwargs["action_mode"]`` (what the model's
            actions mean, ``gym_cnc.actions``); the evaluation envs get it too. None: torques.

    Raises:
        ValueError: an unknown ``eval_on``.
    """
    extra = {} if action_mode is None else {"action_mode": action_mode}
    if eval_on == "train":
        env = gym.make(env_id, **extra)
        return [EvalEpisode(env_id, env, seed) for seed in range(episodes)]
    if eval_on != "dev":
        raise ValueError(f"eval_on must be one of {EVAL_ON}, got {eval_on!r}")
    from baselines.comparison.scenarios import DEV_SCENARIOS, SCENARIOS

    dev = [SCENARIOS[name] for name in DEV_SCENARIOS]
    chosen = [s for s in dev if s.base == env_id] or dev
    out = []
    for scenario in chosen:
        env = scenario.make_env(action_mode)
        out += [EvalEpisode(scenario.name, env, seed) for seed in scenario.seeds[:episodes]]
    return out


def evaluate_model(model: Any, venv: Any, episodes: list[EvalEpisode]) -> dict[str, float]:
    """Mean :func:`gym_cnc.evaluation.metrics` of the deterministic policy over ``episodes``."""
    policy = _LivePolicy(model, venv)
    runs = [metrics(rollout(e.env, policy, seed=e.seed)) for e in episodes]
    out = {k: float(np.mean([r[k] for r in runs])) for k in runs[0]}
    out["return"] = float("nan")
    return out


def _save_norm(venv: Any, path: Path) -> None:
    """Write ``venv``'s observation statistics (if it normalises) to ``path``, atomically."""
    if hasattr(venv, "obs_rms"):
        rms = venv.obs_rms
        with files.atomic_path(path) as temporary, open(temporary, "wb") as f:
            save_normalization(f, rms.mean, rms.var, venv.clip_obs, venv.epsilon)


def _load_norm(venv: Any, folder: Path, meta: dict[str, Any], count: float | None = None) -> None:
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


def init_source(algo: str, init_from: str, seed: int | None = None) -> Path:
    """The model directory ``init_from`` names: a registered id's shipped model, or a folder.

    Args:
        algo: the algorithm.
        init_from: a registered id or a ``train.py`` run directory.
        seed: for a registered id, the shipped model of this training seed (the warm-started
            run's own, so that each seed of a family descends from the same seed of its
            source); None: the default seed.

    Raises:
        ValueError: neither a shipped model (of that seed) nor a run directory holding
            ``model.zip``.
    """
    if init_from in gym.registry:
        folder = shipped_model_dir(algo, init_from, seed)
    else:
        folder = Path(init_from)
    if not (folder / MODEL_FILE).is_file():
        which = f" of training seed {seed}" if seed is not None else ""
        raise ValueError(
            f"init_from {init_from!r}: no {MODEL_FILE}{which} in {folder} (train and ship that"
            " model first, or give a train.py run directory)"
        )
    return folder


def prefill(model: Any, venv: Any, steps: int) -> None:
    """Fill an off-policy model's replay buffer with ``steps`` steps of its own policy.

    The policy's stochastic action (SAC) or its action plus the exploration noise (TD3), stored
    as SB3 stores a collected transition (``OffPolicyAlgorithm._store_transition``: the
    unnormalised observations, the terminal observation at an episode end). Used for a warm
    start, so that the first gradient steps see the policy's own behaviour rather than SB3's
    uniform-random warm-up, which drives a trained tracker off its path.
    """
    model._last_obs = venv.reset()
    if getattr(model, "_vec_normalize_env", None) is not None:
        model._last_original_obs = model._vec_normalize_env.get_original_obs()
    low, high = venv.action_space.low, venv.action_space.high
    for _ in range(steps):
        action, _ = model.predict(model._last_obs, deterministic=False)
        if model.action_noise is not None:
            action = np.clip(action + model.action_noise(), low, high)
        new_obs, rewards, dones, infos = venv.step(action)
        model._store_transition(
            model.replay_buffer, model.policy.scale_action(action), new_obs, rewards, dones, infos
        )


def zero_input_weights(policy: Any, columns: np.ndarray, obs_dim: int) -> int:
    """Zero the weights from observation entries ``columns`` in every first layer of ``policy``.

    A first layer is an ``nn.Linear`` fed the observation (``in_features == obs_dim``: actors,
    PPO's value net) or the observation then the action (``obs_dim + action dim``: SB3's
    critics, which concatenate in that order). Returns how many layers were changed.
    """
    import torch

    act_dim = int(np.prod(policy.action_space.shape))
    changed = 0
    with torch.no_grad():
        for module in policy.modules():
            if isinstance(module, torch.nn.Linear) and module.in_features in (
                obs_dim,
                obs_dim + act_dim,
            ):
                module.weight[:, torch.as_tensor(columns, dtype=torch.long)] = 0.0
                changed += 1
    return changed


def warm_start(
    algo: str,
    run: dict[str, Any],
    algo_kwargs: dict[str, Any],
    venv: Any,
    tb_dir: str | None,
    seed: int,
) -> Any:
    """The model ``run["init_from"]`` names, set up to continue on ``venv`` (``init_from``).

    It keeps the source's weights, optimiser states and (SAC) entropy coefficient, and takes this
    run's hyperparameters and seed and an empty replay buffer (pre-filled with ``prefill``
    steps of its own policy if asked). The source's observation statistics, weighted as the
    steps it was trained on, go on updating with this env's observations; entries that never
    varied in the source env (the range readings of a path without obstacles: variance ~1e-9)
    get unit variance, so that they enter the network at their own scale rather than 10^4
    times it, and with ``zero_unseen`` zero weights in every first layer, so that the networks
    start as the source's and learn to use them. A registered id's source is its shipped model
    of this run's seed, in this run's action mode.

    Raises:
        ValueError: no such source, one whose files :class:`baselines.rl.policy.SB3Policy`
            would refuse (another algorithm or training id, a missing or mismatched
            ``obs_norm.npz``, an unreadable ``model.zip``), a network other than the one this
            run asks for, or ``prefill`` for PPO.
    """
    source = init_source(algo, run["init_from"], seed)
    meta = read_metadata(source)
    registered = run["init_from"] if run["init_from"] in gym.registry else None
    check_metadata(meta, source / METADATA_FILE, algo, registered)
    wanted_mode = parse_action_mode((run.get("env_kwargs") or {}).get("action_mode"))
    if model_action_mode(meta) != wanted_mode:
        raise ValueError(
            f"init_from {run['init_from']!r}: {source} was trained with action_mode "
            f"{model_action_mode(meta).name!r}, this run asks for {wanted_mode.name!r}"
        )
    wanted = algo_kwargs.pop("policy_kwargs", None) or {}
    model = load_model(
        algo,
        source / MODEL_FILE,
        env=venv,
        device="cpu",
        tensorboard_log=tb_dir,
        seed=seed,
        verbose=0,
        **algo_kwargs,
    )
    differ = {k: v for k, v in wanted.items() if model.policy_kwargs.get(k) != v}
    if differ:
        raise ValueError(
            f"init_from {run['init_from']!r}: its network has policy_kwargs"
            f" {model.policy_kwargs}, this run asks for {differ}"
        )
    if run.get("prefill") and not hasattr(model, "replay_buffer"):
        raise ValueError(f"prefill is for SAC and TD3, not {algo}")
    _load_norm(venv, source, meta, meta.get("timesteps"))
    if hasattr(venv, "obs_rms"):
        rms = venv.obs_rms
        unseen = rms.var < 1e-6
        rms.var = np.where(unseen, 1.0, rms.var)
        if run.get("zero_unseen"):
            zero_input_weights(model.policy, np.flatnonzero(unseen), int(rms.mean.shape[0]))
    if run.get("prefill"):
        prefill(model, venv, run["prefill"])
    return model


def eval_score(scores: dict[str, float]) -> tuple[float, float]:
    """Rank of an evaluation for ``keep: best`` (lower is better).

    First the share of episodes that collided or ended early (so one evaluation episode ranks
    every failure below every clean run), then the mean sum of the three MSE components of
    eq. 41 (m² + m² + rad²).
    """
    failed = max(scores["collided"], scores["terminated"])
    return failed, scores["mse_x"] + scores["mse_y"] + scores["mse_theta"]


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


def check_checkpoint(folder: Path, args: Args, info: dict[str, Any]) -> None:
    """Refuse to resume from ``folder`` what it was not: another run, or missing files.

    Args:
        folder: a checkpoint folder.
        args: this run's arguments.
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
    needed += [REPLAY_FILE] if args.algo in ("sac", "td3") else []
    for name in needed:
        if not (folder / name).is_file():
            raise ValueError(f"{folder / name}: missing from the checkpoint")
    if info["run"]["normalize"]:
        load_normalization(folder / NORM_FILE)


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


def _write_evaluations(path: Path, rows: list[list[Any]]) -> None:
    text = io.StringIO()
    writer = csv.writer(text)
    writer.writerow(["timesteps", "wall_s", "ep_return", *EVAL_KEYS])
    writer.writerows(rows)
    files.write_text(path, text.getvalue())


def _copy_folder(source: Path, target: Path) -> None:
    """Copy the files of ``source`` into ``target`` (created if needed)."""
    target.mkdir(parents=True, exist_ok=True)
    for path in source.iterdir():
        if path.is_file():
            shutil.copy2(path, target / path.name)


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
        _save_norm(venv, folder / NORM_FILE)
        if isinstance(model, OffPolicyAlgorithm):
            model.save_replay_buffer(folder / REPLAY_FILE)
        if (run_dir / BEST_DIR).is_dir():
            _copy_folder(run_dir / BEST_DIR, folder / BEST_DIR)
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


def _eval_line(step: int, total: int, scores: dict[str, float], elapsed: float, best: bool) -> str:
    failed = max(scores["collided"], scores["terminated"])
    return (
        f"[{elapsed:8.1f} s] step {step}/{total}: MSE x {scores['mse_x']:.3g}, "
        f"y {scores['mse_y']:.3g} m², θ {scores['mse_theta']:.3g} rad², failed {failed:.0%}"
        + (" (best so far)" if best else "")
    )


def _make_callback(
    run_dir: Path,
    venv: Any,
    episodes: list[EvalEpisode],
    run: dict[str, Any],
    progress: Progress,
    clock: Callable[[], float],
    info: dict[str, Any],
    talk: bool,
) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class TrainingCallback(BaseCallback):
        """Evaluations by step count; checkpoints between rollouts and at the end."""

        def __init__(self) -> None:
            super().__init__()
            self.last_checkpoint: int | None = None

        def _on_step(self) -> bool:
            if self.num_timesteps >= progress.next_eval:
                progress.next_eval += run["eval_freq"]
                self.evaluate()
            return True

        def _on_rollout_start(self) -> None:
            if self.num_timesteps >= progress.next_checkpoint:
                while progress.next_checkpoint <= self.num_timesteps:
                    progress.next_checkpoint += run["checkpoint_freq"]
                self.checkpoint()

        def _on_training_end(self) -> None:
            if self.last_checkpoint != self.num_timesteps:
                self.checkpoint()

        def evaluate(self) -> None:
            scores = evaluate_model(self.model, venv, episodes)
            buffer = self.model.ep_info_buffer
            ep_return = float(np.mean([e["r"] for e in buffer])) if buffer else float("nan")
            for key in EVAL_KEYS:
                self.logger.record(f"eval/{key}", scores[key])
            elapsed = clock()
            row = [self.num_timesteps, round(elapsed, 1), ep_return]
            progress.rows.append(row + [scores[k] for k in EVAL_KEYS])
            _write_evaluations(run_dir / EVALUATIONS_FILE, progress.rows)
            score = eval_score(scores)
            best = progress.best is None or score < progress.best
            if best:
                progress.best, progress.best_step = score, self.num_timesteps
                with files.atomic_dir(run_dir / BEST_DIR) as folder:
                    self.model.save(folder / MODEL_FILE)
                    _save_norm(venv, folder / NORM_FILE)
            if talk:
                total = run["timesteps"]
                print(_eval_line(self.num_timesteps, total, scores, elapsed, best), flush=True)

        def checkpoint(self) -> None:
            progress.wall_s = clock()
            folder = save_checkpoint(run_dir, self.model, venv, progress, info)
            self.last_checkpoint = self.num_timesteps
            if talk:
                print(f"[{progress.wall_s:8.1f} s] checkpoint {folder}", flush=True)

    return TrainingCallback()


def _versions() -> dict[str, str]:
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


def _git_commit() -> str | None:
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


def _settings(args: Args) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The hyperparameter file's settings, the run settings and the algorithm's kwargs."""
    settings = load_hyperparams(args.algo, args.env, args.hyperparams)
    run_settings, algo_kwargs = split(settings)
    run = {**_RUN_DEFAULTS, **run_settings}
    if args.timesteps is not None:
        run["timesteps"] = args.timesteps
    if args.n_envs is not None:
        run["n_envs"] = args.n_envs
    if run["keep"] not in ("last", "best"):
        raise ValueError(f"keep must be 'last' or 'best', got {run['keep']!r}")
    if run["eval_on"] not in EVAL_ON:
        raise ValueError(f"eval_on must be one of {EVAL_ON}, got {run['eval_on']!r}")
    if run["keep"] == "best" and run["eval_on"] != "dev":
        raise ValueError(
            "keep: best selects a model, which the benchmark protocol allows on the dev split "
            f"only; set eval_on: dev (got eval_on: {run['eval_on']!r})"
        )
    return settings, run, algo_kwargs


def _new_model(
    args: Args, run: dict[str, Any], algo_kwargs: dict[str, Any], venv: Any, tb_dir: str | None
) -> Any:
    """A fresh model, or the warm start ``init_from`` names."""
    if args.algo == "td3" and "action_noise_std" in run:
        from stable_baselines3.common.noise import NormalActionNoise

        n_act = int(np.prod(venv.action_space.shape))
        algo_kwargs["action_noise"] = NormalActionNoise(
            np.zeros(n_act), np.full(n_act, float(run["action_noise_std"]))
        )
    if "init_from" in run:
        return warm_start(args.algo, run, algo_kwargs, venv, tb_dir, args.seed)
    return algorithm_class(args.algo)(
        "MlpPolicy",
        venv,
        seed=args.seed,
        device="cpu",
        verbose=0,
        tensorboard_log=tb_dir,
        **algo_kwargs,
    )


def _tensorboard_dir(run_dir: Path) -> str | None:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        warnings.warn("tensorboard is not installed: no TensorBoard log", stacklevel=3)
        return None
    return str(run_dir / "tb")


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


def _summary(run_dir: Path, metadata: dict[str, Any], shipped: Path | None) -> str:
    final = metadata["final_metrics"]
    steps = f"{metadata['timesteps']}"
    if metadata["selected_timesteps"] != metadata["timesteps"]:
        steps += f" (kept the model of step {metadata['selected_timesteps']}, keep: best)"
    lines = [
        f"run directory: {run_dir}",
        f"steps: {steps}",
        f"wall time: {metadata['wall_time_s']:.1f} s",
        f"final evaluation ({len(metadata['evaluated_on'])} scenario(s), "
        f"{', '.join(metadata['evaluated_on'])}): "
        + ", ".join(f"{k} {final[k]:.4g}" for k in EVAL_KEYS),
    ]
    if shipped is not None:
        lines.append(f"shipped to: {shipped}")
    return "\n".join(lines)


def main(args: Args) -> dict[str, Any]:
    """Train, write the run directory, and return its metadata (see the module docstring).

    Raises:
        ValueError: bad arguments or settings, a run directory that may not be written into,
            or a checkpoint that does not belong to this run.
    """
    import torch

    _check_args(args)
    torch.set_num_threads(1)
    settings, run, algo_kwargs = _settings(args)
    info = {"algo": args.algo, "env": args.env, "seed": args.seed}
    info |= {"hyperparams": settings, "run": run}
    checkpoint = checkpoint_folder(args.resume) if args.resume is not None else None
    if checkpoint is None:
        run_dir = Path(args.run_dir or f"runs/{args.algo}-{env_name(args.env)}-s{args.seed}")
        prepare_run_dir(run_dir, args.overwrite)
    else:
        run_dir = checkpoint.parent.parent
        if args.run_dir is not None and Path(args.run_dir).resolve() != run_dir.resolve():
            raise ValueError(
                f"checkpoint {checkpoint} belongs to the run directory {run_dir}, not "
                f"{args.run_dir}; a run resumes in its own directory"
            )
        check_checkpoint(checkpoint, args, info)
    episodes = evaluation_episodes(
        args.env,
        run["eval_on"],
        run["eval_episodes"],
        (run.get("env_kwargs") or {}).get("action_mode"),
    )
    tb_dir = _tensorboard_dir(run_dir)
    if checkpoint is not None:
        model, venv, progress = load_checkpoint(checkpoint, args.algo, tb_dir)
        done = int(model.num_timesteps)
    else:
        venv = make_vec_env(
            args.env,
            run["n_envs"],
            args.seed,
            run["normalize"],
            run.get("env_kwargs"),
            run.get("vec_env", "dummy"),
        )
        model = _new_model(args, run, algo_kwargs, venv, tb_dir)
        progress = Progress(next_eval=run["eval_freq"], next_checkpoint=run["checkpoint_freq"])
        done = 0  # a warm start counts anew
    # Everything is loaded: from here on the directory holds a run in progress.
    run_dir.mkdir(parents=True, exist_ok=True)
    marker: dict[str, Any] = {
        "written_by": WRITTEN_BY,
        "status": "running",
        "args": dataclasses.asdict(args),
        "hyperparams": settings,
        "run": run,
        "resumed_from": str(checkpoint) if checkpoint is not None else None,
    }
    files.write_text(run_dir / RUN_FILE, json.dumps(marker, indent=2) + "\n")
    if checkpoint is not None and (checkpoint / BEST_DIR).is_dir():
        with files.atomic_dir(run_dir / BEST_DIR) as folder:
            _copy_folder(checkpoint / BEST_DIR, folder)
    elif (run_dir / BEST_DIR).exists():
        shutil.rmtree(run_dir / BEST_DIR)
    _write_evaluations(run_dir / EVALUATIONS_FILE, progress.rows)  # after a crash: truncated
    start = time.perf_counter() - progress.wall_s

    def clock() -> float:
        return time.perf_counter() - start

    talk = not args.progress
    callback = _make_callback(run_dir, venv, episodes, run, progress, clock, info, talk)
    remaining = run["timesteps"] - done
    if talk:
        print(
            f"training {args.algo} on {args.env} (seed {args.seed}) from step {done} to "
            f"{run['timesteps']}, evaluating every {run['eval_freq']} steps, into {run_dir}",
            flush=True,
        )
    if remaining > 0:
        model.learn(
            remaining,
            callback=callback,
            progress_bar=args.progress,
            reset_num_timesteps=checkpoint is None,
            tb_log_name="run",
        )
    wall = clock()
    trained = int(model.num_timesteps)
    selected = trained
    if run["keep"] == "best" and progress.best_step is not None:
        selected = progress.best_step
        model = load_model(args.algo, run_dir / BEST_DIR / MODEL_FILE, env=venv, device="cpu")
        _load_norm(venv, run_dir / BEST_DIR, {"run": run})

    with files.atomic_path(run_dir / MODEL_FILE) as temporary:
        model.save(temporary)
    _save_norm(venv, run_dir / NORM_FILE)
    final = evaluate_model(model, venv, episodes)
    final.pop("return")
    metadata = {
        "args": dataclasses.asdict(args),
        "hyperparams": settings,
        "run": run,
        "seed": args.seed,
        "timesteps": trained,
        "selected_timesteps": selected,
        "versions": _versions(),
        "git_commit": _git_commit(),
        "wall_time_s": round(wall, 1),
        "final_metrics": final,
        "evaluated_on": sorted({f"{e.scenario}" for e in episodes}),
        "evaluation_seeds": sorted({e.seed for e in episodes}),
        "selected_on": (sorted({e.scenario for e in episodes}) if run["keep"] == "best" else None),
        "resumed_from": marker["resumed_from"],
    }
    text = json.dumps(metadata, indent=2, allow_nan=True) + "\n"
    files.write_text(run_dir / METADATA_FILE, text)
    if progress.rows:
        plot_learning_curve(
            run_dir / EVALUATIONS_FILE, run_dir / CURVE_FILE, f"{args.algo} {args.env}"
        )
    finished = {**marker, "status": "finished"}
    files.write_text(run_dir / RUN_FILE, json.dumps(finished, indent=2) + "\n")
    shipped = ship(run_dir, args.algo, args.env, args.seed) if args.ship else None
    venv.close()
    for env in {id(e.env): e.env for e in episodes}.values():
        env.close()
    print(_summary(run_dir, metadata, shipped), flush=True)
    return metadata
