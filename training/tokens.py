"""The UAVs' episode tokens, and what a team derives from them: each UAV's rank in its cell.

Tokens (``agent_id: token`` / ``ranked_token``, :mod:`training.features`) replace the UAV's
index: they break the symmetry of UAVs with identical inputs without naming an index or the
team's size.

The rank in the cell (``cell_rank: true``, the batched trainer's option beside the tokens): a
deterministic shared policy moves UAVs with the same inputs the same way, so a team that once
shares a cell (the start, or two UAVs meeting) tends to fly on as one clump (docs/training.md,
"Why the greedy policy is slow"). A token alone gives each UAV a different number, but not a
*relation* to its cell-mates that an MLP can turn into different moves. :func:`cell_ranks`
gives it directly: UAV ``i``'s rank ``k`` by token among the linked teammates in its own cell
(0 for the lowest token, the cell's "first") and their number ``n``, as a one-hot of
``min(k, CELL_RANKS - 1)`` then ``min(n, CELL_RANKS - 1) / (CELL_RANKS - 1)``: ``CELL_RANKS + 1``
inputs, the same for every grid and team (ranks and counts from ``CELL_RANKS - 1`` on share the
last slot; teams of up to ``CELL_RANKS`` are told apart completely).

Which teammates count: those in the UAV's cell that are linked to it. A UAV's observation marks
the cells of its linked teammates (the teammates channel, binary), so "a linked teammate is in my
cell" is its own knowledge; the cell-mates counted are the UAVs ``j`` in the cell whose own
observation marks a linked teammate there too (links are undirected). With two UAVs in a cell
this is exactly the link; with three or more and a dropped link (packet loss), a cell-mate linked
only to a third one is counted as well: our choice, documented here, as the observation does not
say which teammate a mark belongs to. The tokens of the counted cell-mates are what the linked
UAVs would exchange with their maps.
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs.search.views import POSITION, TEAMMATES

CELL_RANKS = 8
"""``cell_rank``: slots of the one-hot rank (the last one shared by ranks >= 7)."""

TOKEN_STREAM = 0x70CE
"""Stream tag of the UAVs' episode tokens (``agent_id: token``): :func:`episode_tokens`."""


def episode_tokens(seed: int, n_uavs: int, ranked: bool = False) -> np.ndarray:
    """``(A,)`` float32 tokens in [0, 1) of the episode with seed ``seed`` (``agent_id: token``;
    ``ranked``: sorted ascending, ``agent_id: ranked_token``).

    Drawn from ``default_rng([seed, TOKEN_STREAM])``: a stream of their own (never the env's
    bits), the same for an episode whether it is played in training, on the vector env or on
    the ParallelEnv. They break the symmetry of UAVs with identical inputs (the same start cell
    and merged maps). Unranked, without an order: the tokens are independent and identically
    distributed, so relabelling the UAVs (with their tokens) relabels their moves, and no
    input names a UAV's index or the team's size. Ranked: an order (module docstring).
    """
    tokens = np.random.default_rng([int(seed), TOKEN_STREAM]).random(int(n_uavs))
    return (np.sort(tokens) if ranked else tokens).astype(np.float32)


class EpisodeTokens:
    """The tokens (:func:`episode_tokens`) of ``n_slots`` episodes played at once, as one
    ``(n_slots * A,)`` row per call, redrawn only for the slots whose episode seed changed."""

    def __init__(self, n_slots: int, n_uavs: int, ranked: bool = False) -> None:
        self.n_uavs = int(n_uavs)
        self.ranked = bool(ranked)
        self.seeds = np.full(int(n_slots), -1, dtype=np.int64)
        self.tokens = np.zeros((int(n_slots), self.n_uavs), dtype=np.float32)

    def __call__(self, seeds: np.ndarray) -> np.ndarray:
        seeds = np.asarray(seeds, dtype=np.int64).reshape(-1)
        for k in np.flatnonzero(seeds != self.seeds).tolist():
            self.tokens[k] = episode_tokens(int(seeds[k]), self.n_uavs, self.ranked)
            self.seeds[k] = seeds[k]
        return self.tokens.reshape(-1)


def cell_ranks(maps: np.ndarray, tokens: np.ndarray) -> np.ndarray:
    """``(T * A, CELL_RANKS + 1)`` float32 rank-in-cell inputs of ``T`` teams (module docstring).

    Args:
        maps: ``(T, A, C, n_cells)`` the UAVs' observations, a team's UAVs in index order (a
            UAV whose position channel is all zero, absent, has no cell-mates and is none).
        tokens: ``(T * A,)`` or ``(T, A)`` the UAVs' episode tokens (equal tokens are ordered
            by index).
    """
    maps = np.asarray(maps)
    t, a = maps.shape[:2]
    tok = np.asarray(tokens, dtype=np.float64).reshape(t, a)
    where = maps[:, :, POSITION]
    pos = where.argmax(axis=2)
    present = where.max(axis=2) > 0
    mate_here = np.take_along_axis(maps[:, :, TEAMMATES], pos[:, :, None], axis=2)[:, :, 0] > 0
    sees = present & mate_here
    same = (pos[:, :, None] == pos[:, None, :]) & sees[:, :, None] & sees[:, None, :]
    same &= ~np.eye(a, dtype=bool)[None]
    index = np.arange(a)
    # lower[t, i, j]: j comes before i (a lower token; equal tokens by index)
    lower = (tok[:, None, :] < tok[:, :, None]) | (
        (tok[:, None, :] == tok[:, :, None]) & (index[None, :] < index[:, None])[None]
    )
    rank = (same & lower).sum(axis=2).reshape(-1)
    count = same.sum(axis=2).reshape(-1)
    out = np.zeros((t * a, CELL_RANKS + 1), dtype=np.float32)
    out[np.arange(t * a), np.minimum(rank, CELL_RANKS - 1)] = 1.0
    out[:, CELL_RANKS] = np.minimum(count, CELL_RANKS - 1) / np.float32(CELL_RANKS - 1)
    return out
