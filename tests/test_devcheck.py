"""The RL dev check (``baselines.rl.devcheck``): the same episodes as ``baselines.evaluate``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from baselines import evaluate
from baselines.comparison.scenarios import DEV_SCENARIOS, LATER_DEV_SCENARIOS, SCENARIOS
from baselines.rl import devcheck


def test_dev_scenarios_of_an_id_include_those_training_never_evaluates_on() -> None:
    names = devcheck.dev_scenarios_of("gym_cnc/SquareObstacle-v0")
    assert set(LATER_DEV_SCENARIOS) <= set(names)
    assert all(SCENARIOS[n].split == "dev" for n in names)
    assert all(SCENARIOS[n].base == "gym_cnc/SquareObstacle-v0" for n in names)


def test_the_generalist_id_runs_every_dev_scenario() -> None:
    assert devcheck.dev_scenarios_of("gym_cnc/RandomTracking-v0") == list(DEV_SCENARIOS)


def test_an_id_that_is_neither_a_base_nor_a_training_id_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="Tracking-v0"):
        devcheck.dev_scenarios_of("gym_cnc/Tracking-v0")


def test_a_missing_model_is_named(tmp_path: Path) -> None:
    args = devcheck.Args(algo="ppo", env="gym_cnc/Square-v0", root=str(tmp_path), seeds=(3,))
    with pytest.raises(ValueError, match=r"ppo/Square-v0/seed3"):
        devcheck.main(args)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [("algo", "a2c", "--algo"), ("episodes", 0, "--episodes"), ("seeds", (), "--seeds")],
)
def test_bad_arguments_are_refused(field: str, value: object, message: str) -> None:
    args = devcheck.Args(env="gym_cnc/Square-v0", **{field: value})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=message):
        devcheck.main(args)


def test_the_check_scores_the_episodes_evaluate_runs(tmp_path: Path) -> None:
    out = tmp_path / "check.json"
    args = devcheck.Args(
        algo="ppo",
        env="gym_cnc/Square-v0",
        seeds=(0,),
        episodes=2,
        workers=1,
        json=str(out),
        progress=False,
    )
    record = devcheck.main(args)
    assert record == json.loads(out.read_text())
    (name,) = record["scenarios"]
    ref = evaluate.main(
        evaluate.Args(
            policy="ppo",
            scenario=name,
            episodes=2,
            seed=SCENARIOS[name].seeds[0],
            model=str(devcheck.model_dir(devcheck.MODELS_DIR, "ppo", "gym_cnc/Square-v0", 0)),
        )
    )
    seed = record["seeds"]["0"]
    assert seed["episodes"] == 2 and record["episodes"] == 2
    failed = sum(1 for e in ref["episodes"] if e["collided"] or e["terminated"])
    assert seed["failed"] == failed == record["failed"]
    done = [e for e in ref["episodes"] if not (e["collided"] or e["terminated"])]
    for key in ("mse_x", "mse_y", "mse_theta"):
        assert seed[key] == pytest.approx(math.fsum(e[key] for e in done) / len(done), rel=1e-12)
    assert record["median_mse_sum"] == seed["mse_sum"]
