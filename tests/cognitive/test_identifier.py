"""Tests of the posture identifier and its trainer: the modified Elman network, eqs. 4–5
(``identifier``), its loss of eq. 6 and learning (``identifier_learning``), its weights file
(``identifier_io``) and ``train_identifier``; one file, since they share the fixtures."""

from __future__ import annotations

import dataclasses
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from baselines.cognitive import identifier as idf
from baselines.cognitive import identifier_io as weights
from baselines.cognitive import identifier_learning as learning
from baselines.cognitive import train_identifier as tr
from gym_cnc import dynamics

PAPER_MSE = 5.7e-6  # eq. 6, §4


def random_params(rng: np.random.Generator, hidden: int = 5, **kwargs: Any) -> idf.ElmanParams:
    inputs, next_poses = tr.prbs_dataset(rng, 2, 20)
    params = idf.init_params(
        hidden, rng, normalisation=idf.fit_normalisation(inputs, next_poses), **kwargs
    )
    return params.with_weights(
        tuple(w + 0.3 * rng.standard_normal(w.shape) for w in params.weights)
    )


def random_inputs(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.column_stack(
        [
            rng.uniform(-0.2, 0.2, (n, 2)),
            rng.uniform(-1, 1, (n, 2)),
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-0.1, 0.3, n),
            rng.uniform(-1, 1, n),
        ]
    )


@pytest.fixture(scope="module")
def tiny_weights(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("weights") / "tiny.npz"
    tr.main(
        tr.Args(epochs=5, sequences=2, patterns=20, hidden_size=4, out=str(path), progress=False)
    )
    return path


def test_make_inputs_orders_the_parts() -> None:
    inputs = idf.make_inputs([0.1, 0.2], np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]), [0.3, 0.4])
    np.testing.assert_array_equal(inputs[1], [0.1, 0.2, 4.0, 5.0, 6.0, 0.3, 0.4])
    assert inputs.shape == (2, 7)


def test_increment_round_trip() -> None:
    rng = np.random.default_rng(0)
    pose = random_inputs(rng, 10)[:, 2:5]
    increment = np.column_stack([rng.uniform(-0.1, 0.1, (10, 2)), rng.uniform(-1, 1, 10)])
    np.testing.assert_allclose(
        idf.robot_frame_increment(pose, idf.compose_pose(pose, increment)), increment, atol=1e-12
    )


@pytest.mark.parametrize("activation", ["tanh", "sigmoid"])
def test_forward_batch_and_sequence_agree_with_single_steps(activation: str) -> None:
    rng = np.random.default_rng(1)
    params = random_params(rng, activation=activation)
    inputs = random_inputs(rng, 6)
    contexts = rng.standard_normal((6, params.hidden_size))
    batch_out, batch_ctx = idf.forward(params, contexts, inputs)
    for i in range(6):
        out, ctx = idf.forward(params, contexts[i], inputs[i])
        np.testing.assert_allclose(out, batch_out[i], atol=1e-14)
        np.testing.assert_allclose(ctx, batch_ctx[i], atol=1e-14)
    # eq. 4's context recursion: c(k+1) = alpha c(k) + h(k), h bounded by F.
    seq_out, final = idf.forward_sequence(params, inputs)
    c = idf.initial_context(params)
    for k in range(6):
        out, c = idf.forward(params, c, inputs[k])
        np.testing.assert_allclose(out, seq_out[k], atol=1e-14)
    np.testing.assert_allclose(final, c, atol=1e-14)


