"""Reusing finished episodes in the comparison: what is reused, what reruns, the cache file."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from baselines import compare
from baselines.compare import Args, main, parse_args
from baselines.comparison import cache, report
from baselines.comparison.jobs import Job, JobResult

DETERMINISTIC_FILES = ("table.md", "episodes.csv", "summary.json")
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(autouse=True)
def fixed_code(monkeypatch: pytest.MonkeyPatch) -> None:
    """The code hash of one tree (the sources may change while the tests run)."""
    monkeypatch.setattr(cache, "code_hash", lambda root=cache.ROOT: "code-1")


@pytest.fixture
def ran(monkeypatch: pytest.MonkeyPatch) -> list[Job]:
    """The jobs that really run (in this process: workers=1)."""
    jobs: list[Job] = []

    def counted(job: Job) -> JobResult:
        jobs.append(job)
        return run_job(job)

    run_job = compare.run_job
    monkeypatch.setattr(compare, "run_job", counted)
    return jobs


def _run(out: Path, **kwargs: Any) -> dict[str, Any]:
    options: dict[str, Any] = {
        "policies": ("backstepping",),
        "scenarios": ("square",),
        "episodes": 2,
        "figures": False,
        **kwargs,
    }
    return main(Args(workers=1, out=str(out), progress=False, **options))


def _files(out: Path) -> dict[str, bytes]:
    return {name: (out / name).read_bytes() for name in DETERMINISTIC_FILES}


def test_rerun_reuses_every_episode_and_writes_the_same_bytes(
    tmp_path: Path, ran: list[Job]
) -> None:
    options: dict[str, Any] = {
        "policies": ("backstepping", "cognitive"),
        "scenarios": ("square", "square-paper"),
        "figures": True,
    }
    first = _run(tmp_path, **options)
    fresh = _files(tmp_path)
    figures = {p.name: p.read_bytes() for p in (tmp_path / "figures").glob("*.png")}
    assert first["reused"] == 0 and first["ran"] == len(ran) == 6
    arrays = sorted((tmp_path / "cache" / cache.ARRAYS_DIR).glob("*.npz"))
    assert len(arrays) == 2  # the two exact paper episodes drawn in the figures
    ran.clear()
    again = _run(tmp_path, **options)
    # Every episode is reused, the figure episodes with their recorded arrays.
    assert ran == [] and (again["ran"], again["reused"]) == (0, 6)
    assert _files(tmp_path) == fresh
    assert {p.name: p.read_bytes() for p in (tmp_path / "figures").glob("*.png")} == figures
    timing = (tmp_path / "timing.md").read_text()
    assert "0 episode(s) ran, 6 reused from cache/episodes.jsonl" in timing
    assert "are those of the run that computed them" in timing
    assert (tmp_path / "cache" / ".gitignore").read_text().endswith("*\n")
    assert not list(tmp_path.rglob("*.tmp"))

    # A damaged or missing array file: that figure episode runs again, and the figures and
    # files are still those of the fresh run.
    arrays[0].write_bytes(b"not an npz")
    arrays[1].unlink()
    ran.clear()
    third = _run(tmp_path, **options)
    assert sorted((j.policy, j.scenario) for j in ran) == [
        ("backstepping", "square-paper"),
        ("cognitive", "square-paper"),
    ]
    assert (third["ran"], third["reused"]) == (2, 4)
    assert _files(tmp_path) == fresh
    assert {p.name: p.read_bytes() for p in (tmp_path / "figures").glob("*.png")} == figures


def test_arrays_read_back_exactly_and_unkept_ones_are_deleted(tmp_path: Path) -> None:
    job = Job("backstepping", "square-paper", 1, None, keep_episode=True)
    result = compare.run_job(job)
    assert result.episode is not None
    path = tmp_path / cache.CACHE_FILE
    kept = cache.EpisodeCache(path, "code-1")
    assert kept.put(result, "print")
    kept.write()
    back = cache.EpisodeCache(path, "code-1").get(job, "print")
    assert back is not None and back.episode is not None
    for field in ("time", "pose", "reference_pose", "torque", "velocity", "clearance", "actions"):
        original, restored = getattr(result.episode, field), getattr(back.episode, field)
        assert restored.dtype == original.dtype
        assert restored.tobytes() == original.tobytes()
    assert back.episode.collided.dtype == np.bool_
    assert back.episode.terminated is result.episode.terminated
    assert back.episode.truncated is result.episode.truncated
    # Another fingerprint finds no arrays; a user's file in the folder is never deleted.
    assert cache.EpisodeCache(path, "code-1").get(job, "other") is None
    mine = kept.arrays / "notes.txt"
    mine.write_text("a user's file")
    fresh = cache.EpisodeCache(path, "code-1", read=False)
    fresh.write()  # keeps no entry: the episode's arrays go, the user's file stays
    assert not list(kept.arrays.glob("*.npz"))
    assert mine.read_text() == "a user's file"


def test_no_reuse_runs_every_episode_and_rewrites_the_cache(
    tmp_path: Path, ran: list[Job], capsys: pytest.CaptureFixture[str]
) -> None:
    _run(tmp_path)
    ran.clear()
    result = _run(tmp_path, reuse=False)
    assert (result["ran"], result["reused"]) == (2, 0) and len(ran) == 2
    assert "2 episode(s) ran, 0 reused" in capsys.readouterr().out
    assert _run(tmp_path)["reused"] == 2  # --no-reuse wrote the cache


def test_a_changed_code_hash_reruns_every_episode(
    tmp_path: Path, ran: list[Job], monkeypatch: pytest.MonkeyPatch
) -> None:
    _run(tmp_path)
    ran.clear()
    monkeypatch.setattr(cache, "code_hash", lambda root=cache.ROOT: "code-2")
    assert _run(tmp_path)["reused"] == 0 and len(ran) == 2
    header = json.loads((tmp_path / cache.CACHE_FILE).read_text().splitlines()[0])
    assert header["code"] == "code-2"


def test_the_code_hash_covers_the_episode_code_and_not_the_reports() -> None:
    names = {p.as_posix() for p in cache.code_files()}
    assert {"gym_cnc/dynamics.py", "baselines/comparison/jobs.py"} <= names
    assert "baselines/cognitive/data/identifier.npz" in names
    assert not names & set(cache.REPORT_ONLY)
    assert not names & set(cache.RECORDS)
    assert all((cache.ROOT / record).is_file() for record in cache.RECORDS)
    assert not any(n.startswith(("baselines/models/", "baselines/hyperparams/")) for n in names)
    assert set(cache.versions()) == {"python", "machine", *cache.LIBRARIES}


@pytest.mark.slow
def test_episodes_import_none_of_the_modules_left_out_of_the_hash() -> None:
    """A job's process never imports a module that :data:`cache.REPORT_ONLY` leaves out."""
    script = f"""
import sys
from baselines.comparison.jobs import Job, run_job
run_job(Job("backstepping", "square-paper", 0))
run_job(Job("cognitive", "square-paper", 0))
run_job(Job("ppo", "square-paper", 0, 0))
import baselines.mpc.nmpc, baselines.mpc.oracle
left_out = {[n.removesuffix(".py").replace("/", ".") for n in cache.REPORT_ONLY]!r}
print(sorted(set(left_out) & set(sys.modules)))
"""
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert done.stdout.splitlines()[-1] == "[]"


