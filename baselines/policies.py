"""``make_policy``: build any controller of the benchmark by name.

The registry maps a name to a factory ``(env, **options) -> policy``; every policy has SB3's
``predict(observation, state=None, episode_start=None, deterministic=False)``:

* ``cognitive``, ``cognitive-literal``, ``backstepping``: the scripted controllers
  (``baselines.cognitive.policy``);
* ``cognitive-no-identifier``, ``cognitive-no-adaptation``, ``cognitive-no-replan``: ablations
  of ``cognitive``, each with one of the paper's parts removed and the same law, gains and
  look-ahead otherwise: the nominal robot model predicts q_m(k+1) instead of the Elman
  identifier (eqs. 4–6; eq. 22 then uses the model's torque Jacobian); no gain adaptation
  (eq. 22 off, Δk = 0); no PSO re-planning (eqs. 26–38: it follows the environment's reference,
  into any obstacle on it);
* ``nmpc``: nonlinear model-predictive control on the nominal robot, with the obstacles as
  constraints (``baselines.mpc.nmpc``, CasADi and IPOPT), predicting with two on-line
  estimates, both the dev split's choice: the robot's acceleration per torque
  (``NMPCOptions.gain_adaptation``) and a sinusoidal disturbance at the paper's frequency
  (``NMPCOptions.disturbance_estimate``);
* ``nmpc-no-observer``: ``nmpc`` without the disturbance estimate;
* ``nmpc-nominal``: ``nmpc`` without either estimate (it predicts with the nominal robot);
* ``oracle``: the achievable limit, open-loop torques optimised in hindsight for the whole
  episode with the true robot and disturbance (``baselines.mpc.oracle``); not a controller;
* ``ppo``, ``sac``, ``td3``: the shipped Stable-Baselines3 model trained on the env's own id
  (``baselines/models/<algo>/<EnvName>/seed<k>/``, the default seed unless ``train_seed=k``),
  or the one at ``path=`` (a ``train.py`` run directory), or the shipped one trained on
  ``trained_on=`` another id;
* ``ppo-random``, ``sac-random``, ``td3-random``: the shipped model trained on
  ``gym_cnc/RandomTracking-v0``, for any env (generalisation).

The scripted controllers output wheel torques and need an env in the torque action mode (the
default); an RL model needs the action mode it was trained in (``SB3Policy.action_mode``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym

from baselines.cognitive.policy import BacksteppingPolicy, CognitivePolicy
from baselines.rl.hyperparams import ALGOS

# The order of the comparison's tables: the oracle first (the floor every row is read
# against), then the paper's controller, its ablations and the other controllers.
SCRIPTED: tuple[str, ...] = (
    "oracle",
    "cognitive",
    "cognitive-no-identifier",
    "cognitive-no-adaptation",
    "cognitive-no-replan",
    "cognitive-literal",
    "backstepping",
    "nmpc",
    "nmpc-no-observer",
    "nmpc-nominal",
)
# Names that are gone, with what to use instead.
RENAMED: dict[str, str] = {
    "nmpc-adaptive": "nmpc-adaptive is now nmpc-no-observer: the dev split chose its gain "
    "adaptation and a disturbance estimate as nmpc's defaults; nmpc-nominal has neither",
}
RANDOM_ENV_ID = "gym_cnc/RandomTracking-v0"

PolicyFactory = Callable[..., Any]


def _cognitive(env: gym.Env[Any, Any], **options: Any) -> CognitivePolicy:
    """The cognitive controller with the corrected acceleration law (docs/paper-notes.md §4)."""
    return CognitivePolicy(env, **{"law": "corrected", **options})


def _cognitive_literal(env: gym.Env[Any, Any], **options: Any) -> CognitivePolicy:
    """The cognitive controller with eq. 13 as printed."""
    return CognitivePolicy(env, **{"law": "literal", **options})


def _ablation(removed: str, **settings: bool) -> PolicyFactory:
    def factory(env: gym.Env[Any, Any], **options: Any) -> CognitivePolicy:
        fixed = sorted(set(settings) & set(options))
        if fixed:
            raise ValueError(f"this ablation fixes {', '.join(fixed)}; do not pass it")
        return CognitivePolicy(env, **{"law": "corrected", **options, **settings})

    factory.__doc__ = f"``cognitive`` without {removed}."
    return factory


def _backstepping(env: gym.Env[Any, Any], **options: Any) -> BacksteppingPolicy:
    """Eq. 12 with fixed gains on the true pose."""
    return BacksteppingPolicy(env, **options)


def _nmpc(env: gym.Env[Any, Any], **options: Any) -> Any:
    """Nonlinear MPC (``baselines.mpc.nmpc.NMPCPolicy``; options: ``NMPCOptions`` fields)."""
    from baselines.mpc.nmpc import NMPCPolicy

    return NMPCPolicy(env, options or None)


def _nmpc_variant(name: str, description: str, **fixed: bool) -> Callable[..., Any]:
    """A factory of ``nmpc`` with the ``NMPCOptions`` fields ``fixed`` set."""

    def factory(env: gym.Env[Any, Any], **options: Any) -> Any:
        given = sorted(set(fixed) & set(options))
        if given:
            raise ValueError(f"{name} fixes {', '.join(given)}; do not pass it")
        return _nmpc(env, **options, **fixed)

    factory.__doc__ = f"``nmpc`` {description}."
    return factory


def _oracle(env: gym.Env[Any, Any], **options: Any) -> Any:
    """The achievable limit (``baselines.mpc.oracle.OraclePolicy``; ``OracleOptions`` fields)."""
    from baselines.mpc.oracle import OraclePolicy

    return OraclePolicy(env, options or None)


def _rl(algo: str, trained_on: str | None = None) -> PolicyFactory:
    def factory(env: gym.Env[Any, Any], **options: Any) -> Any:
        from baselines.rl.policy import load_policy

        try:
            return load_policy(algo, env, **{"trained_on": trained_on, **options})
        except ModuleNotFoundError as error:  # a core install has no SB3 (nor torch)
            if (error.name or "").split(".")[0] not in ("stable_baselines3", "torch"):
                raise
            raise ModuleNotFoundError(
                f"the {algo} policy needs Stable-Baselines3 ({error.name} is not installed): "
                'pip install "gym-cnc[baselines]"',
                name=error.name,
            ) from error

    factory.__doc__ = f"The shipped {algo} model" + (
        f" trained on {trained_on}." if trained_on else "."
    )
    return factory


POLICIES: dict[str, PolicyFactory] = {
    "oracle": _oracle,
    "cognitive": _cognitive,
    "cognitive-no-identifier": _ablation(
        "the identifier (the nominal model predicts)", use_identifier=False
    ),
    "cognitive-no-adaptation": _ablation("gain adaptation (eq. 22 off)", adapt_gains=False),
    "cognitive-no-replan": _ablation("PSO re-planning (the env's reference)", replan=False),
    "cognitive-literal": _cognitive_literal,
    "backstepping": _backstepping,
    "nmpc": _nmpc,
    "nmpc-no-observer": _nmpc_variant(
        "nmpc-no-observer", "without the disturbance estimate", disturbance_estimate=False
    ),
    "nmpc-nominal": _nmpc_variant(
        "nmpc-nominal",
        "predicting with the nominal robot (no on-line estimate)",
        gain_adaptation=False,
        disturbance_estimate=False,
    ),
    **{algo: _rl(algo) for algo in ALGOS},
    **{f"{algo}-random": _rl(algo, RANDOM_ENV_ID) for algo in ALGOS},
}


def make_policy(name: str, env: gym.Env[Any, Any], **options: Any) -> Any:
    """Build the policy called ``name`` for ``env``.

    Args:
        name: one of :data:`POLICIES`' keys.
        env: the environment it will act in.
        **options: keyword arguments of the policy's constructor.

    Raises:
        ValueError: an unknown name (the message lists the valid ones).
    """
    try:
        factory = POLICIES[name]
    except KeyError:
        if name in RENAMED:
            raise ValueError(RENAMED[name]) from None
        raise ValueError(
            f"unknown policy {name!r}; valid names: {', '.join(sorted(POLICIES))}"
        ) from None
    mode = getattr(env.unwrapped, "action_mode", None)
    if name in SCRIPTED and mode is not None and mode.name != "torque":
        raise ValueError(
            f"{name} outputs wheel torques, but this environment's action_mode is "
            f"{mode.name!r}; make it with the default action_mode='torque'"
        )
    return factory(env, **options)
