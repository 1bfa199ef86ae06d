"""The comparison command: splits, files, reruns of single rows, statistics, reproducibility."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import gym_cnc  # noqa: F401
from baselines import compare, make_policy
from baselines.compare import QUICK_LEFT_OUT, QUICK_OUT, Args, main, parse_args, select_policies
from baselines.comparison import jobs, report, summary
from baselines.comparison.jobs import SCRIPTED
from baselines.comparison.scenarios import (
    DEV_SCENARIOS,
    FIRST_DEV_SCENARIOS,
    PAPER_SCENARIOS,
    QUICK_EPISODES,
    QUICK_SCENARIOS,
    SCENARIOS,
    TEST_SCENARIOS,
    scenario_table,
    select_scenarios,
)
from baselines.rl import policy as rl
from gym_cnc.evaluation import metrics, rollout
from gym_cnc.registration import PAPER_ENV_IDS

DETERMINISTIC_FILES = ("table.md", "episodes.csv", "summary.json")
ROOT = Path(__file__).resolve().parent.parent


# The quick run of these tests: the floor, the paper's controller and the classical reference
# (the ablations and nmpc cost far more per episode; tests/mpc runs nmpc through the comparison).
QUICK_POLICIES = ("oracle", "cognitive", "backstepping")


def _quick(out: Path, workers: int = 1, **kwargs: Any) -> dict[str, Any]:
    return main(
        Args(
            quick=True,
            policies=QUICK_POLICIES,
            workers=workers,
            out=str(out),
            progress=False,
            **kwargs,
        )
    )


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("quick")
    _quick(out)
    return out


def _direct(
    policy: str, scenario: str, episode_seed: int, train_seed: str, action_mode: str = "torque"
) -> dict[str, float]:
    """One episode through the public API only: gym.make, make_policy, env.reset(seed=...)."""
    spec = SCENARIOS[scenario]
    env = gym.make(spec.env_id, **spec.env_kwargs(), action_mode=action_mode)
    options: dict[str, Any] = {"seed": episode_seed} if policy.startswith("cognitive") else {}
    if jobs.rl_algo(policy) is not None:
        options = {"train_seed": int(train_seed)}
        if not policy.endswith("-random"):
            options["trained_on"] = spec.base  # the model of the id the scenario derives from
    agent = make_policy(policy, env, **options)
    episode = rollout(env, agent, seed=episode_seed)
    env.close()
    return metrics(episode)


def _float(cell: str) -> float | None:
    return None if cell == "" else float(cell)


def _assert_row_reruns(row: dict[str, str]) -> None:
    values = _direct(
        row["policy"],
        row["scenario"],
        int(row["episode_seed"]),
        row["train_seed"],
        row.get("action_mode") or "torque",  # episodes.csv names what the actions meant
    )
    for key in ("mse_x", "mse_y", "mse_theta", "min_clearance", "rms_torque", "steps"):
        assert _float(row[key]) == values[key], (row["policy"], row["scenario"], key)
    assert row["completed"] == str(int(summary.completed(values)))


def test_every_scenario_is_in_one_split_and_test_never_tunes() -> None:
    assert set(DEV_SCENARIOS).isdisjoint(TEST_SCENARIOS)
    assert set(DEV_SCENARIOS) | set(TEST_SCENARIOS) == set(SCENARIOS)
    for name, spec in SCENARIOS.items():
        assert spec.split in ("dev", "test"), name
        assert spec.base in PAPER_ENV_IDS, name
        if spec.exact:
            assert spec.split == "test" and spec.seeds == (0,), name
        else:
            assert len(spec.seeds) >= 10 and spec.env_kwargs()["randomize"], name
    dev_seeds = {e for n in DEV_SCENARIOS for e in SCENARIOS[n].seeds}
    test_seeds = {e for n in TEST_SCENARIOS for e in SCENARIOS[n].seeds}
    assert dev_seeds.isdisjoint(test_seeds)
    # The paper's four, randomised and exact, are test; dev holds no paper scenario.
    for base in PAPER_ENV_IDS:
        paper = [s for s in SCENARIOS.values() if s.paper and s.base == base]
        assert {s.split for s in paper} == {"test"} and {s.exact for s in paper} == {True, False}
    assert not any(SCENARIOS[n].paper for n in DEV_SCENARIOS)
    # Test's generalisation set differs from dev in kind: shapes dev never has, and more.
    test_shapes = {
        s.kwargs["trajectory"]["type"]
        for s in SCENARIOS.values()
        if s.split == "test" and isinstance(s.kwargs.get("trajectory"), dict)
    }
    assert {"circle", "figure_eight", "spiral", "waypoints"} <= test_shapes
    assert max(len(SCENARIOS[n].kwargs.get("obstacles", [])) for n in TEST_SCENARIOS) == 3
    assert max(len(SCENARIOS[n].kwargs.get("obstacles", [])) for n in DEV_SCENARIOS) == 1


def test_no_shipped_model_was_selected_on_a_test_scenario() -> None:
    test_ids = {SCENARIOS[n].base for n in TEST_SCENARIOS}
    for meta_file in sorted(rl.MODELS_DIR.glob("*/*/**/metadata.json")):
        meta = json.loads(meta_file.read_text())
        if meta["run"].get("keep", "last") != "best":
            continue  # the last model: nothing was selected
        if "selected_on" in meta:
            assert meta["run"]["eval_on"] == "dev" and meta["selected_on"], meta_file
            # ... and on the dev scenarios training evaluates on, which the later ninth is not.
            assert set(meta["selected_on"]) <= set(FIRST_DEV_SCENARIOS), meta_file
        else:  # selected before the dev split, on reset seeds of the training id itself
            assert meta["args"]["env"] not in test_ids, meta_file


def test_list_scenarios_names_split_and_difference(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(parse_args(["--list-scenarios"])) == {}
    printed = capsys.readouterr().out
    for name, spec in SCENARIOS.items():
        line = next(x for x in printed.splitlines() if x.startswith(f"| {name} |"))
        assert f"| {spec.split} |" in line and spec.description in line
    assert printed.splitlines() == scenario_table()


@pytest.mark.slow  # the quick comparison run (~1 min) that these tests read
def test_quick_mode_writes_every_file(quick_run: Path) -> None:
    table = (quick_run / "table.md").read_text(encoding="utf-8")
    assert table.startswith("# Controller comparison\n")
    assert all(f"| {p} |" in table for p in QUICK_POLICIES)
    summary = json.loads((quick_run / "summary.json").read_text(encoding="utf-8"))
    assert summary["policies"] == list(QUICK_POLICIES)
    assert [s["name"] for s in summary["scenarios"]] == list(QUICK_SCENARIOS)
    assert "python -m baselines.compare --quick" in (quick_run / "timing.md").read_text()
    figures = sorted(p.name for p in (quick_run / "figures").glob("*.png"))
    exact = [s for s in QUICK_SCENARIOS if SCENARIOS[s].exact]
    assert figures == sorted(["aggregate.png", *(f"{s}.png" for s in exact)])
    assert not list(quick_run.rglob("*.tmp"))  # no temporary file left behind


@pytest.mark.slow  # the quick comparison run (~1 min) that these tests read
def test_episodes_csv_has_one_row_per_episode(quick_run: Path) -> None:
    rows = report.read_episodes(quick_run / "episodes.csv")
    assert list(rows[0]) == list(report.EPISODE_COLUMNS)
    expected = [
        (p, s, e)
        for s in QUICK_SCENARIOS
        for p in QUICK_POLICIES
        for e in SCENARIOS[s].seeds[:QUICK_EPISODES]
    ]
    assert [(r["policy"], r["scenario"], int(r["episode_seed"])) for r in rows] == expected
    for r in rows:
        assert r["split"] == SCENARIOS[r["scenario"]].split and r["train_seed"] == ""
    # Randomised episodes really vary; the exact paper episode is one.
    square = [
        float(r["mse_y"])
        for r in rows
        if (r["policy"], r["scenario"]) == ("backstepping", "square")
    ]
    assert len(set(square)) == QUICK_EPISODES
    assert sum(r["scenario"] == "square-paper" for r in rows) == len(QUICK_POLICIES)


@pytest.mark.slow  # the quick comparison run (~1 min) that these tests read
def test_any_row_reruns_alone_through_the_public_api(quick_run: Path) -> None:
    rows = report.read_episodes(quick_run / "episodes.csv")
    for policy in QUICK_POLICIES:
        mine = [r for r in rows if r["policy"] == policy]
        for row in (mine[1], mine[len(mine) // 2], mine[-1]):
            _assert_row_reruns(row)


@pytest.mark.slow  # the quick comparison run (~1 min) that these tests read
def test_evaluate_reruns_a_row(quick_run: Path, tmp_path: Path) -> None:
    from baselines import evaluate

    row = next(
        r
        for r in report.read_episodes(quick_run / "episodes.csv")
        if r["policy"] == "cognitive" and r["scenario"] == "square-obstacle"
    )
    out = tmp_path / "row.json"
    argv = ["--policy", "cognitive", "--scenario", "square-obstacle", "--seed", row["episode_seed"]]
    evaluate.main(evaluate.parse_args([*argv, "--json", str(out)]))
    values = json.loads(out.read_text())["episodes"][0]
    for key in ("mse_x", "mse_y", "mse_theta", "replanned_mse_x", "replanned_mse_theta"):
        assert values[key] == float(row[key]), key


@pytest.mark.slow  # the quick comparison run (~1 min) that these tests read
def test_summary_matches_the_episodes(quick_run: Path) -> None:
    data = json.loads((quick_run / "summary.json").read_text())
    rows = report.read_episodes(quick_run / "episodes.csv")
    for record in data["rows"]:
        mine = [
            r
            for r in rows
            if (r["policy"], r["scenario"]) == (record["policy"], record["scenario"])
        ]
        done = [r for r in mine if r["completed"] == "1"]
        assert record["episodes"] == len(mine) and record["completed"] == len(done)
        assert record["collided"] == sum(r["collided"] == "1" for r in mine)
        assert record["split"] == SCENARIOS[record["scenario"]].split
        if done:
            mean, interval = summary.mean_interval([float(r["mse_x"]) for r in done])
            assert record["mse_x_mean"] == mean
            assert record["mse_x_ci"] == (None if interval is None else list(interval))
        else:
            assert "mse_x_mean" not in record  # a failed episode is never averaged in
        if record.get("mse_x_ci") is not None:
            low, high = record["mse_x_ci"]
            assert low <= record["mse_x_mean"] <= high
    aggregated = data["aggregate_scenarios"]
    assert aggregated and all(
        SCENARIOS[s].split == "test" and not SCENARIOS[s].exact for s in aggregated
    )
    for a in data["aggregates"]:
        scores = [
            summary.FAILURE_RMSE
            if r["completed"] != "1"
            else math.sqrt(float(r["mse_x"]) + float(r["mse_y"]))
            for r in rows
            if r["policy"] == a["policy"] and r["scenario"] in aggregated
        ]
        from scipy import stats

        assert a["iqm_position_rmse"] == pytest.approx(stats.trim_mean(scores, 0.25), rel=1e-12)
        low, high = a["iqm_position_rmse_ci"]
        assert low <= a["iqm_position_rmse"] <= high


@pytest.mark.slow  # the quick comparison run (~1 min) that these tests read
def test_tables_state_split_inputs_and_failures(quick_run: Path) -> None:
    table = (quick_run / "table.md").read_text()
    assert "## What each controller is given" in table
    assert jobs.INPUTS["cognitive"] in table
    assert "### square-obstacle-paper (test, paper (exact), `SquareObstacle-v0`)" in table
    assert "paper, simulation | 0.039 | 0.055 | 0.0317 |" in table
    assert "| completed | collided | left arena |" in table
    assert "↳ vs its re-planned path" in table
    assert "median_compute" not in (quick_run / "episodes.csv").read_text()  # timing apart


@pytest.mark.slow  # the quick comparison run (~1 min) that these tests read
def test_same_run_gives_byte_identical_files(quick_run: Path, tmp_path: Path) -> None:
    """In worker processes and another folder: the same bytes (the timing file excepted)."""
    _quick(tmp_path, workers=2)
    for name in DETERMINISTIC_FILES:
        assert (tmp_path / name).read_bytes() == (quick_run / name).read_bytes(), name
    for png in (quick_run / "figures").glob("*.png"):
        assert (tmp_path / "figures" / png.name).read_bytes() == png.read_bytes(), png.name


@pytest.mark.slow
def test_rl_rows_rerun_alone(tmp_path: Path) -> None:
    names = [p for p in compare.POLICY_GROUPS["rl"] if not jobs.missing_models(p, ("square",))]
    if not names:
        pytest.skip("no RL model shipped")
    main(
        Args(
            policies=tuple(names),
            scenarios=("square-obstacle", "square-obstacle-paper"),
            episodes=1,
            workers=1,
            out=str(tmp_path),
            figures=False,
            progress=False,
        )
    )
    rows = report.read_episodes(tmp_path / "episodes.csv")
    assert {r["train_seed"] for r in rows} != {""}
    for row in rows:
        _assert_row_reruns(row)
        assert row["replanned_mse_x"] == ""  # RL policies follow the env's reference


def test_rl_seeds_default_runs_only_the_seed_make_policy_loads() -> None:
    names = [p for p in compare.POLICY_GROUPS["rl"] if not jobs.missing_models(p, ("square",))]
    if not names:
        pytest.skip("no RL model shipped")
    policies = ("backstepping", *names)
    every = compare.make_jobs(policies, ("square",), 2, figures=False)
    default = compare.make_jobs(policies, ("square",), 2, figures=False, default_seed_only=True)
    for policy in names:
        model_id = jobs.trained_on(policy, SCENARIOS["square"])
        assert model_id is not None
        chosen = rl.default_train_seed(policy.split("-")[0], model_id)
        seeds = {j.train_seed for j in default if j.policy == policy}
        assert seeds == {chosen}
        assert {j.train_seed for j in every if j.policy == policy} == set(
            jobs.policy_train_seeds(policy, model_id)
        )
    # The scripted policies are untouched, and every default-seed job is one of the full run's.
    assert [j for j in default if j.policy == "backstepping"] == [
        j for j in every if j.policy == "backstepping"
    ]
    assert set(default) <= set(every)
    assert parse_args(["--rl-seeds", "default"]).rl_seeds == "default"
    assert parse_args([]).rl_seeds is None
    assert compare.command_line(parse_args(["--quick"])) == "python -m baselines.compare --quick"
    assert compare.command_line(parse_args(["--rl-seeds", "default"])).endswith(
        "--rl-seeds default"
    )


def test_bad_input_is_refused_before_anything_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def never(job: Any) -> Any:
        raise AssertionError("an episode ran")

    monkeypatch.setattr(compare, "run_job", never)
    with pytest.raises(ValueError, match="unknown policy 'nope'; valid names: oracle, cognitive,"):
        main(Args(policies=("nope",), out=str(tmp_path / "a")))
    with pytest.raises(ValueError, match="unknown scenario 'nope'; valid names: lemniscate,"):
        main(Args(scenarios=("nope",), out=str(tmp_path / "a")))
    with pytest.raises(ValueError, match="episodes must be >= 1"):
        main(Args(episodes=0, out=str(tmp_path / "a")))
    with pytest.raises(ValueError, match="workers must be >= 1"):
        main(Args(workers=0, out=str(tmp_path / "a")))
    assert not (tmp_path / "a").exists()
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(ValueError, match="is not writable"):
        main(Args(policies=("backstepping",), out=str(blocker / "results")))


def test_quick_writes_its_own_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "table.md").write_text("the full results")
    main(
        Args(
            quick=True,
            policies=("backstepping",),
            scenarios=("square-paper",),
            workers=1,
            figures=False,
            progress=False,
        )
    )
    assert (tmp_path / QUICK_OUT / "episodes.csv").is_file()
    assert (tmp_path / "results" / "table.md").read_text() == "the full results"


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


def test_quick_leaves_out_the_variants_unless_named() -> None:
    every, _ = select_policies((), ("square",))
    quick, _ = select_policies((), ("square",), quick=True)
    assert set(QUICK_LEFT_OUT) <= set(every)
    assert quick == tuple(p for p in every if p not in QUICK_LEFT_OUT)
    assert {"oracle", "cognitive", "backstepping", "nmpc"} <= set(quick)
    named, _ = select_policies(("nmpc-nominal", "cognitive"), ("square",), quick=True)
    assert named == ("cognitive", "nmpc-nominal")


def test_parse_args() -> None:
    args = parse_args(["--quick", "--policies", "cognitive,backstepping", "ppo", "--episodes", "3"])
    assert args.quick and args.episodes == 3 and args.figures
    assert args.policies == ("cognitive", "backstepping", "ppo")
    args = parse_args(["--scenarios", "test", "--workers", "2", "--no-figures", "--out", "x"])
    assert args.scenarios == ("test",) and args.workers == 2 and not args.figures
    assert args.out == "x" and args.episodes is None and args.policies == ()
    assert select_scenarios(["test"]) == TEST_SCENARIOS


def test_statistics_helpers() -> None:
    mean, interval = summary.mean_interval([1.0, 2.0, 3.0, 4.0])
    assert mean == 2.5 and interval is not None and 1.0 <= interval[0] < 2.5 < interval[1] <= 4.0
    assert summary.mean_interval([1.0, 2.0, 3.0, 4.0]) == (mean, interval)  # seeded
    assert summary.mean_interval([5.0]) == (5.0, None)
    assert summary.mean_interval([0.25, 0.25, 0.25]) == (0.25, (0.25, 0.25))
    assert summary.mean_interval([math.inf, math.inf]) == (math.inf, (math.inf, math.inf))
    with pytest.raises(ValueError, match="no values"):
        summary.mean_interval([])
    failed = {"truncated": 0.0, "terminated": 1.0, "collided": 1.0, "mse_x": 0.0, "mse_y": 0.0}
    assert summary.position_rmse(failed) == summary.FAILURE_RMSE
    assert summary.outcome(failed) == "collided"
    assert summary.outcome({**failed, "collided": 0.0}) == "left arena"
    rows = [
        {
            "scenario": "a",
            "policy": p,
            "episodes": 2,
            "completed": c,
            "mse_x_mean": m,
            "mse_y_mean": 0.0,
        }
        for p, c, m in (("p", 2, 0.2), ("q", 2, 0.1), ("r", 1, 0.0))
    ]
    rows.append({"scenario": "a", "policy": "s", "episodes": 2, "completed": 0})
    ranking = summary.rank(rows, ["p", "q", "r", "s"])
    assert [r["policy"] for r in ranking] == ["q", "p", "r", "s"]
    assert [r["clean"] for r in ranking] == [1, 1, 0, 0]
    assert ranking[-1]["median_position_mse"] == math.inf


def test_formatting() -> None:
    assert report.fmt(-0.0) == "0" and report.fmt(0.000123456) == "0.000123"
    assert report.fmt(None) == "—" and report.fmt(math.nan) == "—"
    row = {"a_mean": 0.0256, "a_ci": [0.021, 0.031], "b_mean": 0.5, "b_ci": None}
    assert report.fmt_interval(row, "a") == "0.0256 [0.021, 0.031]"
    assert report.fmt_interval(row, "b") == "0.5"
    assert report.fmt_interval({"c_mean": 0.2, "c_ci": [0.2, 0.2]}, "c") == "0.2"
    assert report.fmt_interval(row, "z") == "—"


def test_readme_block_is_rewritten_and_the_rest_kept(tmp_path: Path) -> None:
    readme = tmp_path / "README.md"
    before, after = "# Title\n\nintro\n\n", "\n\n## Next\n\ntext\n"
    readme.write_text(f"{before}{report.README_BEGIN}\nold\n{report.README_END}{after}")
    args = Args(
        policies=("backstepping",),
        scenarios=("square-obstacle", "square-obstacle-paper"),
        episodes=2,
        workers=1,
        out=str(tmp_path / "results"),
        progress=False,
        readme=str(readme),
    )
    main(args)
    text = readme.read_text()
    assert text.startswith(before + report.README_BEGIN)
    assert text.endswith(report.README_END + after)
    assert "old" not in text
    assert "--episodes 2 --readme README.md" in text
    assert "### The paper's Table 1 beside ours" in text and "| square, with obstacle |" in text
    assert "| backstepping | scripted |" in text
    assert "](results/figures/aggregate.png)" in text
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


def test_shipped_readme_block_is_generated_from_the_shipped_results() -> None:
    """No number in the README's results block is typed by hand."""
    data = json.loads((ROOT / "results" / "summary.json").read_text())
    restore = lambda v: math.inf if v is None else v  # noqa: E731  (JSON's null was inf)
    rows = [
        {k: restore(v) if k.endswith("_worst") else v for k, v in r.items()} for r in data["rows"]
    ]
    figures = [
        Path("results/figures/aggregate.png"),
        Path("results/figures/lemniscate-obstacle-paper.png"),
    ]
    lines = report.readme_lines(
        rows,
        data["aggregates"],
        data["ranking"],
        data["policies"],
        data["command"],
        Path("results/table.md"),
        [f for f in figures if (ROOT / f).is_file()],
        data.get("seeds", []),
    )
    text, begin, end = report.readme_markers(ROOT / "README.md")
    block = [report.README_BEGIN, "", *lines]
    while block[-1] == "":
        block.pop()
    assert text[begin : end + 1] == [*block, "", report.README_END]