@pytest.mark.slow
def test_episodes_open_none_of_the_records_left_out_of_the_hash() -> None:
    """No job reads a tuner's record (:data:`cache.RECORDS`): the defaults are in the code."""
    script = """
import sys
opened = []
sys.addaudithook(lambda event, args: opened.append(str(args[0])) if event == "open" else None)
from baselines.comparison.jobs import Job, run_job
run_job(Job("cognitive", "square-obstacle-paper", 0))
run_job(Job("nmpc", "square-obstacle-paper", 0))
run_job(Job("nmpc-no-observer", "square-obstacle-paper", 0))
run_job(Job("nmpc-nominal", "square-obstacle-paper", 0))
print("identifier.npz" in " ".join(opened), [p for p in opened if p.endswith("tuning.json")])
"""
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, check=True
    )
    # The audit sees the opens (the identifier's weights are read), and no record among them.
    assert done.stdout.splitlines()[-1] == "True []"


@pytest.mark.slow
def test_a_changed_model_reruns_only_the_jobs_that_load_it(
    tmp_path: Path, ran: list[Job], monkeypatch: pytest.MonkeyPatch
) -> None:
    from baselines.rl import policy as rl

    models = tmp_path / "models"
    for seed in (0, 1):
        shutil.copytree(
            rl.MODELS_DIR / "ppo" / "Square-v0" / f"seed{seed}",
            models / "ppo" / "Square-v0" / f"seed{seed}",
        )
    monkeypatch.setattr(rl, "MODELS_DIR", models)
    out = tmp_path / "out"
    first = _run(out, policies=("backstepping", "ppo"), episodes=1)
    assert first["ran"] == 3  # backstepping, ppo seed 0, ppo seed 1
    fresh = _files(out)
    ran.clear()
    with open(models / "ppo" / "Square-v0" / "seed1" / "evaluations.csv", "a") as handle:
        handle.write("\n")
    again = _run(out, policies=("backstepping", "ppo"), episodes=1)
    assert [(j.policy, j.train_seed) for j in ran] == [("ppo", 1)]
    assert again["reused"] == 2
    assert _files(out) == fresh


