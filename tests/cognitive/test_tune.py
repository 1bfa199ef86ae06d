"""The dev-split tuner: its shipped result, its scoring rule, its refusals and a tiny run."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import pytest

from baselines import files
from baselines.cognitive import tune
from baselines.cognitive.feedback import GainDesign
from baselines.cognitive.planner import PlannerParams
from baselines.comparison.scenarios import DEV_SCENARIOS, SCENARIOS, TEST_SCENARIOS

ROOT = Path(__file__).resolve().parents[2]
TUNING = ROOT / tune.DEFAULT_OUT
DOC = ROOT / tune.DEFAULT_DOC


def _shipped_tuning() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(TUNING.read_text(encoding="utf-8"))
    return data


def test_defaults_are_the_chosen_candidate() -> None:
    chosen = _shipped_tuning()["chosen"]["settings"]
    planner, design = PlannerParams(), GainDesign()
    assert planner.inflate == chosen["inflate"]
    assert planner.extend == chosen["extend"]
    assert planner.smoothness == chosen["smoothness"]
    assert design.placement == chosen["placement"]
    assert design.lateral_damping == chosen["lateral_damping"]
    assert design.natural_frequency == chosen["natural_frequency"]
    assert design.gain_max[1] == chosen["k_y_max"]
    assert tune.shipped() == tune.Candidate(**chosen)


def test_tuning_used_only_dev_scenarios() -> None:
    data = _shipped_tuning()
    names = [s["name"] for s in data["scenarios"]]
    assert names and all(s["split"] == "dev" for s in data["scenarios"])
    assert set(names) <= set(DEV_SCENARIOS)
    assert not set(names) & set(TEST_SCENARIOS)
    for record in data["candidates"]:
        assert set(record["scenarios"]) == set(names)
    for s in data["scenarios"]:
        assert tuple(s["episode_seeds"]) == SCENARIOS[s["name"]].seeds[: len(s["episode_seeds"])]


def test_doc_block_is_the_shipped_tuning() -> None:
    lines, begin, end = files.marked_block(DOC, tune.DOC_BEGIN, tune.DOC_END)
    block = "\n".join(lines[begin:end])
    assert f"`{_shipped_tuning()['command']}`" in block


def _episode(mse: float, terminated: bool = False, truncated: bool = True) -> dict[str, float]:
    return {
        "mse_x": mse,
        "mse_y": mse,
        "mse_theta": mse,
        "terminated": float(terminated),
        "truncated": float(truncated),
    }


def test_score_ranks_a_failure_below_any_completion() -> None:
    perfect_but_collided = [_episode(0.0), _episode(0.0, terminated=True, truncated=False)]
    poor_but_completed = [_episode(1e3), _episode(1e3)]
    assert tune.score(poor_but_completed) < tune.score(perfect_but_collided)
    # An episode that neither terminated nor truncated did not complete either.
    assert tune.score([_episode(0.0, truncated=False)]).failures == 1
    # The MSEs are means over the completed episodes only.
    assert tune.score(perfect_but_collided) == tune.Score(1, 0.0, 0.0)
    assert tune.score([_episode(1.0), _episode(3.0)]) == tune.Score(0, 4.0, 2.0)
    assert tune.score([_episode(0.0, terminated=True)]) == tune.Score(1, math.inf, math.inf)
    with pytest.raises(ValueError, match="at least one episode"):
        tune.score([])


def test_refuses_test_scenarios() -> None:
    with pytest.raises(ValueError, match="'test' split"):
        tune.dev_scenarios(["square-obstacle"], 1)
    with pytest.raises(ValueError, match="'test' split"):
        tune.dev_scenarios(["test"], 1)
    with pytest.raises(ValueError, match="unknown scenario"):
        tune.dev_scenarios(["no-such-scenario"], 1)
    with pytest.raises(ValueError, match="episodes must be in"):
        tune.dev_scenarios(["dev"], 0)
    assert tuple(tune.dev_scenarios(["dev"], 3)) == DEV_SCENARIOS


def test_search_is_block_coordinate() -> None:
    """On a made-up score the search finds the grid's block-wise optimum, each candidate once."""
    grid: dict[str, tuple[Any, ...]] = {
        "inflate": (0.08, 0.1, 0.12),
        "extend": (4, 8, 12),
        "smoothness": (0.1, 0.3, 1.0),
        "placement": ("derived", "exact"),
        "lateral_damping": (True, False),
        "natural_frequency": (0.6, 0.8, 1.0),
        "k_y_max": (30.0, 60.0),
    }
    target = tune.Candidate(0.12, 4, 1.0, "derived", True, 0.6, 30.0)

    def distance(c: tune.Candidate) -> float:
        pairs = zip(c.settings().values(), target.settings().values(), strict=True)
        return sum(float(a != b) if isinstance(a, str) else abs(a - b) for a, b in pairs)

    def run(candidates: list[tune.Candidate]) -> list[tune.Evaluation]:
        return [tune.Evaluation(c, tune.Score(0, distance(c), 0.0), {}) for c in candidates]

    evaluated, passes = tune.search(grid, 2, run)
    candidates = [e.candidate for e in evaluated]
    assert len(set(candidates)) == len(candidates)
    assert candidates[0] == tune.Candidate(0.1, 8, 0.3, "exact", False, 0.8, 60.0)  # the centre
    assert candidates[passes[-1]["best"]] == target
    assert [p["block"] for p in passes] == ["planner", "controller", "planner"]
    assert len(candidates) == 1 + 26 + 23 + 26


