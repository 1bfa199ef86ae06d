"""One job of the comparison: a (policy, scenario, seed) episode, run anywhere, deterministically.

:func:`run_job` makes the scenario's environment, builds the policy with :func:`build_policy`
(the RL rule of :mod:`baselines.comparison.scenarios`), rolls one episode out with
:func:`gym_cnc.evaluation.rollout` and scores it with :func:`gym_cnc.evaluation.metrics`
against the environment's reference and, for the cognitive policies, against the reference they
followed (``policy.reference``: the PSO re-planned one where they re-planned). The same call in
a test, in this process or in a worker gives the same numbers: every job builds its env and its
scripted policy afresh, RL models run with ``torch.set_num_threads(1)`` and are deterministic.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from typing import Any

import numpy as np

from baselines.cognitive.policy import CognitivePolicy
from baselines.comparison.scenarios import SCENARIOS, ComparisonScenario
from baselines.policies import POLICIES, RANDOM_ENV_ID, make_policy
from baselines.rl.hyperparams import ALGOS
from gym_cnc.evaluation import Episode, metrics, rollout

SCRIPTED: tuple[str, ...] = ("cognitive", "cognitive-literal", "backstepping")
TIMING_KEYS: tuple[str, ...] = ("median_compute_s",)  # wall clock: not reproducible

# RL models loaded in this process, by (policy, trained_on): loading takes far longer than an
# episode, and SB3's deterministic predict keeps no state between calls.
_MODELS: dict[tuple[str, str], Any] = {}


def rl_algo(policy: str) -> str | None:
    """``ppo`` for ``ppo`` and ``ppo-random``; None for a scripted policy."""
    algo = policy.split("-")[0]
    return algo if algo in ALGOS and policy not in SCRIPTED else None


def trained_on(policy: str, scenario: ComparisonScenario) -> str | None:
    """The env id whose shipped model ``policy`` uses on ``scenario``; None if scripted."""
    if rl_algo(policy) is None:
        return None
    return RANDOM_ENV_ID if policy.endswith("-random") else scenario.base


def model_available(policy: str, env_id: str) -> bool:
    """Whether the shipped model of ``policy`` trained on ``env_id`` is there."""
    from baselines.rl import policy as rl

    algo = rl_algo(policy)
    assert algo is not None, policy
    return (rl.shipped_model_dir(algo, env_id) / rl.MODEL_FILE).is_file()


def missing_models(policy: str, scenarios: tuple[str, ...]) -> list[str]:
    """The env ids of the models ``policy`` needs on ``scenarios`` that are not shipped."""
    needed = {trained_on(policy, SCENARIOS[s]) for s in scenarios} - {None}
    return sorted(env_id for env_id in needed if env_id and not model_available(policy, env_id))


def policy_options(policy: str, seed: int) -> dict[str, Any]:
    """The keyword arguments of ``make_policy``: the PSO seed for the cognitive policies."""
    return {"seed": seed} if policy.startswith("cognitive") else {}


def build_policy(policy: str, scenario: ComparisonScenario, env: Any, seed: int) -> Any:
    """The policy ``policy`` for one episode of ``scenario`` in ``env``.

    Scripted policies are built afresh; RL models are loaded once per process (with
    ``torch.set_num_threads(1)``: one core per worker, and the same arithmetic everywhere).
    """
    model_id = trained_on(policy, scenario)
    if model_id is None:
        return make_policy(policy, env, **policy_options(policy, seed))
    key = (policy, model_id)
    if key not in _MODELS:
        import torch

        torch.set_num_threads(1)
        _MODELS[key] = make_policy(policy, env, trained_on=model_id)
    return _MODELS[key]


@dataclasses.dataclass(frozen=True)
class Job:
    """One episode to run.

    Attributes:
        policy: a :data:`baselines.policies.POLICIES` name.
        scenario: a :data:`SCENARIOS` name.
        seed: the reset seed and the cognitive policies' PSO seed.
        keep_episode: return the recorded episode (for the figures).
    """

    policy: str
    scenario: str
    seed: int
    keep_episode: bool = False


@dataclasses.dataclass(frozen=True)
class JobResult:
    """What a job returns.

    Attributes:
        job: the job.
        metrics: :func:`gym_cnc.evaluation.metrics` of the episode, timing keys removed.
        timing: the wall-clock keys (``median_compute_s`` [s] per ``predict``) and the job's
            total wall time ``wall_s`` [s]; they differ from run to run.
        replan: for a re-planning policy on a scenario with obstacles: ``"ok"`` or
            ``"failed: <reason>"``; else None.
        episode: the recorded episode when ``job.keep_episode``.
        followed: (K, 2) the (x, y) of the reference the policy followed when it differs from
            the environment's (the re-planned one), when ``job.keep_episode``.
        warnings: the warnings raised during the job (not part of the results).
    """

    job: Job
    metrics: dict[str, float]
    timing: dict[str, float]
    replan: str | None = None
    episode: Episode | None = None
    followed: np.ndarray | None = None
    warnings: tuple[str, ...] = ()


def followed_reference(agent: Any) -> Any:
    """The reference a re-planning (cognitive) policy followed in its last episode, else None.

    It is the environment's own where there was nothing to re-plan, so the ``replanned_mse_*``
    metrics are there for every episode of those policies and for no other.
    """
    return agent.reference if isinstance(agent, CognitivePolicy) else None


def evaluate(
    policy: str, scenario: ComparisonScenario, seed: int
) -> tuple[dict[str, float], Episode, Any, Any]:
    """Roll ``policy`` out once on ``scenario`` with ``seed``: (metrics, episode, policy, env).

    This is the direct evaluation every number of the comparison comes from.
    """
    env = scenario.make_env(seed)
    agent = build_policy(policy, scenario, env, seed)
    episode = rollout(env, agent, seed=seed)
    result = metrics(episode, followed_reference(agent))
    env.close()
    return result, episode, agent, env


def run_job(job: Job) -> JobResult:
    """Run one job (module level, so that worker processes can call it)."""
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        values, episode, agent, env = evaluate(job.policy, SCENARIOS[job.scenario], job.seed)
    timing = {k: values.pop(k) for k in TIMING_KEYS if k in values}
    replan = None
    outcome = getattr(agent, "replan_result", None)
    if outcome is not None:
        replan = "ok" if outcome.ok else f"failed: {outcome.reason}"
    followed = None
    reference = followed_reference(agent)
    if job.keep_episode and reference is not None and reference is not env.unwrapped.task.reference:
        followed = np.stack([reference.x, reference.y], axis=1)
    timing["wall_s"] = time.perf_counter() - start
    return JobResult(
        job=job,
        metrics=values,
        timing=timing,
        replan=replan,
        episode=episode if job.keep_episode else None,
        followed=followed,
        warnings=tuple(dict.fromkeys(f"{w.category.__name__}: {w.message}" for w in caught)),
    )


def known_policy(name: str) -> None:
    """Raise ``ValueError`` listing the valid names unless ``name`` is a policy."""
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; valid names: {', '.join(POLICIES)}")
