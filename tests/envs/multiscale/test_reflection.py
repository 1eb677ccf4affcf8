"""Reflection at the region's border (Eq. 3.2's last part): the numpy function and its
compiled twin on hand-computed values, and the twins bit for bit on random ones."""

from __future__ import annotations

import numpy as np
import pytest

from uavsurv_envs._core.reflection import reflect, reflect_scalar

SIZE = 10.0
# (position, velocity) -> (position, velocity) in [0, 10], worked out by hand: a point beyond
# each wall, on the walls, and points that cross twice (velocity kept) or three times (flipped).
CASES = [
    ((12.0, 3.0), (8.0, -3.0)),  # beyond size: 10 - (12 - 10)
    ((-2.0, -1.0), (2.0, 1.0)),  # beyond 0: mirrored at 0
    ((-0.5, -4.0), (0.5, 4.0)),
    ((10.0, 2.0), (10.0, 2.0)),  # on a wall: stays, velocity kept
    ((0.0, -2.0), (0.0, -2.0)),
    ((-0.0, -2.0), (0.0, -2.0)),  # -0.0 folds to +0.0 (numpy's remainder)
    ((20.0, 5.0), (0.0, 5.0)),  # to 10 and back to 0: two crossings
    ((23.0, 5.0), (3.0, 5.0)),  # off 10, then off 0: two crossings, velocity kept
    ((-13.0, -5.0), (7.0, -5.0)),  # off 0, then off 10
    ((-25.0, -7.0), (5.0, 7.0)),  # off 0, 10 and 0 again: three crossings, flipped
    ((5.0, 1.0), (5.0, 1.0)),  # inside: unchanged
]


@pytest.mark.parametrize("given, expected", CASES)
def test_both_twins_on_hand_computed_values(given, expected):
    pos, vel = reflect(np.array(given[0]), np.array(given[1]), SIZE)
    assert (float(pos), float(vel)) == expected
    assert np.signbit(pos) == np.signbit(expected[0])
    p, v = reflect_scalar(given[0], given[1], SIZE)
    assert (p, v) == expected
    assert np.signbit(p) == np.signbit(expected[0])


def test_a_corner_reflects_both_components():
    """A target beyond the corner (x > width, y < 0) of a 10 x 4 region: both components
    mirror and both velocities flip, each against its own side."""
    pos, vel = reflect(np.array([11.0, -1.0]), np.array([2.0, -3.0]), np.array([10.0, 4.0]))
    assert pos.tolist() == [9.0, 1.0]
    assert vel.tolist() == [-2.0, 3.0]
    assert reflect_scalar(11.0, 2.0, 10.0) == (9.0, -2.0)
    assert reflect_scalar(-1.0, -3.0, 4.0) == (1.0, 3.0)


def test_the_compiled_twin_is_bit_identical_to_numpy():
    rng = np.random.default_rng(5)
    size = np.array([4096.0, 317.25, 1e-3, 1e9])[:, None]
    pos = rng.normal(0.0, 3.0, (4, 500)) * size
    vel = rng.normal(0.0, 1.0, (4, 500))
    want_pos, want_vel = reflect(pos, vel, size)
    for r in range(4):
        for c in range(500):
            p, v = reflect_scalar(pos[r, c], vel[r, c], size[r, 0])
            assert p == want_pos[r, c] and v == want_vel[r, c]
            assert (0.0 <= p <= size[r, 0]) and abs(v) == abs(vel[r, c])
