"""Tests of the evaluation script (:mod:`baselines.evaluate`) and the reproduction experiments
(:mod:`baselines.reproduce`), with tiny budgets."""

from __future__ import annotations

import csv
import json
import math
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines import evaluate as ev
from baselines import reproduce as rp
from baselines.evaluation import replay, runner, stats
from baselines.evaluation.stats import summarize_observation

SMALL = {"grid_shape": (4, 5), "n_uavs": 2}

SEARCH_KEYS = set(
    "algo env env_kwargs applied policy_kwargs solver seed runs wall_time cpu_ms_per_episode "
    "mean_time std_time time_ci95 median_time error_rate error_ci95 fdr fdr_ci95 truncated_rate "
    "mean_obs_std mean_false_declarations mean_missed_targets".split()
)


# -- evaluate() ---------------------------------------------------------------------------------


def test_evaluate_returns_documented_keys():
    summary = ev.evaluate("random", SMALL, runs=3, seed=5)
    assert SEARCH_KEYS <= set(summary)
    assert summary["runs"] == 3
    assert summary["solver"] is None
    assert summary["seed"] == 5
    assert summary["env_kwargs"]["grid_shape"] == (4, 5)
    assert 0.0 <= summary["error_rate"] <= 1.0
    assert summary["mean_time"] >= 1
    assert math.isfinite(summary["time_ci95"])


def test_evaluate_applies_required_settings_and_states_solver():
    summary = ev.evaluate("DDI", SMALL, runs=2, policy_kwargs={"theta_minus": 0.1111})
    assert summary["solver"] == "builtin"
    assert summary["env_kwargs"]["start"] == "ground_station"
    assert summary["env_kwargs"]["merge"] == "bu"
    assert summary["policy_kwargs"] == {"theta_minus": 0.1111}
    assert ev.evaluate("US", SMALL, runs=1)["env_kwargs"]["merge"] == "none"


def test_rows_use_seed_plus_index_and_match_single_episodes():
    summary = ev.evaluate("CS", SMALL, runs=3, seed=10, return_rows=True)
    rows = summary["rows"]
    assert [r["run"] for r in rows] == [0, 1, 2]
    assert [r["seed"] for r in rows] == [10, 11, 12]
    single = ev.run_episode("CS", SMALL, 11)
    assert {k: rows[1][k] for k in single} == single


def test_results_identical_whatever_jobs():
    settings = [
        ev.Setting("random", SMALL, tags={"label": "random"}),
        ev.Setting("DDI", {**SMALL, "n_targets": 2}, tags={"label": "DDI"}),
        ev.Setting("CCT", SMALL, {"M": 2}, tags={"label": "CCT"}),
    ]
    s1, rows1 = ev.evaluate_settings(settings, runs=5, seed=3, jobs=1)
    s2, rows2 = ev.evaluate_settings(settings, runs=5, seed=3, jobs=2)
    assert rows1 == rows2
    for a, b in zip(s1, s2, strict=True):
        for key in ("wall_time_all_settings", "cpu_ms_per_episode"):
            assert a.pop(key) >= 0 and b.pop(key) >= 0
        assert a == b


@pytest.mark.parametrize(
    "algo, env_kwargs, policy_kwargs, extra",
    [
        ("random", {}, {}, {}),
        ("US", {}, {}, {}),
        ("CS", {"comm_range": 2.0}, {}, {}),
        ("CCT", {"comm_range": 2.0}, {"M": 2}, {}),
        ("CDI", {"n_targets": 2}, {"theta_minus": 0.1111}, {}),
        ("DDI", {"comm_range": 3.0}, {}, {"trace": True}),
        ("DCI", {}, {}, {}),
        ("DCS", {"comm_range": 2.0}, {}, {}),
        ("sweep", {"merge": "avg", "comm_range": 2.0, "p": 0.9, "q": 0.2}, {}, {"premerge": True}),
        ("sweep", {"merge": "wiog", "packet_loss": 0.3}, {}, {}),
        ("sweep", {"merge": "sdm", "comm_range": 1.5}, {}, {}),
    ],
)
def test_batched_episodes_equal_single_episodes(algo, env_kwargs, policy_kwargs, extra):
    # The evaluation steps many episodes of a setting on one SearchEpisodeBatch; each must be
    # exactly run_episode's episode of its seed (slots restart with the next seed mid-batch).
    kw = {**SMALL, "n_uavs": 3, **env_kwargs}
    setting = ev.Setting(algo, kw, policy_kwargs, **extra)
    seeds = list(range(20, 27))
    batched = ev.run_search_batch(setting, seeds, slots=3)
    for seed, (row, cpu) in zip(seeds, batched, strict=True):
        single = ev.run_episode(algo, kw, seed, policy_kwargs=policy_kwargs, **extra)
        assert row == single
        assert cpu > 0