def test_a_failed_run_keeps_the_episodes_it_finished(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run_job = compare.run_job

    def second_fails(job: Job) -> JobResult:
        if job.episode_seed != 1000:
            raise RuntimeError("interrupted")
        return run_job(job)

    monkeypatch.setattr(compare, "run_job", second_fails)
    with pytest.raises(RuntimeError, match="interrupted"):
        _run(tmp_path)
    monkeypatch.setattr(compare, "run_job", run_job)
    again = _run(tmp_path)
    assert (again["ran"], again["reused"]) == (1, 1)


@pytest.mark.parametrize(
    "text",
    ["{not json\n", '{"rows": []}\n', f'{{"format": "{cache.FORMAT}", "version": 99}}\n', ""],
)
def test_a_corrupt_or_foreign_cache_warns_and_every_episode_runs(
    tmp_path: Path, ran: list[Job], text: str
) -> None:
    _run(tmp_path)
    path = tmp_path / cache.CACHE_FILE
    if text:
        path.write_text(text)
    else:  # one of our files with a damaged entry
        lines = path.read_text().splitlines()
        path.write_text("\n".join([lines[0], lines[1][:-20], *lines[2:]]) + "\n")
    ran.clear()
    with pytest.warns(UserWarning, match=f"{path}: not a readable episode cache"):
        result = _run(tmp_path)
    assert result["reused"] == 0 and len(ran) == 2
    assert _run(tmp_path)["reused"] == 2  # replaced by ours


def test_nan_and_infinite_metrics_read_back_exactly(tmp_path: Path) -> None:
    path = tmp_path / "cache.jsonl"
    values = {
        "nan": math.nan,
        "inf": math.inf,
        "minus_inf": -math.inf,
        "minus_zero": -0.0,
        "tenth": 0.1,
        "tiny": 5e-324,
        "third": 1 / 3,
        "steps": 600.0,
    }
    job = Job("ppo", "square", 1000, 3)
    result = JobResult(
        job,
        values,
        {"median_compute_s": 1.25e-4, "wall_s": 2.5},
        replan="failed: no path",
        action_mode="velocity",
        warnings=("UserWarning: a", "RuntimeWarning: b"),
    )
    kept = cache.EpisodeCache(path, "code-1")
    assert kept.put(result, "print")
    kept.write()
    back = cache.EpisodeCache(path, "code-1").get(job, "print")
    assert back is not None
    assert repr(back) == repr(result)
    assert [math.copysign(1, v) for v in back.metrics.values()] == [
        math.copysign(1, v) for v in values.values()
    ]
    assert cache.EpisodeCache(path, "code-1").get(job, "other print") is None
    assert cache.EpisodeCache(path, "code-2").get(job, "print") is None  # other code
    assert cache.EpisodeCache(path, "code-1", read=False).entries == {}
    # A value JSON would not give back as it was (a NumPy scalar) is not kept.
    odd = JobResult(Job("ppo", "square", 1001, 3), {"mse_x": np.float64(0.5)}, {})
    assert not kept.put(odd, "print")


def test_a_reused_run_keeps_the_readme_timing_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    readme = tmp_path / "README.md"
    readme.write_text(f"{report.README_BEGIN}\n{report.README_END}\n{report.TIMING_BEGIN}\n")
    readme.write_text(readme.read_text() + f"{report.TIMING_END}\n")
    monkeypatch.setitem(compare.SCENARIO_GROUPS, "quick", ("square-paper",))
    monkeypatch.setattr(
        compare, "select_policies", lambda names, s, quick=False: (("backstepping",), {})
    )
    args = Args(quick=True, workers=1, figures=False, progress=False, readme=str(readme))
    main(args)
    timed = readme.read_text()
    assert "- `python -m baselines.compare --quick`: 1 episodes in " in timed
    assert main(args)["reused"] == 1
    assert readme.read_text() == timed


def test_parse_args_reuse() -> None:
    assert parse_args([]).reuse
    assert not parse_args(["--no-reuse"]).reuse
    assert parse_args(["--reuse"]).reuse
