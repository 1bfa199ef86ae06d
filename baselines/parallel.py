"""An ordered map over a local process pool, with a progress bar (the tuners and checks)."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import TypeVar

from tqdm import tqdm

J = TypeVar("J")
R = TypeVar("R")


def map_episodes(
    function: Callable[[J], R],
    jobs: Sequence[J],
    workers: int | None,
    desc: str,
    progress: bool,
) -> list[R]:
    """``function`` of each job, in order, over ``workers`` processes (None: one per CPU;
    1: in this process), with a progress bar (``function`` must be module level)."""
    workers = workers or os.cpu_count() or 1
    results: list[R] = []
    with tqdm(total=len(jobs), desc=desc, disable=not progress, file=sys.stderr) as bar:
        if workers == 1:
            for job in jobs:
                results.append(function(job))
                bar.update()
        else:
            with ProcessPoolExecutor(workers) as pool:
                for result in pool.map(function, jobs):
                    results.append(result)
                    bar.update()
    return results