@pytest.mark.parametrize("activation", ["tanh", "sigmoid"])
def test_jacobian_torque_matches_finite_differences(activation: str) -> None:
    rng = np.random.default_rng(2)
    params = random_params(rng, activation=activation)
    inputs = random_inputs(rng, 4)
    context = rng.standard_normal((4, params.hidden_size))
    jac = idf.jacobian_torque(params, context, inputs)
    assert jac.shape == (4, 3, 2)
    eps = 1e-7
    for j in range(2):
        step = np.zeros(7)
        step[j] = eps
        plus, _ = idf.forward(params, context, inputs + step)
        minus, _ = idf.forward(params, context, inputs - step)
        np.testing.assert_allclose(
            jac[:, :, j], (plus - minus) / (2 * eps), rtol=1e-5, atol=1e-9 * np.abs(jac).max()
        )
    np.testing.assert_allclose(idf.jacobian_torque(params, context[0], inputs[0]), jac[0])


def test_bptt_gradient_matches_finite_differences_and_rtrl() -> None:
    rng = np.random.default_rng(3)
    params = random_params(rng)
    inputs, next_poses = tr.prbs_dataset(rng, 2, 12)
    g = idf.normalise_inputs(params, inputs)
    y = idf.normalise_targets(params, inputs, next_poses)
    c0 = 0.3 * rng.standard_normal((2, params.hidden_size))
    loss, grads, _ = learning.bptt_gradient(params, g, y, c0)
    flat = np.concatenate([d.ravel() for d in grads])
    vector = tr._flatten(params)
    fd = np.empty_like(vector)
    eps = 1e-6
    for i in range(len(vector)):
        step = np.zeros_like(vector)
        step[i] = eps
        fd[i] = (
            tr._loss(tr._unflatten(params, vector + step), g, y, c0)
            - tr._loss(tr._unflatten(params, vector - step), g, y, c0)
        ) / (2 * eps)
    np.testing.assert_allclose(flat, fd, atol=1e-7 * max(1.0, np.abs(fd).max()))
    res, jac = tr.residual_jacobian(params, g, y, c0)
    assert loss == pytest.approx(np.sum(res**2) / 24)
    np.testing.assert_allclose(2 * jac.T @ res / 24, flat, atol=1e-12)


@pytest.mark.slow
def test_learns_a_linear_system_with_memory() -> None:
    """d(k) = B0 u(k) + B1 u(k-1): the one-step memory must come through the context (eq. 4)."""
    rng = np.random.default_rng(4)
    inputs = random_inputs(rng, 4 * 60).reshape(4, 60, 7)
    u = inputs[..., [0, 1, 5, 6]] / np.array([0.2, 0.2, 0.2, 1.0])
    previous = np.concatenate([np.zeros((4, 1, 4)), u[:, :-1]], axis=1)
    b0, b1 = 0.05 * rng.standard_normal((3, 4)), 0.03 * rng.standard_normal((3, 4))
    next_poses = idf.compose_pose(inputs[..., 2:5], u @ b0.T + previous @ b1.T)
    params = idf.init_params(8, rng, normalisation=idf.fit_normalisation(inputs, next_poses))
    initial = learning.sequence_loss(params, inputs, next_poses)["J_normalised"]
    trained, history = tr.fit(params, inputs, next_poses, epochs=80)
    final = learning.sequence_loss(trained, inputs, next_poses)["J_normalised"]
    assert final == pytest.approx(history[-1])
    assert final < 1e-3 < initial
    no_memory = trained.with_weights(
        (trained.VH, np.zeros_like(trained.VC), trained.Vb, trained.W, trained.Wb)
    )
    assert (
        learning.sequence_loss(dataclasses.replace(no_memory, alpha=0.0), inputs, next_poses)[
            "J_normalised"
        ]
        > 10 * final
    )


