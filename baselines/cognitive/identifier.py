"""Posture identifier: the paper's modified Elman recurrent network (eqs. 4–6).

The identifier predicts the robot's next pose q_m(k+1) = (x_m, y_m, theta_m) one control period
(Ts = 0.5 s) ahead from the wheel torques applied over the period and the robot's measured state.
Every function here is pure numpy; the parameters are an immutable :class:`ElmanParams`.

**Network (eqs. 4–5, ``docs/paper-notes.md`` §3).** With hidden size H and F = tanh (or the
logistic sigmoid)::

    c(k)   = alpha c(k-1) + h(k-1)               context units, self-connection alpha (fixed)
    h(k)   = F(VH g(k) + VC c(k) + Vb)           eq. 4
    o(k)   = W h(k) + Wb                         eq. 5, linear output layer
    q_m(k+1) = q(k) (+) D(o(k))                  fixed rigid-motion output map (below)

c(0) = 0 at the start of an episode. The carried state is the context *for the next step*:
:func:`forward` takes c(k) and returns c(k+1) = alpha c(k) + h(k).

**Inputs G(k) (open in the paper; our choice).** The public input vector is
``(tau_L, tau_R, x, y, theta, v, omega)``: the two wheel torques [N·m] held over the period,
the measured pose [m, m, rad] and the measured body velocities [m/s, rad/s] (the environment
observes v and omega). The next pose is a function of exactly these (the plant is
(x, y, theta, v, omega) driven by the torque), so the one-step problem is well-posed; without
v and omega the network would have to rebuild them from past poses, and with no friction in
the plant v is the integral of *all* past torques. The increment of the pose expressed in the
robot frame does not depend on (x, y, theta) at all — the dynamics are invariant under planar
rigid motions — so the trained layers see only g(k) = A (u(k) - mu_u) with
u = (tau_L, tau_R, v, omega), and the pose enters through the fixed, untrained output map::

    D(o)      = out_mean + out_scale * o         de-normalised increment (forward, left, dtheta)
    q (+) d   = (x + cos(theta) d_f - sin(theta) d_l,  y + sin(theta) d_f + cos(theta) d_l,
                 theta + d_theta)

A network fed (x, y) would only be valid in the region the excitation happened to visit.
With v and omega measured, the nominal plant's one-step map is static, so the context units
(kept, as the paper's structure) carry no information the inputs lack; they matter only for
effects outside the inputs (an unmodelled disturbance, a model mismatch being adapted to).

**Normalisation.** mu_u and the symmetric whitening matrix A = Sigma_u^(-1/2) come from the
training inputs (the two torques are nearly opposite, tau_L + tau_R being ~50× smaller than
tau_R - tau_L for this robot's inertia; whitening decorrelates them); out_mean and out_scale
are the per-component mean and standard deviation of the training increments.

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

**Jacobian.** :func:`jacobian_torque` gives d q_m(k+1) / d (tau_L, tau_R) analytically, for the
controller's gain update (eq. 22); the context does not depend on the current torque.

Weights live in a ``.npz`` file (:func:`save_identifier`, :func:`load_identifier`).
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
Activation = Literal["tanh", "sigmoid"]

FORMAT_VERSION = 1
INPUT_NAMES: tuple[str, ...] = ("tau_left", "tau_right", "x", "y", "theta", "v", "omega")
NETWORK_INPUT_NAMES: tuple[str, ...] = ("tau_left", "tau_right", "v", "omega")
INCREMENT_NAMES: tuple[str, ...] = ("forward", "left", "theta")
OUTPUT_NAMES: tuple[str, ...] = ("x", "y", "theta")
WEIGHT_NAMES: tuple[str, ...] = ("VH", "VC", "Vb", "W", "Wb")
_NET_COLUMNS = (0, 1, 5, 6)  # columns of INPUT_NAMES fed to the trained layers
N_INPUTS = len(NETWORK_INPUT_NAMES)
N_OUTPUTS = len(OUTPUT_NAMES)
DEFAULT_WEIGHTS = Path(__file__).resolve().parent / "data" / "identifier.npz"


@dataclasses.dataclass(frozen=True, eq=False)
class ElmanParams:
    """Weights and fixed constants of the modified Elman identifier (eqs. 4–5).

    Attributes:
        VH: (H, 4) input-to-hidden weights (eq. 4).
        VC: (H, H) context-to-hidden weights (eq. 4).
        Vb: (H,) hidden biases (eq. 4).
        W: (3, H) hidden-to-output weights (eq. 5).
        Wb: (3,) output biases (eq. 5).
        alpha: fixed self-connection of the context units, 0 <= alpha < 1.
        activation: F of eq. 4, ``"tanh"`` or ``"sigmoid"``.
        in_mean: (4,) mean of u = (tau_L, tau_R, v, omega) [N·m, N·m, m/s, rad/s].
        in_transform: (4, 4) whitening matrix A, g = A (u - in_mean).
        out_mean: (3,) mean of the increment (forward, left, dtheta) [m, m, rad].
        out_scale: (3,) standard deviation of the increment [m, m, rad], > 0.
    """

    VH: FloatArray
    VC: FloatArray
    Vb: FloatArray
    W: FloatArray
    Wb: FloatArray
    alpha: float = 0.5
    activation: Activation = "tanh"
    in_mean: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(N_INPUTS))
    in_transform: FloatArray = dataclasses.field(default_factory=lambda: np.eye(N_INPUTS))
    out_mean: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(N_OUTPUTS))
    out_scale: FloatArray = dataclasses.field(default_factory=lambda: np.ones(N_OUTPUTS))

    def __post_init__(self) -> None:
        hidden = np.shape(self.Vb)[0] if np.ndim(self.Vb) == 1 else -1
        if hidden < 1:
            raise ValueError(
                f"ElmanParams.Vb must be a non-empty 1-D array, got shape {np.shape(self.Vb)}"
            )
        expected = expected_shapes(hidden)
        for name, shape in expected.items():
            arr = np.array(getattr(self, name), dtype=np.float64)
            if arr.shape != shape:
                raise ValueError(
                    f"ElmanParams.{name} must have shape {shape} for hidden size {hidden}, "
                    f"got {arr.shape}"
                )
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"ElmanParams.{name} must be finite")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if not (math.isfinite(self.alpha) and 0.0 <= self.alpha < 1.0):
            raise ValueError(f"ElmanParams.alpha must be in [0, 1), got {self.alpha!r}")
        object.__setattr__(self, "alpha", float(self.alpha))
        if self.activation not in ("tanh", "sigmoid"):
            raise ValueError(
                f"ElmanParams.activation must be 'tanh' or 'sigmoid', got {self.activation!r}"
            )
        if not np.all(self.out_scale > 0):
            raise ValueError(f"ElmanParams.out_scale must be > 0, got {self.out_scale}")

    @property
    def hidden_size(self) -> int:
        """H, the number of hidden (and context) units."""
        return int(self.Vb.shape[0])

    @property
    def weights(self) -> tuple[FloatArray, ...]:
        """The trainable arrays (VH, VC, Vb, W, Wb)."""
        return tuple(getattr(self, name) for name in WEIGHT_NAMES)

    def with_weights(self, weights: tuple[ArrayLike, ...]) -> ElmanParams:
        """A copy with the trainable arrays replaced (same order as :attr:`weights`)."""
        changes: dict[str, Any] = dict(zip(WEIGHT_NAMES, weights, strict=True))
        return dataclasses.replace(self, **changes)


def expected_shapes(hidden_size: int) -> dict[str, tuple[int, ...]]:
    """Shape of every array of :class:`ElmanParams` for a hidden size."""
    h = hidden_size
    return {
        "VH": (h, N_INPUTS),
        "VC": (h, h),
        "Vb": (h,),
        "W": (N_OUTPUTS, h),
        "Wb": (N_OUTPUTS,),
        "in_mean": (N_INPUTS,),
        "in_transform": (N_INPUTS, N_INPUTS),
        "out_mean": (N_OUTPUTS,),
        "out_scale": (N_OUTPUTS,),
    }


def init_params(
    hidden_size: int,
    rng: np.random.Generator,
    *,
    alpha: float = 0.5,
    activation: Activation = "tanh",
    normalisation: Mapping[str, FloatArray] | None = None,
) -> ElmanParams:
    """Random initial weights (uniform, Glorot scale; VC and W start small).

    Args:
        hidden_size: H.
        rng: the random generator.
        alpha: self-connection of the context units.
        activation: F of eq. 4.
        normalisation: ``in_mean``, ``in_transform``, ``out_mean``, ``out_scale``
            (see :func:`fit_normalisation`); identity if None.
    """
    h = hidden_size
    limit = math.sqrt(6.0 / (N_INPUTS + h))
    weights = {
        "VH": rng.uniform(-limit, limit, (h, N_INPUTS)),
        "VC": rng.uniform(-0.1, 0.1, (h, h)) / h,
        "Vb": rng.uniform(-0.1, 0.1, h),
        "W": rng.uniform(-1.0, 1.0, (N_OUTPUTS, h)) / math.sqrt(h),
        "Wb": np.zeros(N_OUTPUTS),
    }
    return ElmanParams(**weights, alpha=alpha, activation=activation, **(normalisation or {}))


def initial_context(params: ElmanParams, batch: int | None = None) -> FloatArray:
    """c(0) = 0: (H,) or (batch, H)."""
    shape = (params.hidden_size,) if batch is None else (batch, params.hidden_size)
    return np.zeros(shape)


def make_inputs(torque: ArrayLike, pose: ArrayLike, velocity: ArrayLike) -> FloatArray:
    """G(k) in the order of :data:`INPUT_NAMES` from its parts.

    Args:
        torque: (..., 2) (tau_L, tau_R) held over the coming period [N·m].
        pose: (..., 3) measured (x, y, theta) [m, m, rad].
        velocity: (..., 2) measured (v, omega) [m/s, rad/s].

    Returns:
        (..., 7) inputs for :func:`forward`.
    """
    parts = [np.asarray(a, dtype=np.float64) for a in (torque, pose, velocity)]
    batch = np.broadcast_shapes(*(p.shape[:-1] for p in parts))
    return np.concatenate([np.broadcast_to(p, (*batch, p.shape[-1])) for p in parts], axis=-1)


def robot_frame_increment(pose: ArrayLike, next_pose: ArrayLike) -> FloatArray:
    """(forward, left, dtheta) of ``next_pose`` relative to ``pose`` (the rotation of eq. 10).

    Args:
        pose, next_pose: (..., 3) poses (x, y, theta) [m, m, rad].

    Returns:
        (..., 3) increment [m, m, rad]; dtheta is wrapped to [-pi, pi).
    """
    q = np.asarray(pose, dtype=np.float64)
    q1 = np.asarray(next_pose, dtype=np.float64)
    dx, dy = q1[..., 0] - q[..., 0], q1[..., 1] - q[..., 1]
    c, s = np.cos(q[..., 2]), np.sin(q[..., 2])
    dth = np.mod(q1[..., 2] - q[..., 2] + np.pi, 2.0 * np.pi) - np.pi
    return np.stack([c * dx + s * dy, -s * dx + c * dy, dth], axis=-1)


def compose_pose(pose: ArrayLike, increment: ArrayLike) -> FloatArray:
    """q (+) d: apply a robot-frame increment to a pose (inverts :func:`robot_frame_increment`)."""
    q = np.asarray(pose, dtype=np.float64)
    d = np.asarray(increment, dtype=np.float64)
    c, s = np.cos(q[..., 2]), np.sin(q[..., 2])
    return np.stack(
        [
            q[..., 0] + c * d[..., 0] - s * d[..., 1],
            q[..., 1] + s * d[..., 0] + c * d[..., 1],
            q[..., 2] + d[..., 2],
        ],
        axis=-1,
    )


def fit_normalisation(inputs: ArrayLike, next_poses: ArrayLike) -> dict[str, FloatArray]:
    """Input whitening and output scaling from training data (see the module docstring).

    Args:
        inputs: (..., 7) input vectors in the order of :data:`INPUT_NAMES`.
        next_poses: (..., 3) the measured next poses.

    Returns:
        ``in_mean``, ``in_transform``, ``out_mean``, ``out_scale`` for :class:`ElmanParams`.
    """
    x = np.asarray(inputs, dtype=np.float64)
    u = x[..., _NET_COLUMNS].reshape(-1, N_INPUTS)
    d = robot_frame_increment(x[..., 2:5], next_poses).reshape(-1, N_OUTPUTS)
    mean = u.mean(axis=0)
    eigval, eigvec = np.linalg.eigh(np.cov(u, rowvar=False))
    transform = (eigvec / np.sqrt(np.maximum(eigval, 1e-12 * eigval.max()))) @ eigvec.T
    return {
        "in_mean": mean,
        "in_transform": transform,
        "out_mean": d.mean(axis=0),
        "out_scale": np.maximum(d.std(axis=0), 1e-12),
    }


def activate(params: ElmanParams, z: FloatArray) -> tuple[FloatArray, FloatArray]:
    """F(z) of eq. 4 and its derivative F'(z), elementwise."""
    if params.activation == "tanh":
        h = np.tanh(z)
        return h, 1.0 - h * h
    h = 1.0 / (1.0 + np.exp(-z))
    return h, h * (1.0 - h)


