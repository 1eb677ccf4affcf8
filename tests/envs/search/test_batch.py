"""SearchEpisodeBatch: slots are ParallelEnvs whose episodes equal the standalone env's."""

import numpy as np
import pytest

from uavsurv_envs import search_v0
from uavsurv_envs.search import SearchEpisodeBatch

KW = dict(grid_shape=(5, 6), n_uavs=3, n_targets=2, comm_range=2.5, merge="avg", max_cycles=60)


def _actions(rng, agents):
    return {a: int(rng.integers(5)) for a in agents}


@pytest.mark.parametrize("merge", ["bu", "avg", "wiog", "sdm", "none"])
def test_slots_replay_the_parallel_env_episodes(merge):
    kw = {**KW, "merge": merge, "packet_loss": 0.2}
    batch = SearchEpisodeBatch(3, **kw)
    seeds = [11, 12, 13, 14, 15, 16, 17]
    queue = list(seeds)
    slot_seed: dict[int, int] = {}
    rngs: dict[int, np.random.Generator] = {}
    got: dict[int, list] = {s: [] for s in seeds}
    for k in range(3):
        s = queue.pop(0)
        slot_seed[k] = s
        rngs[k] = np.random.default_rng(s)
        obs, infos = batch.reset(k, seed=s)
        got[s].append((obs, infos))
    while slot_seed:
        actions = {k: _actions(rngs[k], batch.envs[k].agents) for k in slot_seed}
        for k, out in batch.step(actions).items():
            got[slot_seed[k]].append(out)
            if not batch.envs[k].agents:
                del slot_seed[k]
                if queue:
                    s = queue.pop(0)
                    slot_seed[k], rngs[k] = s, np.random.default_rng(s)
                    got[s].append(batch.reset(k, seed=s))
    for s in seeds:
        env = search_v0.parallel_env(**kw)
        rng = np.random.default_rng(s)
        want = [env.reset(seed=s)]
        while env.agents:
            want.append(env.step(_actions(rng, env.agents)))
        assert len(want) == len(got[s])
        for w, g in zip(want, got[s], strict=True):
            for wd, gd in zip(w, g, strict=True):
                assert wd.keys() == gd.keys()
                for a in wd:
                    if isinstance(wd[a], np.ndarray):
                        assert np.array_equal(wd[a], gd[a])
                    elif isinstance(wd[a], dict):
                        for key in wd[a]:
                            assert np.array_equal(
                                np.asarray(wd[a][key], dtype=object),
                                np.asarray(gd[a][key], dtype=object),
                            ), key
                    else:
                        assert wd[a] == gd[a]


def test_slot_accessors_read_their_own_episode():
    batch = SearchEpisodeBatch(2, **KW)
    batch.reset(0, seed=1)
    batch.reset(1, seed=2)
    env = search_v0.parallel_env(**KW)
    env.reset(seed=2)
    for _ in range(5):
        batch.step({0: {a: 4 for a in batch.envs[0].agents}, 1: {a: 2 for a in env.agents}})
        env.step({a: 2 for a in env.agents})
    view = batch.envs[1]
    assert view.t == env.t == 5
    for name in ("uav_0", "uav_2", "ground_station"):
        assert np.array_equal(view.belief(name), env.belief(name))
        assert np.array_equal(view.timestamps(name), env.timestamps(name))
        assert np.array_equal(view.observation_counts(name), env.observation_counts(name))
    assert np.array_equal(view.state(), env.state())


def test_batch_errors():
    with pytest.raises(ValueError, match="n_envs"):
        SearchEpisodeBatch(0, **KW)
    with pytest.raises(ValueError, match="render_mode"):
        SearchEpisodeBatch(2, render_mode="rgb_array", **KW)
    batch = SearchEpisodeBatch(2, **KW)
    with pytest.raises(ValueError, match="slot"):
        batch.reset(2, seed=0)
    batch.reset(0, seed=0)
    with pytest.raises(RuntimeError, match="step the batch"):
        batch.envs[0].step({a: 0 for a in batch.envs[0].agents})
    with pytest.raises(ValueError, match="missing"):
        batch.step({0: {"uav_0": 0}})
    with pytest.raises(RuntimeError, match="reset"):
        batch.step({1: {"uav_0": 0, "uav_1": 0, "uav_2": 0}})  # never reset: no live agents


@pytest.mark.parametrize("merge", ["bu", "avg", "sdm"])
def test_step_actions_gives_the_episodes_of_step(merge):
    # step_actions (arrays, no dicts) and step (dicts) drive two batches to the same states,
    # the same (rewards, terminated, truncated) and the same last_episode of every slot.
    kw = {**KW, "merge": merge}
    batches = [SearchEpisodeBatch(3, **kw) for _ in range(2)]
    for b in batches:
        for k in range(3):
            b.reset(k, seed=40 + k)
    rng = np.random.default_rng(0)
    live = [0, 1, 2]
    while live:
        act = rng.integers(5, size=(3, KW["n_uavs"]))
        agents = batches[0].possible_agents
        out = batches[0].step({k: dict(zip(agents, act[k].tolist(), strict=True)) for k in live})
        rewards, term, trunc = batches[1].step_actions(act, np.array(live))
        for k in live:
            _obs, r, te, tr, _infos = out[k]
            assert r["uav_0"] == rewards[k] and te["uav_0"] == term[k] and tr["uav_0"] == trunc[k]
        for name in ("pos", "logodds", "stamps", "team_declared", "t"):
            assert np.array_equal(getattr(batches[0].core, name), getattr(batches[1].core, name))
        live = [k for k in live if batches[0].envs[k].agents]
        assert live == [k for k in range(3) if batches[1].envs[k].agents]
    for k in range(3):
        assert batches[0].envs[k].last_episode == batches[1].envs[k].last_episode


def test_step_actions_errors():
    batch = SearchEpisodeBatch(2, **KW)
    batch.reset(0, seed=1)
    good = np.zeros((2, KW["n_uavs"]), dtype=np.int64)
    with pytest.raises(ValueError, match="shape"):
        batch.step_actions(good[:1], [0])
    with pytest.raises(ValueError, match=r"in \[0, 4\]"):
        batch.step_actions(good + 5, [0])
    with pytest.raises(ValueError, match=r"slots must be in \[0, 1\]"):
        batch.step_actions(good, np.array([2]))
    with pytest.raises(RuntimeError, match="slot 1 has no running episode"):
        batch.step_actions(good, [0, 1])
    lossy = SearchEpisodeBatch(1, **KW, uav_failure_prob=0.1)
    lossy.reset(0, seed=1)
    with pytest.raises(ValueError, match="does not support UAV loss"):
        lossy.step_actions(np.zeros((1, KW["n_uavs"]), dtype=np.int64), [0])
