"""Smoke tests of the chapter 6 reproduction (tiny budgets; the real runs use runs=100)."""

from __future__ import annotations

import os

import pytest

from baselines import reproduce_ch6

SMALL = {
    "fig6_4": {},
    "fig6_5": {"early": 5},
    "fig6_6": {"n_uavs": (1, 2), "n_targets": (2, 4), "alphas": (0.1, 0.9)},
    "fig6_7": {"depths": (1, 3), "alphas": (0.5, 1.0)},
    "fig6_8": {},
    "fig6_9": {"noises": (0.0, 1e4)},
}


@pytest.mark.parametrize("name", sorted(SMALL))
def test_figures_run_and_write_png(name, tmp_path):
    fn = getattr(reproduce_ch6, name)
    out = fn(runs=2, jobs=1, seed=0, out_dir=str(tmp_path), max_cycles=15, **SMALL[name])
    assert os.path.getsize(out["figure"]) > 1000
    assert out["figure"] == str(tmp_path / f"{name}.png")
    assert "summaries" in out


def test_results_do_not_depend_on_jobs(tmp_path):
    kw = {"runs": 3, "seed": 5, "max_cycles": 15, "noises": (0.0, 100.0)}
    one = reproduce_ch6.fig6_9(jobs=1, out_dir=str(tmp_path / "a"), **kw)
    two = reproduce_ch6.fig6_9(jobs=2, out_dir=str(tmp_path / "b"), **kw)
    one.pop("figure"), two.pop("figure")
    assert one == two


def test_fig6_7_alpha_one_is_flat(tmp_path):
    out = reproduce_ch6.fig6_7(runs=2, out_dir=str(tmp_path), max_cycles=15,
                               depths=(1, 2, 4), alphas=(1.0,))  # fmt: skip
    assert out["g"] == [[1.0, 1.0, 1.0]]  # α = 1: a UAV at the root sees everything


def test_fig6_5_paths_are_the_first_runs_nodes(tmp_path):
    out = reproduce_ch6.fig6_5(runs=3, out_dir=str(tmp_path), max_cycles=12, early=6,
                               alphas=(0.5, 0.1))  # fmt: skip
    from baselines import make_policy
    from baselines.evaluation.runner import run_observation_episode

    for alpha, run0, share in zip((0.5, 0.1), out["run0"], out["leaf_share_early"], strict=True):
        env_kwargs = {**reproduce_ch6.BASE_ENV, "alpha": alpha, "max_cycles": 12}
        row = run_observation_episode(make_policy("quadtree-greedy"), env_kwargs, 0,
                                      record_paths=True)  # fmt: skip
        assert run0["depth"] == row["paths"]["depth"]
        assert len(run0["depth"]) == 12 and len(run0["depth"][0]) == 3
        assert all(0.0 <= v <= 1.0 for v in share) and len(share) == 3
