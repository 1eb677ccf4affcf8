"""The reproduction (baselines/reproduction, baselines/reproduce.py) on shrunken sweeps."""

from __future__ import annotations

import csv
import gzip
import json

import numpy as np
import pytest

from baselines import reproduce as rp
from baselines.evaluation.stats import percent_gain
from baselines.reproduction import common

# Every sweep shrunk so that all experiments run in seconds, on smaller grids.
TINY = {
    "table4_2": {"team": (2,), "ranges": (2, 14)},
    "table4_2_outdated": {"team": (2,), "ranges": (2,)},
    "table4_2_unvisited": {"team": (2,), "ranges": (2,)},
    "fig4_9_unvisited": {"ranges": (2,), "n_uavs": 2},
    "table4_2_premerge": {"team": (2,)},
    "fig4_5": {"q": (0.2,)},
    "fig4_6": {"q": (0.2,), "n_uavs": 2},
    "fig4_7": {"team": (2,), "ticks": (1, 2)},
    "fig4_8": {"ranges": (0, 14)},
    "fig4_9": {"ranges": (2,), "n_uavs": 2},
    "fig5_4": {"team": (2,), "M": (1,), "theta_minus": (0.5,)},
    "fig5_5": {"ranges": (0, 14)},
    "fig5_6": {"team": (2,)},
    "fig5_6_simultaneous": {"team": (2,), "algos": ("CS",)},
    "fig5_7": {"steps": 12},
    "fig5_8": {"sizes": (4,)},
    "fig5_9": {"team": (2,), "targets": (2,)},
    "fig5_10": {"team": (2,), "ranges": (2,)},
    "fig6_4": {},
    "fig6_5": {"early": 5},
    "fig6_6": {"n_uavs": (1, 2), "n_targets": (2, 4), "alphas": (0.1, 0.9)},
    "fig6_7": {"depths": (1, 3), "alphas": (0.5, 1.0)},
    "fig6_8": {},
    "fig6_9": {"noises": (0.0, 1e4)},
    "beyond_failures": {"algos": ("DDI",), "probs": (0.0, 0.05)},
    "beyond_flight_time": {"algos": ("DDI",), "flight_times": (30,)},
    "beyond_no_fly": {"algos": ("US", "DDI")},
    "beyond_delay": {"algos": ("CS",), "delays": (0, 2), "merges": ("bu", "sdm")},
}
ENV = {4: {"grid_shape": (6, 7)}, 5: {"grid_shape": (5, 4)}, 6: {"max_cycles": 15},
       7: {"max_cycles": 150}}  # fmt: skip


def chapter(name: str) -> int:
    """4, 5, 6 for the thesis's experiments; 7 for those beyond it (its chapter 7)."""
    if name.startswith("beyond"):
        return 7
    return int(name[3] if name.startswith("fig") else name[5])


@pytest.fixture(autouse=True)
def fresh_cache():
    common.clear_cache()
    yield
    common.clear_cache()


def run(name, tmp_path, runs=2, **kw):
    return rp.run_experiment(name, runs=runs, jobs=1, out_dir=str(tmp_path), sweep=TINY[name],
                             env=ENV[chapter(name)], **kw)  # fmt: skip


def test_tiny_sweeps_cover_every_experiment():
    assert set(TINY) == set(rp.EXPERIMENTS)


