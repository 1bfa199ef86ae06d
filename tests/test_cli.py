"""Command lines end an expected error with one line and exit status 2 (baselines.cli)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from baselines.cli import run


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["baselines.compare", "--policies", "nope"], "unknown policy 'nope'"),
        (["baselines.evaluate", "--policy", "nope"], "unknown policy 'nope'"),
        (["baselines.mpc.tune", "--scenarios", "lemniscate", "--no-doc"], "'test' split"),
        (["baselines.rl.sweep", "--algos", "nope", "--envs", "x", "--seeds", "0"], "'nope'"),
    ],
)
def test_an_expected_error_is_one_line_and_status_2(argv: list[str], needle: str) -> None:
    env = {k: v for k, v in os.environ.items() if k != "GYM_CNC_TRACEBACK"}
    done = subprocess.run(
        [sys.executable, "-m", *argv], capture_output=True, text=True, env=env, timeout=300
    )
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"python -m {argv[0]}: error: ")
    assert needle in lines[0] and "Traceback" not in done.stderr


def test_run_keeps_the_traceback_of_a_bug_and_on_request(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def bug() -> None:
        raise RuntimeError("a bug")

    def bad_input() -> None:
        raise ValueError("bad input")

    with pytest.raises(RuntimeError, match="a bug"):
        run(bug, "prog")
    with pytest.raises(SystemExit) as exited:
        run(bad_input, "prog")
    assert exited.value.code == 2
    assert capsys.readouterr().err == "prog: error: bad input\n"
    monkeypatch.setenv("GYM_CNC_TRACEBACK", "1")
    with pytest.raises(ValueError, match="bad input"):
        run(bad_input, "prog")


def test_train_py_ends_an_expected_error_with_one_line(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "GYM_CNC_TRACEBACK"}
    script = Path(__file__).resolve().parent.parent / "train.py"
    argv = ["--algo", "ppo", "--env", "gym_cnc/Nope-v0", "--run-dir", str(tmp_path / "r")]
    done = subprocess.run(
        [sys.executable, str(script), *argv], capture_output=True, text=True, env=env, timeout=300
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [done.stderr.strip()]
    assert done.stderr.startswith("train.py: error: unknown environment id 'gym_cnc/Nope-v0'")
