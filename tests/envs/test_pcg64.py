"""The PCG64 bridge (uavsurv_envs/_core/pcg64.py): a draw made in compiled code through it is
the draw numpy's ``Generator(PCG64)`` makes in Python, and it leaves the same generator state,
so both can take turns on one generator."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

from uavsurv_envs._core import pcg64
from uavsurv_envs._core.jit import njit


@njit
def _doubles(address, state, out):
    for i in range(out.size):
        out[i] = pcg64.call_double(address, state)


@njit
def _uint32s(address, state, out):
    for i in range(out.size):
        out[i] = pcg64.call_uint32(address, state)


def _pair(seed):
    return np.random.default_rng(seed), np.random.default_rng(seed)


@pytest.mark.parametrize("seed", [0, 1, 12345])
def test_doubles_equal_generator_random(seed):
    ours, theirs = _pair(seed)
    out = np.empty(7)
    _doubles(pcg64.NEXT_DOUBLE, pcg64.state_address(ours), out)
    assert out.tolist() == theirs.random(7).tolist()  # bit for bit
    assert ours.bit_generator.state == theirs.bit_generator.state
    assert ours.random() == theirs.random()  # Python and compiled draws interleave


@pytest.mark.parametrize("before", [0, 1, 2])
def test_uint32s_use_the_buffered_half_as_numpy_does(before):
    ours, theirs = _pair(7)
    for g in (ours, theirs):
        g.integers(2**31, size=before, dtype=np.uint32)  # leaves a buffered half or not
    out = np.empty(5, dtype=np.uint32)
    _uint32s(pcg64.NEXT_UINT32, pcg64.state_address(ours), out)
    assert out.tolist() == theirs.integers(2**32, size=5, dtype=np.uint32).tolist()
    assert ours.bit_generator.state == theirs.bit_generator.state


@pytest.mark.parametrize("count", [2, 3, 10, 1000, 2**31 + 1, 2**32 - 1])
def test_integers_equal_generator_integers(count):
    ours, theirs = _pair(count)
    address = pcg64.state_address(ours)
    got = [pcg64.integers(pcg64.NEXT_UINT32, address, count) for _ in range(20)]
    assert got == [theirs.integers(count) for _ in range(20)]
    assert ours.bit_generator.state == theirs.bit_generator.state


def test_the_first_draws_of_seed_zero():
    # Pinned, independently of numpy's Python path: default_rng(0).random(2) and integers(10).
    rng = np.random.default_rng(0)
    out = np.empty(2)
    _doubles(pcg64.NEXT_DOUBLE, pcg64.state_address(rng), out)
    assert out.tolist() == [0.6369616873214543, 0.2697867137638703]
    rng = np.random.default_rng(0)
    assert pcg64.integers(pcg64.NEXT_UINT32, pcg64.state_address(rng), 10) == 8


def test_state_address_is_zero_for_other_generators():
    assert pcg64.state_address(np.random.Generator(np.random.MT19937(0))) == 0
    assert pcg64.state_address(np.random.RandomState(0)) == 0
    assert pcg64.state_address(np.random.default_rng(0)) != 0