def test_atomic_writes_keep_the_old_file_on_failure(tmp_path: Path) -> None:
    from baselines import files

    target = tmp_path / "out.txt"
    files.write_text(target, "old")
    with pytest.raises(RuntimeError), files.atomic_path(target) as temporary:
        temporary.write_text("half")
        raise RuntimeError("disk full")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    assert target.stat().st_mode & 0o777 == plain.stat().st_mode & 0o777  # not private


def test_planned_reference_starts_at_the_original_first_sample() -> None:
    from baselines.cognitive.planner import PlannerParams

    spec = SCENARIOS["square-obstacle-paper"]
    env = spec.make_env()
    # A window extended to sample 0, so that the planner moves sample 0 to the robot's start.
    agent = make_policy("cognitive", env, seed=0, planner=PlannerParams(extend=8))
    rollout(env, agent, seed=0)
    original = env.unwrapped.task.reference  # type: ignore[attr-defined]
    planned = jobs.planned_reference(agent, original)
    assert planned is not None
    assert (planned.x[0], planned.y[0]) == (original.x[0], original.y[0])
    assert (agent.reference.x[0], agent.reference.y[0]) != (original.x[0], original.y[0])
    np.testing.assert_array_equal(planned.x[1:], agent.reference.x[1:])
    assert jobs.planned_reference(make_policy("backstepping", env), original) is None


