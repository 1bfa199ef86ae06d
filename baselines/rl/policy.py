"""A trained Stable-Baselines3 model behind the scripted policies' ``predict`` interface.

A model directory (a ``train.py`` run directory, or a shipped one) holds ``model.zip`` (the SB3
model), ``obs_norm.npz`` (the observation normalisation statistics, when training normalised
observations) and ``metadata.json`` (how it was trained). :class:`SB3Policy` normalises each raw
observation exactly as SB3's ``VecNormalize`` did during training, then calls the model's
``predict``. It refuses, naming the file, a directory whose files disagree with each other or
with what was asked: a ``model.zip`` that is no readable zip of that algorithm, a metadata
algorithm or env id other than the expected one, a missing ``obs_norm.npz`` where the metadata
says the run normalised, statistics of another shape than the model's observations, and a
``train.py`` run that has not finished (its ``run.json`` says so).

**Training seeds.** The model of training seed ``k`` lives in
``baselines/models/<algo>/<EnvName>/seed<k>/``; the comparison runs every seed there is
(:func:`train_seeds`). ``make_policy(algo, env)`` loads the *default* seed,
:func:`default_train_seed`, chosen by a rule on the dev split (never a test scenario): among the
seeds whose final evaluation (``final_metrics`` in ``metadata.json``) was on the dev scenarios
(``run.eval_on`` ``dev``, which ``evaluated_on`` lists), the first by
:func:`baselines.rl.callbacks.eval_score` (share of failed episodes, then the MSE sum of eq. 41),
ties to the lowest seed; a seed not evaluated on dev is eligible only if none is, ranked the
same way. ``make_policy(..., train_seed=k)`` loads seed ``k``.
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path
from typing import Any, BinaryIO

import gymnasium as gym
import numpy as np

from baselines.rl.hyperparams import ALGOS, algorithm_class
from gym_cnc.actions import ActionMode, parse_action_mode

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
MODEL_FILE = "model.zip"
NORM_FILE = "obs_norm.npz"
METADATA_FILE = "metadata.json"
# Written by train.py when a run starts ("status": "running") and when it ends ("finished").
RUN_FILE = "run.json"
SEED_PREFIX = "seed"


def env_name(env_id: str) -> str:
    """The directory name of an env id: ``gym_cnc/Square-v0`` -> ``Square-v0``."""
    return env_id.split("/")[-1]


def _family_dir(algo: str, env_id: str, models_dir: Path | None) -> Path:
    return (MODELS_DIR if models_dir is None else models_dir) / algo / env_name(env_id)


def seed_folders(family: Path) -> dict[int, Path]:
    """The ``seed<k>/`` folders of ``family`` (``<models>/<algo>/<EnvName>``) holding a model."""
    out = {}
    for folder in family.glob(f"{SEED_PREFIX}*"):
        digits = folder.name[len(SEED_PREFIX) :]
        if digits.isdigit() and (folder / MODEL_FILE).is_file():
            out[int(digits)] = folder
    return dict(sorted(out.items()))


def read_metadata(model_dir: Path) -> dict[str, Any]:
    """``model_dir/metadata.json``, or ``{}`` where there is none.

    Raises:
        ValueError: the file is not a JSON object, its ``args``, ``run`` or
            ``run.env_kwargs`` is not an object, or ``run.env_kwargs.action_mode`` is no action
            mode (the message names the file).
    """
    path = model_dir / METADATA_FILE
    if not path.is_file():
        return {}
    meta = read_json(path)
    # Readers call meta.get("run", {}).get(...): a list there used to raise AttributeError.
    for key in ("args", "run"):
        if key in meta and not isinstance(meta[key], dict):
            raise ValueError(
                f"{path}: {key!r} must be a JSON object, got {type(meta[key]).__name__}"
            )
    env_kwargs = meta.get("run", {}).get("env_kwargs")
    if env_kwargs is not None and not isinstance(env_kwargs, dict):
        raise ValueError(
            f"{path}: 'run.env_kwargs' must be a JSON object, got {type(env_kwargs).__name__}"
        )
    try:
        model_action_mode(meta)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{path}: 'run.env_kwargs.action_mode': {error}") from None
    return meta


def read_json(path: Path) -> dict[str, Any]:
    """The JSON object in ``path``.

    Raises:
        ValueError: the file is not a JSON object (the message names it).
    """
    try:
        meta = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{path}: not valid JSON ({error})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(meta).__name__}")
    return meta


def evaluated_on_dev(meta: dict[str, Any]) -> bool:
    """Whether a run's final evaluation (``final_metrics``) was on the dev split."""
    run = meta.get("run")
    return (
        isinstance(run, dict)
        and run.get("eval_on") == "dev"
        and bool(meta.get("evaluated_on"))
        and isinstance(meta.get("final_metrics"), dict)
    )


