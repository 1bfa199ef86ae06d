"""The per-episode comparison figure: one path panel per policy, all on the reference's view."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from baselines.comparison import figures
from baselines.comparison.jobs import Job, JobResult, run_job
from baselines.comparison.scenarios import SCENARIOS
from baselines.policies import POLICIES

pytest.importorskip("matplotlib")

SCENARIO = "square-obstacle-paper"


@pytest.fixture(scope="module")
def results() -> list[JobResult]:
    """One kept episode per policy name: backstepping's, and every third one sent far away."""
    base = run_job(Job("backstepping", SCENARIO, episode_seed=0, keep_episode=True))
    assert base.episode is not None
    out = []
    for i, name in enumerate(POLICIES):
        episode = base.episode
        if i % 3 == 1:  # diverges: 50 m off along x by the end
            pose = episode.pose.copy()
            pose[:, 0] += np.linspace(0.0, 50.0, len(pose))
            episode = dataclasses.replace(episode, pose=pose)
        job = dataclasses.replace(base.job, policy=name)
        out.append(dataclasses.replace(base, job=job, episode=episode))
    return out


def _task() -> Any:
    env = SCENARIOS[SCENARIO].make_env()
    env.reset(seed=0)
    task = env.unwrapped.task  # type: ignore[attr-defined]
    env.close()
    return task


def test_every_policy_has_its_own_panel_on_the_reference_view(results: list[JobResult]) -> None:
    figure = figures.scenario_figure(SCENARIO, results)
    axes = figure.axes
    assert len(axes) == len(results) + 1  # the path panels, then the tracking error
    x0, x1, y0, y1 = _task().reference.bounds()
    m = figures.MARGIN
    for i, (ax, result) in enumerate(zip(axes, results, strict=False)):
        name = result.job.policy
        assert ax.get_title().split("\n")[0] == name
        # The same limits in every panel, a diverging path's included: it is clipped.
        np.testing.assert_allclose(ax.get_xlim(), (x0 - m, x1 + m))
        np.testing.assert_allclose(ax.get_ylim(), (y0 - m, y1 + m))
        assert ("left the view" in ax.get_title()) == (i % 3 == 1), ax.get_title()
    assert axes[-1].get_yscale() == "log"
    assert [t.get_text() for t in figure.legends[0].get_texts()] == list(POLICIES)


def test_every_policy_has_its_own_colour() -> None:
    colors = [figures.COLORS[name] for name in POLICIES]
    assert len(set(colors)) == len(colors)
    assert not {"#7f7f7f", "#c7c7c7"} & set(colors)  # the greys are the reference's


def test_figure_bytes_repeat(results: list[JobResult], tmp_path: Path) -> None:
    first = figures.write_figures(tmp_path / "a", results, list(POLICIES))
    second = figures.write_figures(tmp_path / "b", results, list(POLICIES))
    assert [p.name for p in first] == [f"{SCENARIO}.png"]
    assert first[0].read_bytes() == second[0].read_bytes()