def test_nmpc_s_re_planned_path_is_scored_only_where_it_followed_one() -> None:
    spec = SCENARIOS["square-obstacle-paper"]
    env = spec.make_env()
    agent = make_policy("nmpc", env, replan_seed=0)
    env.reset(seed=0)
    agent.reset()
    original = env.unwrapped.task.reference  # type: ignore[attr-defined]
    planned = jobs.planned_reference(agent, original)
    assert planned is not None and agent.replan_result.ok
    np.testing.assert_array_equal(planned.y[1:], agent.reference.y[1:])
    assert not np.array_equal(planned.y, original.y)
    task = make_policy("nmpc", env, reference="task")
    task.reset()
    assert jobs.planned_reference(task, original) is None


def test_timing_block_keeps_one_line_per_command(tmp_path: Path) -> None:
    readme = tmp_path / "README.md"
    readme.write_text(f"a\n{report.TIMING_BEGIN}\n{report.TIMING_END}\nb\n")
    assert report.update_timing(readme, "python -m baselines.compare", "10 episodes in 3 s")
    assert report.update_timing(readme, "python -m baselines.compare --quick", "2 in 1 s")
    assert report.update_timing(readme, "python -m baselines.compare", "10 episodes in 4 s")
    assert readme.read_text().split("\n") == [
        "a",
        report.TIMING_BEGIN,
        "- `python -m baselines.compare --quick`: 2 in 1 s",
        "- `python -m baselines.compare`: 10 episodes in 4 s",
        report.TIMING_END,
        "b",
        "",
    ]
    plain = tmp_path / "plain.md"
    plain.write_text("no block\n")
    assert not report.update_timing(plain, "python -m baselines.compare", "x")
    assert plain.read_text() == "no block\n"


