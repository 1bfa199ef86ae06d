"""The nmpc tuner: dev only, its record is what NMPCOptions defaults to, its files are written."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from baselines.comparison.scenarios import DEV_SCENARIOS, EPISODES, SCENARIOS
from baselines.mpc import tune
from baselines.mpc.nmpc import NMPCOptions

ROOT = Path(__file__).resolve().parents[2]


def test_the_defaults_are_the_tuned_choice() -> None:
    record = json.loads((ROOT / tune.DEFAULT_OUT).read_text(encoding="utf-8"))
    defaults = NMPCOptions()
    assert record["chosen"] == {name: getattr(defaults, name) for name in tune.TUNED}
    assert all(name.startswith("dev-") for name in record["scenarios"])
    # The shipped record is the tuner's full default grid on every dev scenario.
    grid = tune.Args()
    assert record["grid"] == {name: list(getattr(grid, name)) for name in tune.TUNED}
    assert record["scenarios"] == list(grid.scenarios) == list(DEV_SCENARIOS)
    # Every episode the comparison scores a dev scenario on, so that the comparison's dev
    # rows show nothing the tuner did not see.
    assert grid.episodes == EPISODES
    for name, seeds in record["seeds"].items():
        assert seeds == list(SCENARIOS[name].seeds), name
    assert record["command"] == tune.PROG


def test_the_estimates_grid_chose_what_the_default_grid_keeps() -> None:
    record = json.loads((ROOT / tune.ESTIMATES_OUT).read_text(encoding="utf-8"))
    assert record["grid"] == {name: list(values) for name, values in tune.ESTIMATES_GRID.items()}
    assert record["command"] == tune.ESTIMATES_COMMAND
    assert record["scenarios"] == list(DEV_SCENARIOS)
    args = tune.parse_args(tune.ESTIMATES_COMMAND.split()[3:])
    assert {name: getattr(args, name) for name in tune.TUNED} == tune.ESTIMATES_GRID
    assert (args.out, args.block) == (tune.ESTIMATES_OUT, tune.ESTIMATES_BLOCK)
    # Both estimates were chosen on; the default grid fixes them so.
    grid = tune.Args()
    for name in ("gain_adaptation", "disturbance_estimate"):
        assert record["chosen"][name] is True
        assert getattr(grid, name) == (True,)


@pytest.mark.parametrize(
    ("out", "block"),
    [(tune.DEFAULT_OUT, tune.DOC_BLOCK), (tune.ESTIMATES_OUT, tune.ESTIMATES_BLOCK)],
)
def test_the_doc_block_is_the_record(out: str, block: str) -> None:
    record = json.loads((ROOT / out).read_text(encoding="utf-8"))
    text = (ROOT / tune.DEFAULT_DOC).read_text(encoding="utf-8").split("\n")
    begin, end = tune.markers(block)
    first, last = text.index(begin), text.index(end)
    assert text[first + 1 : last] == tune.doc_lines(record)


def test_refuses_a_test_scenario(tmp_path: Path) -> None:
    args = tune.Args(scenarios=("lemniscate",), out=str(tmp_path / "t.json"), doc=None)
    with pytest.raises(ValueError, match="'lemniscate' is in the 'test' split"):
        tune.main(args)
    assert not (tmp_path / "t.json").exists()


def test_a_small_run_writes_the_record_and_the_block(tmp_path: Path) -> None:
    doc = tmp_path / "doc.md"
    begin, end = tune.markers("small-block")
    # Another tuner's block in the same file is left alone.
    doc.write_text(
        f"before\n{begin}\nold\n{end}\n{tune.DOC_BEGIN}\nkept\n{tune.DOC_END}\nafter\n",
        encoding="utf-8",
    )
    args = tune.Args(
        horizon=(4, 6),
        heading_weight=(0.1,),
        velocity_weight=(1.0,),
        inflation=(0.03,),
        gain_adaptation=(True,),
        disturbance_estimate=(False,),
        reference=("replanned",),
        scenarios=("dev-square-obstacle-early",),
        episodes=1,
        workers=1,
        out=str(tmp_path / "t.json"),
        doc=str(doc),
        block="small-block",
        progress=False,
    )
    record = tune.main(args)
    assert [c["settings"]["horizon"] for c in record["candidates"]] == [4, 6]
    best = min(record["candidates"], key=lambda c: (tuple(c["score"]), c["index"]))
    assert record["chosen"] == best["settings"]
    assert json.loads((tmp_path / "t.json").read_text(encoding="utf-8")) == record
    lines = doc.read_text(encoding="utf-8").split("\n")
    assert lines[0] == "before" and lines[-2] == "after"
    assert lines[2 : lines.index(end)] == tune.doc_lines(record)
    assert lines[lines.index(tune.DOC_BEGIN) + 1] == "kept"
    assert "--block small-block" in record["command"]
    assert "--horizon 4 6" in record["command"]
    assert "--disturbance-estimate off" in record["command"]
    assert "--reference replanned" in record["command"]
    assert f"--out {tmp_path / 't.json'}" in record["command"]
    assert tune.parse_args(record["command"].split()[3:]) == dataclasses.replace(
        args, doc=tune.DEFAULT_DOC, workers=None, progress=True
    )
