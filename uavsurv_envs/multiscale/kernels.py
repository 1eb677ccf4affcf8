"""Compiled step of the multi-scale observation core (numba), bit-identical to the numpy one.

:class:`~uavsurv_envs.multiscale.core.MultiScaleCore` with ``kernel="numba"`` (the default when
numba imports) runs its step, its sensing and its observations through the functions here
(called by :class:`~uavsurv_envs.multiscale.compiled.CompiledStep`); with ``kernel="numpy"``
it runs the numpy reference (:mod:`.stages`, :mod:`.reward`, :mod:`.features`), which the
property test (``tests/envs/multiscale/test_compiled.py``) compares against episode for
episode, bit for bit.

Bit-identity rules kept here:

* the random numbers are drawn by the core with the same ``np.random.Generator`` calls, in the
  same order, as the reference, and passed in;
* no ``fastmath`` (no reassociation, no FMA contraction), and no transcendental function: the
  target's initial heading (``cos``/``sin``, Eq. 3.1) stays in numpy, in ``reset``;
* sums over targets follow numpy's pairwise summation (:func:`_pairwise_sum`), the order of
  ``np.add.reduce`` on a contiguous float64 row, so rewards, Υ and Ψ match to the last bit
  (above 128 targets the core sums with numpy after the kernel);
* the constant-velocity product ``Φ x`` (Eq. 3.2) is ``x + ẋ`` and ``ẋ + 0.0`` (the zeros of
  ``Φ`` are exact; ``+ 0.0`` turns ``-0.0`` into ``+0.0`` as the matrix product does);
* ``np.remainder`` is ``fmod`` with the sign fix of numpy's ``npy_divmod``
  (:func:`uavsurv_envs._core.reflection.reflect_scalar`, the twin of the reference's
  :func:`~uavsurv_envs._core.reflection.reflect`).

Compiled code is cached on disk (``cache=True``), so only the first run after an install pays
the compilation (measured by ``python -m benchmarks.bench_observation``); where no cache
location is writable it is compiled in memory, with one warning (:mod:`uavsurv_envs._core.jit`).
"""

from __future__ import annotations

import math

import numpy as np

from uavsurv_envs._core.jit import njit
from uavsurv_envs._core.reflection import reflect_scalar

# Columns of the integer node table (``node_table``) and the float one (``node_ftable``).
NI_DEPTH, NI_ROW, NI_COL = 14, 15, 16  # after the 14 neighbours
NF_RES, NF_FOV, NF_CENTRE = 0, 1, 5  # resolution, fov x0 y0 x1 y1, centre x y
# Slots of the float parameter vector (``fparams``) and the integer one (``iparams``).
(
    FP_LEAF_X, FP_LEAF_Y, FP_WIDTH, FP_HEIGHT, FP_SQRT_Q, FP_SQRT_U,
    FP_P_DETECT, FP_FALSE_ALARM, FP_RANGE, FP_ALPHA, FP_BETA, FP_INV_W, FP_INV_H, FP_INV_E,
) = range(14)  # fmt: skip
N_FPARAMS = 14
IP_DEPTH, IP_LEAF_SIDE, IP_NOISE, IP_DETECT, IP_FALSE_ALARM, IP_LIMITED = range(6)
N_IPARAMS = 6


_njit = njit(fastmath=False, nogil=True)
"""Without numba the functions stay plain Python (:func:`uavsurv_envs._core.jit.njit`)."""


@_njit
def _pairwise_sum(a, lo, n):
    """``np.add.reduce`` of the float64 row ``a[lo:lo + n]`` for ``n <= 128`` (PW_BLOCKSIZE),
    to the last bit: sequential below 8 values, else 8 accumulators combined pairwise, then
    the rest. Longer rows (numpy halves them recursively) are summed by numpy itself, after
    the kernel (:meth:`.compiled.CompiledStep.advance`, :func:`.reward.reward_and_psi`)."""
    if n < 8:
        res = -0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    end = n - n % 8
    while i < end:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@_njit