def rank_seeds(folders: dict[int, Path]) -> list[int]:
    """The seeds of ``folders`` (seed -> model directory), best first by the default rule.

    See the module docstring: dev-evaluated seeds first, each group by
    :func:`baselines.rl.callbacks.eval_score` of its ``final_metrics`` (a NaN counts as the
    worst), ties to the lower seed; a seed without metadata or final metrics comes last.
    """
    from baselines.rl.callbacks import eval_score

    def key(seed: int) -> tuple[bool, float, float, int]:
        meta = read_metadata(folders[seed])
        final = meta.get("final_metrics")
        try:
            failed, mse = eval_score(final)  # type: ignore[arg-type]
        except (KeyError, TypeError):
            failed, mse = math.inf, math.inf
        worst = [math.inf if math.isnan(v) else v for v in (failed, mse)]
        return (not evaluated_on_dev(meta), worst[0], worst[1], seed)

    return sorted(folders, key=key)


def train_seeds(algo: str, env_id: str, models_dir: Path | None = None) -> tuple[int, ...]:
    """The training seeds of the shipped ``algo`` models trained on ``env_id``, ascending."""
    return tuple(seed_folders(_family_dir(algo, env_id, models_dir)))


def default_train_seed(algo: str, env_id: str, models_dir: Path | None = None) -> int:
    """The training seed of the default shipped ``algo`` model for ``env_id`` (module docstring).

    Raises:
        ValueError: no model of any seed is shipped for that id.
    """
    family = _family_dir(algo, env_id, models_dir)
    folders = seed_folders(family)
    if not folders:
        raise ValueError(
            f"no shipped {algo} model for {env_id!r}: no {SEED_PREFIX}<k>/ in {family}"
        )
    return rank_seeds(folders)[0]


def shipped_model_dir(
    algo: str, env_id: str, train_seed: int | None = None, models_dir: Path | None = None
) -> Path:
    """Where the shipped ``algo`` model trained on ``env_id`` lives (it may not exist).

    Args:
        algo: ``ppo``, ``sac`` or ``td3``.
        env_id: the training id.
        train_seed: a training seed; None for the default one (:func:`default_train_seed`, or
            seed 0 where none is shipped).
        models_dir: the models' root; :data:`MODELS_DIR` if None.
    """
    family = _family_dir(algo, env_id, models_dir)
    if train_seed is None:
        folders = seed_folders(family)
        train_seed = rank_seeds(folders)[0] if folders else 0
    return family / f"{SEED_PREFIX}{train_seed}"


def save_normalization(
    path: Path | BinaryIO, mean: np.ndarray, var: np.ndarray, clip: float, eps: float
) -> None:
    """Write VecNormalize's observation statistics as plain arrays (no pickle).

    ``path`` may be a file name or an open binary file (so that it can be written atomically).
    """
    np.savez(path, mean=mean, var=var, clip=np.float64(clip), epsilon=np.float64(eps))


def load_normalization(path: Path, shape: tuple[int, ...] | None = None) -> dict[str, Any]:
    """The statistics :func:`save_normalization` wrote: ``mean``, ``var``, ``clip``, ``epsilon``.

    Args:
        path: an ``obs_norm.npz``.
        shape: the observation shape they must have; not checked if None.

    Raises:
        ValueError: no such file, not such a file, or statistics of another shape (the message
            names the file).
    """
    if not path.is_file():
        raise ValueError(f"{path}: no such file (the observation normalisation statistics)")
    try:
        with np.load(path, allow_pickle=False) as data:
            out = {
                k: np.array(data[k], dtype=np.float64) for k in ("mean", "var", "clip", "epsilon")
            }
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as error:
        raise ValueError(
            f"{path}: not normalisation statistics written by train.py ({error})"
        ) from None
    # Readable but wrong numbers (a negative variance, a NaN clip) gave NaN observations.
    if out["clip"].shape != () or out["epsilon"].shape != ():
        raise ValueError(f"{path}: 'clip' and 'epsilon' must be single numbers")
    if not (np.isfinite(out["mean"]).all() and np.isfinite(out["var"]).all()):
        raise ValueError(f"{path}: 'mean' and 'var' must be finite")
    if (out["var"] < 0).any() or not (out["clip"] > 0 and out["epsilon"] >= 0):
        raise ValueError(
            f"{path}: expected var >= 0, clip > 0 and epsilon >= 0, got clip {out['clip']} "
            f"and epsilon {out['epsilon']}"
        )
    if shape is not None and (out["mean"].shape != shape or out["var"].shape != shape):
        raise ValueError(
            f"{path}: statistics of shape {out['mean'].shape}, but the model's observations "
            f"have shape {shape}"
        )
    return out