@settings(max_examples=20, deadline=None)
@given(
    shape=st.sampled_from([(1, 1), (1, 5), (3, 4), (6, 6)]),
    n_uavs=st.integers(1, 4),
    algo=st.sampled_from(["sweep", "US", "CS"]),
    merge=st.sampled_from(["bu", "avg", "wiog", "sdm"]),
    comm_range=st.sampled_from([0.0, 1.5, math.inf]),
    window=st.integers(1, 9),
    seed=st.integers(0, 1000),
)
def test_replayed_sweep_rows_equal_single_episodes(
    shape, n_uavs, algo, merge, comm_range, window, seed
):
    # The sweep on an open grid is replayed from its fixed moves (replay.replay_fixed_moves,
    # no dicts, windows of `window` steps): every row is run_episode's.
    kw = {"grid_shape": shape, "n_uavs": n_uavs, "n_targets": 1, "max_cycles": 25}
    if algo == "sweep":
        kw.update(merge=merge, comm_range=comm_range)
    setting = ev.Setting(algo, kw)
    seeds = [seed + k for k in range(5)]
    with mock.patch.object(replay, "REPLAY_WINDOW", window):
        batched = ev.run_search_batch(setting, seeds, slots=2)
    for s_, (row, _cpu) in zip(seeds, batched, strict=True):
        assert row == ev.run_episode(algo, kw, s_)


def test_replay_is_used_for_the_sweep_only_where_its_moves_are_fixed():
    calls = []
    real = runner.replay_fixed_moves

    def spy(batch, queue, running, rows, start_next):
        before = len(queue)
        real(batch, queue, running, rows, start_next)
        calls.append(before - len(queue) - len(running))  # episodes finished by the replay

    with mock.patch.object(runner, "replay_fixed_moves", spy):
        ev.run_search_batch(ev.Setting("sweep", SMALL), [1, 2, 3])
        ev.run_search_batch(ev.Setting("DDI", SMALL), [1, 2, 3])
        ev.run_search_batch(ev.Setting("sweep", {**SMALL, "no_fly_cells": [(1, 1)]}), [1, 2])
    assert calls == [3, 0, 0]


def test_trace_ends_at_the_episode_statistic():
    row = ev.run_episode("DDI", {**SMALL, "n_targets": 0, "max_cycles": 30}, 0, trace=True)
    assert len(row["obs_std_trace"]) == 30 == row["search_time"]
    assert row["obs_std_trace"][-1] == pytest.approx(row["obs_std"])


def test_premerge_check():
    base = {**rp.CH4_ENV, "grid_shape": (6, 7), "n_uavs": 2}
    for seed in range(3):
        uc = ev.run_episode("sweep", {**base, "merge": "none"}, seed, premerge=True)
        assert (uc["premerge_time"], uc["premerge_error"]) == (uc["search_time"], uc["error"])
        avg = ev.run_episode("sweep", {**base, "merge": "avg"}, seed, premerge=True)
        assert avg["premerge_time"] <= avg["search_time"]
    with pytest.raises(ValueError, match="n_targets"):
        ev.run_episode("sweep", {**SMALL, "n_targets": 2}, 0, premerge=True)


