"""Reflection at the region's border, the last part of a target's motion (Eq. 3.2).

After ``x' = Φ x + γ`` a target's position may lie outside ``[0, size]``; it is mirrored back
inside and the velocity component that crossed flips sign, so that targets never leave the
region. Any number of crossings in one step is handled: the position follows a triangle wave
of period ``2 size`` (fold ``pos`` into ``[0, 2 size)``, then mirror the upper half), and the
velocity flips when the number of crossings is odd. A position exactly on a wall stays there
with its velocity.

Two twins, bit-identical to each other:

* :func:`reflect`, numpy, batched over any shape (the reference of
  :func:`uavsurv_envs.multiscale.targets.propagate`);
* :func:`reflect_scalar`, one coordinate in compiled code (numba; the compiled step of
  :mod:`uavsurv_envs.multiscale.kernels` and the quad-tree baselines' estimate): numpy's
  ``remainder`` is ``fmod`` with the sign fix of numpy's ``npy_divmod`` (a negative remainder
  moves up by the divisor, a zero one is ``+0.0``).
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs._core.jit import njit

__all__ = ["reflect", "reflect_scalar"]


def reflect(pos: np.ndarray, vel: np.ndarray, size) -> tuple[np.ndarray, np.ndarray]:
    """Fold positions back into ``[0, size]`` by mirror reflections at 0 and ``size``.

    Any number of crossings in one step is handled (a triangle wave of period ``2 size``); the
    velocity flips sign when the number of crossings is odd.

    Args:
        pos, vel: arrays of the same shape.
        size: region extent, a scalar or an array broadcasting against ``pos``.

    Returns:
        ``(pos, vel)`` new arrays of the same shape.
    """
    m = np.remainder(pos, 2.0 * size)
    odd = m > size
    return size - np.abs(m - size), np.where(odd, -vel, vel)


@njit(fastmath=False, nogil=True)
def reflect_scalar(p: float, v: float, size: float) -> tuple[float, float]:
    """:func:`reflect` of one coordinate ``p`` with velocity ``v`` in ``[0, size]``, for
    compiled code (plain Python without numba): ``np.remainder`` by ``fmod``."""
    size2 = 2.0 * size
    m = np.fmod(p, size2)
    if m != 0.0:
        if m < 0.0:
            m += size2
    else:
        m = 0.0
    if m > size:
        v = -v
    return size - abs(m - size), v
