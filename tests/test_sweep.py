"""The sweep: every run of a grid, the same results on either backend, resumably."""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from baselines.rl.policy import SB3Policy
from baselines.rl.sweep import (
    Args,
    RunResult,
    Task,
    cli,
    exit_status,
    main,
    parse_args,
    write_csv,
)

# Tiny settings, each file valid on its own (the shipped ones set env_kwargs and keep, which a
# --hyperparams file replaces whole): a checkpoint every 128 steps, no evaluation before the
# final one (which leaves out the learning-curve figure: faster).
HYPERPARAMS = {
    "ppo": "n_steps: 64\n  batch_size: 32\n  n_epochs: 2",
    "sac": "learning_starts: 128\n  batch_size: 16\n  buffer_size: 1000",
}
LAYOUT = """
default:
  eval_freq: 512
  checkpoint_freq: 128
  {settings}
  policy_kwargs: {{net_arch: [8, 8]}}
"""
SQUARE = "gym_cnc/Square-v0"


def _args(root: Path, **kw: Any) -> Args:
    """The tiny sweep (ppo and sac, Square-v0, seeds 0 and 1, 256 steps) into ``root/runs``."""
    folder = root / "hyperparams"
    folder.mkdir(exist_ok=True)
    for algo, settings in HYPERPARAMS.items():
        (folder / f"{algo}.yaml").write_text(LAYOUT.format(settings=settings))
    grid: dict[str, Any] = {"algos": ("ppo", "sac"), "envs": (SQUARE,), "seeds": (0, 1)}
    return Args(
        **{**grid, **kw},
        timesteps=256,
        runs_dir=str(root / "runs"),
        hyperparams_dir=str(folder),
        progress=False,
    )


def _run_dir(root: Path, algo: str, seed: int) -> Path:
    return root / "runs" / algo / "Square-v0" / f"seed{seed}"


def _assert_same_run(first: Path, second: Path) -> None:
    """The same model parameters, normalisation and final metrics (but for the timings)."""
    a, b = SB3Policy(first), SB3Policy(second)
    for p, q in zip(a.model.policy.parameters(), b.model.policy.parameters(), strict=True):
        np.testing.assert_array_equal(p.detach().numpy(), q.detach().numpy())
    np.testing.assert_equal(a._norm, b._norm)
    scores = [
        {k: v for k, v in policy.metadata["final_metrics"].items() if "compute" not in k}
        for policy in (a, b)
    ]
    assert scores[0] == scores[1]


def _csv(root: Path) -> list[dict[str, str]]:
    return list(csv.DictReader((root / "runs" / "sweep.csv").open()))


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[RunResult]]:
    """The tiny sweep on the local backend, 2 worker processes."""
    root = tmp_path_factory.mktemp("local")
    return root, main(_args(root, backend="local", workers=2))


