"""baselines.rl.zoo: the RL Zoo files are generated from ours and build the same SB3 models."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
import yaml
from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.utils import ConstantSchedule
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import gym_cnc  # noqa: F401 - registers the ids
from baselines.rl.hyperparams import ALGOS, algorithm_class, load_hyperparams, split
from baselines.rl.training import make_vec_env
from baselines.rl.zoo import (
    NO_ZOO_EQUIVALENT,
    ZOO_COMMAND_LINE,
    ZOO_DIR,
    Args,
    main,
    parse_args,
    parse_policy_kwargs,
    policy_kwargs_text,
    render,
)
from gym_cnc.registration import ENV_IDS

# What Zoo's ExperimentManager takes out of a section before the algorithm's constructor.
ZOO_RUN_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "env_kwargs")


def _load(algo: str) -> dict[str, Any]:
    data = yaml.safe_load((ZOO_DIR / f"{algo}.yml").read_text())
    assert isinstance(data, dict)
    return data


def zoo_eval(text: str) -> Any:
    """A policy_kwargs string evaluated as Zoo does (torch.nn as nn), with only dict and nn."""
    return eval(text, {"__builtins__": {}}, {"dict": dict, "nn": torch.nn})


def zoo_model_kwargs(section: dict[str, Any]) -> dict[str, Any]:
    """The algorithm's keyword arguments, converted as Zoo converts them."""
    kwargs = {k: v for k, v in section.items() if k not in ZOO_RUN_KEYS}
    if "policy_kwargs" in kwargs:
        kwargs["policy_kwargs"] = zoo_eval(kwargs["policy_kwargs"])
    for key in ("learning_rate", "clip_range", "clip_range_vf"):
        if isinstance(kwargs.get(key), (int, float)) and kwargs[key] >= 0:
            kwargs[key] = ConstantSchedule(float(kwargs[key]))
    if "noise_type" in kwargs:
        assert kwargs.pop("noise_type") == "normal"
        std = kwargs.pop("noise_std")
        kwargs["action_noise"] = NormalActionNoise(np.zeros(2), np.full(2, std))
    return kwargs


def test_shipped_files_are_what_the_generator_writes(tmp_path: Path) -> None:
    paths = main(parse_args(["--out", str(tmp_path)]))
    assert [p.name for p in paths] == [f"{algo}.yml" for algo in ALGOS]
    for path in paths:
        shipped = ZOO_DIR / path.name
        assert shipped.read_text() == path.read_text(), (
            f"{shipped} is stale: run python -m baselines.rl.zoo"
        )
    assert Args().out == str(ZOO_DIR)


@pytest.mark.parametrize("algo", ALGOS)
def test_every_id_has_our_settings(algo: str) -> None:
    data = _load(algo)
    assert list(data) == list(ENV_IDS)
    text = render(algo)
    for key in NO_ZOO_EQUIVALENT:
        assert key in text.split("\n\n")[0], f"the header names {key}"
    for env_id, section in data.items():
        ours = load_hyperparams(algo, env_id)
        run, algo_kwargs = split(ours)
        assert section["policy"] == "MlpPolicy"
        assert section["n_timesteps"] == run["timesteps"]
        assert section["n_envs"] == run["n_envs"]
        assert section["normalize"] == (
            {"norm_obs": True, "norm_reward": False, "clip_obs": 10.0}
            if run["normalize"]
            else False
        )
        assert section.get("env_kwargs") == run.get("env_kwargs")
        assert section.get("noise_std") == run.get("action_noise_std")
        for key in (*NO_ZOO_EQUIVALENT, *ZOO_COMMAND_LINE, "timesteps", "action_noise_std"):
            assert key not in section, f"{env_id}: {key}"
        assert parse_policy_kwargs(section["policy_kwargs"]) == ours["policy_kwargs"]
        plain = {k: v for k, v in ours.items() if k in algo_kwargs and k != "policy_kwargs"}
        assert {k: section[k] for k in plain} == plain, env_id


def test_policy_kwargs_round_trip_and_refusals() -> None:
    kwargs = {"net_arch": {"pi": [64, 64], "vf": [32]}, "log_std_init": -2.0, "ortho_init": False}
    for activation in ("tanh", "relu", "elu", "leaky_relu"):
        both = {**kwargs, "activation_fn": activation}
        text = policy_kwargs_text(both)
        assert parse_policy_kwargs(text) == both
        assert issubclass(zoo_eval(text)["activation_fn"], torch.nn.Module)
    with pytest.raises(ValueError, match="activation_fn"):
        policy_kwargs_text({"activation_fn": "sigmoid"})
    for bad in ("dict(net_arch=os.system('x'))", "print(1)", "dict(activation_fn=nn.Sigmoid)"):
        with pytest.raises(ValueError):
            parse_policy_kwargs(bad)


@pytest.mark.parametrize("algo", ALGOS)
def test_zoo_settings_build_our_models(algo: str) -> None:
    """Zoo's env and model from each section equal ours: spaces, hyperparameters, weights."""
    cls = algorithm_class(algo)
    for env_id, section in _load(algo).items():
        env = sb3_make_vec_env(
            env_id,
            n_envs=section["n_envs"],
            seed=0,
            vec_env_cls=DummyVecEnv,
            env_kwargs=section.get("env_kwargs"),
        )
        if section["normalize"]:
            env = VecNormalize(env, **section["normalize"])
        zoo = cls(section["policy"], env, seed=0, device="cpu", **zoo_model_kwargs(section))
        run, algo_kwargs = split(load_hyperparams(algo, env_id))
        if "action_noise_std" in run:
            std = run["action_noise_std"]
            algo_kwargs["action_noise"] = NormalActionNoise(np.zeros(2), np.full(2, std))
        venv = make_vec_env(env_id, run["n_envs"], 0, run["normalize"], run.get("env_kwargs"))
        ours = cls("MlpPolicy", venv, seed=0, device="cpu", **algo_kwargs)
        assert zoo.n_envs == ours.n_envs, env_id
        for key in algo_kwargs:
            if key in ("policy_kwargs", "action_noise", "learning_rate"):
                continue
            mine, theirs = getattr(zoo, key), getattr(ours, key)
            if callable(theirs):  # a schedule: compare its values
                mine, theirs = [mine(p) for p in (1.0, 0.5)], [theirs(p) for p in (1.0, 0.5)]
            assert mine == theirs, f"{env_id}: {key}"
        assert [zoo.lr_schedule(p) for p in (1.0, 0.5)] == [ours.lr_schedule(p) for p in (1.0, 0.5)]
        assert type(zoo.action_noise) is type(ours.action_noise), env_id
        assert repr(zoo.action_noise) == repr(ours.action_noise), env_id
        assert repr(zoo.policy) == repr(ours.policy), env_id
        for (name, mine), theirs in zip(
            zoo.policy.state_dict().items(), ours.policy.state_dict().values(), strict=True
        ):
            assert torch.equal(mine, theirs), f"{env_id}: {name}"
        for vec in (env, venv):
            vec.close()
