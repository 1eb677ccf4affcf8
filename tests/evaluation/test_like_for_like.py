"""One comparison, one scenario: every row (algorithm x team size) shares every env argument but
the team size asked for and the algorithms' own information sharing; what an algorithm requires
or a learned policy was trained with is applied to every row and said, and a setting the rows
cannot share is refused with the reason (baselines.evaluation.scenario.like_for_like)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest

from baselines.base import EnvShiftWarning, register_policy_loader
from baselines.evaluation import cli
from baselines.evaluation.api import (
    check_setting,
    evaluate,
    evaluate_comparison,
    plan_comparison,
)
from baselines.evaluation.scenario import like_for_like, resolve, scenario_line

MODELS = Path(__file__).resolve().parents[2] / "models"
MODEL = f"maskable_ppo:{MODELS / 'search8x8_a2_bc_maskable_ppo' / 'model.zip'}"
DDI = ("DDI", {"start": "ground_station", "comm_topology": "uav", "merge": "bu"}, None)
NAMES = {"start": "--start", "n_uavs": "--n-uavs", "comm_range": "--comm-range"}


def _learned(label, required, **trained):
    return (label, required, {"start": "random", "comm_range": float("inf"), **trained})


# -- the rule, on the policies' declarations ------------------------------------------------------


def test_a_requirement_applies_to_every_row_and_is_said():
    shared, applied = like_for_like("search", [("random", {}, None), DDI], {})
    assert shared == {"start": "ground_station"}  # merge, comm_topology: each algorithm's own
    assert [a["text"] for a in applied] == ["start='ground_station' for every row: required by DDI"]
    assert applied[0]["required_by"] == ["DDI"] and applied[0]["trained_with"] == []


def test_an_explicit_value_an_algorithm_cannot_run_with_is_refused():
    with pytest.raises(ValueError) as info:
        like_for_like("search", [("random", {}, None), DDI], {"start": "random"}, names=NAMES)
    assert str(info.value).startswith(
        "start='random' was given (--start), but DDI needs start='ground_station'"
    )
    with pytest.raises(ValueError, match=r"merge='avg' was given, but US needs merge='none'"):
        like_for_like("search", [("US", {"merge": "none"}, None)], {"merge": "avg"})


def test_a_presets_values_count_as_given():
    message = (
        r"the scenario 'ch4' sets start='random', but DDI needs start='ground_station'.*"
        r"give start='ground_station' \(--start\)"
    )
    with pytest.raises(ValueError, match=message):
        like_for_like("search", [DDI], {"scenario": "ch4"}, names=NAMES)
    shared, applied = like_for_like("search", [DDI], {"scenario": "ch4", "start": "ground_station"})
    assert shared == {"scenario": "ch4", "start": "ground_station"} and applied == []


def test_two_algorithms_that_require_different_values_are_refused():
    other = ("sweep-at-random", {"start": "random"}, None)
    message = "DDI needs start='ground_station' and sweep-at-random needs start='random'"
    with pytest.raises(ValueError, match=message):
        like_for_like("search", [DDI, other], {})


def test_a_requirement_against_a_training_env_is_refused_with_the_way_out():
    model = _learned("rllib:run", {"n_uavs": 2})
    message = (
        r"DDI needs start='ground_station', but rllib:run was trained with start='random': "
        r"give start \(--start\)"
    )
    with pytest.raises(ValueError, match=message):
        like_for_like("search", [DDI, model], {}, names=NAMES)
    shared, _ = like_for_like("search", [DDI, model], {"start": "ground_station"})
    assert shared["start"] == "ground_station"  # the user's choice: the model runs off its env


def test_a_training_env_applies_to_every_row_and_wins_over_the_tools_default():
    model = _learned("ppo:run", {"n_uavs": 2}, max_cycles=40)
    defaults = {"start": "ground_station", "n_uavs": 3}
    shared, applied = like_for_like("search", [("random", {}, None), model], {}, defaults=defaults)
    assert shared == {"n_uavs": 2, "start": "random", "max_cycles": 40}
    texts = [a["text"] for a in applied]
    assert texts == [
        "n_uavs=2 for every row: the input shape of ppo:run",
        "start='random', max_cycles=40 for every row: the training values of ppo:run",
    ]


def test_the_users_value_beats_a_training_value():
    model = _learned("ppo:run", {})
    shared, applied = like_for_like("search", [("CS", {}, None), model], {"comm_range": 2.0})
    assert shared["comm_range"] == 2.0
    assert all("comm_range" not in a["env_kwargs"] for a in applied)


def test_two_training_envs_that_differ_are_refused_unless_the_user_chooses():
    a, b = _learned("A", {}), _learned("B", {}, comm_range=4.0)
    message = r"A was trained with comm_range=inf and B with comm_range=4\.0: give comm_range \("
    with pytest.raises(ValueError, match=message + r"--comm-range\)"):
        like_for_like("search", [a, b], {}, names=NAMES)
    shared, _ = like_for_like("search", [a, b], {"comm_range": 4.0})
    assert shared["comm_range"] == 4.0


def test_varied_team_sizes_must_suit_a_fixed_input_shape():
    model = _learned("ppo:run", {"n_uavs": 2})
    message = r"n_uavs=\[2, 3\] was given \(--n-uavs\), but ppo:run needs n_uavs=2 \(its input"
    with pytest.raises(ValueError, match=message):
        like_for_like("search", [model], {}, vary={"n_uavs": [2, 3]}, names=NAMES)
    shared, _ = like_for_like("search", [model], {}, vary={"n_uavs": [2]})
    assert "n_uavs" not in shared  # each row adds its own team size


def test_algorithms_keep_their_own_information_sharing():
    plan = plan_comparison(["US", "CS", "DCI"], "search", {"grid_shape": (4, 5), "n_uavs": 2})
    used = {s.tags["label"]: resolve("search", check_setting(s, 0)["env_kwargs"])
            for s in plan.settings}  # fmt: skip
    assert {k: (v["merge"], v["comm_topology"], v["relay"]) for k, v in used.items()} == {
        "US": ("none", "uav", "none"),
        "CS": ("bu", "uav", "none"),
        "DCI": ("bu", "ground_station", "connected"),
    }
    assert {v["start"] for v in used.values()} == {"ground_station"}  # DCI's, for every row
    line = scenario_line("search", {}, ["n_uavs", "merge", "comm_topology", "relay"])
    assert line.endswith("; varying: n_uavs; each algorithm's own: merge, comm_topology, relay")


# -- the Python API -------------------------------------------------------------------------------


def test_evaluate_comparison_runs_every_row_on_one_scenario():
    algos = ["random", "CS", "DDI"]
    result = evaluate_comparison(algos, {"grid_shape": (4, 5)}, runs=2, n_uavs=[2, 3])
    summaries = result["summaries"]
    assert [(s["label"], s["n_uavs"]) for s in summaries] == [
        (a, n) for a in ("random", "CS", "DDI") for n in (2, 3)
    ]
    assert {s["env_kwargs"]["start"] for s in summaries} == {"ground_station"}
    assert result["scenario"]["start"] == "ground_station"
    assert "start" not in result["varied"] and "n_uavs" in result["varied"]
    assert [a["text"] for a in result["applied"]] == [
        "start='ground_station' for every row: required by DDI"
    ]
    single = evaluate("DDI", {"grid_shape": (4, 5), "n_uavs": 2}, runs=1)
    assert single["applied"] == result["applied"]


# -- a learned policy beside the baselines (the evaluation command) -------------------------------


def _argv(tmp_path, *extra):
    return ["--runs", "2", "--jobs", "1", "--out", str(tmp_path), "--no-plot", "--no-progress",
            *extra]  # fmt: skip


def test_a_learned_policy_and_the_baselines_share_one_start(tmp_path, capsys):
    pytest.importorskip("sb3_contrib")
    argv = _argv(tmp_path, "--algos", "random", "CS", "DDI", MODEL, "--grid", "8x8",
                 "--n-uavs", "2")  # fmt: skip
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    header, note = out.splitlines()[:2]
    assert header.startswith("scenario (search):") and "start='ground_station'" in header
    assert "varying" not in header
    reason = f"required by DDI; the training value of {MODEL}"
    assert note == f"start='ground_station' for every row: {reason}"
    data = json.loads((tmp_path / "evaluate.json").read_text())
    assert {s["env_kwargs"]["start"] for s in data["summaries"]} == {"ground_station"}
    assert data["varied"] == [] and data["scenario"]["start"] == "ground_station"
    assert [a["text"] for a in data["applied"]] == [note]


def test_a_learned_policys_shape_is_every_rows(tmp_path):
    pytest.importorskip("sb3_contrib")
    args = cli.build_parser().parse_args(["--algos", "random", MODEL])
    plan = cli.build_comparison(args)
    assert {s.env_kwargs["grid_shape"] for s in plan.settings} == {(8, 8)}
    assert {s.tags["n_uavs"] for s in plan.settings} == {2}
    assert [a["text"] for a in plan.applied] == [
        f"grid_shape=(8, 8), n_uavs=2 for every row: the input shape of {MODEL}",
        f"start='ground_station' for every row: the training value of {MODEL}",
    ]


def test_an_explicit_start_the_comparison_cannot_share_is_refused(tmp_path, capsys):
    pytest.importorskip("sb3_contrib")
    argv = _argv(tmp_path / "x", "--algos", "random", "CS", "DDI", MODEL, "--grid", "8x8",
                 "--n-uavs", "2", "--start", "random")  # fmt: skip
    with pytest.raises(SystemExit) as info:
        cli.main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "start='random' was given (--start), but DDI needs start='ground_station'" in err
    assert not (tmp_path / "x").exists()


# -- an RLlib checkpoint's training env (its config.json; no Ray needed to read it) -------------


def _load_rllib_config(path, algo="rllib-config", **kwargs):
    """An RLlib run's policy without its module (enough to plan a comparison)."""
    from training.rllib import RLlibPolicy

    policy = RLlibPolicy(None, json.loads((Path(path) / "config.json").read_text()))
    policy.name = f"{algo}:{path}"
    return policy