def sense(slots, t, uav_node, targets, normal, n_off, uniform, ntab, ftab, fp, ip,
          seen, observed, best, best_uav, team_z, team_t, uav_z, uav_t, in_range):  # fmt: skip
    """Observe and measure the targets of episodes ``slots`` (Eq. 3.5-3.7, 3.12, 3.13, 6.2).

    Row ``r`` of ``normal``/``uniform`` belongs to ``slots[r]``; the measurement noise of UAV
    ``i`` and target ``j`` is ``normal[r, n_off + 2 (i B + j) + c]``, the missed detections
    ``uniform[r, i B + j]`` and the false alarms ``uniform[r, A B + 4 i + c]`` (the layout of
    :meth:`.draws.StepDraws.start` and :func:`.stages.sense`).
    """
    a = uav_node.shape[1]
    b = targets.shape[1]
    depth = ip[IP_DEPTH]
    side = ip[IP_LEAF_SIDE]
    detect = ip[IP_DETECT] != 0
    limited = ip[IP_LIMITED] != 0
    su = fp[FP_SQRT_U]
    rows = np.empty(b, dtype=np.int64)
    cols = np.empty(b, dtype=np.int64)
    res = np.empty((a, b), dtype=np.float64)
    z = np.empty((a, b, 2), dtype=np.float64)
    got = np.zeros((a, b), dtype=np.bool_)
    for r in range(slots.shape[0]):
        k = slots[r]
        tk = t[k]
        for j in range(b):
            c = np.int64(targets[k, j, 0] * fp[FP_LEAF_X])
            w = np.int64(targets[k, j, 2] * fp[FP_LEAF_Y])
            cols[j] = min(max(c, 0), side - 1)
            rows[j] = min(max(w, 0), side - 1)
            observed[k, j] = False
            best[k, j] = 0.0
            best_uav[k, j] = 0
        for i in range(a):
            node = uav_node[k, i]
            shift = depth - ntab[node, NI_DEPTH]
            nrow, ncol = ntab[node, NI_ROW], ntab[node, NI_COL]
            s_i = ftab[node, NF_RES]
            for j in range(b):
                see = (rows[j] >> shift) == nrow and (cols[j] >> shift) == ncol
                if detect and see:
                    see = uniform[r, i * b + j] < fp[FP_P_DETECT]
                seen[k, i, j] = see
                res[i, j] = s_i if see else 0.0
                if see:
                    observed[k, j] = True
                    if s_i > best[k, j]:  # argmax: the lowest UAV index on ties
                        best[k, j] = s_i
                        best_uav[k, j] = i
                o = n_off + 2 * (i * b + j)
                z[i, j, 0] = targets[k, j, 0] + su * normal[r, o]
                z[i, j, 1] = targets[k, j, 2] + su * normal[r, o + 1]
        for j in range(b):
            if observed[k, j]:
                src = best_uav[k, j]
                team_z[k, j, 0] = z[src, j, 0]
                team_z[k, j, 1] = z[src, j, 1]
                team_t[k, j] = tk
        if limited:
            for q in range(a):
                cq = uav_node[k, q]
                for s in range(a):
                    cs = uav_node[k, s]
                    dx = ftab[cq, NF_CENTRE] - ftab[cs, NF_CENTRE]
                    dy = ftab[cq, NF_CENTRE + 1] - ftab[cs, NF_CENTRE + 1]
                    in_range[k, q, s] = math.sqrt(dx * dx + dy * dy) <= fp[FP_RANGE]
                for j in range(b):
                    top = 0.0
                    src = 0
                    for s in range(a):
                        if in_range[k, q, s] and res[s, j] > top:
                            top = res[s, j]
                            src = s
                    got[q, j] = top > 0.0
                    if top > 0.0:
                        uav_z[k, q, j, 0] = z[src, j, 0]
                        uav_z[k, q, j, 1] = z[src, j, 1]
                        uav_t[k, q, j] = tk
        if ip[IP_FALSE_ALARM] != 0:
            for i in range(a):
                o = a * b + 4 * i
                if not uniform[r, o] < fp[FP_FALSE_ALARM]:
                    continue
                j = min(np.int64(uniform[r, o + 1] * b), b - 1)
                node = uav_node[k, i]
                x0, y0 = ftab[node, NF_FOV], ftab[node, NF_FOV + 1]
                px = x0 + uniform[r, o + 2] * (ftab[node, NF_FOV + 2] - x0)
                py = y0 + uniform[r, o + 3] * (ftab[node, NF_FOV + 3] - y0)
                if not observed[k, j]:  # a true measurement takes precedence
                    team_z[k, j, 0] = px
                    team_z[k, j, 1] = py
                    team_t[k, j] = tk
                if limited:
                    for q in range(a):
                        if in_range[k, q, i] and not got[q, j]:
                            uav_z[k, q, j, 0] = px
                            uav_z[k, q, j, 1] = py
                            uav_t[k, q, j] = tk


