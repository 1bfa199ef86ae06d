"""A trained Stable-Baselines3 model behind the scripted policies' ``predict`` interface.

A model directory (written by ``train.py``, shipped under ``baselines/models/<algo>/<EnvName>/``)
holds ``model.zip`` (the SB3 model), ``obs_norm.npz`` (the observation normalisation statistics,
when training normalised observations) and ``metadata.json`` (how it was trained).
:class:`SB3Policy` normalises each raw observation exactly as SB3's ``VecNormalize`` did during
training, then calls the model's ``predict``.

**Training seeds.** ``baselines/models/<algo>/<EnvName>/`` holds the default model (its
``metadata.json`` names its training seed) and ``seed<K>/`` beside it any other seed's; the
comparison runs every seed there is (:func:`train_seeds`), and ``make_policy`` loads the default
unless given ``train_seed=K``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.rl.hyperparams import ALGOS, algorithm_class

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
MODEL_FILE = "model.zip"
NORM_FILE = "obs_norm.npz"
METADATA_FILE = "metadata.json"


def env_name(env_id: str) -> str:
    """The directory name of an env id: ``gym_cnc/Square-v0`` -> ``Square-v0``."""
    return env_id.split("/")[-1]


def shipped_model_dir(algo: str, env_id: str, train_seed: int | None = None) -> Path:
    """Where the shipped ``algo`` model trained on ``env_id`` lives (it may not exist).

    Args:
        algo: ``ppo``, ``sac`` or ``td3``.
        env_id: the training id.
        train_seed: a training seed; None for the default model.
    """
    root = MODELS_DIR / algo / env_name(env_id)
    if train_seed is None or _metadata_seed(root) == train_seed:
        return root
    return root / f"seed{train_seed}"


def _metadata_seed(model_dir: Path) -> int | None:
    meta = model_dir / METADATA_FILE
    if not (model_dir / MODEL_FILE).is_file() or not meta.is_file():
        return None
    seed = json.loads(meta.read_text()).get("seed")
    return int(seed) if seed is not None else None


def train_seeds(algo: str, env_id: str) -> tuple[int, ...]:
    """The training seeds of the shipped ``algo`` models trained on ``env_id``, ascending."""
    root = MODELS_DIR / algo / env_name(env_id)
    seeds = {_metadata_seed(root)}
    for folder in root.glob("seed*"):
        if folder.name[4:].isdigit() and (folder / MODEL_FILE).is_file():
            seeds.add(int(folder.name[4:]))
    return tuple(sorted(s for s in seeds if s is not None))


def save_normalization(
    path: Path, mean: np.ndarray, var: np.ndarray, clip: float, eps: float
) -> None:
    """Write VecNormalize's observation statistics as plain arrays (no pickle)."""
    np.savez(path, mean=mean, var=var, clip=np.float64(clip), epsilon=np.float64(eps))


class SB3Policy:
    """A trained PPO/SAC/TD3 model with SB3's ``predict``.

    Args:
        model_dir: a directory holding ``model.zip`` (and ``obs_norm.npz`` if normalised).
        algo: one of ``ppo``, ``sac``, ``td3``; read from ``metadata.json`` when None.
        observation_space: the space the policy will see; a model trained on another shape
            is refused.

    Raises:
        ValueError: missing files, an unknown algorithm, or an observation space mismatch.
    """

    def __init__(
        self,
        model_dir: str | Path,
        algo: str | None = None,
        observation_space: gym.spaces.Space[Any] | None = None,
    ) -> None:
        self.model_dir = Path(model_dir)
        model_file = self.model_dir / MODEL_FILE
        if not model_file.is_file():
            raise ValueError(f"no trained model at {model_file}")
        meta_file = self.model_dir / METADATA_FILE
        self.metadata: dict[str, Any] = (
            json.loads(meta_file.read_text()) if meta_file.is_file() else {}
        )
        algo = algo or self.metadata.get("args", {}).get("algo")
        if algo not in ALGOS:
            raise ValueError(f"unknown algorithm {algo!r} for {model_file}; valid: {ALGOS}")
        self.algo: str = algo
        self.model = algorithm_class(algo).load(model_file, device="cpu")
        trained = self.model.observation_space
        if observation_space is not None and (
            getattr(observation_space, "shape", None) != trained.shape
        ):
            raise ValueError(
                f"the model at {self.model_dir} was trained on observations of shape "
                f"{trained.shape}, but this environment's are {observation_space.shape}"
            )
        norm_file = self.model_dir / NORM_FILE
        self._norm: tuple[np.ndarray, np.ndarray, float] | None = None
        if norm_file.is_file():
            with np.load(norm_file) as data:
                scale = 1.0 / np.sqrt(data["var"] + float(data["epsilon"]))
                self._norm = (data["mean"].astype(np.float64), scale, float(data["clip"]))

    def normalize(self, observation: np.ndarray) -> np.ndarray:
        """The observation as the network saw it in training (VecNormalize's formula)."""
        obs = np.asarray(observation, dtype=np.float64)
        if self._norm is None:
            return obs.astype(np.float32)
        mean, scale, clip = self._norm
        return np.clip((obs - mean) * scale, -clip, clip).astype(np.float32)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Any]:
        """SB3's ``predict`` on the normalised observation (a single one or a batch)."""
        action, _ = self.model.predict(
            self.normalize(observation), state=state, deterministic=deterministic
        )
        return action, state


def load_policy(
    algo: str,
    env: gym.Env[Any, Any],
    path: str | Path | None = None,
    trained_on: str | None = None,
    train_seed: int | None = None,
) -> SB3Policy:
    """The shipped ``algo`` model for ``env``'s id, or the one at ``path``.

    Args:
        algo: ``ppo``, ``sac`` or ``td3``.
        env: the environment it will act in (its spec id picks the shipped model).
        path: a model directory written by ``train.py``; overrides the shipped one.
        trained_on: use the shipped model trained on this env id instead of ``env``'s
            (e.g. ``gym_cnc/RandomTracking-v0`` to test generalisation).
        train_seed: the shipped model of this training seed; None for the default one.

    Raises:
        ValueError: no shipped model for that id or seed (the message lists those there are).
    """
    if path is None:
        env_id = trained_on or (env.spec.id if env.spec is not None else "")
        model_dir = shipped_model_dir(algo, env_id, train_seed)
        if not (model_dir / MODEL_FILE).is_file():
            shipped = sorted(p.parent.name for p in (MODELS_DIR / algo).glob(f"*/{MODEL_FILE}"))
            if train_seed is not None and env_name(env_id) in shipped:
                seeds = ", ".join(str(k) for k in train_seeds(algo, env_id))
                raise ValueError(
                    f"no shipped {algo} model for {env_id!r} with training seed {train_seed}; "
                    f"shipped seeds: {seeds}"
                )
            raise ValueError(
                f"no shipped {algo} model for {env_id!r}; shipped: {', '.join(shipped) or 'none'}"
                " (train one with train.py and pass path=)"
            )
    else:
        model_dir = Path(path)
    return SB3Policy(model_dir, algo=algo, observation_space=env.observation_space)
