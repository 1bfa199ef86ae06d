"""Our hyperparameter files in RL Baselines3 Zoo's format, generated so that they never drift.

``python -m baselines.rl.zoo --out baselines/hyperparams/zoo`` writes ``ppo.yml``, ``sac.yml``
and ``td3.yml`` there from ``baselines/hyperparams/<algo>.yaml`` (see
:mod:`baselines.rl.hyperparams`), one section per registered id with our ``default`` merged
in, as Zoo reads one section per env id and merges nothing. Then, for example::

    python -m rl_zoo3.train --algo ppo --env gym_cnc/Lemniscate-v0 --gym-packages gym_cnc \\
        --conf-file baselines/hyperparams/zoo/ppo.yml

The translation (:func:`zoo_section`):

| ours                        | Zoo                                                          |
|-----------------------------|--------------------------------------------------------------|
| ``timesteps``               | ``n_timesteps``                                              |
| (implicit)                  | ``policy: MlpPolicy``                                        |
| ``n_envs``, ``env_kwargs``  | the same                                                     |
| ``normalize: true``         | ``normalize: {norm_obs: true, norm_reward: false,``          |
|                             | ``clip_obs: 10.0}``, training's ``VecNormalize``             |
| ``action_noise_std`` (TD3)  | ``noise_type: normal``, ``noise_std``                        |
| ``policy_kwargs`` mapping   | a string ``"dict(net_arch=[64, 64], ...)"`` that Zoo         |
|                             | evaluates, ``activation_fn`` as ``nn.Tanh`` ...              |
| SB3 constructor keywords    | the same                                                     |

Left out, with a comment in each file: the keys Zoo has no equivalent for
(:data:`NO_ZOO_EQUIVALENT`), and those it sets on the command line for a whole run rather than
per env id (:data:`ZOO_COMMAND_LINE`). ``tests/test_zoo.py`` checks that the shipped files are
what this module writes and that their settings build the same SB3 models as ours.
"""

from __future__ import annotations

import ast
import dataclasses
import json
from pathlib import Path
from typing import Any

from baselines.files import write_text
from baselines.rl.hyperparams import ALGOS, HYPERPARAMS_DIR, load_hyperparams

# What train.py uses where a file sets nothing: the same defaults, not a copy of them.
from baselines.rl.training import _RUN_DEFAULTS
from baselines.rl.vec_env import NORMALIZE_KWARGS
from gym_cnc import cli
from gym_cnc.registration import ENV_IDS

ZOO_DIR = HYPERPARAMS_DIR / "zoo"
NO_ZOO_EQUIVALENT: tuple[str, ...] = (
    "init_from",
    "keep",
    "eval_on",
    "zero_unseen",
    "prefill",
    "vec_env",  # Zoo's --vec-env takes SB3's dummy/subproc, not our numpy vector env
)
# Zoo's --eval-freq, --eval-episodes and --save-freq; its evaluation is on the registered id.
ZOO_COMMAND_LINE: dict[str, str] = {
    "eval_freq": "--eval-freq",
    "eval_episodes": "--eval-episodes",
    "checkpoint_freq": "--save-freq",
}
# Our activation names (baselines.rl.hyperparams) and the torch.nn classes Zoo's strings name.
ACTIVATIONS: dict[str, str] = {
    "tanh": "Tanh",
    "relu": "ReLU",
    "elu": "ELU",
    "leaky_relu": "LeakyReLU",
}


def policy_kwargs_text(policy_kwargs: dict[str, Any]) -> str:
    """Zoo's string form of ``policy_kwargs``: ``dict(net_arch=[64, 64], log_std_init=-2.0)``.

    Raises:
        ValueError: an ``activation_fn`` other than the names of :data:`ACTIVATIONS`.
    """
    parts = []
    for key, value in policy_kwargs.items():
        if key == "activation_fn":
            if value not in ACTIVATIONS:
                raise ValueError(
                    f"policy_kwargs.activation_fn must be one of {', '.join(ACTIVATIONS)}, "
                    f"got {value!r}"
                )
            parts.append(f"{key}=nn.{ACTIVATIONS[value]}")
        else:
            parts.append(f"{key}={value!r}")
    return f"dict({', '.join(parts)})"


