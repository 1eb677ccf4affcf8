"""The ``random`` reference policy serves both environments."""

import numpy as np
import pytest

from baselines import make_policy
from uavsurv_envs import observation_v0, search_v0


@pytest.mark.parametrize(
    ("module", "kwargs"),
    [
        (search_v0, dict(grid_shape=(3, 4), n_uavs=2, max_cycles=30)),
        (observation_v0, dict(depth=3, n_uavs=2, n_targets=3, max_cycles=30)),
    ],
)
@pytest.mark.parametrize("allow_stay", [True, False])
def test_random_moves_only_where_the_mask_allows(module, kwargs, allow_stay):
    env = module.parallel_env(**kwargs)
    policy = make_policy("random", allow_stay=allow_stay)
    obs, infos = env.reset(seed=0)
    policy.reset(env, seed=0)
    seen = set()
    while env.agents:
        actions = policy.act(obs, infos)
        for a, act in actions.items():
            assert infos[a]["action_mask"][act] == 1
            assert allow_stay or act != env.stay_action
            seen.add(act)
        obs, _, _, _, infos = env.step(actions)
    assert len(seen) > 2


def test_random_is_seeded_and_aliased():
    env = search_v0.parallel_env(grid_shape=(4, 4), n_uavs=2, max_cycles=20)
    runs = []
    for name in ("random", "random", "quadtree-random"):
        policy = make_policy(name)
        obs, infos = env.reset(seed=1)
        policy.reset(env, seed=5)
        runs.append([policy.act(obs, infos) for _ in range(10)])
    assert runs[0] == runs[1] == runs[2]
    with pytest.raises(ValueError, match="allow_stay"):
        make_policy("random", allow_stay="no")
    assert np.unique([a["uav_0"] for a in runs[0]]).size > 1
