"""Hyperparameters of the RL baselines: plain YAML, one file per algorithm.

Each file under ``baselines/hyperparams/`` (``ppo.yaml``, ``sac.yaml``, ``td3.yaml``) maps
``default`` and any registered env id to a mapping of settings; an env id's settings override the
defaults key by key. Two kinds of key are allowed:

* our own (:data:`RUN_KEYS`): ``timesteps``, ``n_envs``, ``normalize`` (observation
  normalisation), ``eval_freq`` and ``eval_episodes`` (evaluation during training, in environment
  steps summed over the ``n_envs`` copies), ``checkpoint_freq``, and ``action_noise_std`` (TD3's
  Gaussian exploration noise, in normalised action units), and ``env_kwargs`` (keyword
  arguments of ``gym.make`` for the *training* copies only, e.g. ``terminate_on_collision:
  false``; evaluation uses the dev scenarios unchanged but for ``action_mode``, which says what
  the model's actions mean and so applies to every env the model acts in), and ``init_from``
  (warm start: a registered id, whose shipped model of the same algorithm is loaded, or a
  ``train.py`` run directory; training then continues from its weights and observation
  statistics), and
  ``keep`` (``last``, the default: ship the model as training ends; ``best``: the one of the
  evaluation during training with the best score, :func:`baselines.rl.callbacks.eval_score`),
  and ``eval_on`` (``dev``, the default: the evaluation episodes are the first
  ``eval_episodes`` seeds of every dev scenario of the comparison derived from the training id,
  every dev scenario for ``gym_cnc/RandomTracking-v0``, see ``baselines.comparison.scenarios``;
  ``train``: reset seeds 0 … ``eval_episodes`` - 1 of the training id itself, which for the
  paper's ids is the test scenario, so ``keep: best`` refuses it),
  and ``prefill`` (SAC/TD3 with ``init_from``: fill the replay buffer with this many steps of
  the warm-started policy's own actions before learning, instead of SB3's uniform-random
  warm-up of ``learning_starts`` steps), and ``zero_unseen`` (with ``init_from``: the
  observation entries that never varied in the source env start with zero weights), and
  ``vec_env`` (``dummy``, the default: SB3's ``DummyVecEnv`` of single envs; ``numpy``: the
  rows of the id's numpy vector env, ``baselines.rl.vec_env``, the same environments step for
  step);
* any keyword argument of the Stable-Baselines3 algorithm's constructor (``learning_rate``,
  ``n_steps``, ``batch_size``, ``gamma``, ``policy_kwargs`` ...). ``policy_kwargs.activation_fn``
  is written as a name (``tanh``, ``relu``, ``elu``).

Anything else is an error naming the key, so a misspelt setting never passes silently.
"""

from __future__ import annotations

import copy
import inspect
from pathlib import Path
from typing import Any

ALGOS: tuple[str, ...] = ("ppo", "sac", "td3")
HYPERPARAMS_DIR = Path(__file__).resolve().parent.parent / "hyperparams"
RUN_KEYS: dict[str, type | tuple[type, ...]] = {
    "timesteps": int,
    "n_envs": int,
    "normalize": bool,
    "eval_freq": int,
    "eval_episodes": int,
    "checkpoint_freq": int,
    "action_noise_std": (int, float),
    "env_kwargs": dict,
    "init_from": str,
    "keep": str,
    "eval_on": str,
    "prefill": int,
    "zero_unseen": bool,
    "vec_env": str,
}
_ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu")
# Set by train.py itself, never by a file.
_RESERVED = {"policy", "env", "seed", "device", "verbose", "tensorboard_log", "action_noise"}


def algorithm_class(algo: str) -> Any:
    """The Stable-Baselines3 class of ``algo`` (one of :data:`ALGOS`).

    Raises:
        ValueError: an unknown algorithm (the message lists the valid ones).
    """
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; valid: {', '.join(ALGOS)}")
    import stable_baselines3 as sb3

    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo]


def _read_yaml(path: Path) -> dict[str, Any]:
    import yaml

    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML ({exc})") from exc
    if data is None:
        return {}
    if not isinstance(data, dict) or not all(isinstance(v, dict | None) for v in data.values()):
        raise ValueError(f"{path}: expected a mapping of env ids to mappings of settings")
    return {str(k): dict(v or {}) for k, v in data.items()}


def validate(algo: str, settings: dict[str, Any], source: str) -> None:
    """Check every key of ``settings`` for ``algo``; ``source`` names them in errors.

    Raises:
        ValueError: an unknown or reserved key, or a value of the wrong type.
    """
    parameters = inspect.signature(algorithm_class(algo).__init__).parameters
    allowed = {name for name in parameters if not name.startswith("_")} - {"self"}
    for key, value in settings.items():
        if key in RUN_KEYS:
            kind = RUN_KEYS[key]
            if isinstance(value, bool) and kind is not bool:
                raise ValueError(f"{source}: {key} must be a number, got {value!r}")
            if not isinstance(value, kind):
                raise ValueError(f"{source}: {key} has the wrong type: {value!r}")
            if isinstance(value, int) and kind is int and value < 1:
                raise ValueError(f"{source}: {key} must be >= 1, got {value}")
        elif key in _RESERVED or key not in allowed:
            valid = sorted((allowed - _RESERVED) | set(RUN_KEYS))
            raise ValueError(
                f"{source}: unknown hyperparameter {key!r} for {algo}; valid keys: "
                + ", ".join(valid)
            )
    activation = settings.get("policy_kwargs", {}).get("activation_fn")
    if activation is not None and activation not in _ACTIVATIONS:
        raise ValueError(
            f"{source}: policy_kwargs.activation_fn must be one of {', '.join(_ACTIVATIONS)}, "
            f"got {activation!r}"
        )


def load_hyperparams(algo: str, env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """The settings of ``algo`` on ``env_id``: the file's ``default`` overridden by ``env_id``.

    Args:
        algo: one of :data:`ALGOS`.
        env_id: a registered id; it need not appear in the file.
        path: a YAML file of the same layout; the shipped ``<algo>.yaml`` when None.

    Returns:
        A fresh dict (``policy_kwargs`` merged key by key too).

    Raises:
        ValueError: unknown algorithm, unreadable file, unknown key or badly typed value.
    """
    algorithm_class(algo)
    file = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yaml"
    if not file.is_file():
        raise ValueError(f"hyperparameter file not found: {file}")
    data = _read_yaml(file)
    for section, settings in data.items():
        validate(algo, settings, f"{file} [{section}]")
    base = copy.deepcopy(data.get("default", {}))
    override = copy.deepcopy(data.get(env_id, {}))
    policy_kwargs = {**base.get("policy_kwargs", {}), **override.get("policy_kwargs", {})}
    merged = {**base, **override}
    if policy_kwargs:
        merged["policy_kwargs"] = policy_kwargs
    return merged


def split(settings: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Separate :data:`RUN_KEYS` from the algorithm's own keyword arguments.

    ``policy_kwargs.activation_fn`` is turned from its name into the torch class.
    """
    run = {k: v for k, v in settings.items() if k in RUN_KEYS}
    algo_kwargs = {k: copy.deepcopy(v) for k, v in settings.items() if k not in RUN_KEYS}
    policy_kwargs = algo_kwargs.get("policy_kwargs")
    if policy_kwargs and "activation_fn" in policy_kwargs:
        import torch

        names = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "elu": torch.nn.ELU}
        names["leaky_relu"] = torch.nn.LeakyReLU
        policy_kwargs["activation_fn"] = names[policy_kwargs["activation_fn"]]
    return run, algo_kwargs
