"""Where episodes run: local worker processes (the default).

:func:`run_episodes` cuts the episodes of all settings into chunks and hands them to a
:class:`~concurrent.futures.ProcessPoolExecutor`; rows are put back in setting and run order,
so every number is the same whatever ``jobs`` is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from .runner import CHUNK_EPISODES, Setting, Task, run_chunk

__all__ = ["run_episodes"]


def _progress_bar(total: int, desc: str, enabled: bool) -> Any:
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # tqdm is optional (the eval extra)
        return None
    return tqdm(total=total, desc=desc, unit="ep", dynamic_ncols=True, leave=False)


def run_episodes(
    settings: Sequence[Setting],
    runs: int,
    seed: int = 0,
    jobs: int = 1,
    *,
    progress: bool = False,
    desc: str = "episodes",
) -> list[list[dict[str, Any]]]:
    """Run ``runs`` episodes of every setting, over ``jobs`` local processes.

    Episode ``i`` of every setting uses seed ``seed + i``. The work is cut into chunks of a few
    episodes handed to a :class:`~concurrent.futures.ProcessPoolExecutor`; the rows are put back
    in order, so the result does not depend on ``jobs``.

    Returns:
        One list of rows per setting, in run order; each row starts with the setting's tags and
        ``run``.
    """
    return _execute(settings, runs, seed, jobs, progress, desc)[0]


def _execute(
    settings: Sequence[Setting], runs: int, seed: int, jobs: int, progress: bool, desc: str
) -> tuple[list[list[dict[str, Any]]], list[float]]:
    """:func:`run_episodes`, plus the CPU seconds spent on each setting's episodes."""
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    tasks: list[Task] = [
        (index, run, setting, seed + run)
        for index, setting in enumerate(settings)
        for run in range(runs)
    ]
    results: list[list[dict[str, Any] | None]] = [[None] * runs for _ in settings]
    cpu = [0.0] * len(settings)

    def collect(done: Sequence[tuple[int, int, dict[str, Any], float]]) -> None:
        for index, run, row, seconds in done:
            results[index][run] = row
            cpu[index] += seconds
        if bar is not None:
            bar.update(len(done))

    bar = _progress_bar(len(tasks), desc, progress)
    try:
        size = max(1, min(CHUNK_EPISODES, math.ceil(len(tasks) / (jobs * 8))))
        chunks = [tasks[i : i + size] for i in range(0, len(tasks), size)]
        if jobs == 1 or len(chunks) == 1:
            for chunk in chunks:
                collect(run_chunk(chunk))
        else:
            with ProcessPoolExecutor(max_workers=min(jobs, len(chunks))) as pool:
                futures = [pool.submit(run_chunk, chunk) for chunk in chunks]
                for future in as_completed(futures):
                    collect(future.result())
    finally:
        if bar is not None:
            bar.close()
    return [[row for row in rows if row is not None] for rows in results], cpu
