"""Off-line training of the posture identifier (paper §4; ``baselines.cognitive.identifier``).

``python -m baselines.cognitive.train_identifier [--seed S] [--epochs N] [--out FILE]`` excites
the robot model (``gym_cnc.dynamics.step``, the paper's ``RobotParams``, Ts = 0.5 s, no
disturbance) with pseudo-random binary signals, fits the modified Elman network of eqs. 4–5 by
minimising eq. 6, reports eq. 6 on the training set, on a held-out PRBS record and on a
lemniscate-tracking run, and writes the weights. Same seed and arguments → byte-identical file
on the same machine and numpy/OpenBLAS build (the command line runs BLAS on one thread; other
thread counts or CPUs change the weights in the ~10th digit). The shipped
``baselines/cognitive/data/identifier.npz`` is the default run written with
``--out baselines/cognitive/data/identifier.npz``; without ``--out`` the weights go to
``identifier.npz`` in the working directory, so a rerun never overwrites the shipped file.

**Excitation (open in the paper).** The plant has no friction, so a torque PRBS integrates into a
velocity random walk. We excite through *velocity commands* instead: each channel
(v, omega) holds a command level that, at every period, is redrawn uniformly in its range with
probability ``switch_probability`` (an amplitude-modulated PRBS); the torque is the inverse
dynamics (docs/paper-notes.md §1) of a random fraction (``tracking_gain``) of the acceleration that
would reach the command in one period, plus a binary PRBS dither of ±``dither`` [m/s², rad/s²],
clipped to the torque limit. v and omega then stay near ``v_range`` and ±``omega_max`` (with
the defaults, −0.21–0.42 m/s and ±1.6 rad/s, covering the lemniscate's 0.07–0.27 m/s and
±0.95 rad/s), and torque and velocity are decorrelated.

**Training set.** The paper's is 125 patterns; one such record covers the 4-D input space too
thinly to generalise (``--sequences 1`` fits it far below the held-out record's J, which
the script reports beside it), so the default is ``sequences`` = 8 independent records of
``patterns`` = 125 (1000 patterns).

**Optimiser.** ``"lm"`` (default): Levenberg–Marquardt on the residuals of eq. 6, whose
Jacobian is propagated forward through the context (real-time recurrent learning: the forward
twin of dynamic back-propagation); one epoch is one accepted LM step (the damping, starting
at ``learning_rate``, is raised ×10 until J decreases and lowered ×10 after), and training
stops early when no damping decreases J (the script prints the J it reached; the fit time is
table (c) of ``python benchmarks/bench_controller.py``). ``"gd"``: the paper's steepest descent
on the dynamic back-propagation gradient with its learning rate 0.1, which on our normalised
data ends far above the paper's J = 5.7e-6 (docs/controller.md).
"""

from __future__ import annotations

import os

if __name__ == "__main__":
    # The thread count changes the last bits of the weights (a 1-thread and a 2-thread run
    # differ by ~1e-10); one thread is also the fastest for these small matrices.
    os.environ["OPENBLAS_NUM_THREADS"] = "1"

import dataclasses
import math
import sys
import time
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from tqdm import tqdm

from baselines.cognitive import identifier as idf
from baselines.cognitive import identifier_io as weights
from baselines.cognitive import identifier_learning as learning
from baselines.cognitive.identifier import ElmanParams, FloatArray
from gym_cnc import cli, dynamics
from gym_cnc.trajectories import lemniscate


@dataclasses.dataclass(frozen=True)
class Excitation:
    """The velocity-command PRBS that excites the robot (see the module docstring).

    Attributes:
        v_range: (low, high) linear-velocity command levels [m/s].
        omega_max: angular-velocity command levels in ±omega_max [rad/s].
        switch_probability: chance per period that a command level is redrawn.
        tracking_gain: (low, high) of the fraction of the one-period command error applied.
        dither: amplitude of the binary PRBS added to (v', omega') [m/s², rad/s²].
    """

    v_range: tuple[float, float] = (-0.1, 0.35)
    omega_max: float = 1.2
    switch_probability: float = 0.3
    tracking_gain: tuple[float, float] = (0.2, 1.0)
    dither: tuple[float, float] = (0.1, 0.5)