def test_parse_args() -> None:
    command = (
        "--algos ppo sac --envs gym_cnc/Lemniscate-v0 gym_cnc/Square-v0 --seeds 0 1 2 "
        "--timesteps 500 --runs-dir out --backend ray --address auto --hyperparams-dir hp "
        "--ship --no-progress"
    )
    args = parse_args(command.split())
    assert args == Args(
        algos=("ppo", "sac"),
        envs=("gym_cnc/Lemniscate-v0", SQUARE),
        seeds=(0, 1, 2),
        timesteps=500,
        runs_dir="out",
        backend="ray",
        address="auto",
        hyperparams_dir="hp",
        ship=True,
        progress=False,
    )
    assert parse_args([]) == Args()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"algos": ("ppo", "a2c")}, "unknown algorithm 'a2c'"),
        ({"envs": ("gym_cnc/Nowhere-v0",)}, "unknown environment id 'gym_cnc/Nowhere-v0'"),
        ({"seeds": (0, 0)}, r"--seeds: an entry given twice in \[0, 0\]"),
        ({"seeds": ()}, "--seeds: give at least one"),
        ({"seeds": (-1,)}, "seeds must be >= 0, got -1"),
        ({"algos": ("td3",)}, r"hyperparameter file not found: .*td3\.yaml"),
        ({"workers": 0}, "workers must be >= 1, got 0"),
        ({"address": "auto"}, "it goes with --backend ray"),
        ({"backend": "ray", "address": "auto", "workers": 2}, "the cluster at --address"),
    ],
)
def test_bad_arguments_fail_before_any_training(
    tmp_path: Path, kwargs: dict[str, Any], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        main(_args(tmp_path, **kwargs))
    assert not (tmp_path / "runs").exists()


def test_a_runs_dir_that_cannot_be_written_is_refused(tmp_path: Path) -> None:
    (tmp_path / "runs").write_text("a file, not a folder")
    with pytest.raises(ValueError, match="is not writable"):
        main(_args(tmp_path))


def test_sweep_csv_keeps_the_rows_of_other_sweeps(tmp_path: Path) -> None:
    path = tmp_path / "sweep.csv"

    def task(algo: str, seed: int) -> Task:
        return Task(algo, SQUARE, seed, str(tmp_path / algo / "Square-v0" / f"seed{seed}"))

    first = [task("sac", 0), task("sac", 1)]
    write_csv(path, first, {first[0]: RunResult(first[0], "failed", error="boom")})
    # A second sweep into the same runs directory, one of whose runs the first had too.
    second = [task("td3", 0), task("sac", 1)]
    write_csv(path, second, {second[1]: RunResult(second[1], "failed", error="again")})
    rows = list(csv.DictReader(path.open()))
    assert [(r["algo"], r["seed"], r["status"], r["error"]) for r in rows] == [
        ("sac", "0", "failed", "boom"),  # the first sweep's own row, kept
        ("td3", "0", "pending", ""),
        ("sac", "1", "failed", "again"),  # the second sweep's row replaces the first's
    ]


def test_a_foreign_sweep_csv_is_refused_before_any_training(tmp_path: Path) -> None:
    foreign = tmp_path / "runs" / "sweep.csv"
    foreign.parent.mkdir()
    foreign.write_text("name,value\nmine,1\n")
    with pytest.raises(ValueError, match=r"sweep\.csv is not a sweep table"):
        main(_args(tmp_path))
    assert foreign.read_text() == "name,value\nmine,1\n"
    assert sorted(p.name for p in foreign.parent.iterdir()) == ["sweep.csv"]


def test_the_ray_backend_without_ray_names_the_extra(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(ImportError, match=r"needs Ray.*pip install 'gym-cnc\[cluster\]'"):
        main(_args(tmp_path, backend="ray"))
    assert not (tmp_path / "runs").exists()


@pytest.mark.slow
def test_local_sweep_trains_every_run_and_a_rerun_skips_them(
    local_sweep: tuple[Path, list[RunResult]], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    root, results = local_sweep
    grid = [("ppo", 0), ("ppo", 1), ("sac", 0), ("sac", 1)]
    assert [(r.task.algo, r.task.seed) for r in results] == grid
    assert [r.status for r in results] == ["trained"] * 4 and exit_status(results) == 0
    rows = _csv(root)
    for row, result in zip(rows, results, strict=True):
        assert result.metadata is not None
        assert row["run_dir"] == str(_run_dir(root, result.task.algo, result.task.seed))
        assert row["status"] == "trained" and int(row["steps"]) == 256
        final = result.metadata["final_metrics"]
        assert [float(row[k]) for k in ("mse_x", "mse_y", "mse_theta")] == [
            final["mse_x"],
            final["mse_y"],
            final["mse_theta"],
        ]
        assert float(row["failed"]) == max(final["collided"], final["terminated"])
        assert "training afresh" in Path(row["run_dir"] + ".log").read_text()
    assert rows[0]["mse_x"] != rows[1]["mse_x"]  # the seeds differ
    # Run again: every run is skipped, its files untouched; the command exits 0.
    before = {p: p.stat().st_mtime_ns for p in (root / "runs").rglob("model.zip")}
    again = main(_args(root))
    assert [r.status for r in again] == ["skipped"] * 4
    assert [r.metadata for r in again] == [r.metadata for r in results]
    assert [row["status"] for row in _csv(root)] == ["skipped"] * 4
    assert {p: p.stat().st_mtime_ns for p in (root / "runs").rglob("model.zip")} == before
    words = ["--algos", "ppo", "--envs", SQUARE, "--seeds", "0", "--timesteps", "256"]
    words += ["--runs-dir", str(root / "runs"), "--hyperparams-dir", str(root / "hyperparams")]
    assert cli([*words, "--no-progress"]) == 0
    # --ship copies every finished run, skipped ones too, into its seed folder.
    monkeypatch.setattr("baselines.rl.policy.MODELS_DIR", tmp_path / "models")
    shipped = main(dataclasses.replace(_args(root), ship=True))
    assert [r.status for r in shipped] == ["skipped"] * 4
    for result in shipped:
        folder = tmp_path / "models" / result.task.algo / "Square-v0" / f"seed{result.task.seed}"
        _assert_same_run(Path(result.task.run_dir), folder)
    # A finished run of other settings is no run of this sweep: it fails, naming what differs.
    other = main(dataclasses.replace(_args(root), timesteps=512))
    assert [r.status for r in other] == ["failed"] * 4 and exit_status(other) == 1
    assert "timesteps 256 (this sweep: 512)" in str(other[0].error)
    assert {p: p.stat().st_mtime_ns for p in (root / "runs").rglob("model.zip")} == before


@pytest.mark.slow
def test_the_ray_backend_gives_the_local_results(
    local_sweep: tuple[Path, list[RunResult]], tmp_path: Path
) -> None:
    pytest.importorskip("ray")
    _, local = local_sweep
    remote = main(_args(tmp_path, backend="ray", workers=2))
    assert [r.status for r in remote] == ["trained"] * 4
    for a, b in zip(local, remote, strict=True):
        assert (a.task.algo, a.task.seed) == (b.task.algo, b.task.seed)
        _assert_same_run(Path(a.task.run_dir), Path(b.task.run_dir))


@pytest.mark.slow
def test_an_interrupted_sweep_resumes_and_ends_as_an_uninterrupted_one(
    local_sweep: tuple[Path, list[RunResult]], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from baselines.rl import callbacks

    local_root, _ = local_sweep
    # One worker: the runs go on in this process, where the crash below is patched in.
    args = _args(tmp_path, algos=("ppo",), seeds=(0, 1, 2), workers=1)
    foreign = _run_dir(tmp_path, "ppo", 2)
    foreign.mkdir(parents=True)
    (foreign / "notes.txt").write_text("not a run")
    real = callbacks.save_checkpoint

    def crash(run_dir: Path, model: Any, *rest: Any) -> Path:
        # Seed 0 dies writing its checkpoint of step 256: its latest one is step 128's.
        if model.seed == 0 and model.num_timesteps >= 256:
            raise RuntimeError("simulated crash")
        return real(run_dir, model, *rest)

    monkeypatch.setattr(callbacks, "save_checkpoint", crash)
    first = main(args)
    monkeypatch.undo()
    assert [r.status for r in first] == ["failed", "trained", "failed"]
    assert exit_status(first) == 1
    assert "RuntimeError: simulated crash" in str(first[0].error)
    assert "not a train.py run directory" in str(first[2].error)
    assert (foreign / "notes.txt").read_text() == "not a run"
    assert [row["error"] != "" for row in _csv(tmp_path)] == [True, False, True]
    crashed = _run_dir(tmp_path, "ppo", 0)
    assert "simulated crash" in crashed.with_suffix(".log").read_text()
    assert sorted(p.name for p in (crashed / "checkpoints").iterdir()) == ["step_128"]
    # Seed 1 as a run that died before its first checkpoint: it starts again.
    started = _run_dir(tmp_path, "ppo", 1)
    shutil.rmtree(started / "checkpoints")
    (started / "metadata.json").unlink()
    marker = json.loads((started / "run.json").read_text())
    (started / "run.json").write_text(json.dumps({**marker, "status": "running"}))

    second = main(dataclasses.replace(args, seeds=(0, 1)))
    assert [r.status for r in second] == ["resumed", "trained"]
    assert second[0].metadata is not None
    assert second[0].metadata["resumed_from"] == str(crashed / "checkpoints" / "step_128")
    for result in second:
        _assert_same_run(_run_dir(local_root, "ppo", result.task.seed), Path(result.task.run_dir))


def test_warm_started_runs_wait_for_their_source(tmp_path: Path) -> None:
    from baselines.rl.sweep import make_tasks, waves

    args = _args(tmp_path, algos=("ppo",), envs=("gym_cnc/SquareObstacle-v0", SQUARE))
    ppo = Path(args.hyperparams_dir) / "ppo.yaml"  # type: ignore[arg-type]
    ppo.write_text(ppo.read_text() + f"{'gym_cnc/SquareObstacle-v0'}:\n  init_from: {SQUARE}\n")
    tasks = make_tasks(args)
    first, second = waves(tasks, ship=True)
    assert [(t.env, t.seed) for t in first] == [(SQUARE, 0), (SQUARE, 1)]
    assert [(t.env, t.seed) for t in second] == [("gym_cnc/SquareObstacle-v0", s) for s in (0, 1)]
    with pytest.raises(ValueError, match="pass --ship"):
        waves(tasks, ship=False)
    # A source this sweep does not train is the shipped one: no wait, no --ship needed.
    (alone,) = waves(
        make_tasks(dataclasses.replace(args, envs=("gym_cnc/SquareObstacle-v0",))), False
    )
    assert len(alone) == 2
