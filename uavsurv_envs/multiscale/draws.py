"""Every random number of the multi-scale observation env, drawn from each episode's
generator in a fixed order.

Each episode (slot) owns one ``np.random.Generator``, given at its reset and used for
everything random in that episode, so that slot ``i`` of a batch and a batch of one (the
ParallelEnv) with the same seed and actions follow identical trajectories. The draws per step
and slot are, in this order: one standard-normal block of ``4 B`` (process noise) + ``2 A B``
(measurement noise per UAV and target) values, then, if detection errors are on, one uniform
block of ``A B`` (missed detections) + ``4 A`` (false alarms) values. A reset draws the
targets' (and with ``start="random_leaves"`` the UAVs') uniforms, then one sensing's normals
(and uniforms).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import numpy as np

from uavsurv_envs._core.validation import check_int
from uavsurv_envs.multiscale.state import MultiScaleTables


class StepDraws:
    """The generators of ``n_envs`` slots and the buffers of a step's draws.

    Attributes:
        rngs: each slot's generator (None before its first reset).
        normal: ``(N, 4 B + 2 A B)`` float64 the step's standard normals.
        uniform: ``(N, A B + 4 A)`` float64 the step's uniforms (``(N, 0)`` without detection
            errors).
    """

    def __init__(self, tables: MultiScaleTables) -> None:
        n = self.n_envs = tables.n_envs
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.n_normal, self.n_uniform = tables.n_normal, tables.n_uniform
        self.normal = np.zeros((n, self.n_normal), dtype=np.float64)
        self.uniform = np.zeros((n, self.n_uniform), dtype=np.float64)
        self.ahead = 1
        self._arange_n = np.arange(n)
        self._bind_views()

    def _bind_views(self) -> None:
        """Each slot's rows of the buffers (a loop over rows is costly)."""
        self._normal_rows = list(self.normal)
        self._uniform_rows = list(self.uniform)
        if self.ahead > 1:
            self._ahead_rows = list(self._ahead_buf.reshape(self.n_envs, -1))

    def __getstate__(self) -> dict[str, Any]:
        """Everything but the row views, which :meth:`__setstate__` binds again to the copied
        buffers (a plain copy would detach them)."""
        state = self.__dict__.copy()
        for name in ("_normal_rows", "_uniform_rows", "_ahead_rows"):
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_views()

    def draw_ahead(self, steps: int) -> None:
        """Let each slot draw the step noise of ``steps`` steps in one generator call.

        The same numbers in the same order as one call per step (``standard_normal`` of ``n``
        values is ``n`` single draws), so episodes are unchanged; only each slot's generator runs
        up to ``steps - 1`` steps ahead of the episode. Use it only when every episode's
        generator is discarded at its end (the vector env does: each reset seeds a new one),
        never when a generator goes on to the next episode (the ParallelEnv's
        ``reset(seed=None)``). Without effect when detection errors are on (their uniforms
        interleave with the normals each step).
        """
        steps = check_int("steps", steps, 1)
        if self.n_uniform:
            steps = 1
        self.ahead = steps
        if steps > 1:
            self._ahead_buf = np.zeros((self.n_envs, steps, self.n_normal))
            self._ahead_pos = np.full(self.n_envs, steps, dtype=np.int64)  # all empty
            self._bind_views()

    def start(
        self,
        slots: np.ndarray,
        rngs: Sequence[np.random.Generator],
        n_start: int,
        n_sense: int,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Give ``slots[k]`` the generator ``rngs[k]`` and draw its reset: ``n_start``
        uniforms (where the episode starts), ``n_sense`` normals and the uniforms of the first
        sensing. Returns the three ``(len(slots), ...)`` arrays."""
        uni_start = np.empty((len(slots), n_start))
        normal = np.empty((len(slots), n_sense))
        uni_sense = np.empty((len(slots), self.n_uniform))
        if self.ahead > 1:
            self._ahead_pos[slots] = self.ahead  # a new generator: nothing drawn ahead
        for i, (slot, rng) in enumerate(zip(slots, rngs, strict=True)):
            self.rngs[slot] = rng
            rng.random(out=uni_start[i])
            rng.standard_normal(out=normal[i])
            if self.n_uniform:
                rng.random(out=uni_sense[i])
        return uni_start, normal, uni_sense

    def step(self) -> None:
        """Every slot's draws of one step into :attr:`normal` (and :attr:`uniform`); every
        slot has been reset (has a generator)."""
        rngs = cast(list[np.random.Generator], self.rngs)
        if self.ahead > 1:
            pos, ahead_rows = self._ahead_pos, self._ahead_rows
            empty = np.flatnonzero(pos >= self.ahead)
            for k in empty.tolist():
                rngs[k].standard_normal(out=ahead_rows[k])
            pos[empty] = 0
            self.normal[...] = self._ahead_buf[self._arange_n, pos]
            pos += 1
        elif self.n_uniform:
            rows = zip(rngs, self._normal_rows, self._uniform_rows, strict=True)
            for rng, normal, uniform in rows:
                rng.standard_normal(out=normal)
                rng.random(out=uniform)
        else:
            for rng, normal in zip(rngs, self._normal_rows, strict=True):
                rng.standard_normal(out=normal)