@pytest.fixture
def rllib_run(tmp_path):
    def make(env, env_kwargs):
        folder = tmp_path / f"rllib_{env}"
        folder.mkdir()
        cfg = {"env": env, "mode": "shared", "algo": "rllib-ppo", "env_kwargs": env_kwargs}
        (folder / "config.json").write_text(json.dumps(cfg))
        return f"rllib-config:{folder}"

    register_policy_loader("rllib-config", _load_rllib_config)
    return make


def test_an_rllib_policys_training_episode_length_is_every_rows(rllib_run):
    name = rllib_run("observation", {"n_uavs": 3, "max_cycles": 200})
    plan = plan_comparison(["quadtree-greedy", "static-root", name], "observation", {})
    assert {s.env_kwargs["max_cycles"] for s in plan.settings} == {200}
    assert {s.tags["n_uavs"] for s in plan.settings} == {3}
    used = [resolve("observation", check_setting(s, 0)["env_kwargs"]) for s in plan.settings]
    assert all(u == used[0] for u in used)
    assert [a["text"] for a in plan.applied] == [
        f"max_cycles=200 for every row: the training value of {name}"
    ]


def test_an_rllib_policy_trained_elsewhere_than_ddi_needs_is_refused(rllib_run):
    name = rllib_run("search", {"grid_shape": [5, 6], "n_uavs": 2})
    message = f"DDI needs start='ground_station', but {name} was trained with start='random'"
    with pytest.raises(ValueError, match=message):
        plan_comparison(["DDI", name], "search", {})
    plan = plan_comparison(["DDI", name], "search", {"start": "ground_station"})
    with pytest.warns(EnvShiftWarning, match="start='ground_station' \\(trained with 'random'\\)"):
        check_setting(plan.settings[1], 0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", EnvShiftWarning)
        check_setting(plan.settings[0], 0)
