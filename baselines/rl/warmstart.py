"""Warm starts: a run that begins from a trained model (the ``init_from`` run key).

:func:`warm_start` loads the source :func:`init_source` names and sets it up for this run: its
observation statistics carried over, the entries its env never varied given unit variance and,
with ``zero_unseen``, zero input weights (:func:`zero_input_weights`), and with ``prefill`` a
replay buffer filled by its own policy (:func:`prefill`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.rl.policy import (
    METADATA_FILE,
    MODEL_FILE,
    check_metadata,
    load_model,
    model_action_mode,
    read_metadata,
    shipped_model_dir,
)
from baselines.rl.rundir import load_norm
from gym_cnc.actions import parse_action_mode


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
    load_norm(venv, source, meta, meta.get("timesteps"))
    if hasattr(venv, "obs_rms"):
        rms = venv.obs_rms
        unseen = rms.var < 1e-6
        rms.var = np.where(unseen, 1.0, rms.var)
        if run.get("zero_unseen"):
            zero_input_weights(model.policy, np.flatnonzero(unseen), int(rms.mean.shape[0]))
    if run.get("prefill"):
        prefill(model, venv, run["prefill"])
    return model