def load_model(algo: str, path: Path, **kwargs: Any) -> Any:
    """``algorithm_class(algo).load(path, **kwargs)``, refusing a file that is no such model.

    Raises:
        ValueError: no such file, not a (complete) zip archive, or no SB3 ``algo`` model in it
            (the message names the file).
    """
    if not path.is_file():
        raise ValueError(f"no trained model at {path}")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path}: not a zip archive (a truncated file, or no SB3 model)")
    try:
        with zipfile.ZipFile(path) as archive:
            damaged = archive.testzip()
            names = set(archive.namelist())
    except (zipfile.BadZipFile, OSError, EOFError) as error:
        raise ValueError(f"{path}: damaged zip archive ({error})") from None
    if damaged is not None:
        raise ValueError(f"{path}: damaged zip archive (bad CRC in {damaged!r})")
    if not {"data", "policy.pth"} <= names:
        raise ValueError(
            f"{path}: not a complete Stable-Baselines3 model (no 'data' and 'policy.pth' in the"
            " archive: a truncated file, or a zip of something else)"
        )
    saved = _saved_algorithm(path)
    if saved is not None and saved != algo:
        raise ValueError(f"{path}: a {saved} model (by its policy class), not a {algo} model")
    try:
        return algorithm_class(algo).load(path, **kwargs)
    except (
        AssertionError,
        AttributeError,  # a policy of another algorithm: "... has no attribute 'actor'"
        KeyError,
        ValueError,
        RuntimeError,
        EOFError,
        TypeError,
    ) as error:
        raise ValueError(f"{path}: cannot be loaded as a {algo} model ({error})") from None


# The module of each algorithm's policy classes, as SB3 records it in a model's "data".
_POLICY_MODULES = {
    "stable_baselines3.common.policies": "ppo",
    "stable_baselines3.sac.policies": "sac",
    "stable_baselines3.td3.policies": "td3",
}


def _saved_algorithm(path: Path) -> str | None:
    """The algorithm whose policy class a model zip names; None where it names no known one."""
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
        module = data["policy_class"]["__module__"]
    except (KeyError, TypeError, ValueError, OSError, zipfile.BadZipFile):
        return None  # SB3's own load says what is wrong
    return _POLICY_MODULES.get(module)


def check_metadata(meta: dict[str, Any], where: Path, algo: str, env_id: str | None) -> None:
    """Refuse a model directory's metadata that names another algorithm or training id.

    Raises:
        ValueError: ``args.algo`` is not ``algo``, or ``env_id`` is given and ``args.env`` is
            not it (the message names ``where``).
    """
    args = meta.get("args", {}) if isinstance(meta.get("args"), dict) else {}
    if "algo" in args and args["algo"] != algo:
        raise ValueError(f"{where}: a {args['algo']} model, not {algo}")
    if env_id is not None and "env" in args and args["env"] != env_id:
        raise ValueError(
            f"{where}: trained on {args['env']!r}, not {env_id!r} (to use it on another env, "
            f"say what it was trained on: trained_on={args['env']!r})"
        )


class SB3Policy:
    """A trained PPO/SAC/TD3 model with SB3's ``predict``.

    Args:
        model_dir: a directory holding ``model.zip`` (and ``obs_norm.npz`` if normalised).
        algo: one of ``ppo``, ``sac``, ``td3``; read from ``metadata.json`` when None.
        observation_space: the space the policy will see; a model trained on another shape
            is refused.
        env_id: the id the model must have been trained on (``metadata.json``'s ``args.env``);
            not checked if None.

    Raises:
        ValueError: missing or unreadable files, an unknown algorithm, metadata naming another
            algorithm or env id, an unfinished run, or an observation space mismatch; each
            message names the file.
    """

    def __init__(
        self,
        model_dir: str | Path,
        algo: str | None = None,
        observation_space: gym.spaces.Space[Any] | None = None,
        env_id: str | None = None,
    ) -> None:
        self.model_dir = Path(model_dir)
        model_file = self.model_dir / MODEL_FILE
        if not model_file.is_file():
            raise ValueError(f"no trained model at {model_file}")
        run_file = self.model_dir / RUN_FILE
        if run_file.is_file() and read_json(run_file).get("status") != "finished":
            raise ValueError(
                f"{run_file}: this train.py run has not finished (resume it or train again)"
            )
        self.metadata: dict[str, Any] = read_metadata(self.model_dir)
        meta_file = self.model_dir / METADATA_FILE
        algo = algo or self.metadata.get("args", {}).get("algo")  # read_metadata: a dict
        if algo not in ALGOS:
            raise ValueError(f"unknown algorithm {algo!r} for {model_file}; valid: {ALGOS}")
        check_metadata(self.metadata, meta_file, algo, env_id)
        self.algo: str = algo
        self.model = load_model(algo, model_file, device="cpu")
        trained = self.model.observation_space
        if observation_space is not None and (
            getattr(observation_space, "shape", None) != trained.shape
        ):
            raise ValueError(
                f"the model at {self.model_dir} was trained on observations of shape "
                f"{trained.shape}, but this environment's are {observation_space.shape}"
            )
        norm_file = self.model_dir / NORM_FILE
        normalized = self.metadata.get("run", {}).get("normalize")
        if normalized and not norm_file.is_file():
            raise ValueError(
                f"{norm_file}: missing, but {meta_file} says the run normalised its observations"
            )
        self._norm: tuple[np.ndarray, np.ndarray, float] | None = None
        if norm_file.is_file() and normalized is not False:
            stats = load_normalization(norm_file, trained.shape)
            scale = 1.0 / np.sqrt(stats["var"] + float(stats["epsilon"]))
            self._norm = (stats["mean"], scale, float(stats["clip"]))

    @property
    def action_mode(self) -> ActionMode:
        """What the model's actions mean (``gym_cnc.actions``): the ``action_mode`` of its
        training copies (``metadata.json``'s ``run.env_kwargs``), torques if it names none."""
        return model_action_mode(self.metadata)

    def check_env(self, env: gym.Env[Any, Any]) -> None:
        """Refuse an env whose actions mean something else than the model's.

        Raises:
            ValueError: naming the model's and the env's action modes and how to make the env.
        """
        mode = getattr(env.unwrapped, "action_mode", None)
        if mode is None or mode == self.action_mode:
            return
        raise ValueError(
            f"the model at {self.model_dir} was trained with action_mode "
            f"{self.action_mode.to_dict()}, but this environment's is {mode.to_dict()}; make it "
            f"with gym.make(id, action_mode={self.action_mode.name!r})"
        )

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


