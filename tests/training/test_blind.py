"""A policy trained without an input (``blind``, training/features.py): the named channels read as
all ones whatever the env gives, in training and in evaluation; refused where it cannot work;
the two configs of the memory and error comparisons are the third general config with one
change each."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.training.test_batched_mix import _args

CONFIGS = Path(__file__).resolve().parents[2] / "training" / "configs"


def _obs(n_uavs: int = 3):
    from uavsurv_envs.vector import make_vector_env

    venv = make_vector_env("search", 2, 3, grid_shape=(5, 6), n_uavs=n_uavs)
    obs, infos = venv.reset()
    rng = np.random.default_rng(0)
    for _ in range(4):  # a few allowed moves, so that the staleness is no longer all ones
        scores = rng.random(infos["action_mask"].shape) * infos["action_mask"]
        obs, *_, infos = venv.step(scores.argmax(axis=-1))
    return venv, obs.reshape(venv.n_envs * n_uavs, *venv.single_observation_space.shape)


@pytest.mark.parametrize("kwargs", [{"kind": "ego", "ego_window": 5, "global_pool": 2},
                                    {"kind": "flat"}])  # fmt: skip
def test_a_blind_channel_reads_as_all_ones_and_nothing_else_changes(kwargs):
    from training.features import ObsFeatures
    from uavsurv_envs.search.views import BELIEF, STALENESS

    venv, obs = _obs()
    kind = kwargs.pop("kind")
    shape = venv.single_observation_space.shape
    blind = ObsFeatures("search", shape, 3, kind, "scalar", blind=["staleness"], **kwargs)
    seeing = ObsFeatures("search", shape, 3, kind, "scalar", **kwargs)
    assert blind.blind == ("staleness",) and blind.dim == seeing.dim
    index = np.tile(np.arange(3), 2)
    assert not np.allclose(obs[:, STALENESS], 1.0)
    before = obs.copy()
    x = blind(obs, index)
    assert np.array_equal(obs, before), "the caller's observations are never written"
    ones = obs.copy()
    ones[:, STALENESS] = 1.0
    assert np.array_equal(x, seeing(ones, index))
    assert not np.array_equal(x, seeing(obs, index))
    other = obs.copy()
    other[:, STALENESS] = np.random.default_rng(1).random(other[:, STALENESS].shape)
    assert np.array_equal(blind(other, index), x), "the staleness no longer matters"
    other[:, BELIEF, 0, 0] = 0.5 if obs[0, BELIEF, 0, 0] != 0.5 else 0.25
    assert not np.array_equal(blind(other, index), x), "every other channel still does"


def test_blind_is_refused_where_it_cannot_work():
    from training.features import ObsFeatures, check_blind

    assert check_blind("staleness") == ("staleness",)
    assert check_blind(["teammates", "staleness", "teammates"]) == ("teammates", "staleness")
    assert check_blind(()) == ()
    for bad in (["position"], ["stale"], 3, [["staleness"]]):
        with pytest.raises(ValueError, match=r"blind must be a list of channels out of "
                                             r"\['belief', 'teammates', 'staleness'"):  # fmt: skip
            check_blind(bad)
    with pytest.raises(ValueError, match="blind is for the search env's channels"):
        ObsFeatures("observation", (12,), 2, "flat", True, blind=["staleness"])


def test_a_blind_run_plays_the_same_episodes_on_the_parallel_env(tmp_path):
    """The run records ``blind``; its policy on the ParallelEnv (loaded from the run folder)
    and the vector-env evaluation read the channel as ones alike: the same episodes."""
    pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from tests.training.test_cell_rank import held_out_episodes
    from training.batched_policy import read_run
    from training.policy import features_for
    from training.train import main

    out = tmp_path / "run"
    main(_args(out, total_timesteps=256, blind=["staleness"]))
    cfg = read_run(out)[1]
    assert cfg["blind"] == ["staleness"] and features_for(cfg).blind == ("staleness",)
    rows, pz = held_out_episodes(out)
    assert [r["search_time"] for r in rows] == [r["search_time"] for r in pz]


@pytest.mark.parametrize(("name", "key", "value"), [
    ("search_general_no_staleness.yaml", "blind", ["staleness"]),
    ("search_general_error_priced.yaml", "env_kwargs", "penalty_false"),
])  # fmt: skip
def test_the_comparison_configs_are_the_cell_rank_config_with_one_change(tmp_path, name, key,
                                                                          value):  # fmt: skip
    import dataclasses

    from training.train import check_args, load_args

    args = load_args(CONFIGS / name, [], out=str(tmp_path / "g"))
    check_args(args)
    base = load_args(CONFIGS / "search_general_cell_rank.yaml", [], out=str(tmp_path / "g"))
    mine, theirs = dataclasses.asdict(args), dataclasses.asdict(base)
    changed = sorted(k for k in mine if mine[k] != theirs[k] and k != "config")
    assert changed == [key]
    if key == "env_kwargs":
        diff = {k: v for k, v in mine[key].items() if theirs[key].get(k) != v}
        assert diff == {value: 4.0}
    else:
        assert mine[key] == value


def test_the_priced2_evidence_config_is_the_cell_rank_config_with_the_runs_overrides(tmp_path):
    """Its runs were made as ``--set`` overrides of the cell-rank config (the command in the
    file's header gives them); the file resolves to the same arguments, and to nothing else."""
    import dataclasses

    from training.train import check_args, load_args

    out = str(tmp_path / "g")
    args = load_args(CONFIGS / "search_general_priced2_evidence.yaml", [], out=out)
    check_args(args)
    sets = ["env_kwargs.penalty_false=2", "shaping.confirm=0", "belief=evidence"]
    runs = load_args(CONFIGS / "search_general_cell_rank.yaml", sets, out=out)
    base = load_args(CONFIGS / "search_general_cell_rank.yaml", [], out=out)
    mine, theirs, plain = (dataclasses.asdict(a) for a in (args, runs, base))
    for d in (mine, theirs, plain):
        d.pop("config")
    assert mine == theirs
    assert sorted(k for k in mine if mine[k] != plain[k]) == ["belief", "env_kwargs", "shaping"]
    assert mine["belief"] == "evidence" and mine["env_kwargs"]["penalty_false"] == 2
    assert mine["shaping"] == {**plain["shaping"], "confirm": 0}