@dataclasses.dataclass
class Args:
    """Command-line arguments."""

    seed: int = 0
    """random seed (data and weights)"""
    epochs: int = 300
    """optimiser epochs"""
    out: str = "identifier.npz"
    """weights file to write (.npz); the shipped one is baselines/cognitive/data/identifier.npz"""
    hidden_size: int = 8
    """H, hidden/context units"""
    alpha: float = 0.5
    """context self-connection"""
    activation: Literal["tanh", "sigmoid"] = "tanh"
    """the hidden units' activation"""
    patterns: int = 125
    """patterns per PRBS record"""
    sequences: int = 8
    """PRBS records for training"""
    optimizer: Literal["lm", "gd"] = "lm"
    """lm (Levenberg-Marquardt) or gd (gradient descent)"""
    learning_rate: float = 0.1
    """gd: step size; lm: initial damping"""
    control_dt: float = 0.5
    """Ts [s]"""
    progress: bool = True
    """show a progress bar"""


def prbs_dataset(
    rng: np.random.Generator,
    sequences: int,
    patterns: int,
    robot: dynamics.RobotParams | None = None,
    excitation: Excitation | None = None,
    control_dt: float = 0.5,
    disturbance: dynamics.Disturbance | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Simulate PRBS-excited records of the robot model.

    Args:
        rng: the random generator.
        sequences: S, independent records (random initial pose and velocities).
        patterns: T, periods per record.
        robot: the plant (default: the paper's).
        excitation: the PRBS (default :class:`Excitation`).
        control_dt: Ts [s].
        disturbance: default none (the identifier learns the nominal model).

    Returns:
        ((S, T, 7) inputs G(k) in the order of ``identifier.INPUT_NAMES``,
        (S, T, 3) measured next poses q(k+1)).
    """
    robot = robot or dynamics.RobotParams()
    ex = excitation or Excitation()
    dist = disturbance or dynamics.Disturbance.off()
    quad = dynamics.Quadrature.make(control_dt)
    (v_lo, v_hi), w_max, s = ex.v_range, ex.omega_max, sequences
    state: tuple[Any, ...] = (
        rng.uniform(-1.0, 1.0, s),
        rng.uniform(-1.0, 1.0, s),
        rng.uniform(-math.pi, math.pi, s),
        rng.uniform(v_lo, v_hi, s),
        rng.uniform(-w_max, w_max, s),
    )
    command = np.stack([rng.uniform(v_lo, v_hi, s), rng.uniform(-w_max, w_max, s)])
    low, high = np.array([[v_lo], [-w_max]]), np.array([[v_hi], [w_max]])
    inputs = np.empty((s, patterns, 7))
    next_poses = np.empty((s, patterns, 3))
    for k in range(patterns):
        redraw = rng.random((2, s)) < ex.switch_probability
        command = np.where(redraw, rng.uniform(low, high, (2, s)), command)
        gain = rng.uniform(*ex.tracking_gain, (2, s))
        bits = np.where(rng.random((2, s)) < 0.5, -1.0, 1.0)
        accel = gain * (command - np.stack(state[3:])) / control_dt
        accel += np.array(ex.dither)[:, None] * bits
        tau_l, tau_r = dynamics.inverse_dynamics(accel[0], accel[1], robot)
        tau = np.clip(np.stack([tau_l, tau_r]), -robot.torque_limit, robot.torque_limit)
        inputs[:, k] = np.stack([tau[0], tau[1], *state], axis=-1)
        state = dynamics.step(state, (tau[0], tau[1]), k * control_dt, robot, dist, quad, xp=np)
        next_poses[:, k] = np.stack(state[:3], axis=-1)
    return inputs, next_poses


def lemniscate_dataset(
    robot: dynamics.RobotParams | None = None,
    control_dt: float = 0.5,
    disturbance: dynamics.Disturbance | None = None,
) -> tuple[FloatArray, FloatArray]:
    """A lemniscate-tracking record (eq. 39, start (0.75, -0.25, π/2) at rest), (1, K-1, ·).

    The torques come from Kanayama's law (eq. 12; k_x = 1, k_y = 10, k_theta = 3) turned into
    torques by one-period inverse dynamics — a stand-in for the paper's controller that visits
    the same operating points.
    """
    robot = robot or dynamics.RobotParams()
    dist = disturbance or dynamics.Disturbance.off()
    quad = dynamics.Quadrature.make(control_dt)
    ref = lemniscate(dt=control_dt)
    state: tuple[float, float, float, float, float] = (0.75, -0.25, math.pi / 2, 0.0, 0.0)
    rows, poses = [], []
    for k in range(ref.num_samples - 1):
        x, y, th, v, w = state
        xr, yr, thr = ref.pose(k + 1)
        dx, dy = xr - x, yr - y
        e_x, e_y = math.cos(th) * dx + math.sin(th) * dy, -math.sin(th) * dx + math.cos(th) * dy
        e_th = thr - th
        vr, wr = float(ref.v[k + 1]), float(ref.omega[k + 1])
        v_c = vr * math.cos(e_th) + 1.0 * e_x
        w_c = wr + 10.0 * vr * e_y + 3.0 * vr * math.sin(e_th)
        tau_l, tau_r = dynamics.inverse_dynamics(
            (v_c - v) / control_dt, (w_c - w) / control_dt, robot
        )
        lim = robot.torque_limit
        tau = (min(max(tau_l, -lim), lim), min(max(tau_r, -lim), lim))
        rows.append([tau[0], tau[1], *state])
        state = dynamics.step(state, tau, k * control_dt, robot, dist, quad)
        poses.append(state[:3])
    return np.array(rows)[None], np.array(poses)[None]


def _flatten(params: ElmanParams) -> FloatArray:
    return np.concatenate([w.ravel() for w in params.weights])


def _unflatten(params: ElmanParams, vector: FloatArray) -> ElmanParams:
    parts, start = [], 0
    for w in params.weights:
        parts.append(vector[start : start + w.size].reshape(w.shape))
        start += w.size
    return params.with_weights(tuple(parts))


def residual_jacobian(
    params: ElmanParams, g: FloatArray, y: FloatArray, context: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Residuals o - y of eq. 6 and their Jacobian, by forward propagation through the context.

    Args:
        params: the network.
        g, y: (S, T, 4) normalised inputs and (S, T, 3) normalised targets.
        context: (S, H) c(0).

    Returns:
        ((S T 3,) residuals, (S T 3, P) Jacobian), P the number of weights, ordered as the
        flattened (VH, VC, Vb, W, Wb).
    """
    n_seq, n_steps, n_in = g.shape
    hid, n_out = params.hidden_size, idf.N_OUTPUTS
    o_vc = hid * n_in
    o_vb = o_vc + hid * hid
    o_w = o_vb + hid
    o_wb = o_w + n_out * hid
    n_par = o_wb + n_out
    rows_h, rows_o = np.arange(hid)[:, None], np.arange(n_out)[:, None]
    col_vh = rows_h * n_in + np.arange(n_in)
    col_vc = o_vc + rows_h * hid + np.arange(hid)
    col_w = o_w + rows_o * hid + np.arange(hid)
    diag_h, diag_o = np.arange(hid), np.arange(n_out)
    pre = g @ params.VH.T + params.Vb
    c = context
    d_c = np.zeros((n_seq, hid, n_par))
    res = np.empty((n_seq, n_steps, n_out))
    jac = np.empty((n_seq, n_steps, n_out, n_par))
    for k in range(n_steps):
        h, slope = idf.activate(params, pre[:, k] + c @ params.VC.T)
        d_z = params.VC @ d_c
        d_z[:, rows_h, col_vh] += g[:, k, None, :]
        d_z[:, rows_h, col_vc] += c[:, None, :]
        d_z[:, diag_h, o_vb + diag_h] += 1.0
        d_h = slope[:, :, None] * d_z
        d_o = params.W @ d_h
        d_o[:, rows_o, col_w] += h[:, None, :]
        d_o[:, diag_o, o_wb + diag_o] += 1.0
        jac[:, k] = d_o
        res[:, k] = h @ params.W.T + params.Wb - y[:, k]
        d_c = params.alpha * d_c + d_h
        c = params.alpha * c + h
    return res.ravel(), jac.reshape(-1, n_par)


def _loss(params: ElmanParams, g: FloatArray, y: FloatArray, context: FloatArray) -> float:
    pre = g @ params.VH.T + params.Vb
    c, total = context, 0.0
    for k in range(g.shape[1]):
        h, _ = idf.activate(params, pre[:, k] + c @ params.VC.T)
        err = h @ params.W.T + params.Wb - y[:, k]
        total += float(np.sum(err * err))
        c = params.alpha * c + h
    return total / (g.shape[0] * g.shape[1])


def fit(
    params: ElmanParams,
    inputs: FloatArray,
    next_poses: FloatArray,
    epochs: int,
    optimizer: Literal["lm", "gd"] = "lm",
    learning_rate: float = 0.1,
    progress: bool = False,
) -> tuple[ElmanParams, list[float]]:
    """Minimise eq. 6 (normalised) on teacher-forced records, each started from c(0) = 0.

    Args:
        params: initial network (its normalisation is used as is).
        inputs, next_poses: (S, T, 7) and (S, T, 3) records.
        epochs: LM steps or gradient steps.
        optimizer: ``"lm"`` (Levenberg–Marquardt) or ``"gd"`` (steepest descent, BPTT).
        learning_rate: gd step size, or the initial LM damping.
        progress: show a tqdm bar.

    Returns:
        (trained network, J per epoch).
    """
    g = idf.normalise_inputs(params, inputs)
    y = idf.normalise_targets(params, inputs, next_poses)
    c0 = np.zeros((g.shape[0], params.hidden_size))
    history: list[float] = []
    damping = learning_rate
    bar = tqdm(
        range(epochs), desc=f"identifier ({optimizer})", disable=not progress, file=sys.stderr
    )
    loss = _loss(params, g, y, c0)
    for _ in bar:
        if optimizer == "gd":
            loss, grads, _ = learning.bptt_gradient(params, g, y, c0)
            params = params.with_weights(
                tuple(w - learning_rate * d for w, d in zip(params.weights, grads, strict=True))
            )
        else:
            if damping >= 1e10:  # no step decreased J at any damping: converged
                break
            res, jac = residual_jacobian(params, g, y, c0)
            normal, rhs = jac.T @ jac, jac.T @ res
            vector = _flatten(params)
            while damping < 1e10:
                trial = _unflatten(
                    params, vector - np.linalg.solve(normal + damping * np.eye(len(vector)), rhs)
                )
                trial_loss = _loss(trial, g, y, c0)
                if trial_loss < loss:
                    params, loss, damping = trial, trial_loss, max(damping / 10.0, 1e-12)
                    break
                damping *= 10.0
        history.append(loss)
        bar.set_postfix(J=f"{loss:.3e}", refresh=False)
    if optimizer == "gd":
        history[-1] = _loss(params, g, y, c0)
    return params, history


def main(args: Args) -> dict[str, Any]:
    """Generate the data, train, evaluate and write ``args.out``; returns the results."""
    if args.optimizer not in ("lm", "gd"):
        raise ValueError(f"optimizer must be 'lm' or 'gd', got {args.optimizer!r}")
    if args.activation not in ("tanh", "sigmoid"):
        raise ValueError(f"activation must be 'tanh' or 'sigmoid', got {args.activation!r}")
    if args.epochs < 1 or args.sequences < 1 or args.patterns < 1 or args.hidden_size < 1:
        raise ValueError(
            "epochs, sequences, patterns and hidden_size must be >= 1, got "
            f"{args.epochs}, {args.sequences}, {args.patterns}, {args.hidden_size}"
        )
    data_rng, test_rng, init_rng = (np.random.default_rng([args.seed, i]) for i in range(3))
    excitation = Excitation()
    inputs, next_poses = prbs_dataset(
        data_rng, args.sequences, args.patterns, excitation=excitation, control_dt=args.control_dt
    )
    params = idf.init_params(
        args.hidden_size,
        init_rng,
        alpha=args.alpha,
        activation=args.activation,
        normalisation=idf.fit_normalisation(inputs, next_poses),
    )
    start = time.perf_counter()
    params, history = fit(
        params,
        inputs,
        next_poses,
        args.epochs,
        args.optimizer,
        args.learning_rate,
        args.progress,
    )
    seconds = time.perf_counter() - start
    held_out = prbs_dataset(
        test_rng, 4, args.patterns, excitation=excitation, control_dt=args.control_dt
    )
    results = {
        "train": learning.sequence_loss(params, inputs, next_poses),
        "held_out_prbs": learning.sequence_loss(params, *held_out),
        "lemniscate": learning.sequence_loss(
            params, *lemniscate_dataset(control_dt=args.control_dt)
        ),
        "lemniscate_velocity_disturbance": learning.sequence_loss(
            params,
            *lemniscate_dataset(control_dt=args.control_dt, disturbance=dynamics.Disturbance()),
        ),
    }
    config = {**dataclasses.asdict(args), "excitation": dataclasses.asdict(excitation)}
    del config["out"], config["progress"]
    weights.save_identifier(
        args.out, params, {"training": config, "results": results, "epochs_run": len(history)}
    )
    print(
        f"trained in {seconds:.1f} s; eq. 6 J (physical, m²+m²+rad²): "
        + ", ".join(f"{name} {r['J_physical']:.3g}" for name, r in results.items())
        + f"; normalised training J {results['train']['J_normalised']:.3g}; wrote {args.out}"
    )
    return {"results": results, "history": history, "seconds": seconds, "params": params}


def parse_args(argv: Sequence[str] | None = None) -> Args:
    """Build :class:`Args` from the command line (:func:`gym_cnc.cli.parse`)."""
    return cli.parse(Args, argv, prog="python -m baselines.cognitive.train_identifier")


if __name__ == "__main__":
    from baselines.cli import run

    run(lambda: main(parse_args()), "python -m baselines.cognitive.train_identifier")