def parse_policy_kwargs(text: str) -> dict[str, Any]:
    """The inverse of :func:`policy_kwargs_text`, without evaluating code.

    Accepts ``dict(key=literal, ..., activation_fn=nn.Name)``; returns our form (the activation
    as its name, e.g. ``"tanh"``).

    Raises:
        ValueError: anything else (the message quotes the text).
    """
    try:
        call = ast.parse(text, mode="eval").body
    except SyntaxError as err:
        raise ValueError(f"policy_kwargs {text!r} is not a Python expression") from err
    if not (
        isinstance(call, ast.Call)
        and isinstance(call.func, ast.Name)
        and call.func.id == "dict"
        and not call.args
        and all(keyword.arg is not None for keyword in call.keywords)
    ):
        raise ValueError(f"policy_kwargs must read dict(key=value, ...), got {text!r}")
    by_class = {name: ours for ours, name in ACTIVATIONS.items()}
    parsed: dict[str, Any] = {}
    for keyword in call.keywords:
        node = keyword.value
        if keyword.arg == "activation_fn":
            if not (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id == "nn"
                and node.attr in by_class
            ):
                classes = ", ".join(f"nn.{name}" for name in by_class)
                raise ValueError(f"activation_fn must be one of {classes}, got {text!r}")
            parsed["activation_fn"] = by_class[node.attr]
        else:
            try:
                parsed[str(keyword.arg)] = ast.literal_eval(node)
            except ValueError as err:
                raise ValueError(f"policy_kwargs.{keyword.arg} is not a literal: {text!r}") from err
    return parsed


def zoo_section(algo: str, env_id: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """Zoo's settings of ``algo`` on ``env_id``, and ours that Zoo's section cannot hold.

    Returns:
        (the Zoo section, the settings left out: :data:`NO_ZOO_EQUIVALENT` and
        :data:`ZOO_COMMAND_LINE` keys).
    """
    defaults = {key: _RUN_DEFAULTS[key] for key in ("timesteps", "n_envs", "normalize")}
    settings = {**defaults, **load_hyperparams(algo, env_id)}
    section: dict[str, Any] = {
        "n_timesteps": settings.pop("timesteps"),
        "policy": "MlpPolicy",
        "n_envs": settings.pop("n_envs"),
        "normalize": dict(NORMALIZE_KWARGS) if settings.pop("normalize") else False,
    }
    if "env_kwargs" in settings:
        section["env_kwargs"] = settings.pop("env_kwargs")
    left_out = {
        key: settings.pop(key) for key in (*NO_ZOO_EQUIVALENT, *ZOO_COMMAND_LINE) if key in settings
    }
    if "action_noise_std" in settings:
        section["noise_type"] = "normal"
        section["noise_std"] = settings.pop("action_noise_std")
    policy_kwargs = settings.pop("policy_kwargs", None)
    section.update(settings)
    if policy_kwargs:
        section["policy_kwargs"] = policy_kwargs_text(policy_kwargs)
    return section, left_out


def _header(algo: str) -> str:
    command_line = ", ".join(f"{ours} ({zoo})" for ours, zoo in ZOO_COMMAND_LINE.items())
    return (
        f"# {algo.upper()} hyperparameters in RL Baselines3 Zoo's format, one section per env id.\n"
        f"# Generated from baselines/hyperparams/{algo}.yaml by python -m baselines.rl.zoo;\n"
        "# do not edit (tests/test_zoo.py checks that this file is what it writes).\n"
        "#\n"
        "# Left out, as a comment under each id that sets them:\n"
        f"# - {', '.join(NO_ZOO_EQUIVALENT)}: Zoo has no equivalent\n"
        "#   (see baselines/rl/hyperparams.py for what they do in train.py);\n"
        f"# - {command_line}:\n"
        "#   Zoo sets them on the command line, for the whole run.\n"
        "# normalize is baselines.rl.training's VecNormalize: observations only, clipped at 10.\n"
    )


def render(algo: str) -> str:
    """The text of ``<algo>.yml``: the header, then each registered id's section."""
    import yaml

    blocks = [_header(algo)]
    for env_id in ENV_IDS:
        section, left_out = zoo_section(algo, env_id)
        lines = yaml.safe_dump({env_id: section}, sort_keys=False, default_flow_style=None)
        comments = "".join(
            f"  # left out: {key}: {json.dumps(value)}\n" for key, value in left_out.items()
        )
        head, _, body = lines.partition("\n")
        blocks.append(f"{head}\n{comments}{body}")
    return "\n".join(blocks)


def write(out: str | Path = ZOO_DIR) -> list[Path]:
    """Write ``<algo>.yml`` for every algorithm into ``out``; return the paths."""
    paths = []
    for algo in ALGOS:
        path = Path(out) / f"{algo}.yml"
        write_text(path, render(algo))
        paths.append(path)
    return paths


@dataclasses.dataclass
class Args:
    """Command-line arguments of ``python -m baselines.rl.zoo``."""

    out: str = str(ZOO_DIR)
    """Directory to write ppo.yml, sac.yml and td3.yml into."""


def parse_args(argv: list[str] | None = None) -> Args:
    """Parse the command line into :class:`Args` (:func:`gym_cnc.cli.parse`)."""
    return cli.parse(
        Args,
        argv,
        prog="python -m baselines.rl.zoo",
        description="Write our hyperparameters in RL Baselines3 Zoo's format.",
    )


def main(args: Args) -> list[Path]:
    """Write the files (see :func:`write`) and print their paths."""
    paths = write(args.out)
    for path in paths:
        print(f"wrote {path}")
    return paths


if __name__ == "__main__":
    from baselines.cli import run

    run(lambda: main(parse_args()), "python -m baselines.rl.zoo")
