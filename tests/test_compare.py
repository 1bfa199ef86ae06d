"""The comparison command: quick mode, table contents, direct re-evaluation, reproducibility."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import gym_cnc  # noqa: F401
from baselines import make_policy
from baselines.cognitive.policy import CognitivePolicy
from baselines.compare import Args, main, parse_args, select_policies
from baselines.comparison import report, scenarios, summary
from baselines.comparison.jobs import SCRIPTED, model_available
from baselines.comparison.scenarios import (
    GENERALISATION_SCENARIOS,
    PAPER_SCENARIOS,
    QUICK_SCENARIOS,
    SCENARIOS,
)
from baselines.rl.hyperparams import ALGOS
from gym_cnc.evaluation import metrics, rollout
from gym_cnc.registration import PAPER_ENV_IDS

DETERMINISTIC_FILES = ("table.md", "results.csv", "results.json")


def _quick(out: Path, workers: int = 1) -> dict[str, Any]:
    return main(Args(quick=True, policies=SCRIPTED, workers=workers, out=str(out), progress=False))


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("quick")
    _quick(out)
    return out


def _direct(policy: str, scenario: str, seed: int) -> dict[str, float]:
    """rollout + metrics, built here without the comparison's job code."""
    spec = SCENARIOS[scenario]
    env = gym.make(spec.base) if spec.paper else gym.make(spec.env_id, **spec.env_kwargs(seed))
    options = {"seed": seed} if policy.startswith("cognitive") else {}
    if policy not in SCRIPTED and not policy.endswith("-random"):
        options = {"trained_on": spec.base}  # the model of the paper scenario it derives from
    agent = make_policy(policy, env, **options)
    episode = rollout(env, agent, seed=seed)
    followed = agent.reference if isinstance(agent, CognitivePolicy) else None
    values = metrics(episode, followed)
    values.pop("median_compute_s")
    env.close()
    return values


def _table_rows(table: str, scenario: str) -> dict[str, list[str]]:
    """The cells of each policy's row in the section of ``scenario``."""
    section = table.split(f"### {scenario} (", 1)[1].split("\n### ", 1)[0].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| ")][1:]
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in rows]
    return {c[0]: c for c in cells}


def test_quick_mode_writes_every_file(quick_run: Path) -> None:
    for name in (*DETERMINISTIC_FILES, "timing.md", "timing.csv"):
        assert (quick_run / name).stat().st_size > 0, name
    figures = sorted(p.name for p in (quick_run / "figures").glob("*.png"))
    assert figures == sorted(f"{s}.png" for s in PAPER_SCENARIOS)


def test_table_has_a_row_per_policy_and_scenario(quick_run: Path) -> None:
    table = (quick_run / "table.md").read_text()
    for scenario in QUICK_SCENARIOS:
        assert sorted(_table_rows(table, scenario)) == sorted(SCRIPTED), scenario
    with open(quick_run / "results.csv", newline="") as handle:
        pairs = [(r["scenario"], r["policy"]) for r in csv.DictReader(handle)]
    assert pairs == [(s, p) for s in QUICK_SCENARIOS for p in SCRIPTED]
    assert "paper, simulation | 0.023 | 0.027 | 0.0356" in table
    assert "paper, simulation | 0.039 | 0.055 | 0.0317" in table
    assert "paper, experiment | 0.024 | 0.029 | 0.0399" in table
    assert "median_compute" not in (quick_run / "results.csv").read_text()  # timing kept apart


