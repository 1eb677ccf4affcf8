"""The rank-in-cell inputs (``cell_rank``, training/tokens.py): by hand, their invariants, on the
env's own observations, in a run and on the ParallelEnv, and refused where they cannot work."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("torch")
pytest.importorskip("torchrl")

from tests.training.test_batched_mix import _args

CONFIGS = Path(__file__).resolve().parents[2] / "training" / "configs"


def _team(positions, links, n_cells=3):
    """One team's observations ``(1, A, 5, n_cells)``: the position channel and the linked
    teammates' cells (links undirected)."""
    maps = np.zeros((1, len(positions), 5, n_cells), np.float32)
    for i, p in enumerate(positions):
        maps[0, i, 1, p] = 1.0
    for i, j in links:
        maps[0, i, 2, positions[j]] = 1.0
        maps[0, j, 2, positions[i]] = 1.0
    return maps


def test_cell_ranks_by_hand():
    from training.tokens import CELL_RANKS, cell_ranks

    # UAVs 0, 1, 2 in cell 1, linked 0-1 and 1-2 (0-2 dropped); UAV 3 alone in cell 2
    maps = _team([1, 1, 1, 2], [(0, 1), (1, 2)])
    out = cell_ranks(maps, np.array([0.5, 0.2, 0.9, 0.1]))
    assert out.shape == (4, CELL_RANKS + 1)
    ranks = out[:, :CELL_RANKS].argmax(axis=1).tolist()
    assert ranks == [1, 0, 2, 0] and out[:, :CELL_RANKS].sum(axis=1).tolist() == [1.0] * 4
    # cell-mates: 2, 2, 2 (0 and 2 both mark a linked teammate in the cell: counted), 0
    assert out[:, -1].tolist() == pytest.approx([2 / 7, 2 / 7, 2 / 7, 0.0])
    # the same cell without a link: nobody knows of a cell-mate
    alone = cell_ranks(_team([1, 1], []), np.array([0.3, 0.1]))
    assert alone[:, 0].tolist() == [1.0, 1.0] and alone[:, -1].tolist() == [0.0, 0.0]
    # equal tokens: by index; an absent UAV (position channel empty) is nobody's cell-mate
    maps = _team([0, 0, 0], [(0, 1), (0, 2), (1, 2)])
    maps[0, 2] = 0.0
    tie = cell_ranks(maps, np.array([0.4, 0.4, 0.0]))
    assert tie[:, :CELL_RANKS].argmax(axis=1).tolist() == [0, 1, 0]
    assert tie[:, -1].tolist() == pytest.approx([1 / 7, 1 / 7, 0.0])
    # ten UAVs in one cell: ranks from 7 on share the last slot, the count is capped at 7 / 7
    n = 10
    full = cell_ranks(_team([0] * n, [(i, j) for i in range(n) for j in range(i)], 1),
                      np.arange(n) / n)  # fmt: skip
    assert full[:, :CELL_RANKS].argmax(axis=1).tolist() == [0, 1, 2, 3, 4, 5, 6, 7, 7, 7]
    assert full[:, -1].tolist() == [1.0] * n


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 6), st.integers(0, 2**32 - 1))
def test_cell_ranks_follow_the_uavs_when_they_are_relabelled(a, seed):
    """Relabelling the UAVs (with their tokens, cells and links) relabels the rows: no input
    depends on the UAVs' order; each cell's ranks are 0..n-1 among its linked UAVs."""
    from training.tokens import CELL_RANKS, cell_ranks

    rng = np.random.default_rng(seed)
    positions = rng.integers(0, 3, a).tolist()
    links = [(i, j) for i in range(a) for j in range(i) if rng.random() < 0.7]
    tokens = rng.random(a)
    out = cell_ranks(_team(positions, links), tokens)
    perm = rng.permutation(a)
    inv = np.argsort(perm)
    relabelled = cell_ranks(
        _team([positions[p] for p in perm], [(inv[i], inv[j]) for i, j in links]), tokens[perm]
    )
    assert np.array_equal(relabelled, out[perm])
    ranks = out[:, :CELL_RANKS].argmax(axis=1)
    counts = np.rint(out[:, -1] * (CELL_RANKS - 1)).astype(int)
    for c in set(positions):
        members = [i for i in range(a) if positions[i] == c and counts[i] > 0]
        assert sorted(ranks[members].tolist()) == list(range(len(members)))