def normalise_inputs(params: ElmanParams, inputs: ArrayLike) -> FloatArray:
    """g = A (u - mu_u) for (..., 7) inputs: (..., 4)."""
    u = np.asarray(inputs, dtype=np.float64)[..., _NET_COLUMNS]
    return (u - params.in_mean) @ params.in_transform.T


def normalise_targets(params: ElmanParams, inputs: ArrayLike, next_poses: ArrayLike) -> FloatArray:
    """Normalised target increments (d - out_mean) / out_scale: (..., 3)."""
    pose = np.asarray(inputs, dtype=np.float64)[..., 2:5]
    return (robot_frame_increment(pose, next_poses) - params.out_mean) / params.out_scale


def _check(params: ElmanParams, context: ArrayLike, inputs: ArrayLike) -> tuple[FloatArray, ...]:
    c = np.asarray(context, dtype=np.float64)
    x = np.asarray(inputs, dtype=np.float64)
    if x.shape[-1:] != (len(INPUT_NAMES),):
        raise ValueError(
            f"inputs must have a last axis of {len(INPUT_NAMES)} {INPUT_NAMES}, got shape {x.shape}"
        )
    if c.shape[-1:] != (params.hidden_size,):
        raise ValueError(f"context must have a last axis of {params.hidden_size}, got {c.shape}")
    return c, x


