"""Roll a policy out on a ``TrackingEnv`` and score it (the paper's eq. 41 and more).

:func:`rollout` runs one episode of any object with SB3's ``predict`` and records an
:class:`Episode`; :func:`metrics` turns it into a flat dict of numbers:

* ``mse_x``, ``mse_y``, ``mse_theta``: eq. 41, MSE = (1/n) Σ (q_r(k) - q(k))² per component over
  the recorded samples (k = 0 … n-1, the initial one included), theta's error wrapped to
  [-π, π) [m², m², rad²], against the environment's reference; with ``reference`` given, the same
  against that one (``replanned_mse_*``; same sampling, indexed by step);
* ``collision_steps`` (steps in contact), ``collided`` (any), ``min_clearance`` [m];
* ``peak_torque``, ``rms_torque`` [N·m] over both wheels; ``torque_smoothness``
  Σ_k |τ(k) - τ(k-1)|² over the applied torques [N²·m²];
* ``mean_speed`` mean v [m/s], ``peak_angular_speed`` max |omega| [rad/s];
* ``median_compute_s`` the median wall time of one ``policy.predict`` [s];
* ``steps``, ``terminated``, ``truncated``.

Only numpy and gymnasium: nothing here depends on a particular controller.
"""

from __future__ import annotations

import dataclasses
import time as _time
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from gym_cnc.dynamics import wheel_speeds
from gym_cnc.geometry import FloatArray, wrap_angle
from gym_cnc.trajectories import Reference


class Policy(Protocol):
    """Anything with SB3's ``predict``."""

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = False,
    ) -> tuple[Any, Any]: ...


@dataclasses.dataclass(frozen=True)
class Episode:
    """One recorded episode, n samples (the reset sample plus one per step).

    Attributes:
        time: (n,) t [s].
        pose: (n, 3) true (x, y, theta) [m, m, rad].
        reference_pose: (n, 3) the environment's (x_r, y_r, theta_r) at the same instants.
        torque: (n-1, 2) applied (tau_L, tau_R) of each step [N·m].
        velocity: (n, 2) (v, omega) [m/s, rad/s].
        wheel_speed: (n, 2) (left, right) wheel angular speeds [rad/s].
        clearance: (n,) footprint-to-obstacle gap, inf without obstacles [m].
        collided: (n,) footprint touches an obstacle.
        compute_time: (n-1,) wall time of each ``policy.predict`` [s].
        actions: (n-1, 2) the actions returned by the policy.
        terminated, truncated: how the episode ended.
    """

    time: FloatArray
    pose: FloatArray
    reference_pose: FloatArray
    torque: FloatArray
    velocity: FloatArray
    wheel_speed: FloatArray
    clearance: FloatArray
    collided: np.ndarray
    compute_time: FloatArray
    actions: FloatArray
    terminated: bool = False
    truncated: bool = False

    @property
    def steps(self) -> int:
        """Number of environment steps."""
        return len(self.torque)


def rollout(
    env: gym.Env[Any, Any], policy: Policy, seed: int | None = 0, max_steps: int = 100_000
) -> Episode:
    """Run one episode, calling ``policy.predict`` once per step, and record it.

    Args:
        env: a ``TrackingEnv`` (possibly wrapped); its ``info`` supplies pose, reference, etc.
        policy: anything with SB3's ``predict``; ``episode_start`` is true on the first call.
        seed: passed to ``env.reset``.
        max_steps: safety bound on the episode length.
    """
    obs, info = env.reset(seed=seed)
    robot = env.unwrapped.scenario.robot  # type: ignore[attr-defined]
    infos = [info]
    actions: list[np.ndarray] = []
    compute: list[float] = []
    state: Any = None
    start = True
    terminated = truncated = False
    for _ in range(max_steps):
        t0 = _time.perf_counter()
        action, state = policy.predict(
            obs, state=state, episode_start=np.array([start]), deterministic=True
        )
        compute.append(_time.perf_counter() - t0)
        start = False
        actions.append(np.asarray(action, dtype=np.float64).reshape(-1))
        obs, _, terminated, truncated, info = env.step(action)
        infos.append(info)
        if terminated or truncated:
            break
    velocity = np.array([i["velocity"] for i in infos], dtype=np.float64)
    left, right = wheel_speeds(velocity[:, 0], velocity[:, 1], robot)
    return Episode(
        time=np.array([i["time"] for i in infos], dtype=np.float64),
        pose=np.array([i["pose"] for i in infos], dtype=np.float64),
        reference_pose=np.array([i["reference_pose"] for i in infos], dtype=np.float64),
        torque=np.array([i["torque"] for i in infos[1:]], dtype=np.float64).reshape(-1, 2),
        velocity=velocity,
        wheel_speed=np.stack([left, right], axis=1),
        clearance=np.array([i["clearance"] for i in infos], dtype=np.float64),
        collided=np.array([i["collided"] for i in infos], dtype=bool),
        compute_time=np.array(compute, dtype=np.float64),
        actions=np.array(actions, dtype=np.float64).reshape(-1, 2),
        terminated=bool(terminated),
        truncated=bool(truncated),
    )


def _mse(pose: np.ndarray, reference: np.ndarray) -> tuple[float, float, float]:
    err = reference - pose
    err[:, 2] = wrap_angle(err[:, 2])  # squared below: its -pi for +pi changes nothing
    mse = np.mean(err**2, axis=0)
    return float(mse[0]), float(mse[1]), float(mse[2])


def metrics(episode: Episode, reference: Reference | None = None) -> dict[str, float]:
    """The scores of an episode (see the module docstring for each key).

    Args:
        episode: from :func:`rollout`.
        reference: another reference with the same sampling (e.g. the re-planned one); its
            samples 0 … n-1 are compared with the recorded poses.
    """
    out: dict[str, float] = {}
    mx, my, mt = _mse(episode.pose.copy(), episode.reference_pose)
    out.update(mse_x=mx, mse_y=my, mse_theta=mt)
    if reference is not None:
        n = len(episode.pose)
        idx = np.minimum(np.arange(n), reference.num_samples - 1)
        ref = np.stack([reference.x[idx], reference.y[idx], reference.theta[idx]], axis=1)
        rx, ry, rt = _mse(episode.pose.copy(), ref)
        out.update(replanned_mse_x=rx, replanned_mse_y=ry, replanned_mse_theta=rt)
    out["collision_steps"] = float(np.count_nonzero(episode.collided))
    out["collided"] = float(bool(np.any(episode.collided)))
    out["min_clearance"] = float(np.min(episode.clearance))
    tau = episode.torque
    if tau.size:
        out["peak_torque"] = float(np.max(np.abs(tau)))
        out["rms_torque"] = float(np.sqrt(np.mean(tau**2)))
        out["torque_smoothness"] = float(np.sum(np.diff(tau, axis=0) ** 2))
    else:
        out.update(peak_torque=0.0, rms_torque=0.0, torque_smoothness=0.0)
    out["mean_speed"] = float(np.mean(episode.velocity[:, 0]))
    out["peak_angular_speed"] = float(np.max(np.abs(episode.velocity[:, 1])))
    out["median_compute_s"] = (
        float(np.median(episode.compute_time)) if episode.compute_time.size else 0.0
    )
    out["steps"] = float(episode.steps)
    out["terminated"] = float(episode.terminated)
    out["truncated"] = float(episode.truncated)
    return out