def test_every_number_matches_a_direct_evaluation(quick_run: Path) -> None:
    data = json.loads((quick_run / "results.json").read_text())
    assert data["seeds"] == [0, 1]
    table = (quick_run / "table.md").read_text()
    direct: dict[tuple[str, str], list[dict[str, float]]] = {}
    for record in data["episodes"]:
        values = _direct(record["policy"], record["scenario"], record["seed"])
        stored = {k: (math.inf if v is None else v) for k, v in record["metrics"].items()}
        assert stored == values, record
        direct.setdefault((record["scenario"], record["policy"]), []).append(values)
    assert len(direct) == len(QUICK_SCENARIOS) * len(SCRIPTED)
    for row in data["summary"]:
        episodes = direct[(row["scenario"], row["policy"])]
        assert row["seeds"] == len(episodes) == 2
        for key in ("mse_x", "mse_y", "mse_theta", "rms_torque", "torque_smoothness"):
            mean, std = summary.mean_std([e[key] for e in episodes])
            assert row[f"{key}_mean"] == mean and row[f"{key}_std"] == std
        completed = np.mean([e["truncated"] and not e["terminated"] for e in episodes])
        assert row["completed_rate"] == completed
        assert row["collided_rate"] == np.mean([e["collided"] for e in episodes])
        cells = _table_rows(table, row["scenario"])[row["policy"]]
        expected = [
            report.fmt_mean_std(
                {"seeds": 2, **dict(zip(("m_mean", "m_std"), summary.mean_std(x), strict=True))},
                "m",
            )
            for x in ([e[k] for e in episodes] for k in ("mse_x", "mse_y", "mse_theta"))
        ]
        assert cells[2:5] == expected
        assert cells[5] == f"{round(completed * 2)}/2"


def test_same_seeds_give_byte_identical_files(quick_run: Path, tmp_path: Path) -> None:
    """In worker processes and another folder: the same bytes (timing files excepted)."""
    _quick(tmp_path, workers=2)
    for name in DETERMINISTIC_FILES:
        assert (tmp_path / name).read_bytes() == (quick_run / name).read_bytes(), name
    for png in (quick_run / "figures").glob("*.png"):
        assert (tmp_path / "figures" / png.name).read_bytes() == png.read_bytes(), png.name