def forward(
    params: ElmanParams, context: ArrayLike, inputs: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """One step of the identifier: eqs. 4–5 and the output map.

    Args:
        params: the network.
        context: c(k): (H,) or (N, H).
        inputs: G(k) = (tau_L, tau_R, x, y, theta, v, omega): (7,) or (N, 7).

    Returns:
        (q_m(k+1), c(k+1)): (3,) or (N, 3) predicted pose [m, m, rad], and the next context.
    """
    c, x = _check(params, context, inputs)
    h, _ = activate(params, normalise_inputs(params, x) @ params.VH.T + c @ params.VC.T + params.Vb)
    increment = params.out_mean + params.out_scale * (h @ params.W.T + params.Wb)
    return compose_pose(x[..., 2:5], increment), params.alpha * c + h


def forward_sequence(
    params: ElmanParams, inputs: ArrayLike, context: ArrayLike | None = None
) -> tuple[FloatArray, FloatArray]:
    """Run :func:`forward` along sequences, each step fed the measured inputs (series-parallel).

    Args:
        params: the network.
        inputs: (T, 7) or (S, T, 7) inputs G(0..T-1).
        context: c(0): (H,) or (S, H); zeros if None.

    Returns:
        ((T, 3) or (S, T, 3) predicted next poses, (H,) or (S, H) context after the last step).
    """
    x = np.asarray(inputs, dtype=np.float64)
    c = np.zeros((*x.shape[:-2], params.hidden_size)) if context is None else context
    c, x = _check(params, c, x)
    outputs = np.empty((*x.shape[:-1], N_OUTPUTS))
    for k in range(x.shape[-2]):
        outputs[..., k, :], c = forward(params, c, x[..., k, :])
    return outputs, c


def jacobian_torque(params: ElmanParams, context: ArrayLike, inputs: ArrayLike) -> FloatArray:
    """d q_m(k+1) / d (tau_L, tau_R), analytic.

    d q_m / d tau = R(theta) diag(out_scale) W diag(F'(z)) VH A[:, :2], with R(theta) the
    rotation of the output map (theta_m's row is not rotated).

    Args:
        params: the network.
        context: c(k): (H,) or (N, H).
        inputs: G(k): (7,) or (N, 7).

    Returns:
        (3, 2) or (N, 3, 2) [m/(N·m), m/(N·m), rad/(N·m)]; columns tau_L, tau_R.
    """
    c, x = _check(params, context, inputs)
    z = normalise_inputs(params, x) @ params.VH.T + c @ params.VC.T + params.Vb
    _, slope = activate(params, z)
    hidden_to_tau = params.VH @ params.in_transform[:, :2]  # (H, 2)
    d_inc = (params.out_scale[:, None] * params.W) @ (slope[..., :, None] * hidden_to_tau)
    cos, sin = np.cos(x[..., 4])[..., None], np.sin(x[..., 4])[..., None]
    return np.stack(
        [
            cos * d_inc[..., 0, :] - sin * d_inc[..., 1, :],
            sin * d_inc[..., 0, :] + cos * d_inc[..., 1, :],
            d_inc[..., 2, :],
        ],
        axis=-2,
    )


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
    err[..., 2] = np.mod(err[..., 2] + np.pi, 2.0 * np.pi) - np.pi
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
    c, x = _check(params, context, inputs)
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


def save_identifier(
    path: str | Path, params: ElmanParams, metadata: Mapping[str, Any] | None = None
) -> None:
    """Write the network to a ``.npz`` file, byte-for-byte reproducibly.

    The archive holds the arrays of :class:`ElmanParams`, ``alpha``, ``activation``,
    ``hidden_size``, ``format_version`` and ``metadata`` (a JSON string: input/output names and
    whatever the caller adds, e.g. the training configuration and results). Entries carry a
    fixed timestamp so that equal parameters give identical files.
    """
    meta = {
        "input_names": INPUT_NAMES,
        "network_input_names": NETWORK_INPUT_NAMES,
        "increment_names": INCREMENT_NAMES,
        "output_names": OUTPUT_NAMES,
        **(metadata or {}),
    }
    entries: dict[str, np.ndarray] = {
        name: np.asarray(getattr(params, name)) for name in expected_shapes(params.hidden_size)
    }
    entries.update(
        alpha=np.asarray(params.alpha),
        activation=np.asarray(params.activation),
        hidden_size=np.asarray(params.hidden_size),
        format_version=np.asarray(FORMAT_VERSION),
        metadata=np.asarray(json.dumps(meta, sort_keys=True)),
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as archive:
        for name, arr in entries.items():
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.asarray(arr, order="C"), allow_pickle=False)
            archive.writestr(
                zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0)), buffer.getvalue()
            )


