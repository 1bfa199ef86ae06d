"""Train a Stable-Baselines3 baseline (PPO, SAC or TD3) on a gym-cnc environment.

``python train.py --algo sac --env gym_cnc/Lemniscate-v0 --seed 0`` (see :class:`Args`) does:

1. read the hyperparameters (``baselines/hyperparams/<algo>.yaml``, or ``--hyperparams FILE``);
2. build ``n_envs`` copies of the env (SB3 ``DummyVecEnv``, each in a ``Monitor``), seeded
   ``seed, seed + 1, ...``, wrapped in ``VecNormalize`` for the observations when ``normalize``;
   a fresh model, or a warm start from another (``init_from``, :mod:`baselines.rl.warmstart`);
3. train with a progress bar (with ``--no-progress``, a printed line per evaluation instead),
   logging SB3's statistics and, every ``eval_freq`` steps, the tracking MSE (eq. 41) of the
   deterministic policy on the evaluation episodes
   (:func:`baselines.rl.callbacks.evaluation_episodes`: by default the comparison's dev
   scenarios, never a test one) to TensorBoard (``<run>/tb``) and to ``<run>/evaluations.csv``;
   the best evaluation's model so far goes to ``<run>/best/`` (:mod:`baselines.rl.callbacks`);
4. write the run directory: ``model.zip``, ``obs_norm.npz``, ``metadata.json`` (arguments,
   hyperparameters, seed, package versions, git commit, wall time, final metrics),
   ``evaluations.csv`` and ``learning_curve.png`` (:func:`baselines.rl.curves.plot_curves`);
   with ``--ship``, copy them into ``baselines/models/<algo>/<EnvName>/seed<seed>/`` (that
   seed's folder replaced whole, :func:`baselines.rl.rundir.ship`), where
   ``baselines.make_policy`` finds them; and print a summary.

The run directory is train.py's own, and its files appear whole: :mod:`baselines.rl.rundir`.
Every ``checkpoint_freq`` steps and at the end the whole training state is checkpointed, and
``--resume`` continues from a checkpoint exactly: :mod:`baselines.rl.checkpoint`.

Training is deterministic for a given seed on one machine: torch runs on one CPU thread
(``torch.set_num_threads(1)``, which ``docs/performance.md`` records as never slower here) and
every random draw comes from the seeded algorithm and environments.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines import files
from baselines.rl.callbacks import (
    EVAL_KEYS,
    EVAL_ON,
    evaluate_model,
    evaluation_episodes,
    make_callback,
    write_evaluations,
)
from baselines.rl.checkpoint import Progress, check_checkpoint, checkpoint_folder, load_checkpoint
from baselines.rl.curves import plot_curves
from baselines.rl.hyperparams import ALGOS, algorithm_class, load_hyperparams, split
from baselines.rl.policy import METADATA_FILE, MODEL_FILE, NORM_FILE, RUN_FILE, env_name, load_model
from baselines.rl.rundir import (
    BEST_DIR,
    CURVE_FILE,
    EVALUATIONS_FILE,
    WRITTEN_BY,
    copy_folder,
    git_commit,
    load_norm,
    prepare_run_dir,
    save_norm,
    ship,
    versions,
)
from baselines.rl.warmstart import warm_start
from gym_cnc import cli
from gym_cnc.registration import ENV_IDS

VEC_ENVS: tuple[str, ...] = ("dummy", "numpy")  # the vec_env run key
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


@dataclasses.dataclass
class Args:
    """Command-line arguments of ``train.py``."""

    algo: str = dataclasses.field(default="ppo", metadata={"cli": {"choices": list(ALGOS)}})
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
    """Parse the command line into :class:`Args` (:func:`gym_cnc.cli.parse`)."""
    return cli.parse(
        Args, argv, prog="train.py", description="Train an SB3 baseline on a gym-cnc environment."
    )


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
        check_checkpoint(checkpoint, args.algo, info)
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
            copy_folder(checkpoint / BEST_DIR, folder)
    elif (run_dir / BEST_DIR).exists():
        shutil.rmtree(run_dir / BEST_DIR)
    write_evaluations(run_dir / EVALUATIONS_FILE, progress.rows)  # after a crash: truncated
    start = time.perf_counter() - progress.wall_s

    def clock() -> float:
        return time.perf_counter() - start

    talk = not args.progress
    callback = make_callback(run_dir, venv, episodes, run, progress, clock, info, talk)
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
        load_norm(venv, run_dir / BEST_DIR, {"run": run})

    with files.atomic_path(run_dir / MODEL_FILE) as temporary:
        model.save(temporary)
    save_norm(venv, run_dir / NORM_FILE)
    final = evaluate_model(model, venv, episodes)
    final.pop("return")
    metadata = {
        "args": dataclasses.asdict(args),
        "hyperparams": settings,
        "run": run,
        "seed": args.seed,
        "timesteps": trained,
        "selected_timesteps": selected,
        "versions": versions(),
        "git_commit": git_commit(),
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
        curve = {f"{args.algo} {args.env}": {args.algo: [(run_dir / EVALUATIONS_FILE, True)]}}
        plot_curves(run_dir / CURVE_FILE, curve)
    finished = {**marker, "status": "finished"}
    files.write_text(run_dir / RUN_FILE, json.dumps(finished, indent=2) + "\n")
    shipped = ship(run_dir, args.algo, args.env, args.seed) if args.ship else None
    venv.close()
    for env in {id(e.env): e.env for e in episodes}.values():
        env.close()
    print(_summary(run_dir, metadata, shipped), flush=True)
    return metadata