@_njit
def move_uavs(actions, uav_node, ntab):
    """Step 1, the twin of :func:`.stages.move_uavs`: each UAV to the node its action names
    (column ``actions[k, i]`` of the node table); an unavailable move (-1) keeps it."""
    n, a = uav_node.shape
    for k in range(n):
        for i in range(a):
            new = ntab[uav_node[k, i], actions[k, i]]
            if new >= 0:
                uav_node[k, i] = new


@_njit
def move_targets(targets, normal, fp, ip):
    """Step 2, the twin of :func:`.stages.move_targets`: ``Φ x`` (Eq. 3.2) as ``x + ẋ`` and
    ``ẋ + 0.0``, the process noise ``sqrt(q) normal[k, 4 j + c]``, then the reflection at the
    border (:func:`uavsurv_envs._core.reflection.reflect_scalar`)."""
    n, b = targets.shape[0], targets.shape[1]
    noise = ip[IP_NOISE] != 0
    sq = fp[FP_SQRT_Q]
    w, h = fp[FP_WIDTH], fp[FP_HEIGHT]
    for k in range(n):
        for j in range(b):
            x = targets[k, j, 0] + targets[k, j, 1]
            vx = targets[k, j, 1] + 0.0
            y = targets[k, j, 2] + targets[k, j, 3]
            vy = targets[k, j, 3] + 0.0
            if noise:
                x += sq * normal[k, 4 * j]
                vx += sq * normal[k, 4 * j + 1]
                y += sq * normal[k, 4 * j + 2]
                vy += sq * normal[k, 4 * j + 3]
            x, vx = reflect_scalar(x, vx, w)
            y, vy = reflect_scalar(y, vy, h)
            targets[k, j, 0] = x
            targets[k, j, 1] = vx
            targets[k, j, 2] = y
            targets[k, j, 3] = vy


@_njit
def score(uav_node, observed, best, best_uav, ntab, fp, ip,
          upsilon, psi, cost, obs_counts, uav_depth, rewards):  # fmt: skip
    """Step 4, the twin of :func:`.reward.score`: the team reward
    ``g_t = (1/B) Σ_j (α O_j + (1 - α) ŝ_j)`` (Eq. 6.4 with OR/max, Eq. 3.15) into
    ``rewards``, and the running Υ, Ψ (Eq. 3.11, 3.14), C (Eq. 6.5, 6.6) and the depth
    histograms. Above 128 targets the rewards and Ψ are left to numpy
    (:func:`.reward.reward_and_psi`, after the kernel)."""
    n, a = uav_node.shape
    b = observed.shape[1]
    depth = ip[IP_DEPTH]
    alpha, beta = fp[FP_ALPHA], fp[FP_BETA]
    vals = np.empty(b, dtype=np.float64)
    short = b <= 128  # else rewards and Ψ are numpy's sums, after the kernel
    for k in range(n):
        count = 0
        for j in range(b):
            o = 1.0 if observed[k, j] else 0.0
            vals[j] = alpha * o + beta * best[k, j]
            count += observed[k, j]
        upsilon[k] += count
        if short:
            rewards[k] = _pairwise_sum(vals, 0, b) / b
            psi[k] += _pairwise_sum(best[k], 0, b)
        used = 0
        for i in range(a):
            d = ntab[uav_node[k, i], NI_DEPTH]
            used += d
            uav_depth[k, i, d - 1] += 1
        cost[k] += depth * a - used
        for j in range(b):
            if observed[k, j]:
                d = ntab[uav_node[k, best_uav[k, j]], NI_DEPTH]
                obs_counts[k, j, d - 1] += 1