def _read_archive(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as archive:
            return {name: archive[name] for name in archive.files}
    except FileNotFoundError:
        raise
    except Exception as error:
        raise ValueError(f"{path}: not a readable identifier weights file ({error})") from error


def load_identifier(path: str | Path | None = None) -> ElmanParams:
    """Load a network written by :func:`save_identifier`.

    Args:
        path: the ``.npz`` file; the shipped ``baselines/cognitive/data/identifier.npz`` if None.

    Raises:
        ValueError: the file is corrupted, misses an entry, has another format version, or holds
            an array whose shape does not match the network's hidden size (the message names the
            file and the entry).
    """
    file = DEFAULT_WEIGHTS if path is None else Path(path)
    data = _read_archive(file)
    required = ("format_version", "hidden_size", "alpha", "activation", *expected_shapes(1).keys())
    missing = [name for name in required if name not in data]
    if missing:
        raise ValueError(f"{file}: missing entries {missing} (a weights file holds {required})")
    try:
        version = int(data["format_version"])
        hidden = int(data["hidden_size"])
        alpha = float(data["alpha"])
        activation = str(data["activation"])
    except (TypeError, ValueError) as error:
        raise ValueError(f"{file}: malformed scalar entry ({error})") from error
    if version != FORMAT_VERSION:
        raise ValueError(f"{file}: format version {version}, this code reads {FORMAT_VERSION}")
    if hidden < 1:
        raise ValueError(f"{file}: hidden_size must be >= 1, got {hidden}")
    arrays = {}
    for name, shape in expected_shapes(hidden).items():
        if data[name].shape != shape:
            raise ValueError(
                f"{file}: entry {name!r} has shape {data[name].shape}, expected "
                f"{shape} for hidden_size {hidden}"
            )
        arrays[name] = data[name].astype(np.float64)
    try:
        return ElmanParams(**arrays, alpha=alpha, activation=activation)  # type: ignore[arg-type]
    except ValueError as error:
        raise ValueError(f"{file}: {error}") from error


def load_identifier_metadata(path: str | Path | None = None) -> dict[str, Any]:
    """The JSON metadata of a weights file (training configuration, reported errors, names)."""
    file = DEFAULT_WEIGHTS if path is None else Path(path)
    data = _read_archive(file)
    if "metadata" not in data:
        raise ValueError(f"{file}: missing entry 'metadata'")
    try:
        meta = json.loads(str(data["metadata"]))
    except json.JSONDecodeError as error:
        raise ValueError(f"{file}: metadata is not valid JSON ({error})") from error
    if not isinstance(meta, dict):
        raise ValueError(f"{file}: metadata must be a JSON object, got {type(meta).__name__}")
    return meta
