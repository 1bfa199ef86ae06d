"""nmpc and oracle in the comparison: the same bytes in one process or in two workers."""

from __future__ import annotations

from pathlib import Path

import pytest

from baselines.compare import Args, main


@pytest.mark.slow
def test_the_same_episodes_in_one_process_or_two_workers(tmp_path: Path) -> None:
    outs = []
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        main(
            Args(
                policies=("oracle", "nmpc"),
                scenarios=("square-obstacle", "lemniscate-obstacle-paper"),
                episodes=2,
                workers=workers,
                out=str(out),
                figures=False,
                progress=False,
            )
        )
        outs.append(out)
    for name in ("episodes.csv", "summary.json", "table.md"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