def test_quick_readme_sets_only_its_timing_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    readme = tmp_path / "README.md"
    block = f"{report.README_BEGIN}\nresults\n{report.README_END}"
    readme.write_text(f"{block}\n{report.TIMING_BEGIN}\n{report.TIMING_END}\n")
    monkeypatch.setattr("baselines.comparison.scenarios.QUICK_SCENARIOS", ("square-paper",))
    monkeypatch.setitem(compare.SCENARIO_GROUPS, "quick", ("square-paper",))
    monkeypatch.setattr(
        compare, "select_policies", lambda names, s, quick=False: (("backstepping",), {})
    )
    main(Args(quick=True, workers=1, figures=False, progress=False, readme=str(readme)))
    text = readme.read_text()
    assert text.startswith(block)  # the results are the full run's, never the quick one's
    assert "- `python -m baselines.compare --quick`: 1 episodes in " in text


def test_seed_rows_take_the_median_over_training_seeds() -> None:
    from baselines.comparison.jobs import Job, JobResult
    from baselines.comparison.summary import seed_rows

    def result(train_seed: int, episode: int, mse: float, done: bool = True) -> JobResult:
        values = {"mse_x": mse, "mse_y": 2 * mse, "mse_theta": 3 * mse}
        values.update(truncated=float(done), terminated=float(not done), collided=float(not done))
        return JobResult(Job("ppo", "lemniscate", episode, train_seed), values, {})

    results = [
        result(0, 1000, 0.1),
        result(0, 1001, 0.3),  # seed 0: 0.2
        result(1, 1000, 0.5),
        result(1, 1001, 9.0, done=False),  # seed 1: 0.5, one collision
        result(2, 1000, 0.01),  # seed 2: 0.01
        JobResult(Job("backstepping", "lemniscate", 1000), {"mse_x": 1.0}, {}),
    ]
    (row,) = seed_rows(results, ["ppo", "backstepping"], ["lemniscate"])
    assert row["train_seeds"] == [0, 1, 2] and row["seeds_clean"] == 2
    assert row["mse_x_median"] == pytest.approx(0.2)
    assert row["mse_theta_median"] == pytest.approx(0.6)
    assert [e["collided"] for e in row["per_seed"]] == [0, 1, 0]
    lines = report.seed_lines([row])
    assert any(line.startswith("| lemniscate | ppo | 3 |") and "| no |" in line for line in lines)


def test_the_shipped_oracle_is_the_floor_of_every_episode() -> None:
    """In the committed results, no episode of any policy tracks better than the oracle's.

    The oracle minimises MSE x + MSE y + MSE θ of the same episode (same seed: the same
    disturbance and start), so a policy below it means the optimisation stopped short of the
    optimum; the comparison's numbers would then not be a floor (baselines/mpc/oracle.py).
    """
    rows = report.read_episodes(ROOT / "results" / "episodes.csv")
    total = {
        (r["policy"], r["scenario"], r["episode_seed"], r["train_seed"]): float(r["mse_x"])
        + float(r["mse_y"])
        + float(r["mse_theta"])
        for r in rows
        if r["completed"] == "1"
    }
    floor = {(s, e): v for (p, s, e, _), v in total.items() if p == "oracle"}
    assert floor, "no oracle episode in results/episodes.csv"
    below = [
        (key, value, floor[key[1:3]])
        for key, value in total.items()
        if key[0] != "oracle" and key[1:3] in floor and value < floor[key[1:3]] * (1 - 1e-9)
    ]
    assert not below, below[:5]
