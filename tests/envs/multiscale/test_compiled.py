"""The compiled step (kernel="numba") against the numpy reference (kernel="numpy"): episode for
episode, bit for bit, over many configurations, for the ParallelEnv, the batched core with
partial resets and the observation vector env with auto-reset.

Bit for bit on any CPU: both kernels run here with the same IEEE operations in the same order
(numba with ``fastmath=False``; the only function beyond ``+ - * /`` is ``sqrt``, correctly
rounded everywhere; the targets' ``sin``/``cos`` are numpy's on both sides)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gymnasium.utils import seeding
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uavsurv_envs import observation_v0
from uavsurv_envs._core import params
from uavsurv_envs.multiscale import ObservationConfig, ObservationCore, kernels
from uavsurv_envs.vector import ObservationVectorEnv

CORE_ARRAYS = (
    "uav_node", "targets", "t", "seen", "observed", "best_resolution", "team_z", "team_t",
    "uav_z", "uav_t", "in_range", "upsilon", "psi", "cost", "obs_counts", "_uav_depth",
    "_best_uav",
)  # fmt: skip


def bits(a, b) -> bool:
    """Equal to the last bit: same types, dtypes, shapes and bytes (so -0.0 != 0.0)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(bits(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(map(bits, a, b))
    if isinstance(a, (np.ndarray, np.generic)):
        return (
            type(a) is type(b)
            and a.dtype == b.dtype
            and a.shape == b.shape
            and np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes()
        )
    if isinstance(a, float):
        return type(b) is float and np.float64(a).tobytes() == np.float64(b).tobytes()
    return type(a) is type(b) and a == b


def same_core(x: ObservationCore, y: ObservationCore) -> bool:
    return all(bits(getattr(x, name), getattr(y, name)) for name in CORE_ARRAYS)


configs = st.fixed_dictionaries(
    {
        "depth": st.integers(1, 6),
        "n_uavs": st.integers(1, 5),
        "n_targets": st.one_of(st.integers(1, 20), st.integers(120, 140)),
        "alpha": st.sampled_from([0.0, 0.3, 0.5, 1.0]),
        "max_cycles": st.integers(1, 25),
        "comm_range": st.sampled_from([math.inf, 0.0, 700.0, 2000.0]),
        "p_detect": st.sampled_from([1.0, 0.6]),
        "false_alarm_rate": st.sampled_from([0.0, 0.4]),
        "start": st.sampled_from(["root", "random_leaves"]),
        "region_size": st.sampled_from([(4096.0, 4096.0), (300.0, 170.0)]),
        "target_speed": st.sampled_from([0.0, 5.0, 400.0]),
        "process_noise": st.sampled_from([0.0, 0.1, 50.0]),
        "obs_noise": st.sampled_from([0.0, 1.0, 2500.0]),
        "action_mask_in_obs": st.booleans(),
        "info_format": st.sampled_from(["python", "arrays"]),
    }
)


def test_default_kernel_is_numba_and_bad_values_are_refused(monkeypatch):
    assert ObservationConfig.create().kernel == "numba"
    with pytest.raises(ValueError, match=r"kernel must be one of \('numba', 'numpy'\)"):
        ObservationConfig.create(kernel="cython")
    monkeypatch.setattr(params, "numba_available", lambda: False)
    with pytest.raises(ValueError, match=r'kernel="numba" needs the numba package'):
        ObservationConfig.create(kernel="numba")


@pytest.mark.parametrize("n", range(0, 129))
def test_pairwise_sum_is_numpys_reduction(n):
    x = np.random.default_rng(n).random(n) * np.logspace(-6, 6, n)
    # numpy's float64 add.reduce is its pairwise sum (blocks of 128, 8 partial sums) on every
    # SIMD target (the same with NPY_DISABLE_CPU_FEATURES=X86_V3), so the kernel's copy of it
    # agrees on any CPU
    expected = np.add.reduce(x) if n else 0.0
    assert np.float64(kernels._pairwise_sum(x, 0, n)) == expected
    if n:
        assert np.float64(kernels._pairwise_sum(x, 0, n)).tobytes() == expected.tobytes()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kwargs=configs, seed=st.integers(0, 2**31 - 1))
def test_parallel_env_compiled_equals_reference_bit_for_bit(kwargs, seed):
    ref = observation_v0.parallel_env(kernel="numpy", **kwargs)
    fast = observation_v0.parallel_env(kernel="numba", **kwargs)
    rng = np.random.default_rng(seed)
    for episode in range(2):
        assert bits(ref.reset(seed=seed + episode), fast.reset(seed=seed + episode))
        assert same_core(ref.core, fast.core)
        while ref.agents:
            actions = {a: int(rng.integers(14)) for a in ref.agents}
            assert bits(ref.step(actions), fast.step(dict(actions)))
            assert same_core(ref.core, fast.core)
            assert bits(ref.state(), fast.state())
        assert not fast.agents
        assert bits(ref.last_episode, fast.last_episode)


@settings(max_examples=15, deadline=None)
@given(kwargs=configs, seed=st.integers(0, 2**31 - 1), n_envs=st.integers(2, 5))
def test_batched_core_with_partial_resets_equals_reference(kwargs, seed, n_envs):
    kwargs = {k: v for k, v in kwargs.items() if k not in ("action_mask_in_obs", "info_format")}
    cores = [
        ObservationCore(ObservationConfig.create(kernel=kernel, **kwargs), n_envs)
        for kernel in ("numpy", "numba")
    ]
    for core in cores:
        core.reset(np.arange(n_envs), [seeding.np_random(seed + i)[0] for i in range(n_envs)])
    rng = np.random.default_rng(seed)
    for step in range(30):
        actions = rng.integers(0, 14, size=(n_envs, kwargs["n_uavs"]))
        out = [core.step(actions) for core in cores]
        assert bits(out[0], out[1])
        assert same_core(*cores)
        assert bits(cores[0].observations(), cores[1].observations())
        slots = np.flatnonzero(rng.random(n_envs) < 0.3)
        if slots.size:
            for core in cores:
                core.reset(slots, [seeding.np_random(seed + 100 * step + int(k))[0] for k in slots])
            assert same_core(*cores)
            assert bits(cores[0].observations(slots), cores[1].observations(slots))
    assert all(bits(*(c.episode_stats(k) for c in cores)) for k in range(n_envs))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"max_cycles": 6},
        {"max_cycles": 5, "n_uavs": 4, "n_targets": 9, "comm_range": 900.0, "p_detect": 0.8,
         "false_alarm_rate": 0.2, "start": "random_leaves"},
    ],
)  # fmt: skip
def test_vector_env_with_auto_reset_equals_reference(kwargs):
    ref = ObservationVectorEnv(n_envs=6, seed=3, kernel="numpy", **kwargs)
    fast = ObservationVectorEnv(n_envs=6, seed=3, kernel="numba", **kwargs)
    assert bits(ref.reset(), fast.reset())
    rng = np.random.default_rng(0)
    resets = 0
    for _ in range(17):
        actions = rng.integers(0, 14, size=(6, ref.n_uavs))
        a, b = ref.step(actions), fast.step(actions)
        assert bits(a, b)
        resets += len(a[4].get("done_slots", ()))
        assert bits(ref.state(), fast.state())
    assert resets >= 12


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
@pytest.mark.parametrize("kwargs", [{"max_cycles": 9}, {"p_detect": 0.5, "comm_range": 800.0}])
def test_draw_ahead_gives_the_same_episodes(kernel, kwargs):
    cores = [
        ObservationCore(ObservationConfig.create(kernel=kernel, **kwargs), 4) for _ in range(2)
    ]
    cores[1].draw_ahead(5)  # the vector env's way: several steps of noise per generator call
    for core in cores:
        core.reset(np.arange(4), [seeding.np_random(i)[0] for i in range(4)])
    rng = np.random.default_rng(1)
    for step in range(23):
        actions = rng.integers(0, 14, size=(4, 3))
        assert bits(cores[0].step(actions), cores[1].step(actions))
        assert same_core(*cores)
        if step % 4 == 2:  # restarts mid-block discard what was drawn ahead
            for core in cores:
                core.reset([step % 4, 3], [seeding.np_random(50 + step + k)[0] for k in (0, 1)])
    with pytest.raises(ValueError, match="steps"):
        cores[0].draw_ahead(0)
