"""Helpers shared by the tests (the fixtures in conftest.py wrap them)."""

from __future__ import annotations

from typing import Any

import numpy as np


def deep_equal(a: Any, b: Any) -> bool:
    """Equality of nested dicts, lists, tuples and numpy arrays (same dtype, same values).

    Exact on purpose and portable: the tests compare two computations made in the same process
    (two kernels, a batch and a single env, a copy and its original), never a value recorded on
    another machine, so both sides take this CPU's float paths."""
    if isinstance(a, dict):
        return (
            isinstance(b, dict) and a.keys() == b.keys() and all(deep_equal(a[k], b[k]) for k in a)
        )
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(deep_equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    return a == b


def random_actions(env: Any, rng: np.random.Generator, infos: dict | None = None) -> dict:
    """A uniformly random action per live agent, among the available moves when ``infos``
    carries the masks."""
    actions = {}
    for agent in env.agents:
        if infos is not None and "action_mask" in infos.get(agent, {}):
            allowed = np.flatnonzero(infos[agent]["action_mask"])
            actions[agent] = int(rng.choice(allowed))
        else:
            actions[agent] = int(rng.integers(env.action_space(agent).n))
    return actions


def play(env: Any, seed: int, action_seed: int) -> list:
    """The whole trajectory of an episode under random actions: ``[(obs, infos), step outputs
    ...]``."""
    rng = np.random.default_rng(action_seed)
    obs, infos = env.reset(seed=seed)
    trace: list = [(obs, infos)]
    while env.agents:
        out = env.step(random_actions(env, rng, infos))
        infos = out[4]
        trace.append(out)
    return trace


def lockstep(a: Any, b: Any, seed: int, names: tuple[str, ...]) -> None:
    """Reset two search envs with ``seed``, step both with the same random actions until the
    episode ends, and check after every step that their cores' arrays ``names`` are equal."""
    a.reset(seed=seed)
    b.reset(seed=seed)
    rng = np.random.default_rng(seed)
    while a.agents:
        actions = {agent: int(rng.integers(5)) for agent in a.agents}
        a.step(actions)
        b.step(dict(actions))
        for name in names:
            assert np.array_equal(getattr(a.core, name), getattr(b.core, name)), name
    assert not b.agents


def child_pids(pid: int) -> list[int]:
    """The process ids of ``pid``'s children (``pgrep -P``; Linux and macOS)."""
    import subprocess

    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


def alive_process(pid: int) -> bool:
    """``pid`` exists and is not a zombie (``/proc``, Linux)."""
    import os
    from pathlib import Path

    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split()[2] != "Z"
