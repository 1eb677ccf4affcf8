"""Target dynamics (Eq. 3.2, reflection at the border) and measurements (Eq. 3.7)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavsurv_envs.multiscale import targets as tgt


def test_constant_velocity_without_noise():
    s = np.array([[10.0, 2.0, 20.0, -3.0]])
    out = tgt.propagate(s, np.zeros_like(s), (100.0, 50.0), 0.0)
    assert out.tolist() == [[12.0, 2.0, 17.0, -3.0]]


def test_reflection_flips_velocity_hand_computed():
    s = np.array([[99.0, 3.0, 1.0, -4.0]])
    out = tgt.propagate(s, np.zeros_like(s), (100.0, 50.0), 0.0)
    np.testing.assert_allclose(out, [[98.0, -3.0, 3.0, 4.0]])
    pos, vel = tgt.reflect(np.array([-1.0, 11.0, 21.0, -15.0]), np.ones(4), 10.0)
    assert pos.tolist() == [1.0, 9.0, 1.0, 5.0]
    assert vel.tolist() == [-1.0, -1.0, 1.0, 1.0]


def test_initial_states_speed_and_region():
    u = np.random.default_rng(0).random((3, 50, 3))
    s = tgt.initial_states(u, (300.0, 200.0), 5.0)
    assert s.shape == (3, 50, 4)
    np.testing.assert_allclose(np.hypot(s[..., 1], s[..., 3]), 5.0)
    assert (s[..., 0] >= 0).all() and (s[..., 0] < 300).all()
    assert (s[..., 2] >= 0).all() and (s[..., 2] < 200).all()


def test_measure_noise_scale():
    s = np.zeros((20000, 4))
    normal = np.random.default_rng(0).standard_normal((20000, 2))
    z = tgt.measure(s, normal, 25.0)
    assert abs(z.std() - 5.0) < 0.1
    assert np.array_equal(tgt.measure(s, normal, 0.0), np.zeros((20000, 2)))


@settings(max_examples=60, deadline=None)
@given(
    width=st.floats(1.0, 5000.0),
    height=st.floats(1.0, 5000.0),
    fx=st.floats(0.0, 1.0),
    fy=st.floats(0.0, 1.0),
    vx=st.floats(-20000.0, 20000.0),
    vy=st.floats(-20000.0, 20000.0),
    q=st.floats(0.0, 1e4),
    seed=st.integers(0, 2**32 - 1),
)
def test_targets_never_leave_region(width, height, fx, fy, vx, vy, q, seed):
    rng = np.random.default_rng(seed)
    s = np.array([[fx * width, vx, fy * height, vy]])
    for _ in range(5):
        s = tgt.propagate(s, rng.standard_normal(s.shape), (width, height), q)
        assert 0.0 <= s[0, 0] <= width
        assert 0.0 <= s[0, 2] <= height