def test_bad_names_list_the_valid_ones(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown policy 'nope'; valid names: cognitive"):
        main(Args(policies=("nope",), out=str(tmp_path)))
    with pytest.raises(ValueError, match="unknown scenario 'nope'; valid names: lemniscate,"):
        main(Args(scenarios=("nope",), out=str(tmp_path)))
    with pytest.raises(ValueError, match="seeds must be >= 1"):
        main(Args(seeds=0, out=str(tmp_path)))
    with pytest.raises(ValueError, match="workers must be >= 1"):
        main(Args(workers=0, out=str(tmp_path)))
    assert not any(tmp_path.iterdir())  # nothing written


def test_missing_models_are_skipped_by_default_and_an_error_when_asked(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setattr("baselines.rl.policy.MODELS_DIR", tmp_path)  # nothing shipped
    policies, skipped = select_policies((), PAPER_SCENARIOS)
    assert policies == SCRIPTED
    assert skipped["ppo"] == sorted(PAPER_ENV_IDS)
    assert skipped["sac-random"] == ["gym_cnc/RandomTracking-v0"]
    with pytest.raises(ValueError, match="'td3' needs the shipped model trained on"):
        select_policies(("cognitive", "td3"), ("square",))
    assert select_policies(("scripted",), ("square",)) == (SCRIPTED, {})


def test_one_rl_policy_matches_a_direct_evaluation(tmp_path: Path) -> None:
    shipped = [
        (algo, s)
        for algo in ALGOS
        for s in PAPER_SCENARIOS
        if model_available(algo, SCENARIOS[s].base)
    ]
    if not shipped:
        pytest.skip("no RL model shipped yet")
    algo, scenario = shipped[0]
    args = Args(
        policies=(algo,),
        scenarios=(scenario,),
        seeds=1,
        workers=1,
        out=str(tmp_path),
        figures=False,
        progress=False,
    )
    main(args)
    record = json.loads((tmp_path / "results.json").read_text())["episodes"][0]
    stored = {k: (math.inf if v is None else v) for k, v in record["metrics"].items()}
    assert stored == _direct(algo, scenario, 0)
    assert "replanned_mse_x" not in stored


def test_parse_args() -> None:
    args = parse_args(["--quick", "--policies", "cognitive,backstepping", "ppo", "--seeds", "3"])
    assert args.quick and args.seeds == 3 and args.figures
    assert args.policies == ("cognitive", "backstepping", "ppo")
    args = parse_args(["--scenarios", "paper", "--workers", "2", "--no-figures", "--out", "x"])
    assert args.scenarios == ("paper",) and args.workers == 2 and not args.figures
    assert args.out == "x" and args.seeds is None and args.policies == ()


def test_scenario_set() -> None:
    doc = scenarios.__doc__ or ""
    for name, spec in SCENARIOS.items():
        assert f"| {name} " in doc, name  # the docstring's table lists every scenario
        assert spec.base in PAPER_ENV_IDS
    assert len(PAPER_SCENARIOS) == 4 and len(GENERALISATION_SCENARIOS) >= 10
    assert scenarios.select_scenarios(["square", "paper"]) == PAPER_SCENARIOS
    offset = SCENARIOS["lemniscate-obstacle-start-offset"]
    poses = [offset.env_kwargs(seed)["initial_pose"] for seed in (0, 0, 1)]
    assert poses[0] == poses[1] != poses[2]
    heavy = SCENARIOS["square-obstacle-heavy"].make_env(0)
    robot = heavy.unwrapped.scenario.robot  # type: ignore[attr-defined]
    assert robot.mass == pytest.approx(1.2 * 0.65)
    assert heavy.unwrapped.task.robot.mass == 0.65  # type: ignore[attr-defined]


def test_summary_helpers() -> None:
    assert summary.mean_std([1.0, 3.0]) == (2.0, math.sqrt(2.0))
    assert summary.mean_std([5.0]) == (5.0, 0.0)
    assert summary.mean_std([math.inf, math.inf]) == (math.inf, 0.0)
    assert report.fmt(-0.0) == "0" and report.fmt(0.000123456) == "0.000123"
    assert report.fmt(None) == "—" and report.fmt(math.nan) == "—"
    rows = [
        {
            "scenario": "a",
            "policy": p,
            "completed_rate": c,
            "collided_rate": k,
            "mse_x_mean": m,
            "mse_y_mean": 0.0,
        }
        for p, c, k, m in (("p", 1.0, 0.0, 0.2), ("q", 1.0, 0.0, 0.1), ("r", 0.5, 0.5, 0.0))
    ]
    ranking = summary.rank(rows, ["p", "q", "r"])
    assert [r["policy"] for r in ranking] == ["q", "p", "r"]
    assert [r["clean"] for r in ranking] == [1, 1, 0]


def test_readme_block_is_rewritten_and_the_rest_kept(tmp_path: Path) -> None:
    readme = tmp_path / "README.md"
    before, after = "# Title\n\nintro\n\n", "\n\n## Next\n\ntext\n"
    readme.write_text(f"{before}{report.README_BEGIN}\nold\n{report.README_END}{after}")
    args = Args(
        policies=("backstepping",),
        scenarios=("square-obstacle",),
        seeds=1,
        workers=1,
        out=str(tmp_path / "results"),
        progress=False,
        readme=str(readme),
    )
    main(args)
    text = readme.read_text()
    assert text.startswith(before + report.README_BEGIN) and text.endswith(
        report.README_END + after
    )
    assert "old" not in text
    assert "--scenarios square-obstacle --seeds 1 --readme README.md" in text
    assert "### The paper's Table 1 beside ours" in text and "| square, with obstacle |" in text
    assert "#### square-obstacle (paper" in text and "| backstepping | scripted |" in text
    assert "](results/figures/square-obstacle.png)" in text
    assert (tmp_path / "results" / "figures" / "square-obstacle.png").is_file()
    first = readme.read_bytes()
    main(args)
    assert readme.read_bytes() == first  # idempotent


def test_readme_without_markers_fails_before_running(tmp_path: Path) -> None:
    readme = tmp_path / "README.md"
    readme.write_text("# no markers\n")
    out = tmp_path / "results"
    with pytest.raises(ValueError, match="needs the lines '<!-- compare:begin -->'"):
        main(Args(policies=("backstepping",), out=str(out), readme=str(readme)))
    assert not out.exists()
    with pytest.raises(ValueError, match="no such file"):
        main(Args(policies=("backstepping",), out=str(out), readme=str(tmp_path / "nope.md")))


def test_rounding_noise_in_the_spread_prints_as_zero() -> None:
    row = {"seeds": 5, "a_mean": 0.0256, "a_std": 3.9e-18, "b_mean": 0.0256, "b_std": 3.9e-4}
    assert report.fmt_mean_std(row, "a") == "0.0256 ± 0"
    assert report.fmt_mean_std(row, "b") == "0.0256 ± 0.00039"
