"""The compiled Algorithm 6 decisions against their numpy references: decision for
decision over whole episodes, with the same draws from the policy's generator, on many
configurations (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from baselines import make_policy
from baselines.evaluation import runner
from baselines.evaluation.runner import Setting, run_episode
from tests.baselines.helpers import policy_lockstep
from uavsurv_envs import observation_v0

NAMES = ("quadtree-greedy", "quadtree-greedy-marginal")


def lockstep(name, seed, policy_kwargs=None, **env_kwargs):
    """One episode driven by the compiled policy, the reference deciding alongside from the
    same observations; actions, generator states, target estimates and (Algorithm 6) the
    final ``v_k`` must agree at every step. Returns the number of steps."""

    def check(fast, ref):
        for key in ("estimates", "_last_z", "_last_t"):
            np.testing.assert_array_equal(getattr(fast, key), getattr(ref, key), err_msg=key)
        if name == "quadtree-greedy":
            np.testing.assert_array_equal(fast.values, ref.values)

    return policy_lockstep(observation_v0, name, seed, policy_kwargs, env_kwargs,
                           rng=lambda policy: policy.rng, check=check)  # fmt: skip


def explicit_start(data, depth, n_uavs):
    """A (depth, row, column) node per UAV, drawn by hypothesis."""
    nodes = []
    for _ in range(n_uavs):
        d = data.draw(st.integers(1, depth))
        side = 2 ** (d - 1)
        nodes.append((d, data.draw(st.integers(0, side - 1)), data.draw(st.integers(0, side - 1))))
    return nodes


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    name=st.sampled_from(NAMES),
    depth=st.integers(1, 6),
    region=st.tuples(st.sampled_from([300.0, 1000.0, 4096.0]), st.sampled_from([250.0, 4096.0])),
    n_uavs=st.integers(1, 6),
    n_targets=st.integers(1, 25),
    alpha=st.sampled_from([0.0, 0.1, 0.5, 0.9, 1.0]),
    q_bar=st.sampled_from([0.0, 0.3, 1.0, 50.0]),
    start=st.sampled_from(["root", "random_leaves", "explicit"]),
    obs_noise=st.sampled_from([0.0, 1.0, 1e4]),
    p_detect=st.sampled_from([1.0, 0.5, 0.05]),
    extra=st.sampled_from([{}, {"false_alarm_rate": 0.3}, {"info_format": "arrays"}]),
    seed=st.integers(0, 10_000),
    data=st.data(),
)
def test_fast_equals_reference(
    name,
    depth,
    region,
    n_uavs,
    n_targets,
    alpha,
    q_bar,
    start,
    obs_noise,
    p_detect,
    extra,
    seed,
    data,
):
    env_kwargs = {
        "region_size": region,
        "depth": depth,
        "n_uavs": n_uavs,
        "n_targets": n_targets,
        "alpha": alpha,
        "start": explicit_start(data, depth, n_uavs) if start == "explicit" else start,
        "obs_noise": obs_noise,
        "p_detect": p_detect,
        "target_speed": data.draw(st.sampled_from([0.0, 5.0, 200.0])),
        "max_cycles": 40,
        **extra,
    }
    assert lockstep(name, seed, {"q_bar": q_bar}, **env_kwargs) == 40


@pytest.mark.parametrize("name", NAMES)
def test_fast_equals_reference_on_the_thesis_set_up(name):
    for seed, (a, b) in enumerate([(3, 8), (5, 40), (10, 100)]):  # section 6.3, Fig. 6.6
        lockstep(name, seed, scenario="ch6", n_uavs=a, n_targets=b, max_cycles=150)


@pytest.mark.parametrize("name", NAMES)
def test_team_that_sees_every_leaf_places_unseen_targets_anywhere(name):
    # Four leaves of a depth-2 tree cover the region; p_detect = 0: no target is ever measured.
    start = [(2, 0, 0), (2, 0, 1), (2, 1, 0), (2, 1, 1)]
    lockstep(name, 5, depth=2, n_uavs=4, start=start, p_detect=0.0, max_cycles=20)


@pytest.mark.parametrize("name", NAMES)
def test_rows_are_the_reference_rows(name):
    env_kwargs = {"scenario": "ch6", "n_uavs": 4, "n_targets": 12, "max_cycles": 120}
    fast = run_episode(name, env_kwargs, 3, env="observation", record=("rewards",))
    ref = run_episode(
        name, env_kwargs, 3, env="observation", policy_kwargs={"reference": True},
        record=("rewards",),
    )  # fmt: skip
    assert fast == ref


def test_reference_argument():
    assert make_policy("quadtree-greedy").reference is False
    assert make_policy("quadtree-greedy-marginal", reference=True).reference is True
    with pytest.raises(ValueError, match="reference must be True or False"):
        make_policy("quadtree-greedy", reference="yes")


def test_reused_env_gives_the_rows_of_a_fresh_one():
    # run_observation_episode keeps the env of the last episodes with the same arguments.
    env_kwargs = {"scenario": "ch6", "n_uavs": 2, "start": "random_leaves", "max_cycles": 60}
    rows = [run_episode("quadtree-greedy", env_kwargs, s, env="observation") for s in (4, 9, 4)]
    assert rows[0] == rows[2] != rows[1]
    runner._OBSERVATION_ENVS.clear()
    assert run_episode("quadtree-greedy", env_kwargs, 9, env="observation") == rows[1]


BATCH_CASES = {
    "thesis": ("quadtree-greedy", {"n_uavs": 5, "n_targets": 40}, ()),
    "beyond the thesis": (
        "quadtree-greedy",
        {"start": "random_leaves", "comm_range": 500.0, "p_detect": 0.7, "false_alarm_rate": 0.2},
        ("rewards", "episode", "paths"),
    ),
    "marginal, deep": ("quadtree-greedy-marginal", {"depth": 6, "n_targets": 30}, ("rewards",)),
    "static root": ("static-root", {"n_uavs": 2}, ("episode",)),
}


@pytest.mark.parametrize("case", sorted(BATCH_CASES))
def test_batched_rows_are_the_episode_rows(case):
    algo, over, record = BATCH_CASES[case]
    env_kwargs = {"scenario": "ch6", "max_cycles": 60, **over}
    setting = Setting(algo, env_kwargs, env="observation", record=record)
    seeds = [3, 7, 11, 12, 100]
    batched = runner.run_observation_batch(setting, seeds, slots=2)  # 2 + 2 + 1 slots
    for (row, cpu), seed in zip(batched, seeds, strict=True):
        assert row == run_episode(algo, env_kwargs, seed, env="observation", record=record)
        assert cpu >= 0.0
    # run_chunk takes the batch for these policies; the rows carry the setting's tags
    tasks = [(0, run, Setting(algo, env_kwargs, env="observation", tags={"x": 1}, record=record), s)
             for run, s in enumerate(seeds[:3])]  # fmt: skip
    for (_, run, row, _), (expected, _) in zip(runner.run_chunk(tasks), batched, strict=False):
        assert row == {"x": 1, "run": run, **expected}


def test_batch_refuses_other_policies():
    setting = Setting("quadtree-random", {"max_cycles": 5}, env="observation")
    assert not runner._batchable_observation(setting)
    with pytest.raises(ValueError, match="reads only the infos' nodes"):
        runner.run_observation_batch(setting, [0, 1])
