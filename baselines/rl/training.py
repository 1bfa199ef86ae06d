"""Train a Stable-Baselines3 baseline (PPO, SAC or TD3) on a gym-cnc environment.

``python train.py --algo sac --env gym_cnc/Lemniscate-v0 --seed 0`` (see :class:`Args`) does:

1. read the hyperparameters (``baselines/hyperparams/<algo>.yaml``, or ``--hyperparams FILE``);
2. build ``n_envs`` copies of the env (SB3 ``DummyVecEnv``, each in a ``Monitor``), seeded
   ``seed, seed + 1, ...``, wrapped in ``VecNormalize`` for the observations when ``normalize``;
3. train with a progress bar, logging SB3's statistics and, every ``eval_freq`` steps, the
   tracking MSE (eq. 41) of the deterministic policy on the evaluation episodes
   (:func:`evaluation_episodes`: by default the comparison's dev scenarios, never a test one)
   to TensorBoard (``<run>/tb``) and to ``<run>/evaluations.csv``; checkpoints every
   ``checkpoint_freq`` steps into ``<run>/checkpoints`` (the model, its normalisation
   statistics and, for SAC/TD3, the latest replay buffer, so that ``--resume`` continues
   where it stopped);
4. write the run directory: ``model.zip``, ``obs_norm.npz``, ``metadata.json`` (arguments,
   hyperparameters, seed, package versions, git commit, wall time, final metrics),
   ``evaluations.csv`` and ``learning_curve.png``; with ``--ship``, copy them into
   ``baselines/models/<algo>/<EnvName>/`` where ``baselines.make_policy`` finds them.

Training is deterministic for a given seed on one machine: torch runs on one CPU thread
(``torch.set_num_threads(1)``, which ``docs/paper-notes.md`` §8 records as never slower here) and
every random draw comes from the seeded algorithm and environments.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import platform
import shutil
import subprocess
import time
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import gym_cnc
from baselines.rl.hyperparams import ALGOS, algorithm_class, load_hyperparams, split
from baselines.rl.policy import (
    METADATA_FILE,
    MODEL_FILE,
    NORM_FILE,
    env_name,
    save_normalization,
    shipped_model_dir,
)
from gym_cnc.evaluation import metrics, rollout
from gym_cnc.registration import ENV_IDS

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
BEST_MODEL_FILE = "best_model.zip"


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
    """Output directory; runs/<algo>-<EnvName>-s<seed> if None."""
    resume: str | None = None
    """A checkpoint (.zip under <run>/checkpoints) to continue from, up to --timesteps."""
    ship: bool = False
    """Also copy the result into baselines/models/<algo>/<EnvName>/."""
    overwrite: bool = False
    """Allow writing into a run directory that already holds a model."""
    progress: bool = True
    """Show a progress bar."""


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
    parser.add_argument("--resume", default=None, help="checkpoint .zip to resume from")
    parser.add_argument("--ship", action="store_true", help="copy into baselines/models/")
    parser.add_argument("--overwrite", action="store_true", help="reuse a run directory")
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


def make_vec_env(
    env_id: str, n_envs: int, seed: int, normalize: bool, env_kwargs: dict[str, Any] | None = None
) -> Any:
    """``n_envs`` Monitor-wrapped copies in a DummyVecEnv, optionally VecNormalize-d."""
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


def evaluation_episodes(env_id: str, eval_on: str, episodes: int) -> list[EvalEpisode]:
    """The episodes a run is evaluated on (and, with ``keep: best``, selected on).

    Args:
        env_id: the training id.
        eval_on: ``"dev"``: the first ``episodes`` seeds of every dev scenario of the comparison
            whose ``base`` is ``env_id`` (every dev scenario for an id that is no scenario's
            base, such as ``gym_cnc/RandomTracking-v0``); ``"train"``: reset seeds
            0 … ``episodes`` - 1 of ``env_id`` itself.
        episodes: episodes per scenario.

    Raises:
        ValueError: an unknown ``eval_on``.
    """
    if eval_on == "train":
        env = gym.make(env_id)
        return [EvalEpisode(env_id, env, seed) for seed in range(episodes)]
    if eval_on != "dev":
        raise ValueError(f"eval_on must be one of {EVAL_ON}, got {eval_on!r}")
    from baselines.comparison.scenarios import DEV_SCENARIOS, SCENARIOS

    dev = [SCENARIOS[name] for name in DEV_SCENARIOS]
    chosen = [s for s in dev if s.base == env_id] or dev
    out = []
    for scenario in chosen:
        env = scenario.make_env()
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
    if hasattr(venv, "obs_rms"):
        rms = venv.obs_rms
        save_normalization(path, rms.mean, rms.var, venv.clip_obs, venv.epsilon)


def _load_norm(venv: Any, path: Path, count: float | None = None) -> None:
    """Restore saved observation statistics; ``count`` weighs them against new data."""
    if hasattr(venv, "obs_rms") and path.is_file():
        with np.load(path) as data:
            venv.obs_rms.mean = data["mean"].copy()
            venv.obs_rms.var = data["var"].copy()
        if count is not None:
            venv.obs_rms.count = float(count)


def init_source(algo: str, init_from: str) -> Path:
    """The model directory ``init_from`` names: a registered id's shipped model, or a folder.

    Raises:
        ValueError: neither a shipped model nor a run directory holding ``model.zip``.
    """
    folder = shipped_model_dir(algo, init_from) if init_from in gym.registry else Path(init_from)
    if not (folder / MODEL_FILE).is_file():
        raise ValueError(
            f"init_from {init_from!r}: no {MODEL_FILE} in {folder} (train and ship that model"
            " first, or give a train.py run directory)"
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
    cls: Any,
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
    start as the source's and learn to use them.

    Raises:
        ValueError: no such source, a network other than the one this run asks for, or
            ``prefill`` for PPO.
    """
    source = init_source(algo, run["init_from"])
    wanted = algo_kwargs.pop("policy_kwargs", None) or {}
    model = cls.load(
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
    meta = source / METADATA_FILE
    steps = json.loads(meta.read_text()).get("timesteps") if meta.is_file() else None
    _load_norm(venv, source / NORM_FILE, steps)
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


def _make_callback(
    run_dir: Path, venv: Any, episodes: list[EvalEpisode], run: dict[str, Any], start: float
) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    class TrainingCallback(BaseCallback):
        """Evaluation (tracking MSE to TensorBoard and CSV) and checkpoints, by step count."""

        def __init__(self) -> None:
            super().__init__()
            self.next_eval = 0
            self.next_checkpoint = run["checkpoint_freq"]
            self.csv_path = run_dir / "evaluations.csv"
            self.best: tuple[float, float] | None = None
            self.best_step: int | None = None

        def _on_training_start(self) -> None:
            self.next_eval = self.num_timesteps + run["eval_freq"]
            self.next_checkpoint = self.num_timesteps + run["checkpoint_freq"]
            if not self.csv_path.is_file():
                with open(self.csv_path, "w", newline="") as f:
                    csv.writer(f).writerow(["timesteps", "wall_s", "ep_return", *EVAL_KEYS])

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_eval:
                self.next_eval += run["eval_freq"]
                self.evaluate()
            if self.num_timesteps >= self.next_checkpoint:
                self.next_checkpoint += run["checkpoint_freq"]
                self.checkpoint()
            return True

        def evaluate(self) -> None:
            scores = evaluate_model(self.model, venv, episodes)
            buffer = self.model.ep_info_buffer
            ep_return = float(np.mean([e["r"] for e in buffer])) if buffer else float("nan")
            for key in EVAL_KEYS:
                self.logger.record(f"eval/{key}", scores[key])
            with open(self.csv_path, "a", newline="") as f:
                row = [self.num_timesteps, round(time.perf_counter() - start, 1), ep_return]
                csv.writer(f).writerow(row + [scores[k] for k in EVAL_KEYS])
            score = eval_score(scores)
            if self.best is None or score < self.best:
                self.best, self.best_step = score, self.num_timesteps
                self.model.save(run_dir / BEST_MODEL_FILE)
                _save_norm(venv, run_dir / f"best_{NORM_FILE}")

        def checkpoint(self) -> None:
            folder = run_dir / "checkpoints"
            folder.mkdir(exist_ok=True)
            stem = f"model_{self.num_timesteps}_steps"
            self.model.save(folder / f"{stem}.zip")
            _save_norm(venv, folder / f"{stem}_{NORM_FILE}")
            if isinstance(self.model, OffPolicyAlgorithm):
                self.model.save_replay_buffer(folder / "replay_buffer.pkl")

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


def plot_learning_curve(csv_path: Path, out: Path, title: str) -> None:
    """Tracking MSE per component and mean episode return against training steps (PNG)."""
    import matplotlib.pyplot as plt

    from gym_cnc.rendering import save_figure

    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return
    steps = np.array([float(r["timesteps"]) for r in rows])
    fig, (ax_mse, ax_ret) = plt.subplots(1, 2, figsize=(9, 3.2), layout="constrained")
    for key, label in (("mse_x", "x [m²]"), ("mse_y", "y [m²]"), ("mse_theta", "θ [rad²]")):
        ax_mse.semilogy(steps, [max(float(r[key]), 1e-8) for r in rows], label=label)
    ax_mse.set(xlabel="environment steps", ylabel="tracking MSE (eq. 41)", title=title)
    ax_mse.legend(fontsize=8)
    ax_ret.plot(steps, [float(r["ep_return"]) for r in rows])
    ax_ret.set(xlabel="environment steps", ylabel="mean training episode return")
    save_figure(fig, out)
    plt.close(fig)


def main(args: Args) -> dict[str, Any]:
    """Train, write the run directory, and return its metadata (see the module docstring)."""
    import torch

    _check_args(args)
    torch.set_num_threads(1)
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
    run_dir = Path(args.run_dir or f"runs/{args.algo}-{env_name(args.env)}-s{args.seed}")
    if args.resume is None and (run_dir / MODEL_FILE).exists() and not args.overwrite:
        raise ValueError(f"{run_dir} already holds a model; pass --overwrite or --run-dir")
    if args.resume is None and run_dir.exists() and args.overwrite:
        shutil.rmtree(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)

    venv = make_vec_env(args.env, run["n_envs"], args.seed, run["normalize"], run.get("env_kwargs"))
    episodes = evaluation_episodes(args.env, run["eval_on"], run["eval_episodes"])
    cls = algorithm_class(args.algo)
    try:
        import tensorboard  # noqa: F401

        tb_dir: str | None = str(run_dir / "tb")
    except ImportError:
        warnings.warn("tensorboard is not installed: no TensorBoard log", stacklevel=2)
        tb_dir = None
    if args.resume is not None:
        checkpoint = Path(args.resume)
        if not checkpoint.is_file():
            raise ValueError(f"checkpoint not found: {checkpoint}")
        _load_norm(venv, checkpoint.with_name(f"{checkpoint.stem}_{NORM_FILE}"))
        model = cls.load(checkpoint, env=venv, device="cpu", tensorboard_log=tb_dir)
        buffer = checkpoint.parent / "replay_buffer.pkl"
        if hasattr(model, "replay_buffer") and buffer.is_file():
            model.load_replay_buffer(buffer)
    else:
        if args.algo == "td3" and "action_noise_std" in run:
            from stable_baselines3.common.noise import NormalActionNoise

            n_act = int(np.prod(venv.action_space.shape))
            algo_kwargs["action_noise"] = NormalActionNoise(
                np.zeros(n_act), np.full(n_act, float(run["action_noise_std"]))
            )
        if "init_from" in run:
            model = warm_start(cls, args.algo, run, algo_kwargs, venv, tb_dir, args.seed)
        else:
            model = cls(
                "MlpPolicy",
                venv,
                seed=args.seed,
                device="cpu",
                verbose=0,
                tensorboard_log=tb_dir,
                **algo_kwargs,
            )
    start = time.perf_counter()
    callback = _make_callback(run_dir, venv, episodes, run, start)
    done = model.num_timesteps if args.resume is not None else 0  # a warm start counts anew
    remaining = run["timesteps"] - done
    if remaining > 0:
        model.learn(
            remaining,
            callback=callback,
            progress_bar=args.progress,
            reset_num_timesteps=args.resume is None,
            tb_log_name="run",
        )
    wall = time.perf_counter() - start
    trained = int(model.num_timesteps)
    selected = trained
    if run["keep"] == "best" and callback.best_step is not None:
        selected = callback.best_step
        model = cls.load(run_dir / BEST_MODEL_FILE, env=venv, device="cpu")
        _load_norm(venv, run_dir / f"best_{NORM_FILE}")

    model.save(run_dir / MODEL_FILE)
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
    }
    (run_dir / METADATA_FILE).write_text(json.dumps(metadata, indent=2, allow_nan=True) + "\n")
    csv_path = run_dir / "evaluations.csv"
    if csv_path.is_file():
        plot_learning_curve(csv_path, run_dir / "learning_curve.png", f"{args.algo} {args.env}")
    if args.ship:
        target = shipped_model_dir(args.algo, args.env)
        target.mkdir(parents=True, exist_ok=True)
        for name in (MODEL_FILE, NORM_FILE, METADATA_FILE, "evaluations.csv", "learning_curve.png"):
            if (run_dir / name).is_file():
                shutil.copy2(run_dir / name, target / name)
    venv.close()
    for env in {id(e.env): e.env for e in episodes}.values():
        env.close()
    return metadata