def test_the_start_cell_ranks_the_team_by_token_on_the_env():
    """At the start the whole team is at the ground station, linked: ranks 0..A-1 by token."""
    from training.features import ObsFeatures
    from training.tokens import CELL_RANKS, episode_tokens
    from uavsurv_envs.vector import make_vector_env

    venv = make_vector_env("search", 2, 5, grid_shape=(6, 6), n_uavs=4, start="ground_station")
    obs, infos = venv.reset()
    feats = ObsFeatures("search", venv.single_observation_space.shape, 4, "ego", "token",
                        ego_window=5, cell_rank=True)  # fmt: skip
    tokens = np.concatenate([episode_tokens(int(s), 4) for s in infos["episode_seed"]])
    x = feats(obs.reshape(8, -1), tokens)
    assert feats.dim == 5 * 25 + 2 + 1 + CELL_RANKS + 1 == x.shape[1]
    assert np.array_equal(x[:, 5 * 25 + 2], tokens)  # the token, then the rank and count
    ranks = x[:, -CELL_RANKS - 1 : -1].argmax(axis=1).reshape(2, 4)
    want = np.argsort(np.argsort(tokens.reshape(2, 4), axis=1), axis=1)
    assert np.array_equal(ranks, want) and np.allclose(x[:, -1], 3 / 7)


def test_cell_rank_is_refused_without_tokens_and_off_the_batched_trainer(tmp_path):
    from training.features import ObsFeatures
    from training.train import check_args

    with pytest.raises(ValueError, match=r"cell_rank needs .* agent_id"):
        ObsFeatures("search", (5, 4, 4), 2, "ego", "scalar", ego_window=3, cell_rank=True)
    feats = ObsFeatures("search", (5, 4, 4), 2, "ego", "token", ego_window=3, cell_rank=True)
    with pytest.raises(ValueError, match="cell_rank needs whole teams of n_uavs=2 rows, got 3"):
        feats(np.zeros((3, 5, 4, 4), np.float32), np.zeros(3, np.float32))
    with pytest.raises(ValueError, match=r"cell_rank needs .*'scalar'"):
        check_args(_args(tmp_path / "x", agent_id="scalar", cell_rank=True))
    with pytest.raises(ValueError, match="cell_rank is the batched trainer's"):
        check_args(_args(tmp_path / "y", sets=[], algo="maskable_ppo", critic="local",
                         agent_id="scalar", cell_rank=True))  # fmt: skip
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_a_cell_rank_run_plays_the_same_episodes_on_the_parallel_env(tmp_path):
    """Greedy, on a grid and team it was not trained on: the ParallelEnv policy and the
    vector-env evaluation give the same episodes (the same tokens, ranks and counts)."""
    from training.batched_policy import read_run
    from training.train import main

    out = tmp_path / "run"
    main(_args(out, total_timesteps=256, agent_id="ranked_token", cell_rank=True))
    assert read_run(out)[1]["cell_rank"] is True
    rows, pz = held_out_episodes(out)
    assert [r["search_time"] for r in rows] == [r["search_time"] for r in pz]


def held_out_episodes(out: Path) -> tuple[list[dict], list[dict]]:
    """The greedy episodes of run ``out`` on a grid and team it was not trained on (6x6, A =
    3, seeds 0-3): by the vector-env evaluation and by the ParallelEnv policy."""
    from baselines.evaluate import evaluate
    from training.batched_policy import evaluate_model, load_model, read_run

    model, cfg = read_run(out)
    held_out = {**cfg["env_kwargs"], "grid_shape": [6, 6], "n_uavs": 3}
    rows = evaluate_model(load_model(model)[1], {**cfg, "env_kwargs": held_out}, 4, seed=0,
                          deterministic=True)  # fmt: skip
    with pytest.warns(Warning, match="off its training env"):
        pz = evaluate(f"mappo:{out}", {"grid_shape": (6, 6), "n_uavs": 3, "max_cycles": 30},
                      runs=4, seed=0, env="search", return_rows=True)  # fmt: skip
    return rows, pz["rows"]


def test_the_cell_rank_config_is_the_ranked_config_with_its_two_changes(tmp_path):
    from training.train import check_args, load_args

    args = load_args(CONFIGS / "search_general_cell_rank.yaml", [], out=str(tmp_path / "g"))
    check_args(args)
    ranked = load_args(CONFIGS / "search_general_ranked.yaml", [], out=str(tmp_path / "g"))
    assert (args.cell_rank, ranked.cell_rank) == (True, False)
    changed = [(a, b) for a, b in zip(args.mix, ranked.mix, strict=True) if a != b]
    assert changed == [({**b, "n_uavs": 8}, b) for _, b in changed] and len(changed) == 1
    assert changed[0][1]["grid_shape"] == [14, 14] and changed[0][1]["n_uavs"] == 7
    for key in ("algo_kwargs", "imitation", "env_kwargs", "agent_id", "policy_kwargs"):
        assert getattr(args, key) == getattr(ranked, key), key
