"""One job of the comparison: a (policy, scenario, training seed, episode seed) episode.

:func:`run_job` makes the scenario's environment, builds the policy with :func:`build_policy`
(the RL rule of :mod:`baselines.comparison.scenarios`), rolls one episode out with
:func:`gym_cnc.evaluation.rollout` after ``env.reset(seed=episode_seed)`` and scores it with
:func:`gym_cnc.evaluation.metrics` against the environment's reference and, for the
cognitive policies, against the re-planned path as planned (:func:`planned_reference`). The
same call in a test, in this process or in a worker gives the same numbers: every job builds its
env and its scripted policy afresh, RL models run with ``torch.set_num_threads(1)`` and are
deterministic. So any row of ``episodes.csv`` is rerun alone by ``gym.make(env_id, **kwargs)``,
``make_policy`` and ``env.reset(seed=episode_seed)`` (or ``python -m baselines.evaluate
--policy P --scenario NAME --seed E [--train-seed K]``).
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from typing import Any

import numpy as np

from baselines.cognitive.policy import CognitivePolicy
from baselines.comparison.scenarios import SCENARIOS, ComparisonScenario
from baselines.policies import POLICIES, RANDOM_ENV_ID, SCRIPTED, make_policy
from baselines.rl.hyperparams import ALGOS
from gym_cnc.actions import ActionMode
from gym_cnc.evaluation import Episode, metrics, rollout
from gym_cnc.trajectories import Reference

TIMING_KEYS: tuple[str, ...] = ("median_compute_s",)  # wall clock: not reproducible
# What each kind of controller is given (README, "Results").
INPUTS: dict[str, str] = {
    "cognitive": "observation + task (reference, obstacle vertices, nominal robot)",
    "cognitive-literal": "observation + task (reference, obstacle vertices, nominal robot)",
    "cognitive-no-identifier": "observation + task (reference, obstacle vertices, nominal robot)",
    "cognitive-no-adaptation": "observation + task (reference, obstacle vertices, nominal robot)",
    "cognitive-no-replan": "observation + task (reference, nominal robot)",
    "backstepping": "observation + task (reference, nominal robot)",
    "nmpc": "observation + task (reference, obstacle vertices, nominal robot)"
    " + the disturbance's frequency",
    "nmpc-no-observer": "observation + task (reference, obstacle vertices, nominal robot)",
    "nmpc-nominal": "observation + task (reference, obstacle vertices, nominal robot)",
    "oracle": "task + the true robot and disturbance, the whole episode in advance (open loop)",
    "rl": "observation only (errors, preview, 5 range rays)",
}

# RL models loaded in this process, by (policy, trained_on, train_seed): loading takes far
# longer than an episode, and SB3's deterministic predict keeps no state between calls.
_MODELS: dict[tuple[str, str, int | None], Any] = {}


def rl_algo(policy: str) -> str | None:
    """``ppo`` for ``ppo`` and ``ppo-random``; None for a scripted policy."""
    algo = policy.split("-")[0]
    return algo if algo in ALGOS and policy not in SCRIPTED else None


def inputs(policy: str) -> str:
    """What ``policy`` is given beyond nothing: the observation, and for some the task."""
    return INPUTS["rl"] if rl_algo(policy) is not None else INPUTS[policy]


def trained_on(policy: str, scenario: ComparisonScenario) -> str | None:
    """The env id whose shipped model ``policy`` uses on ``scenario``; None if scripted."""
    if rl_algo(policy) is None:
        return None
    return RANDOM_ENV_ID if policy.endswith("-random") else scenario.base


def policy_train_seeds(policy: str, env_id: str | None) -> tuple[int | None, ...]:
    """The training seeds of ``policy``'s models trained on ``env_id``; (None,) if scripted."""
    if env_id is None:
        return (None,)
    from baselines.rl import policy as rl

    algo = rl_algo(policy)
    assert algo is not None, policy
    return rl.train_seeds(algo, env_id)


def missing_models(policy: str, scenarios: tuple[str, ...]) -> list[str]:
    """The env ids of the models ``policy`` needs on ``scenarios`` that are not shipped."""
    needed = {trained_on(policy, SCENARIOS[s]) for s in scenarios} - {None}
    return sorted(e for e in needed if e and not policy_train_seeds(policy, e))


def shipped_action_mode(
    policy: str, model_id: str | None, train_seed: int | None = None
) -> ActionMode:
    """What the actions of ``policy``'s shipped model trained on ``model_id`` mean.

    Wheel torques for a scripted policy (``model_id`` None); for an RL model the
    ``action_mode`` it was trained with (its ``metadata.json``'s ``run.env_kwargs``; torques if
    it names none, or if no such model is shipped: loading it then names what is missing).
    """
    algo = rl_algo(policy)
    if model_id is None or algo is None:
        return ActionMode()
    from baselines.rl import policy as rl

    folder = rl.shipped_model_dir(algo, model_id, train_seed)
    if not (folder / rl.METADATA_FILE).is_file():
        return ActionMode()
    return rl.model_action_mode(rl.read_metadata(folder))


def action_mode(
    policy: str, scenario: ComparisonScenario, train_seed: int | None = None
) -> ActionMode:
    """What ``policy``'s actions mean on ``scenario`` (``gym_cnc.actions``)."""
    return shipped_action_mode(policy, trained_on(policy, scenario), train_seed)


def make_env(policy: str, scenario: ComparisonScenario, train_seed: int | None = None) -> Any:
    """``scenario``'s environment with the action mode ``policy`` acts in."""
    mode = action_mode(policy, scenario, train_seed)
    return scenario.make_env(None if mode == ActionMode() else mode.to_dict())