def model_action_mode(metadata: dict[str, Any]) -> ActionMode:
    """The action mode a run's training copies used (``run.env_kwargs.action_mode``)."""
    env_kwargs = metadata.get("run", {}).get("env_kwargs") or {}
    return parse_action_mode(env_kwargs.get("action_mode"))


def load_policy(
    algo: str,
    env: gym.Env[Any, Any],
    path: str | Path | None = None,
    trained_on: str | None = None,
    train_seed: int | None = None,
) -> SB3Policy:
    """The shipped ``algo`` model for ``env``'s id, or the one at ``path``.

    The model's ``metadata.json`` must name ``algo`` and the training id that was asked for:
    ``trained_on`` where given; else, for a shipped model, ``env``'s id (whose folder was
    read). A directory given as ``path`` is the caller's choice of model, which may have been
    trained on any id (a ``RandomTracking-v0`` run evaluated on a paper env, a paper model on a
    comparison scenario made from ``Tracking-v0``): its training id is checked only against
    ``trained_on``, when given.

    Args:
        algo: ``ppo``, ``sac`` or ``td3``.
        env: the environment it will act in (its spec id picks the shipped model).
        path: a model directory written by ``train.py``; overrides the shipped one.
        trained_on: use the shipped model trained on this env id instead of ``env``'s
            (e.g. ``gym_cnc/RandomTracking-v0`` to test generalisation).
        train_seed: the shipped model of this training seed; None for the default one
            (:func:`default_train_seed`).

    Raises:
        ValueError: no shipped model for that id or seed (the message lists those there are),
            or a model directory :class:`SB3Policy` refuses.
    """
    env_id = trained_on
    if path is None:
        env_id = env_id or (env.spec.id if env.spec is not None else None)
        if env_id is None:
            raise ValueError("the env has no spec id: pass trained_on= or path=")
        seeds = train_seeds(algo, env_id)
        if not seeds:
            shipped = sorted({p.parent.parent.name for p in _shipped_models(algo)})
            raise ValueError(
                f"no shipped {algo} model for {env_id!r}; shipped: {', '.join(shipped) or 'none'}"
                " (train one with train.py and pass path=)"
            )
        if train_seed is not None and train_seed not in seeds:
            raise ValueError(
                f"no shipped {algo} model for {env_id!r} with training seed {train_seed}; "
                f"shipped seeds: {', '.join(str(k) for k in seeds)}"
            )
        model_dir = shipped_model_dir(algo, env_id, train_seed)
    else:
        model_dir = Path(path)
    policy = SB3Policy(model_dir, algo=algo, observation_space=env.observation_space, env_id=env_id)
    policy.check_env(env)
    seed = policy.metadata.get("seed")
    if path is None and seed is not None and model_dir.name != f"{SEED_PREFIX}{seed}":
        raise ValueError(
            f"{model_dir / METADATA_FILE}: training seed {seed}, not that of {model_dir.name}"
        )
    return policy


def _shipped_models(algo: str) -> list[Path]:
    return sorted((MODELS_DIR / algo).glob(f"*/{SEED_PREFIX}*/{MODEL_FILE}"))