def test_shipped_weights_predict_a_fresh_prbs_record() -> None:
    params = weights.load_identifier()
    meta = weights.load_identifier_metadata()
    defaults = dataclasses.asdict(tr.Args())
    assert {
        k: meta["training"][k]
        for k in ("seed", "epochs", "hidden_size", "sequences", "patterns", "optimizer")
    } == {
        k: defaults[k]
        for k in ("seed", "epochs", "hidden_size", "sequences", "patterns", "optimizer")
    }
    inputs, next_poses = tr.prbs_dataset(np.random.default_rng(2024), 3, 125)
    result = learning.sequence_loss(params, inputs, next_poses)
    assert result["J_physical"] < PAPER_MSE
    assert max(result["rmse_x"], result["rmse_y"], result["rmse_theta"]) < 1e-3
    lem = learning.sequence_loss(params, *tr.lemniscate_dataset())
    assert lem["J_physical"] < PAPER_MSE


def test_adapt_reduces_the_one_step_error() -> None:
    params = weights.load_identifier()
    robot = dynamics.RobotParams().scaled(1.3)  # model mismatch: a heavier robot
    inputs, next_poses = tr.prbs_dataset(np.random.default_rng(5), 1, 10, robot=robot)
    context = idf.initial_context(params)
    for k in range(5):
        _, context = idf.forward(params, context, inputs[0, k])
    x, target = inputs[0, 5], next_poses[0, 5]

    def error(p: idf.ElmanParams) -> float:
        pred, _ = idf.forward(p, context, x)
        return float(np.sum((pred - target) ** 2))

    before = [w.copy() for w in params.weights]
    adapted = learning.adapt(params, context, x, target, lr=0.5)
    assert error(adapted) < 0.95 * error(params)
    for w, w0 in zip(params.weights, before, strict=True):
        np.testing.assert_array_equal(w, w0)  # pure: the input is not modified
    repeated = params
    for _ in range(30):
        repeated = learning.adapt(repeated, context, x, target, lr=1.0)
    assert error(repeated) < 0.01 * error(params)
    # The normalised step is the plain gradient step scaled by 1 / (2 ||J||_F²).
    g = idf.normalise_inputs(params, x).reshape(1, 1, 4)
    y = idf.normalise_targets(params, x, target).reshape(1, 1, 3)
    _, jac = tr.residual_jacobian(params, g, y, context.reshape(1, -1))
    plain = learning.adapt(
        params, context, x, target, lr=0.5 / (2 * np.sum(jac**2)), normalised=False
    )
    for a, b in zip(plain.weights, adapted.weights, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError, match="lr"):
        learning.adapt(params, context, x, target, lr=-1.0)
    with pytest.raises(ValueError, match="one pattern"):
        learning.adapt(
            params, np.zeros((2, params.hidden_size)), inputs[0, :2], next_poses[0, :2], lr=0.1
        )


def test_save_load_round_trip(tmp_path: Path) -> None:
    params = random_params(np.random.default_rng(6), hidden=7, alpha=0.3)
    path = tmp_path / "w.npz"
    weights.save_identifier(path, params, {"note": "x"})
    loaded = weights.load_identifier(path)
    for name in idf.expected_shapes(7):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(params, name))
    assert (loaded.alpha, loaded.activation) == (0.3, "tanh")
    assert weights.load_identifier_metadata(path)["note"] == "x"


def _rewrite(source: Path, target: Path, **replace: np.ndarray | None) -> None:
    with np.load(source) as data:
        entries = {name: data[name] for name in data.files}
    for name, value in replace.items():
        if value is None:
            del entries[name]
        else:
            entries[name] = value
    np.savez(target, **entries)