def test_unlimited_range_equals_range_beyond_the_diagonal():
    # reproduce's cache treats r >= the grid's diagonal as r = inf.
    for algo in ("CS", "DDI"):
        for seed in range(3):
            a = ev.run_episode(algo, {**SMALL, "comm_range": 5.0}, seed)
            b = ev.run_episode(algo, {**SMALL, "comm_range": math.inf}, seed)
            assert a == b


def test_observation_env_delegates():
    kwargs = {"n_uavs": 2, "n_targets": 2, "depth": 3, "max_cycles": 5}
    summary = ev.evaluate("quadtree-greedy", kwargs, runs=2, env="observation")
    assert {"g", "upsilon", "psi", "cost", "runs", "g_ci"} <= set(summary)
    assert summary["runs"] == 2


@pytest.mark.parametrize(
    ("algo", "env_kwargs", "policy_kwargs", "env", "match"),
    [
        ("nope", SMALL, {}, "search", "unknown policy"),
        ("US", {**SMALL, "merge": "avg"}, {}, "search", "merge"),
        ("DDI", {**SMALL, "start": "random"}, {}, "search", "start"),
        ("CS", {**SMALL, "p": 0.4}, {}, "search", "p"),
        ("CS", {**SMALL, "colour": 3}, {}, "search", "colour"),
        ("DDI", SMALL, {"theta_minus": 0.995}, "search", "theta_minus"),
        ("CCT", SMALL, {"M": 0}, "search", "M"),
        ("CCT", SMALL, {"theta_minus": 0.5}, "search", "invalid arguments"),
        ("random", SMALL, {}, "nowhere", "env"),
        ("quadtree-greedy", SMALL, {}, "search", "observation"),
    ],
)
def test_invalid_settings_fail_before_any_episode(
    monkeypatch, algo, env_kwargs, policy_kwargs, env, match
):
    def no_episodes(*args, **kwargs):
        raise AssertionError("an episode ran before validation")

    from baselines.evaluation import backends

    monkeypatch.setattr(backends, "run_chunk", no_episodes)
    with pytest.raises(ValueError, match=match):
        ev.evaluate(algo, env_kwargs, runs=2, env=env, policy_kwargs=policy_kwargs)


def test_runs_and_jobs_must_be_positive():
    with pytest.raises(ValueError, match="runs"):
        ev.evaluate("random", SMALL, runs=0)
    with pytest.raises(ValueError, match="jobs"):
        ev.evaluate("random", SMALL, runs=1, jobs=0)


# -- parsing ------------------------------------------------------------------------------------


def test_parse_algos():
    specs = ev.parse_algos(["US,CS", "CCT[M=2]", "DDI[theta_minus=0.1111,solver=ortools]"])
    assert [s.label for s in specs] == [
        "US",
        "CS",
        "CCT[M=2]",
        "DDI[theta_minus=0.1111,solver=ortools]",
    ]
    assert specs[2].name == "CCT" and specs[2].kwargs == {"M": 2}
    assert specs[3].kwargs == {"theta_minus": 0.1111, "solver": "ortools"}
    assert ev.parse_algo("x[r=inf,flag=true,n=None]").kwargs == {
        "r": math.inf,
        "flag": True,
        "n": None,
    }
    assert ev.parse_algo("ppo:runs/model.zip").name == "ppo:runs/model.zip"


@pytest.mark.parametrize("bad", ["DDI[theta_minus]", "DDI[", "DDI]", "[M=2]", "CCT[M=1,M=2]"])
def test_parse_algos_rejects_malformed(bad):
    with pytest.raises(ValueError):
        ev.parse_algos([bad])


def test_parse_algos_rejects_duplicates():
    with pytest.raises(ValueError, match="more than once"):
        ev.parse_algos(["US", "US"])