def _tiny_args(tmp_path: Path, name: str, workers: int) -> tune.Args:
    doc = tmp_path / f"{name}.md"
    shutil.copy(DOC, doc)
    return tune.Args(
        scenarios=("dev-square-obstacle-early",),
        episodes=1,
        inflate=(0.1,),
        extend=(8,),
        smoothness=(0.3,),
        placement=("exact",),
        lateral_damping=(False,),
        natural_frequency=(0.8, 1.0),
        k_y_max=(60.0,),
        workers=workers,
        out=str(tmp_path / f"{name}.json"),
        doc=str(doc),
        progress=False,
    )


def _outputs(args: tune.Args) -> tuple[str, str]:
    assert args.doc is not None
    return Path(args.out).read_text(encoding="utf-8"), Path(args.doc).read_text(encoding="utf-8")


def test_tiny_run_is_deterministic(tmp_path: Path) -> None:
    first, second = _tiny_args(tmp_path, "a", 1), _tiny_args(tmp_path, "b", 1)
    record = tune.main(first)
    tune.main(second)
    assert _outputs(first) == _outputs(second)
    assert len(record["candidates"]) == 2
    assert [s["name"] for s in record["scenarios"]] == ["dev-square-obstacle-early"]
    best = min(record["candidates"], key=lambda c: tuple(c["score"].values()))
    assert record["chosen"] == best
    text = Path(first.out).read_text(encoding="utf-8")
    assert json.loads(text) == record
    doc = _outputs(first)[1]
    assert record["command"] in doc
    # Only the block between the markers changed.
    lines, begin, end = files.marked_block(DOC, tune.DOC_BEGIN, tune.DOC_END)
    assert doc.startswith("\n".join(lines[: begin + 1]))
    assert doc.endswith("\n".join(lines[end:]))


@pytest.mark.slow
def test_workers_give_the_same_files(tmp_path: Path) -> None:
    one, two = _tiny_args(tmp_path, "one", 1), _tiny_args(tmp_path, "two", 2)
    tune.main(one)
    tune.main(two)
    assert _outputs(one) == _outputs(two)


def test_checks_the_doc_and_grid_before_running(tmp_path: Path) -> None:
    args = _tiny_args(tmp_path, "c", 1)
    no_markers = tmp_path / "plain.md"
    no_markers.write_text("# no markers\n", encoding="utf-8")
    with pytest.raises(ValueError, match="tune:begin"):
        tune.main(tune.Args(**{**vars(args), "doc": str(no_markers)}))
    with pytest.raises(ValueError, match="extend"):
        tune.main(tune.Args(**{**vars(args), "extend": (-1,)}))
    with pytest.raises(ValueError, match="grid of inflate is empty"):
        tune.main(tune.Args(**{**vars(args), "inflate": ()}))
    assert not Path(args.out).exists()


def test_command_line_round_trip() -> None:
    assert tune.command_line(tune.parse_args([])) == tune.PROG
    args = tune.parse_args(["--episodes", "1", "--extend", "4", "8", "--workers", "1"])
    assert args.extend == (4, 8) and args.workers == 1
    assert tune.command_line(args) == f"{tune.PROG} --episodes 1 --extend 4 8"
    assert tune.parse_args(["--no-doc"]).doc is None
    args = tune.parse_args(["--placement", "printed", "exact", "--lateral-damping", "on"])
    assert args.placement == ("printed", "exact") and args.lateral_damping == (True,)
    assert tune.command_line(args) == (
        f"{tune.PROG} --placement printed exact --lateral-damping on"
    )
    with pytest.raises(ValueError, match="placement"):
        tune.Candidate(0.1, 8, 0.3, "other", False, 0.8, 60.0)  # type: ignore[arg-type]