def test_load_rejects_wrong_shapes(tiny_weights: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad_shape.npz"
    _rewrite(tiny_weights, bad, VC=np.zeros((5, 5)))
    with pytest.raises(ValueError, match=r"bad_shape\.npz.*'VC'.*\(5, 5\).*\(4, 4\)"):
        weights.load_identifier(bad)
    _rewrite(tiny_weights, bad, hidden_size=np.asarray(6))
    with pytest.raises(ValueError, match=r"bad_shape\.npz.*hidden_size 6"):
        weights.load_identifier(bad)


def test_load_rejects_missing_entries_and_versions(tiny_weights: Path, tmp_path: Path) -> None:
    bad = tmp_path / "missing.npz"
    _rewrite(tiny_weights, bad, W=None)
    with pytest.raises(ValueError, match=r"missing\.npz.*missing entries \['W'\]"):
        weights.load_identifier(bad)
    _rewrite(tiny_weights, bad, format_version=np.asarray(99))
    with pytest.raises(ValueError, match="format version 99"):
        weights.load_identifier(bad)
    _rewrite(tiny_weights, bad, alpha=np.asarray(1.5))
    with pytest.raises(ValueError, match="alpha"):
        weights.load_identifier(bad)


def test_load_rejects_corrupted_files(tiny_weights: Path, tmp_path: Path) -> None:
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all")
    with pytest.raises(ValueError, match=r"garbage\.npz.*not a readable"):
        weights.load_identifier(garbage)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(tiny_weights.read_bytes()[:600])
    with pytest.raises(ValueError, match=r"truncated\.npz"):
        weights.load_identifier(truncated)
    with pytest.raises(FileNotFoundError):
        weights.load_identifier(tmp_path / "absent.npz")


def test_params_validation() -> None:
    params = random_params(np.random.default_rng(7))
    with pytest.raises(ValueError, match="alpha"):
        dataclasses.replace(params, alpha=1.0)
    with pytest.raises(ValueError, match=r"VC must have shape \(5, 5\)"):
        dataclasses.replace(params, VC=np.zeros((4, 4)))
    with pytest.raises(ValueError, match="activation"):
        dataclasses.replace(params, activation="relu")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="last axis of 7"):
        idf.forward(params, idf.initial_context(params), np.zeros(4))


def test_same_seed_gives_identical_weights_file(tiny_weights: Path, tmp_path: Path) -> None:
    again, other = tmp_path / "again.npz", tmp_path / "other.npz"
    tr.main(
        tr.Args(epochs=5, sequences=2, patterns=20, hidden_size=4, out=str(again), progress=False)
    )
    assert again.read_bytes() == tiny_weights.read_bytes()
    tr.main(
        tr.Args(
            seed=1,
            epochs=5,
            sequences=2,
            patterns=20,
            hidden_size=4,
            out=str(other),
            progress=False,
        )
    )
    assert other.read_bytes() != tiny_weights.read_bytes()
    with zipfile.ZipFile(again) as archive:
        assert {info.date_time for info in archive.infolist()} == {(1980, 1, 1, 0, 0, 0)}


@pytest.mark.slow
def test_default_command_reproduces_the_shipped_weights(tmp_path: Path) -> None:
    """The shipped file is the default run (bit-equal on the machine that made it)."""
    out = tmp_path / "default.npz"
    tr.main(tr.Args(out=str(out), progress=False))
    shipped = weights.load_identifier_metadata()["results"]
    rerun = weights.load_identifier_metadata(out)["results"]
    for name in shipped:
        assert rerun[name]["J_physical"] == pytest.approx(shipped[name]["J_physical"], rel=1e-3)
    assert rerun["held_out_prbs"]["J_physical"] < PAPER_MSE


def test_cli_parses_arguments() -> None:
    args = tr.parse_args(
        ["--seed", "3", "--epochs", "7", "--out", "x.npz", "--no-progress", "--optimizer", "gd"]
    )
    assert (args.seed, args.epochs, args.out, args.progress, args.optimizer) == (
        3,
        7,
        "x.npz",
        False,
        "gd",
    )
    with pytest.raises(ValueError, match="optimizer"):
        tr.main(dataclasses.replace(args, optimizer="adam"))


def test_a_default_retrain_does_not_overwrite_the_shipped_weights() -> None:
    default = Path(tr.Args().out).resolve()
    assert default != Path(weights.DEFAULT_WEIGHTS).resolve()
    assert Path(tr.parse_args(["--out", "x.npz"]).out) == Path("x.npz")
