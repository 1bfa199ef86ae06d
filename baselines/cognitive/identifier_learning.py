"""Learning of the posture identifier: the loss of eq. 6 and its gradient (paper §4).

**Loss, eq. 6.** J = (1/np) sum_i (e_x² + e_y² + e_theta²), the summed squared error of the
three components averaged over the np patterns. Because the output map is a rotation plus a
translation, the pose error equals the increment error; J is minimised on the *normalised*
increments (each component divided by out_scale) and reported in both scales (physical J in
m², m², rad² summed, as eq. 6 is written).

**Learning.** :func:`bptt_gradient` is dynamic back-propagation (back-propagation through time
through the context, gradients with respect to VH, VC, Vb, W, Wb; alpha stays fixed, as the
paper says). :func:`adapt` is one on-line gradient step on the one-step error of eq. 6, the
context held (depth-1 truncation, the classic Elman rule), by default with the normalised-LMS
step size (the plain step's stable range depends on the operating point).

The network itself (eqs. 4–5) is :mod:`baselines.cognitive.identifier`; the off-line training
that uses :func:`bptt_gradient` is ``python -m baselines.cognitive.train_identifier``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from baselines.cognitive.identifier import (
    INPUT_NAMES,
    N_OUTPUTS,
    ElmanParams,
    FloatArray,
    activate,
    check_step,
    forward_sequence,
    normalise_inputs,
    normalise_targets,
    robot_frame_increment,
)
from gym_cnc.geometry import wrap_angle


def bptt_gradient(
    params: ElmanParams, g: FloatArray, y: FloatArray, context: FloatArray
) -> tuple[float, tuple[FloatArray, ...], FloatArray]:
    """Loss of eq. 6 on normalised outputs and its gradient by dynamic back-propagation.

    Args:
        params: the network.
        g: (S, T, 4) normalised network inputs (:func:`normalise_inputs`).
        y: (S, T, 3) normalised targets (:func:`normalise_targets`).
        context: (S, H) c(0).

    Returns:
        (J, gradients of J with respect to (VH, VC, Vb, W, Wb), (S, H) final context), where
        J = (1 / (S T)) sum over patterns of the summed squared normalised error (eq. 6).
    """
    n_seq, n_steps, _ = g.shape
    hidden = params.hidden_size
    pre = g @ params.VH.T + params.Vb  # input part of eq. 4, all steps at once
    hs = np.empty((n_seq, n_steps, hidden))
    slopes = np.empty_like(hs)
    cs = np.empty_like(hs)
    c = context
    vc_t = params.VC.T
    for k in range(n_steps):
        cs[:, k] = c
        h, slopes[:, k] = activate(params, pre[:, k] + c @ vc_t)
        hs[:, k] = h
        c = params.alpha * c + h
    err = hs @ params.W.T + params.Wb - y
    n_patterns = n_seq * n_steps
    loss = float(np.sum(err * err)) / n_patterns
    d_out = (2.0 / n_patterns) * err
    d_h_out = d_out @ params.W
    d_z = np.empty_like(hs)
    d_c = np.zeros((n_seq, hidden))  # dJ/dc(k+1), from the future
    for k in range(n_steps - 1, -1, -1):
        dz = (d_h_out[:, k] + d_c) * slopes[:, k]
        d_z[:, k] = dz
        d_c = dz @ params.VC + params.alpha * d_c
    flat_dz = d_z.reshape(n_patterns, hidden)
    grads = (
        flat_dz.T @ g.reshape(n_patterns, -1),
        flat_dz.T @ cs.reshape(n_patterns, hidden),
        flat_dz.sum(axis=0),
        d_out.reshape(n_patterns, -1).T @ hs.reshape(n_patterns, hidden),
        d_out.reshape(n_patterns, -1).sum(axis=0),
    )
    return loss, grads, c


def sequence_loss(
    params: ElmanParams, inputs: ArrayLike, next_poses: ArrayLike, context: ArrayLike | None = None
) -> dict[str, float]:
    """Eq. 6 of the series-parallel predictions on sequences, in both scales.

    Args:
        params: the network.
        inputs: (T, 7) or (S, T, 7).
        next_poses: (T, 3) or (S, T, 3) measured poses q(k+1).
        context: c(0); zeros if None.

    Returns:
        ``J_physical`` [m² + m² + rad² per pattern], ``J_normalised`` (each increment component
        divided by out_scale), and ``rmse_x``, ``rmse_y`` [m], ``rmse_theta`` [rad].
    """
    pred, _ = forward_sequence(params, inputs, context)
    target = np.asarray(next_poses, dtype=np.float64)
    err = target - pred
    err[..., 2] = wrap_angle(err[..., 2])
    flat = err.reshape(-1, N_OUTPUTS)
    x = np.asarray(inputs, dtype=np.float64)
    inc_err = robot_frame_increment(x[..., 2:5], target) - robot_frame_increment(x[..., 2:5], pred)
    norm = (inc_err / params.out_scale).reshape(-1, N_OUTPUTS)
    rmse = np.sqrt(np.mean(flat * flat, axis=0))
    return {
        "J_physical": float(np.mean(np.sum(flat * flat, axis=1))),
        "J_normalised": float(np.mean(np.sum(norm * norm, axis=1))),
        "rmse_x": float(rmse[0]),
        "rmse_y": float(rmse[1]),
        "rmse_theta": float(rmse[2]),
    }


def adapt(
    params: ElmanParams,
    context: ArrayLike,
    inputs: ArrayLike,
    measured_next_pose: ArrayLike,
    lr: float,
    *,
    normalised: bool = True,
) -> ElmanParams:
    """One on-line gradient step on eq. 6 for the latest pattern (context held fixed).

    J_k = sum_j e_j² with e the normalised one-step error; its gradient 2 Jᵀ e (J the (3, P)
    sensitivity of the normalised outputs to the weights) comes from :func:`bptt_gradient`
    with T = 1. A plain step ``w -= lr * grad`` is stable only for lr < 1 / λ_max(J Jᵀ), about
    1e-4 for the shipped weights, and that bound moves with the operating point; the default
    ``normalised=True`` takes the normalised-LMS step ``w -= lr * grad / (2 ||J||_F²)`` instead,
    which removes at most the fraction ``lr`` of the error along any direction and is stable for
    0 < lr < 2 at every operating point.

    Args:
        params: the network.
        context: c(k) used for the prediction: (H,).
        inputs: G(k): (7,).
        measured_next_pose: q(k+1) measured after the step: (3,).
        lr: step size (> 0); a fraction of the error when ``normalised``.
        normalised: scale the step by 1 / (2 ||J||_F²).

    Returns:
        The updated parameters (the input is not modified).
    """
    if not (math.isfinite(lr) and lr > 0):
        raise ValueError(f"lr must be a finite number > 0, got {lr!r}")
    c, x = check_step(params, context, inputs)
    if x.shape != (len(INPUT_NAMES),) or c.shape != (params.hidden_size,):
        raise ValueError(
            f"adapt takes one pattern: inputs (7,) and context "
            f"({params.hidden_size},), got {x.shape} and {c.shape}"
        )
    g = normalise_inputs(params, x)
    y = normalise_targets(params, x, measured_next_pose)
    _, grads, _ = bptt_gradient(params, g.reshape(1, 1, -1), y.reshape(1, 1, -1), c.reshape(1, -1))
    step = lr
    if normalised:
        # ||J||_F²: d o / d (W, Wb) is (h, 1) per output; d o_a / d (VH, VC, Vb) row i is
        # W[a, i] F'(z_i) (g, c, 1).
        h, slope = activate(params, g @ params.VH.T + c @ params.VC.T + params.Vb)
        sens = float(np.sum((params.W * slope) ** 2)) * float(1.0 + g @ g + c @ c)
        step = lr / (2.0 * (N_OUTPUTS * float(1.0 + h @ h) + sens))
    return params.with_weights(
        tuple(w - step * d for w, d in zip(params.weights, grads, strict=True))
    )