@pytest.mark.parametrize("name", sorted(rp.EXPERIMENTS))
def test_every_experiment_writes_consistent_results(name, tmp_path, capsys):
    result = run(name, tmp_path)
    data = json.loads((tmp_path / f"{name}.json").read_text())
    assert data["runs"] == 2 and data["name"] == name
    summaries = data["summaries"]
    assert summaries and all(s["runs"] == 2 for s in summaries)
    with open(tmp_path / f"{name}.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(summaries)  # one CSV row per setting, in the same order
    key = "g" if chapter(name) == 6 else "mean_time"
    for row, s in zip(rows, summaries, strict=True):
        assert float(row[key]) == pytest.approx(s[key])
    md = (tmp_path / f"{name}.md").read_text().splitlines()
    table_rows = [line for line in md if line.startswith("| ") and "---" not in line][1:]
    assert len(table_rows) == len(result["table"].splitlines()) - 2
    png = (tmp_path / f"{name}.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    assert result["table"] in capsys.readouterr().out


def test_table4_2_gains_are_computed_from_the_summaries(tmp_path):
    result = run("table4_2", tmp_path)
    uc = {s["n_uavs"]: s["mean_time"] for s in result["summaries"] if s["strategy"] == "UC"}
    for s in result["summaries"]:
        if s["strategy"] == "UC":
            continue
        assert s["gain"] == pytest.approx(percent_gain(uc[s["n_uavs"]], s["mean_time"]))
        r = int(s["comm_range"])
        assert result["gains"][r][2][s["strategy"]] == s["gain"]
        assert (
            s["thesis_gain"]
            == rp.THESIS_TABLE4_2[r][2][["BU", "AVG", "WIOG", "SDS"].index(s["strategy"])]
        )
    assert result["thesis"][14][2]["BU"] == 39.8


def test_table4_2_outdated_runs_both_readings(tmp_path):
    result = run("table4_2_outdated", tmp_path, runs=3)
    assert set(result["gains"]) == {"all", "outdated"}
    readings = {(s["merge_receivers"], s["strategy"]) for s in result["summaries"][1:]}
    assert readings == {(m, s) for m in ("all", "outdated") for s in ("AVG", "WIOG")}
    for s in result["summaries"][1:]:
        assert s["env_kwargs"].get("merge_receivers", "all") == s["merge_receivers"]


def test_table4_2_unvisited_runs_both_readings_of_eq_4_4(tmp_path):
    result = run("table4_2_unvisited", tmp_path, runs=3)
    assert set(result["gains"]) == {"literal", "ignore"}
    for s in result["summaries"][1:]:
        # the default (Eq. 4.4 as printed) is not passed: those settings are Table 4.2's
        assert s["env_kwargs"].get("avg_unvisited", "literal") == s["avg_unvisited"]
    table = run("table4_2", tmp_path, runs=3)
    ours = {(s["strategy"], s["n_uavs"], s["comm_range"]): s["mean_time"]
            for s in table["summaries"] if s["strategy"] in ("AVG", "WIOG")}  # fmt: skip
    for s in result["summaries"][1:]:
        if s["avg_unvisited"] == "literal":
            assert s["mean_time"] == ours[s["strategy"], s["n_uavs"], s["comm_range"]]


def test_fig5_6_simultaneous_labels_both_readings(tmp_path):
    result = run("fig5_6_simultaneous", tmp_path, runs=3)
    labels = {(s["label"], s["env_kwargs"].get("merge_simultaneous", "fuse"))
              for s in result["summaries"]}  # fmt: skip
    assert labels == {("CS", "fuse"), ("CS (lowest index)", "lowest_index")}


def test_beyond_delay_runs_sdm_beside_bu(tmp_path):
    result = run("beyond_delay", tmp_path)
    merges = {(s["label"], s["env_kwargs"].get("merge", "bu")) for s in result["summaries"]}
    assert merges == {("CS", "bu"), ("CS (SDM)", "sdm")}


def test_a_second_seed_set_writes_its_own_files(tmp_path):
    first = run("fig4_9", tmp_path)
    second = run("fig4_9", tmp_path, seed=100_000)
    assert (tmp_path / "fig4_9.json").exists() and (tmp_path / "fig4_9_seed100000.json").exists()
    for ext in ("png", "csv", "md"):
        assert (tmp_path / f"fig4_9_seed100000.{ext}").exists()
    assert json.loads((tmp_path / "fig4_9.json").read_text())["seed"] == 0
    assert json.loads((tmp_path / "fig4_9_seed100000.json").read_text())["seed"] == 100_000
    assert "--seed 100000" in second["command"] and "--seed" not in first["command"]
    assert "seed 100000" in (tmp_path / "fig4_9_seed100000.md").read_text()


def test_cli_runs_every_seed_set_and_refuses_overlapping_ones(tmp_path, capsys):
    argv = ["fig6_8", "--runs", "2", "--out", str(tmp_path), "--no-progress"]
    assert rp.main([*argv, "--seed", "0", "100000"]) == 0
    assert (tmp_path / "fig6_8.json").exists() and (tmp_path / "fig6_8_seed100000.json").exists()
    with pytest.raises(SystemExit):
        rp.main([*argv, "--seed", "0", "1"])  # seeds 0, 1 and 1, 2 share seed 1
    assert "overlap" in capsys.readouterr().err
    assert rp.overlapping_seed_sets([0, rp.SECOND_SEED], [1000]) is None
    assert rp.overlapping_seed_sets([0, 500], [1000]) is not None


def test_settings_shared_by_experiments_run_once(tmp_path, monkeypatch):
    calls = []
    real = common.evaluate_settings

    def counting(settings, *args, **kwargs):
        calls.append(len(settings))
        return real(settings, *args, **kwargs)

    monkeypatch.setattr(common, "evaluate_settings", counting)
    run("table4_2", tmp_path)
    run("fig4_7", tmp_path)
    # Fig. 4.7 needs only the single-UAV run: Table 4.2's r = 14 is r = inf on 6 x 7
    assert calls == [1 + 4 * 2, 1]
    assert not any(
        s["reused"] for s in json.loads((tmp_path / "table4_2.json").read_text())["summaries"]
    )
    reused = [s["reused"] for s in json.loads((tmp_path / "fig4_7.json").read_text())["summaries"]]
    assert reused == [False] + [True] * 5


def test_cli_runs_groups_and_saves_every_episode(tmp_path):
    argv = ["table4_2_premerge", "--runs", "2", "--out", str(tmp_path), "--no-progress"]
    assert rp.main([*argv, "--save-runs"]) == 0
    with gzip.open(tmp_path / "table4_2_premerge_runs.csv.gz", "rt") as handle:
        episodes = list(csv.DictReader(handle))
    assert len(episodes) == 2 * (4 + 2 * 4)  # UC and AVG/WIOG for A = 2 ... 5, two runs each
    assert {e["seed"] for e in episodes} == {"0", "1"}


def test_chapter_6_summaries_agree_with_their_rows(tmp_path):
    result = run("fig6_4", tmp_path, runs=3)
    for s, per_depth in zip(result["summaries"], result["per_depth"], strict=True):
        means = [s[f"obs_depth_{d}"] for d in range(1, len(per_depth) + 1)]
        np.testing.assert_allclose(per_depth, means)
    g = run("fig6_7", tmp_path)["g"]
    assert g[1] == [1.0, 1.0]  # α = 1: a UAV at the root sees everything, whatever the depth


def test_fig6_5_paths_are_the_first_runs_nodes(tmp_path):
    from baselines import make_policy
    from baselines.evaluation.runner import run_observation_episode

    result = run("fig6_5", tmp_path, runs=3)
    for alpha, run0, share in zip((0.5, 0.1), result["run0"], result["leaf_share_early"],
                                  strict=True):  # fmt: skip
        env_kwargs = {**rp.CH6_ENV, "alpha": alpha, "max_cycles": 15}
        row = run_observation_episode(make_policy("quadtree-greedy"), env_kwargs, 0,
                                      record_paths=True)  # fmt: skip
        assert run0["depth"] == row["paths"]["depth"]
        assert len(run0["depth"]) == 15 and len(run0["depth"][0]) == 3
        assert all(0.0 <= v <= 1.0 for v in share) and len(share) == 3


def test_results_do_not_depend_on_jobs(tmp_path):
    kw = {"sweep": TINY["fig6_9"], "env": ENV[6], "runs": 3, "seed": 5}
    one = rp.run_experiment("fig6_9", jobs=1, out_dir=str(tmp_path / "a"), **kw)
    common.clear_cache()
    two = rp.run_experiment("fig6_9", jobs=2, out_dir=str(tmp_path / "b"), **kw)
    assert one["g"] == two["g"] and one["cost"] == two["cost"]


def test_unknown_experiments_and_sweep_keys_are_refused(capsys):
    with pytest.raises(ValueError, match="unknown experiment"):
        rp.run_experiment("fig9_9")
    with pytest.raises(ValueError, match="unknown sweep keys"):
        rp.run_experiment("fig5_6", sweep={"teams": (2,)})
    with pytest.raises(SystemExit):
        rp.main(["fig9_9"])


def test_seed_sets_side_by_side_and_verdicts(tmp_path, capsys):
    from baselines.reproduction import seedsets

    run("fig5_6", tmp_path)
    run("fig5_6", tmp_path, seed=seedsets.SECOND_SEED)
    assert seedsets.SECOND_SEED == rp.SECOND_SEED
    sets = [seedsets.load("fig5_6", str(tmp_path), s) for s in (0, seedsets.SECOND_SEED)]
    table = seedsets.side_by_side(*sets)
    assert table.count("\n") == len(sets[0]["summaries"]) + 1 and "T ± CI (set 2)" in table
    x = {"mean_time": 10.0, "time_ci95": 1.0}
    assert seedsets.verdict(x, {"mean_time": 12.5, "time_ci95": 1.0}) == "<"
    assert seedsets.verdict(x, {"mean_time": 11.5, "time_ci95": 1.0}) == "~"
    assert seedsets.verdict({"mean_time": 14.0, "time_ci95": 1.0}, x) == ">"
    marks = seedsets.compare(sets, "label=CS", "label=DDI", "n_uavs")
    assert [v for v, _ in marks] == [2] and len(marks[0][1]) == 2
    assert seedsets.main(["fig5_6", "--out", str(tmp_path), "--order", "label=CS", "label=DDI",
                          "n_uavs"]) == 0  # fmt: skip
    assert "n_uavs = 2: set 1" in capsys.readouterr().out


def test_crosscheck_merges_by_the_printed_equations():
    import numpy as np

    from baselines.reproduction import crosscheck

    probs, stamps = np.array([[0.5], [0.8]]), np.array([[0], [2]])
    assert crosscheck.merge(probs, stamps, "avg")[0][:, 0] == pytest.approx([0.8, 0.65])
    assert crosscheck.merge(probs, stamps, "wiog")[0][:, 0] == pytest.approx([0.695, 0.695])
    assert crosscheck.merge(probs, stamps, "bu")[0][:, 0] == pytest.approx([0.8, 0.8])
    assert crosscheck.merge(probs, np.array([[2], [2]]), "avg")[0][:, 0].tolist() == [0.5, 0.8]
    t, error = crosscheck.episode(2, "avg", 0, max_cycles=50)
    assert 1 <= t <= 50 and isinstance(error, bool)


def test_the_fig5_7_title_names_the_team_and_steps_it_ran(tmp_path):
    rp.run_experiment("fig5_7", runs=1, jobs=1, out_dir=str(tmp_path),
                      sweep={"steps": 12, "n_uavs": 2}, env=ENV[5])  # fmt: skip
    title = json.loads((tmp_path / "fig5_7.json").read_text())["title"]
    assert "E = 12 steps, A = 2, B = 0" in title
