"""TorchRL wraps both envs (info_format="arrays") and rolls out with action masks."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torchrl")

from torchrl.envs import PettingZooWrapper

from uavsurv_envs import observation_v0, search_v0

ENVS = {
    "search": lambda: search_v0.parallel_env(
        n_uavs=2, grid_shape=(5, 4), comm_range=2.0, info_format="arrays", max_cycles=30
    ),
    "observation": lambda: observation_v0.parallel_env(
        n_uavs=2, n_targets=3, depth=3, info_format="arrays", max_cycles=30
    ),
}


@pytest.mark.parametrize("name", sorted(ENVS))
def test_rollout_of_100_steps_with_masks(name):
    env = PettingZooWrapper(env=ENVS[name](), use_mask=True, seed=0)
    td = env.rollout(100, break_when_any_done=False)
    assert td.batch_size[0] == 100
    masks, actions = td["uav", "action_mask"], td["uav", "action"]
    assert masks.dtype.is_floating_point is False and masks.shape[:2] == (100, 2)
    assert bool(masks.gather(-1, actions.unsqueeze(-1)).all())  # sampled within the masks
    assert bool(td["next", "done"].any())  # episodes ended and were reset within the rollout
    if name == "search":
        assert td["uav", "info", "neighbours"].shape == (100, 2, 3)  # 2 UAVs + ground station


@pytest.mark.parametrize("name", sorted(ENVS))
def test_array_infos_have_fixed_dtypes_and_shapes(name):
    env = ENVS[name]()
    _, first = env.reset(seed=1)
    shapes = {a: {k: (np.asarray(v).dtype, np.shape(v)) for k, v in i.items()}
              for a, i in first.items()}  # fmt: skip
    rng = np.random.default_rng(0)
    while env.agents:
        *_, infos = env.step({a: int(rng.choice(np.flatnonzero(first[a]["action_mask"])))
                              for a in env.agents})  # fmt: skip
        first = infos
        for agent, info in infos.items():
            assert {k: (np.asarray(v).dtype, np.shape(v)) for k, v in info.items()} == shapes[agent]
    assert env.last_episode is not None and "episode" not in infos["uav_0"]


def test_a_collector_over_the_batched_env_auto_resets_finished_episodes():
    """TorchRL's Collector over the native batched env (uavsurv_envs.torchrl_env): the partial
    resets of finished episodes go through, a trajectory ends where its episode does."""
    import torch
    from tensordict.nn import TensorDictModule
    from torchrl.collectors import Collector
    from torchrl.modules import MaskedCategorical, ProbabilisticActor

    from uavsurv_envs.torchrl_env import GROUP, SearchTorchRLEnv

    env = SearchTorchRLEnv(n_envs=4, seed=0, grid_shape=(5, 4), n_uavs=2, max_cycles=10)
    uniform = TensorDictModule(lambda mask: torch.zeros(mask.shape),
                               in_keys=[(GROUP, "action_mask")],
                               out_keys=[(GROUP, "logits")])  # fmt: skip
    policy = ProbabilisticActor(uniform, in_keys={"logits": (GROUP, "logits"),
                                                 "mask": (GROUP, "action_mask")},
                                out_keys=[(GROUP, "action")],
                                distribution_class=MaskedCategorical)  # fmt: skip
    torch.manual_seed(0)
    collector = Collector(
        env,
        policy,
        frames_per_batch=4 * 25,
        total_frames=4 * 50,
        auto_register_policy_transforms=False,
    )
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 2 and batches[0].batch_size == (4, 25)
    for data in batches:
        actions, masks = data[GROUP, "action"], data[GROUP, "action_mask"]
        assert bool(masks.gather(-1, actions.unsqueeze(-1)).all())
        done = data["next", "done"][..., 0]
        assert bool(done.any())
        traj = data["collector", "traj_ids"]
        # a new trajectory starts right after every end of an episode
        assert bool((traj[:, 1:] != traj[:, :-1])[done[:, :-1]].all())
        seeds = data["episode_seed"]
        assert bool((seeds[:, 1:] != seeds[:, :-1])[done[:, :-1]].all())


@pytest.mark.parametrize("env_id", ["uavsurv/SearchCoordinator-v0",
                                    "uavsurv/ObservationCoordinator-v0"])  # fmt: skip
def test_gym_env_makes_the_coordinators_with_default_arguments(env_id):
    """TorchRL's GymEnv passes ``frameskip``; the coordinators refuse it with Python's wording,
    on which GymEnv retries without it (and skips frames itself)."""
    from torchrl.envs import GymEnv

    env = GymEnv(env_id)
    td = env.rollout(3)
    assert td.batch_size == (3,)
    assert td["observation"].shape[1:] == env.observation_spec["observation"].shape
    env.close()


def test_pettingzoo_wrapper_over_the_default_search_env():
    """The search env with its default arguments, as it comes: TorchRL's wrapper builds, resets
    and takes masked random steps over whole episodes (the default infos are fixed-shape arrays;
    ``info_format="python"`` gives Python values and neighbour names, which no tensor holds)."""
    env = PettingZooWrapper(env=search_v0.parallel_env(max_cycles=12), use_mask=True)
    td = env.reset()
    assert td["uav", "action_mask"].shape == (2, 5) and td["uav", "info", "detection"].eq(-1).all()
    td = env.rollout(30, break_when_any_done=False)  # across episode ends and resets
    assert td.batch_size == (30,) and bool(td["next", "done"].any())
    assert bool(td["uav", "action_mask"].gather(-1, td["uav", "action"].unsqueeze(-1)).all())
    assert set(td["next", "uav", "info", "detection"].unique().tolist()) <= {-1, 0, 1}
    assert td["uav", "info", "neighbours"].shape[-1] == 3  # one 0/1 entry per holder


def test_pettingzoo_wrapper_over_the_default_observation_env():
    """The observation env with its default arguments wraps as it comes, too."""
    env = PettingZooWrapper(env=observation_v0.parallel_env(max_cycles=12), use_mask=True)
    td = env.rollout(30, break_when_any_done=False)
    assert td.batch_size == (30,) and bool(td["next", "done"].any())
    assert bool(td["uav", "action_mask"].gather(-1, td["uav", "action"].unsqueeze(-1)).all())
