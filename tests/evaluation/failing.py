"""A scheduler that fails on purpose: the chunks of a run stop after a number of them."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from baselines.evaluation import backends


def fail_after_chunks(
    monkeypatch: pytest.MonkeyPatch, chunks: int, error: BaseException | type[BaseException]
) -> Callable[[Any], Any]:
    """Make the scheduler's ``run_chunk`` raise ``error`` once ``chunks`` chunks have run (in
    this process: ``--jobs 1``); returns the real ``run_chunk``, to put it back."""
    real = backends.run_chunk
    calls = []

    def failing(chunk: Any) -> Any:
        if len(calls) == chunks:
            raise error
        calls.append(1)
        return real(chunk)

    monkeypatch.setattr(backends, "run_chunk", failing)
    return real
