"""Run one episode with a simple built-in tracker, print a summary and save a picture.

The first command to try after installing (``pip install 'gym-cnc[render]'``)::

    python -m gym_cnc.demo                                  # the lemniscate with its obstacle
    python -m gym_cnc.demo --env gym_cnc/Square-v0 --out square.png --gif square.gif

The demo's tracker is Kanayama's kinematic back-stepping law (the paper's eq. 12) on the *true*
pose, with the velocity commands turned into torques through the robot's inverse dynamics
(``gym_cnc.dynamics.inverse_dynamics``). It reads the reference from ``env.unwrapped.task``
(privileged knowledge) and ignores obstacles: it drives straight through them, which the
paper's cognitive controller (``baselines/cognitive``) re-plans around. It exists to show the
environment working; it is not one of the benchmark's controllers.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

import gym_cnc  # noqa: F401  (registers the environment ids)
from gym_cnc import cli
from gym_cnc.dynamics import RobotParams, inverse_dynamics
from gym_cnc.geometry import robot_frame, wrap_angle
from gym_cnc.tracking import backstepping_command
from gym_cnc.trajectories import Reference


@dataclasses.dataclass
class Args:
    """Command-line arguments of ``python -m gym_cnc.demo``.

    Raises:
        ValueError: ``steps`` < 1, or ``env`` not a registered gym_cnc id.
    """

    env: str = "gym_cnc/LemniscateObstacle-v0"
    """the environment id to run (any gym_cnc id)"""
    steps: int | None = None
    """stop after this many control steps (default: the whole episode)"""
    seed: int = 0
    """seed passed to env.reset"""
    out: str = "demo.png"
    """PNG file for the picture of the episode"""
    gif: str | None = None
    """also write an animation of the episode to this GIF file (slower)"""
    stop_on_collision: bool = False
    """end the episode at the first collision, as the env does by default; the demo lets the
    robot drive on so that the whole path is drawn"""

    def __post_init__(self) -> None:
        if self.steps is not None and self.steps < 1:
            raise ValueError(
                f"steps must be >= 1 (or omitted for the whole episode), got {self.steps}"
            )
        known = sorted(i for i in gym.registry if i.startswith("gym_cnc/"))
        if self.env not in known:
            raise ValueError(f"env must be one of {known}, got {self.env!r}")


# -- the demo's tracker (private: the benchmark's controllers live in baselines/) -------------


@dataclasses.dataclass(frozen=True)
class _Gains:
    """Gains of Kanayama's law (eq. 12), tuned on the lemniscate at Ts = 0.5 s.

    Attributes:
        k_x: along-track gain [1/s].
        k_y: cross-track gain [1/m²].
        k_theta: heading gain [1/m].
    """

    k_x: float = 2.0
    k_y: float = 20.0
    k_theta: float = 8.0


def _tracking_action(
    pose: Sequence[float],
    velocity: Sequence[float],
    reference: Reference,
    k: int,
    robot: RobotParams,
    gains: _Gains = _Gains(),
) -> np.ndarray:
    """Normalised torques that steer the robot onto reference sample ``k``.

    Kanayama's law (:func:`gym_cnc.tracking.backstepping_command`) gives the velocity commands
    from the error in the robot frame (eq. 10)::

        v_c = v_r cos e_theta + k_x e_x
        omega_c = omega_r + k_y v_r e_y + k_theta v_r sin e_theta

    and the torques are those that reach (v_c, omega_c) at the end of the control period,
    a = (command - current) / Ts, through the inverse dynamics.

    Args:
        pose: (x, y, theta) [m, m, rad].
        velocity: (v, omega) [m/s, rad/s].
        reference: the reference trajectory (privileged knowledge).
        k: the current reference sample.
        robot: the nominal robot (its torque limit normalises the action).
        gains: the gains of the law.

    Returns:
        (2,) float32 action in [-1, 1] (normalised tau_L, tau_R).
    """
    x, y, theta = (float(p) for p in pose[:3])
    v, omega = (float(u) for u in velocity)
    k = min(k, reference.num_samples - 1)
    dx, dy = float(reference.x[k]) - x, float(reference.y[k]) - y
    cos, sin = math.cos(theta), math.sin(theta)
    e_x, e_y = robot_frame(dx, dy, cos, sin)
    e_theta = wrap_angle(float(reference.theta[k]) - theta)
    v_ref, omega_ref = float(reference.v[k]), float(reference.omega[k])
    v_c, omega_c = backstepping_command(
        (e_x, e_y, e_theta), v_ref, omega_ref, (gains.k_x, gains.k_y, gains.k_theta)
    )
    dt = reference.dt
    tau_left, tau_right = inverse_dynamics((v_c - v) / dt, (omega_c - omega) / dt, robot)
    action = np.array([tau_left, tau_right]) / robot.torque_limit
    return np.clip(action, -1.0, 1.0).astype(np.float32)


# -- the episode ---------------------------------------------------------------------------


def main(args: Args) -> dict[str, Any]:
    """Run the episode, print progress and a summary, and save the picture(s).

    Args:
        args: the parsed arguments.

    Returns:
        The summary: ``steps``, ``return``, ``rms_error`` [m], ``mse`` (x, y, theta)
        [m², m², rad²], ``collision_steps``, ``first_collision_time`` [s] (None without one),
        ``terminated``, ``truncated``, ``out`` and ``gif`` (the files written).

    """
    from gym_cnc import figures

    env = gym.make(
        args.env,
        render_mode="rgb_array" if args.gif else None,
        terminate_on_collision=args.stop_on_collision,
    )
    _obs, info = env.reset(seed=args.seed)
    unwrapped: Any = env.unwrapped
    task = unwrapped.task
    reference: Reference = task.reference
    limit = env.spec.max_episode_steps if env.spec is not None else None
    planned = reference.num_samples - 1 if limit is None else min(limit, reference.num_samples - 1)
    if args.steps is not None:
        planned = min(planned, args.steps)
    print(
        f"gym-cnc demo: {args.env}, seed {args.seed}\n"
        f"  reference '{reference.name}': {reference.num_samples} samples every "
        f"{reference.dt:g} s ({reference.duration:g} s, {reference.length:.2f} m), "
        f"{len(task.obstacles)} obstacle(s)\n"
        f"  controller: the demo's Kanayama back-stepping tracker (ignores obstacles)\n"
        f"  running {planned} steps ..."
    )

    poses = [info["pose"]]
    references = [info["reference_pose"]]
    errors: list[float] = []
    frames: list[Any] = [env.render()] if args.gif else []
    total = 0.0
    collision_steps = 0
    first_collision: float | None = None
    terminated = truncated = False
    report_every = max(1, planned // 5)
    step = 0
    while step < planned and not (terminated or truncated):
        action = _tracking_action(
            info["pose"], info["velocity"], reference, unwrapped.step_index, task.robot
        )
        _obs, reward, terminated, truncated, info = env.step(action)
        step += 1
        total += float(reward)
        errors.append(float(info["tracking_error"]))
        poses.append(info["pose"])
        references.append(info["reference_pose"])
        if info["collided"]:
            collision_steps += 1
            if first_collision is None:
                first_collision = float(info["time"])
        if args.gif:
            frames.append(env.render())
        if step % report_every == 0 or terminated or truncated or step == planned:
            print(
                f"  step {step:4d}  t = {info['time']:5.1f} s  error {errors[-1]:.3f} m  "
                f"return {total:8.2f}" + ("  (in collision)" if info["collided"] else "")
            )
    env.close()

    pose_array = np.array(poses)
    ref_array = np.array(references)
    diff = ref_array[1:] - pose_array[1:]
    diff[:, 2] = wrap_angle(diff[:, 2])
    mse = tuple(float(m) for m in np.mean(diff**2, axis=0))
    rms = float(np.sqrt(np.mean(np.square(errors))))
    summary: dict[str, Any] = {
        "steps": step,
        "return": total,
        "rms_error": rms,
        "mse": mse,
        "collision_steps": collision_steps,
        "first_collision_time": first_collision,
        "terminated": bool(terminated),
        "truncated": bool(truncated),
        "out": args.out,
        "gif": args.gif,
    }

    if terminated:
        ended = "terminated: a collision or the robot left the arena"
    elif truncated:
        ended = "reached the end of the reference"
    else:
        ended = f"stopped after --steps {step}"
    print(f"\nSummary ({ended})")
    print(f"  steps            {step} ({step * reference.dt:g} s)")
    print(f"  return           {total:.2f}  ({total / step:.3f} per step)")
    print(f"  tracking RMS     {rms:.3f} m  (max {max(errors):.3f} m)")
    print(f"  MSE x, y, theta  {mse[0]:.4f} m², {mse[1]:.4f} m², {mse[2]:.4f} rad²  (eq. 41)")
    if collision_steps:
        print(
            f"  collisions       {collision_steps} step(s) in contact, first at "
            f"t = {first_collision:g} s: this tracker ignores obstacles"
        )
        if not args.stop_on_collision:
            print("                   (the env itself ends the episode there: --stop-on-collision)")
    else:
        print("  collisions       none")

    ax = figures.plot_episode(task, pose_array, label="demo tracker")
    ax.set_title(
        f"{args.env}: {step} steps, RMS error {rms:.3f} m, {collision_steps} collision step(s)",
        fontsize=9,
    )
    figures.save_figure(ax, args.out)
    print(f"\nSaved the episode's picture to {args.out}")
    if args.gif:
        fps = float(unwrapped.metadata.get("render_fps", 10))
        figures.save_frames_gif(frames, args.gif, fps=fps)
        print(f"Saved the animation ({len(frames)} frames) to {args.gif}")
    return summary


# -- command line --------------------------------------------------------------------------


def parse_args(argv: Sequence[str] | None = None) -> Args:
    """Parse the command line into :class:`Args` (``--help`` shows each field's docstring).

    Invalid values end the program with argparse's usage message (exit status 2).
    """
    return cli.parse(
        Args, argv, prog="python -m gym_cnc.demo", description=(__doc__ or "").split("\n", 1)[0]
    )


if __name__ == "__main__":
    main(parse_args(sys.argv[1:]))