def test_t_quantile_against_known_values():
    # two-sided 95 % Student-t quantiles (tables: t_{0.975, df})
    known = {1: 12.7062047, 2: 4.3026527, 10: 2.2281389, 30: 2.0422725, 31: 2.0395134,
             40: 2.0210754, 60: 2.0002978, 120: 1.9799304, 999: 1.9623415}  # fmt: skip
    for df, value in known.items():
        assert ev.t_quantile(df) == pytest.approx(value, abs=1e-6), df
    assert stats.t_quantile(9, confidence=0.99) == pytest.approx(3.2498355, abs=1e-6)
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="df"):
            ev.t_quantile(bad)
    # the observation summaries use the same quantiles (df = 31: 2.040, not a rounded 2.021)
    rows = [{"g": float(v), "upsilon": 0.0, "psi": 0.0, "cost": 0, "cost_per_uav_step": 0.0}
            for v in range(32)]  # fmt: skip
    summary = summarize_observation(rows)
    expected = 2.0395134 * np.std(np.arange(32.0), ddof=1) / np.sqrt(32)
    assert summary["g_ci"] == pytest.approx(expected, rel=1e-6)
    assert ev.percent_gain(200.0, 150.0) == pytest.approx(25.0)


# -- command line -------------------------------------------------------------------------------


def test_cli_writes_table_csv_json_and_plot(tmp_path, capsys):
    argv = [
        "--algos", "random,US", "CCT[M=2]",
        "--n-uavs", "2-3", "--grid", "4x5", "--runs", "2", "--jobs", "1",
        "--q", "0.1", "--comm-range", "inf", "--out", str(tmp_path), "--no-progress",
    ]  # fmt: skip
    assert ev.main(argv) == 0
    out = capsys.readouterr().out
    assert (
        "gain %" in out
        and "T_ref the mean T of US" in out
        and "CCT[M=2]" in out
        and "builtin" in out
    )
    with open(tmp_path / "evaluate.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 3 * 2 * 2
    assert {r["label"] for r in rows} == {"random", "US", "CCT[M=2]"}
    data = json.loads((tmp_path / "evaluate.json").read_text())
    assert len(data["summaries"]) == 6
    cct = [s for s in data["summaries"] if s["label"] == "CCT[M=2]"]
    assert all(s["policy_kwargs"] == {"M": 2} and s["env_kwargs"]["q"] == 0.1 for s in cct)
    assert data["summaries"][0]["env_kwargs"]["comm_range"] == "inf"
    # the CSV rows and the JSON summaries tell the same story
    for s in data["summaries"]:
        mine = [r for r in rows if r["label"] == s["label"] and int(r["n_uavs"]) == s["n_uavs"]]
        assert [int(r["seed"]) for r in mine] == [0, 1]
        assert s["mean_time"] == pytest.approx(np.mean([int(r["search_time"]) for r in mine]))
        assert s["error_rate"] == pytest.approx(np.mean([r["error"] == "True" for r in mine]))
    png = (tmp_path / "evaluate.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000


def test_cli_global_theta_minus_applies_to_takers_only(tmp_path):
    argv = ["--algos", "US", "DDI", "--theta-minus", "0.1111", "--grid", "4x5", "--runs", "1"]
    argv += ["--jobs", "1", "--out", str(tmp_path), "--no-plot", "--no-progress"]
    assert ev.main(argv) == 0
    data = json.loads((tmp_path / "evaluate.json").read_text())
    kwargs = {s["label"]: s["policy_kwargs"] for s in data["summaries"]}
    assert kwargs == {"US": {}, "DDI": {"theta_minus": 0.1111}}


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--algos", "nope"], "unknown algorithm"),
        (["--algos", "US", "--merge", "avg"], "merge"),
        (["--algos", "US", "--theta-minus", "0.3"], "--theta-minus"),
        (["--algos", "US", "--reference", "CS"], "--reference"),
        (["--algos", "US", "--n-uavs", "two"], "--n-uavs"),
        (["--env", "observation", "--algos", "quadtree-greedy", "--q", "0.1"], "search env"),
        (["--algos", "US", "--env-kwargs", "[1]"], "JSON object"),
    ],
)
def test_cli_errors_exit_2_with_a_message(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as info:
        ev.main([*argv, "--runs", "1", "--out", str(tmp_path / "x"), "--no-progress"])
    assert info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