def policy_options(policy: str, episode_seed: int) -> dict[str, Any]:
    """The keyword arguments of ``make_policy``: the episode seed as the PSO seed, for the
    cognitive policies (``seed``) and the nmpc ones (``replan_seed``, used where they track the
    re-planned reference), so that the two re-plan the same path."""
    if policy.startswith("cognitive"):
        return {"seed": episode_seed}
    if policy.startswith("nmpc"):
        return {"replan_seed": episode_seed}
    return {}


def build_policy(
    policy: str,
    scenario: ComparisonScenario,
    env: Any,
    episode_seed: int,
    train_seed: int | None = None,
) -> Any:
    """The policy ``policy`` for one episode of ``scenario`` in ``env``.

    Scripted policies are built afresh (:func:`policy_options`);
    RL models are loaded once per process (with ``torch.set_num_threads(1)``: one core per
    worker, and the same arithmetic everywhere).
    """
    model_id = trained_on(policy, scenario)
    if model_id is None:
        return make_policy(policy, env, **policy_options(policy, episode_seed))
    key = (policy, model_id, train_seed)
    if key not in _MODELS:
        import torch

        torch.set_num_threads(1)
        _MODELS[key] = make_policy(policy, env, trained_on=model_id, train_seed=train_seed)
    return _MODELS[key]


@dataclasses.dataclass(frozen=True)
class Job:
    """One episode to run.

    Attributes:
        policy: a :data:`baselines.policies.POLICIES` name.
        scenario: a :data:`SCENARIOS` name.
        episode_seed: the ``env.reset`` seed and the cognitive policies' PSO seed.
        train_seed: the RL model's training seed; None for a scripted policy.
        keep_episode: return the recorded episode (for the figures).
    """

    policy: str
    scenario: str
    episode_seed: int
    train_seed: int | None = None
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
        action_mode: what the policy's actions meant (``gym_cnc.actions``): ``"torque"`` or
            ``"velocity"``.
        followed: (K, 2) the (x, y) of the reference the policy followed when it differs from
            the environment's (the re-planned one), when ``job.keep_episode``.
        warnings: the warnings raised during the job (not part of the results).
    """

    job: Job
    metrics: dict[str, float]
    timing: dict[str, float]
    replan: str | None = None
    episode: Episode | None = None
    action_mode: str = "torque"
    followed: np.ndarray | None = None
    warnings: tuple[str, ...] = ()


def followed_reference(agent: Any) -> Reference | None:
    """The reference ``agent`` followed where it is its own: always for the cognitive policies,
    for ``nmpc`` when it tracked the path it re-planned (``replan_result`` ok); else None."""
    followed = getattr(agent, "reference", None)
    if isinstance(agent, CognitivePolicy):
        return followed
    outcome = getattr(agent, "replan_result", None)
    if outcome is None or not outcome.ok:
        return None
    return followed


def planned_reference(agent: Any, original: Reference) -> Reference | None:
    """The re-planned path as planned, for the ``replanned_mse_*`` metrics; None if not re-planning.

    The cognitive policies, and ``nmpc`` on its default reference, follow their re-planned
    reference (:func:`followed_reference`), whose first sample the planner moves to the robot's
    start pose when a detour begins there. Scoring against that would drop the start offset from
    the error, so the path scored here is the one followed with its first sample put back to the
    original reference's.
    """
    followed = followed_reference(agent)
    if followed is None:
        return None
    x, y, theta = followed.x.copy(), followed.y.copy(), followed.theta.copy()
    x[0], y[0], theta[0] = original.x[0], original.y[0], original.theta[0]
    return dataclasses.replace(followed, x=x, y=y, theta=theta)


def evaluate(
    policy: str, scenario: ComparisonScenario, episode_seed: int, train_seed: int | None = None
) -> tuple[dict[str, float], Episode, Any, Any]:
    """Roll ``policy`` out once on ``scenario``: (metrics, episode, policy, env).

    This is the direct evaluation every number of the comparison comes from.
    """
    env = make_env(policy, scenario, train_seed)
    agent = build_policy(policy, scenario, env, episode_seed, train_seed)
    episode = rollout(env, agent, seed=episode_seed)
    original = env.unwrapped.task.reference
    result = metrics(episode, planned_reference(agent, original))
    env.close()
    return result, episode, agent, env


def run_job(job: Job) -> JobResult:
    """Run one job (module level, so that worker processes can call it)."""
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        values, episode, agent, env = evaluate(
            job.policy, SCENARIOS[job.scenario], job.episode_seed, job.train_seed
        )
    timing = {k: values.pop(k) for k in TIMING_KEYS if k in values}
    replan = None
    outcome = getattr(agent, "replan_result", None)
    if outcome is not None:
        replan = "ok" if outcome.ok else f"failed: {outcome.reason}"
    followed = None
    original = env.unwrapped.task.reference
    reference = followed_reference(agent) if job.keep_episode else None
    if reference is not None and reference is not original:
        followed = np.stack([reference.x, reference.y], axis=1)
    timing["wall_s"] = time.perf_counter() - start
    return JobResult(
        job=job,
        metrics=values,
        timing=timing,
        replan=replan,
        episode=episode if job.keep_episode else None,
        action_mode=env.unwrapped.action_mode.name,
        followed=followed,
        warnings=tuple(dict.fromkeys(f"{w.category.__name__}: {w.message}" for w in caught)),
    )


def known_policy(name: str) -> None:
    """Raise ``ValueError`` listing the valid names unless ``name`` is a policy."""
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; valid names: {', '.join(POLICIES)}")
