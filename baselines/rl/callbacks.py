"""Evaluation during training and the model it selects (``keep: best``), as an SB3 callback.

Every ``eval_freq`` steps :func:`make_callback`'s callback scores the deterministic policy
(:func:`evaluate_model`: the tracking MSE of eq. 41 and more) on the run's evaluation episodes
(:func:`evaluation_episodes`: by default the comparison's dev scenarios, never a test one),
logs it to TensorBoard and appends it to ``<run>/evaluations.csv`` (:func:`write_evaluations`);
the best evaluation's model so far (by :func:`eval_score`) goes to ``<run>/best/``. It also
writes the checkpoints (:func:`baselines.rl.checkpoint.save_checkpoint`) between rollouts and
when training ends.
"""

from __future__ import annotations

import csv
import dataclasses
import io
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines import files
from baselines.rl.checkpoint import Progress, save_checkpoint
from baselines.rl.policy import MODEL_FILE, NORM_FILE
from baselines.rl.rundir import BEST_DIR, EVALUATIONS_FILE, save_norm
from gym_cnc.evaluation import metrics, rollout

EVAL_KEYS: tuple[str, ...] = (
    "mse_x",
    "mse_y",
    "mse_theta",
    "collided",
    "min_clearance",
    "terminated",
)
EVAL_ON: tuple[str, ...] = ("dev", "train")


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
            base, such as ``gym_cnc/RandomTracking-v0``), of those in
            ``baselines.comparison.scenarios.FIRST_DEV_SCENARIOS``, which every shipped model
            was selected on; ``"train"``: reset seeds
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
    from baselines.comparison.scenarios import FIRST_DEV_SCENARIOS, SCENARIOS

    dev = [SCENARIOS[name] for name in FIRST_DEV_SCENARIOS]
    chosen = [s for s in dev if s.base == env_id] or dev
    out = []
    for scenario in chosen:
        env = scenario.make_env(action_mode)
        out += [EvalEpisode(scenario.name, env, seed) for seed in scenario.seeds[:episodes]]
    return out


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


def evaluate_model(model: Any, venv: Any, episodes: list[EvalEpisode]) -> dict[str, float]:
    """Mean :func:`gym_cnc.evaluation.metrics` of the deterministic policy over ``episodes``."""
    policy = _LivePolicy(model, venv)
    runs = [metrics(rollout(e.env, policy, seed=e.seed)) for e in episodes]
    out = {k: float(np.mean([r[k] for r in runs])) for k in runs[0]}
    out["return"] = float("nan")
    return out


def eval_score(scores: dict[str, float]) -> tuple[float, float]:
    """Rank of an evaluation for ``keep: best`` (lower is better).

    First the share of episodes that collided or ended early (so one evaluation episode ranks
    every failure below every clean run), then the mean sum of the three MSE components of
    eq. 41 (m² + m² + rad²).
    """
    failed = max(scores["collided"], scores["terminated"])
    return failed, scores["mse_x"] + scores["mse_y"] + scores["mse_theta"]


def write_evaluations(path: Path, rows: list[list[Any]]) -> None:
    text = io.StringIO()
    writer = csv.writer(text)
    writer.writerow(["timesteps", "wall_s", "ep_return", *EVAL_KEYS])
    writer.writerows(rows)
    files.write_text(path, text.getvalue())


def _eval_line(step: int, total: int, scores: dict[str, float], elapsed: float, best: bool) -> str:
    failed = max(scores["collided"], scores["terminated"])
    return (
        f"[{elapsed:8.1f} s] step {step}/{total}: MSE x {scores['mse_x']:.3g}, "
        f"y {scores['mse_y']:.3g} m², θ {scores['mse_theta']:.3g} rad², failed {failed:.0%}"
        + (" (best so far)" if best else "")
    )


def make_callback(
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
            write_evaluations(run_dir / EVALUATIONS_FILE, progress.rows)
            score = eval_score(scores)
            best = progress.best is None or score < progress.best
            if best:
                progress.best, progress.best_step = score, self.num_timesteps
                with files.atomic_dir(run_dir / BEST_DIR) as folder:
                    self.model.save(folder / MODEL_FILE)
                    save_norm(venv, folder / NORM_FILE)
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
