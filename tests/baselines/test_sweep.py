"""Lawnmower sweep with the thesis's initial randomness (baselines.sweep, section 5.4.1)."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines.follower import action_towards
from baselines.policies.sweep import LawnmowerSweep


def walk(shape, start, seed, steps):
    sweep = LawnmowerSweep(shape, start, np.random.default_rng(seed))
    cells = [sweep.next_cell() for _ in range(steps)]
    return sweep, cells


def test_from_the_ground_station_corner():
    # 3 x 5 (non-square): from (0, 0) the initial leg goes east along row 0 or south along
    # column 0, k < W or k < L cells, then back and the boustrophedon over that axis's lanes.
    seen = set()
    for seed in range(40):
        sweep, cells = walk((3, 5), (0, 0), seed, 40)
        k = sweep.initial_leg_length
        if sweep.axis == 0:  # along the rows
            assert 1 <= k < 5
            assert cells[:k] == [(0, c) for c in range(1, k + 1)]
            assert cells[k : 2 * k] == [(0, c) for c in range(k - 1, -1, -1)]
            assert cells[2 * k] == (1, 0)  # next lane, traversed the other way
            assert cells[2 * k : 2 * k + 5] == [(1, c) for c in range(5)]
        else:  # along the columns
            assert 1 <= k < 3
            assert cells[:k] == [(r, 0) for r in range(1, k + 1)]
            assert cells[k : 2 * k] == [(r, 0) for r in range(k - 1, -1, -1)]
            assert cells[2 * k : 2 * k + 3] == [(r, 1) for r in range(3)]
        seen.add((sweep.axis, k))
    assert {axis for axis, _ in seen} == {0, 1}  # both directions occur
    assert len(seen) > 3  # and several leg lengths


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 7),
    st.integers(1, 7),
    st.integers(0, 48),
    st.integers(0, 2**16),
)
def test_moves_are_legal_and_the_sweep_covers_the_grid_repeatedly(n_rows, n_cols, start, seed):
    shape = (n_rows, n_cols)
    start_cell = (start % n_rows, (start // n_rows) % n_cols)
    n = n_rows * n_cols
    _, cells = walk(shape, start_cell, seed, 6 * n + 2 * (n_rows + n_cols))
    previous = start_cell
    for cell in cells:
        assert 0 <= cell[0] < n_rows and 0 <= cell[1] < n_cols
        action_towards(previous, cell)  # 4-neighbour (or stay on a 1 x 1 grid)
        previous = cell
    if n > 1:
        assert all(a != b for a, b in itertools.pairwise(cells))  # never hovers
    # Every cell within the first three grid sizes of steps, and again in the next three.
    half = len(cells) // 2
    assert len(set(cells[:half])) == n
    assert len(set(cells[half:])) == n


def test_deterministic_given_the_generator():
    assert walk((4, 6), (0, 0), 7, 50)[1] == walk((4, 6), (0, 0), 7, 50)[1]
    assert any(walk((4, 6), (0, 0), 1, 50)[1] != walk((4, 6), (0, 0), s, 50)[1] for s in (2, 3))


def test_degenerate_grids():
    _, cells = walk((1, 1), (0, 0), 0, 3)
    assert cells == [(0, 0)] * 3
    _, cells = walk((1, 4), (0, 0), 0, 12)
    assert set(cells) == {(0, c) for c in range(4)}
    sweep, cells = walk((5, 1), (0, 0), 0, 12)
    assert sweep.axis == 1 and set(cells) == {(r, 0) for r in range(5)}