@_njit
def advance(actions, t, uav_node, targets, normal, uniform, ntab, ftab, fp, ip,
            seen, observed, best, best_uav, team_z, team_t, uav_z, uav_t, in_range,
            upsilon, psi, cost, obs_counts, uav_depth, rewards):  # fmt: skip
    """One step of every episode (section 6.2, Fig. 6.2), stage for stage the twin of the
    numpy reference (:meth:`MultiScaleCore._advance`): :func:`move_uavs`,
    :func:`move_targets`, the clock, :func:`sense` (the measurement noise after the ``4 B``
    process noise values of each row of ``normal``) and :func:`score`."""
    n = uav_node.shape[0]
    b = targets.shape[1]
    move_uavs(actions, uav_node, ntab)
    move_targets(targets, normal, fp, ip)
    for k in range(n):
        t[k] += 1
    slots = np.arange(n)
    sense(slots, t, uav_node, targets, normal, 4 * b, uniform, ntab, ftab, fp, ip,
          seen, observed, best, best_uav, team_z, team_t, uav_z, uav_t, in_range)  # fmt: skip
    score(uav_node, observed, best, best_uav, ntab, fp, ip,
          upsilon, psi, cost, obs_counts, uav_depth, rewards)  # fmt: skip


@_njit
def observations(uav_node, t, team_z, team_t, uav_z, uav_t, in_range, own, mate, fp, ip, out):
    """Every UAV's flat observation into ``out`` ``(n, A, obs_dim)`` float32 (layout in
    :mod:`.views`; :func:`.features.observations`): own node and mask rows of ``own``,
    the picture (known, x/width, y/height clipped, age/E), the teammates' rows of ``mate``."""
    n, a = uav_node.shape
    b = team_t.shape[1]
    n_own = own.shape[1]
    limited = ip[IP_LIMITED] != 0
    inv_w, inv_h, inv_e = fp[FP_INV_W], fp[FP_INV_H], fp[FP_INV_E]
    one = np.float32(1.0)
    zero = np.float32(0.0)
    t1 = n_own + 4 * b
    for k in range(n):
        tk = t[k]
        for i in range(a):
            node = uav_node[k, i]
            row = out[k, i]
            for c in range(n_own):
                row[c] = own[node, c]
            for j in range(b):
                if limited:
                    zx, zy, tj = uav_z[k, i, j, 0], uav_z[k, i, j, 1], uav_t[k, i, j]
                else:
                    zx, zy, tj = team_z[k, j, 0], team_z[k, j, 1], team_t[k, j]
                o = n_own + 4 * j
                fx = np.float32(zx * inv_w)
                fy = np.float32(zy * inv_h)
                fx = zero if fx < zero else fx
                fy = zero if fy < zero else fy
                row[o + 1] = one if fx > one else fx
                row[o + 2] = one if fy > one else fy
                if tj >= 0:
                    row[o] = one
                    row[o + 3] = np.float32(min((tk - tj) * inv_e, 1.0))
                else:
                    row[o] = zero
                    row[o + 3] = zero
            o = t1
            for m in range(a):
                if m == i:
                    continue
                if limited and not in_range[k, i, m]:
                    for c in range(4):
                        row[o + c] = zero
                else:
                    other = uav_node[k, m]
                    for c in range(4):
                        row[o + c] = mate[other, c]
                o += 4


SENSE, ADVANCE, OBSERVE = 1, 2, 4
"""Bits of :func:`run`'s ``mode``."""


@_njit
def run(mode, slots, actions, t, uav_node, targets, normal, n_off, uniform, ntab, ftab, fp, ip,
        seen, observed, best, best_uav, team_z, team_t, uav_z, uav_t, in_range,
        upsilon, psi, cost, obs_counts, uav_depth, rewards, own, mate, obs):  # fmt: skip
    """The one entry point from Python (one compilation, one call per step): ``mode`` ORs
    :data:`SENSE` (sense ``slots`` after a reset, :func:`sense`), :data:`ADVANCE` (a step of
    every episode, :func:`advance`) and :data:`OBSERVE` (every UAV's observation into ``obs``,
    :func:`observations`). Arrays a mode does not use may be placeholders of the same types."""
    if mode & SENSE:
        sense(slots, t, uav_node, targets, normal, n_off, uniform, ntab, ftab, fp, ip,
              seen, observed, best, best_uav, team_z, team_t, uav_z, uav_t, in_range)  # fmt: skip
    if mode & ADVANCE:
        advance(actions, t, uav_node, targets, normal, uniform, ntab, ftab, fp, ip,
                seen, observed, best, best_uav, team_z, team_t, uav_z, uav_t, in_range,
                upsilon, psi, cost, obs_counts, uav_depth, rewards)  # fmt: skip
    if mode & OBSERVE:
        observations(uav_node, t, team_z, team_t, uav_z, uav_t, in_range, own, mate, fp, ip, obs)
