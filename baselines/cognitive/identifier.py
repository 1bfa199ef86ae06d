"""Posture identifier: the paper's modified Elman recurrent network (eqs. 4–5).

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

**Jacobian.** :func:`jacobian_torque` gives d q_m(k+1) / d (tau_L, tau_R) analytically, for the
controller's gain update (eq. 22); the context does not depend on the current torque.

The loss of eq. 6 and the learning rules are in :mod:`baselines.cognitive.identifier_learning`,
the weights file in :mod:`baselines.cognitive.identifier_io`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gym_cnc.geometry import robot_frame, wrap_angle

FloatArray = NDArray[np.float64]
Activation = Literal["tanh", "sigmoid"]

INPUT_NAMES: tuple[str, ...] = ("tau_left", "tau_right", "x", "y", "theta", "v", "omega")
NETWORK_INPUT_NAMES: tuple[str, ...] = ("tau_left", "tau_right", "v", "omega")
INCREMENT_NAMES: tuple[str, ...] = ("forward", "left", "theta")
OUTPUT_NAMES: tuple[str, ...] = ("x", "y", "theta")
WEIGHT_NAMES: tuple[str, ...] = ("VH", "VC", "Vb", "W", "Wb")
_NET_COLUMNS = (0, 1, 5, 6)  # columns of INPUT_NAMES fed to the trained layers
N_INPUTS = len(NETWORK_INPUT_NAMES)
N_OUTPUTS = len(OUTPUT_NAMES)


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
    dth = wrap_angle(q1[..., 2] - q[..., 2])
    return np.stack([*robot_frame(dx, dy, c, s), dth], axis=-1)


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


def check_step(
    params: ElmanParams, context: ArrayLike, inputs: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """(context, inputs) as float arrays, after checking their last axes (H and 7)."""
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
    c, x = check_step(params, context, inputs)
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
    c, x = check_step(params, c, x)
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
    c, x = check_step(params, context, inputs)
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
