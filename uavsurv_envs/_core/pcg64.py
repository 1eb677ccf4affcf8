"""numpy's PCG64 bit generator drawn from compiled code: the values ``Generator.random`` and
``Generator.integers`` return, and the generator state they leave, bit for bit.

Compiled code calls numpy's own C functions of the bit generator (``next_double``,
``next_uint32``) on its state (``bit_generator.ctypes.state_address``), so a draw made here
and a draw made in Python by the same ``np.random.Generator(np.random.PCG64(...))`` interleave
freely: each advances the one generator state (``tests/envs/test_pcg64.py`` compares them).

The functions' addresses (:data:`NEXT_DOUBLE`, :data:`NEXT_UINT32`) and a generator's
:func:`state_address` are plain ``uint64`` *arguments* of the compiled functions, never
compiled-in constants (the on-disk cache outlives the process's addresses); :func:`call_double`
and :func:`call_uint32` call them from compiled code without a ctypes object per call. They are
typed as compiled code calls them (numba types an intrinsic as its typing function).

Used by the search env's compiled step (``rng.random``) and DCS's compiled decisions
(``rng.integers`` for ties).
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

from uavsurv_envs._core.jit import njit

__all__ = [
    "NEXT_DOUBLE",
    "NEXT_UINT32",
    "call_double",
    "call_uint32",
    "integers",
    "state_address",
]


def _address(function: Any) -> np.uint64:
    return np.uint64(ctypes.cast(function, ctypes.c_void_p).value or 0)


NEXT_DOUBLE = _address(np.random.PCG64(0).ctypes.next_double)
"""Address of numpy's PCG64 ``next_double`` (what ``Generator.random`` calls once per value),
called from compiled code by :func:`call_double`."""

NEXT_UINT32 = _address(np.random.PCG64(0).ctypes.next_uint32)
"""Address of numpy's PCG64 ``next_uint32`` (buffered halves of its 64-bit outputs, as
``Generator.integers`` uses it), called from compiled code by :func:`call_uint32`."""


def state_address(rng: Any) -> np.uint64:
    """The address of the state of ``rng``'s bit generator if ``rng`` is a
    ``np.random.Generator`` over a ``np.random.PCG64``, else 0 (the caller then draws in
    Python). Valid while ``rng`` lives: take it per call, never keep it."""
    if type(rng) is not np.random.Generator or type(rng.bit_generator) is not np.random.PCG64:
        return np.uint64(0)
    return np.uint64(rng.bit_generator.ctypes.state_address)


def _caller(result: Any, ir_result: Any) -> Any:
    """An intrinsic ``result f(state)`` for the C function at ``address`` (both uint64)."""

    def typer(typingctx: Any, address: Any, state: Any) -> Any:
        sig = result(types.uint64, types.uint64)

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            fnty = ir.FunctionType(ir_result, [ir.IntType(64)])
            return builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [args[1]])

        return sig, codegen

    return typer


def _call_double(typingctx: Any, address: Any, state: Any) -> Any:
    return _caller(types.float64, ir.DoubleType())(typingctx, address, state)


def _call_uint32(typingctx: Any, address: Any, state: Any) -> Any:
    return _caller(types.uint32, ir.IntType(32))(typingctx, address, state)


call_double = cast(Callable[[np.uint64, np.uint64], float], intrinsic(_call_double))
"""``double f(state)`` for the C function at ``address`` (both uint64), from compiled code:
``call_double(NEXT_DOUBLE, state)`` is one ``Generator.random()`` value."""

call_uint32 = cast(Callable[[np.uint64, np.uint64], int], intrinsic(_call_uint32))
"""``uint32 f(state)`` for the C function at ``address`` (both uint64), from compiled code: a
plain integer argument, not a ctypes object each call has to convert."""


@njit
def integers(next_uint32: Any, state: Any, count: int) -> int:
    """``Generator.integers(count)`` of a PCG64 generator, ``2 <= count < 2**32``: numpy's
    ``random_bounded_uint64_fill`` for ``rng = count - 1`` in 32 bits, Lemire's rejection
    (``buffered_bounded_lemire_uint32``), drawing through the bit generator's own
    ``next_uint32`` (the same values and generator state after; tests compare them)."""
    mask32 = np.uint64(0xFFFFFFFF)
    rng_excl = np.uint64(count)  # rng + 1
    m = np.uint64(call_uint32(next_uint32, state)) * rng_excl
    leftover = m & mask32
    if leftover < rng_excl:
        threshold = (mask32 - np.uint64(count - 1)) % rng_excl
        while leftover < threshold:
            m = np.uint64(call_uint32(next_uint32, state)) * rng_excl
            leftover = m & mask32
    return np.int64(m >> np.uint64(32))
