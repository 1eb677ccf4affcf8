"""The evaluation's results JSON: the resolved scenario once at the top, each row only what it
has of its own, and :func:`row_scenario` giving a row's full scenario back (also from files of
the earlier layout, with the whole scenario in every row)."""

from __future__ import annotations

import json

import pytest

from baselines.evaluation import cli
from baselines.evaluation.io import jsonable, own_scenario, row_scenario
from baselines.evaluation.scenario import resolve

ARGV = ["--algos", "US", "CS", "--n-uavs", "2", "3", "--grid", "4x5", "--runs", "2",
        "--jobs", "1", "--no-plot", "--no-progress"]  # fmt: skip


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("json")
    assert cli.main([*ARGV, "--out", str(out)]) == 0
    return json.loads((out / "evaluate.json").read_text())


def test_rows_hold_only_their_own_arguments(result):
    assert "scenario" not in result["summaries"][0]
    owns = {(s["label"], s["n_uavs"]): s["own_scenario"] for s in result["summaries"]}
    assert owns[("US", 2)]["n_uavs"] == 2 and owns[("US", 2)]["merge"] == "none"
    assert owns[("CS", 3)]["n_uavs"] == 3 and owns[("CS", 3)]["merge"] == "bu"
    for own in owns.values():
        assert not set(own) & set(result["scenario"])
        assert set(own) <= set(result["varied"])
    assert "kernel" in result["scenario"] and result["scenario"]["grid_shape"] == [4, 5]


def test_row_scenario_is_the_row_full_resolved_scenario(result):
    for s in result["summaries"]:
        expected = jsonable(resolve("search", s["env_kwargs"]))
        assert row_scenario(result, s) == json.loads(json.dumps(expected))


def test_row_scenario_reads_a_file_of_the_earlier_layout(result):
    old = json.loads(json.dumps(result))
    for s in old["summaries"]:
        s["scenario"] = row_scenario(result, s)
        del s["own_scenario"]
    assert [row_scenario(old, s) for s in old["summaries"]] == [
        row_scenario(result, s) for s in result["summaries"]
    ]


def test_own_scenario_keeps_missing_and_changed_arguments():
    shared = {"grid_shape": (4, 5), "p": 0.9}
    row = {"grid_shape": (4, 5), "p": 0.8, "n_uavs": 2}
    assert own_scenario(row, shared) == {"p": 0.8, "n_uavs": 2}
    assert row_scenario({"scenario": shared}, {"own_scenario": own_scenario(row, shared)}) == row


def test_row_scenario_names_what_is_missing():
    with pytest.raises(ValueError, match="result must hold the shared 'scenario' mapping"):
        row_scenario({}, {"own_scenario": {}})
    with pytest.raises(ValueError, match="summary 'DDI' has no 'own_scenario' mapping"):
        row_scenario({"scenario": {}}, {"label": "DDI"})
