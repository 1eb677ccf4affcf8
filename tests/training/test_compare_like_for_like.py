"""python -m training.compare runs its rows like for like, as python -m baselines.evaluate does:
every row shares every env argument but each algorithm's own information sharing; what an
algorithm requires or the runs were trained with applies to every row and is printed and saved
('applied'); a setting the rows cannot share is refused in one line with exit status 2, before
any episode (baselines.evaluation.scenario.like_for_like). The run folder is a shipped model's
(models/, trained with start='ground_station' on 8x8 with two UAVs); two episodes per row."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

from training.compare import compare, main

RUN = str(Path(__file__).resolve().parents[2] / "models" / "search8x8_a2_bc_maskable_ppo")


def _argv(*extra: str) -> list[str]:
    return [RUN, "--runs", "2", *extra]


def _error(capsys) -> str:
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "Traceback" not in out, out  # one line
    assert out.startswith("training.compare: error: "), out
    return out.strip()


def test_a_run_trained_at_the_ground_station_puts_every_row_there_and_says_so(tmp_path, capsys):
    out = tmp_path / "cmp" / "result.json"
    assert main(_argv("--baselines", "random", "CS", "--out", str(out))) == 0
    lines = capsys.readouterr().out.splitlines()
    note = f"start='ground_station' for every row: the training value of {RUN}"
    assert lines[0].startswith("scenario (search): ") and "start='ground_station'" in lines[0]
    assert note in lines[1:3] and lines[3].startswith("| policy | mode |")
    data = json.loads(out.read_text())
    assert note in [a["text"] for a in data["applied"]]
    assert data["scenario"]["start"] == "ground_station" and "start" not in data["varied"]
    assert data["env_kwargs"]["start"] == "ground_station"
    rows = {(r["run"], r["mode"]) for r in data["rows"]}
    assert rows == {(RUN, "greedy"), (RUN, "sampled"), ("random", "baseline"), ("CS", "baseline")}
    assert [r["own_env_kwargs"] for r in data["rows"] if r["mode"] == "baseline"] == [{}, {}]


def test_requirements_and_training_values_are_said_together_and_sharing_is_each_rows_own():
    result = compare([RUN], ["DDI", "CCT"], n_runs=2)
    texts = [a["text"] for a in result["applied"]]
    reason = f"required by DDI and CCT; the training value of {RUN}"
    assert f"start='ground_station' for every row: {reason}" in texts
    own = {r["run"]: r["own_env_kwargs"] for r in result["rows"] if r["mode"] == "baseline"}
    assert own == {"DDI": {}, "CCT": {"comm_topology": "ground_station"}}
    assert result["varied"] == ["comm_topology"]  # CCT through the ground station, nothing else


def test_the_baselines_rows_are_the_evaluation_commands_rows():
    from baselines.evaluate import evaluate_comparison

    result = compare([RUN], ["random", "CS"], n_runs=2, seed=3)
    model = f"maskable_ppo:{RUN}/model.zip"
    evaluation = evaluate_comparison([model, "random", "CS"], {}, runs=2, seed=3)
    assert result["env_kwargs"] == evaluation["env_kwargs"]
    assert result["scenario"] == evaluation["scenario"]
    theirs = {s["label"]: s for s in evaluation["summaries"]}
    for row in result["rows"]:
        if row["mode"] == "baseline":  # numpy episodes: the same numbers
            assert row["mean_time"] == theirs[row["run"]]["mean_time"]
            assert row["error_rate"] == theirs[row["run"]]["error_rate"]
    for row in result["rows"]:  # the error rate's Wilson interval, wide even at 0 or 1
        assert row["error_ci95_low"] <= row["error_rate"] <= row["error_ci95_high"]
        assert row["error_ci95_high"] - row["error_ci95_low"] > 0.3  # two episodes


def test_a_user_value_an_algorithm_cannot_run_with_is_refused_in_one_line(tmp_path, capsys):
    out = tmp_path / "never.json"
    argv = _argv("--baselines", "random", "DDI", "--env-kwargs", '{"start": "random"}',
                 "--out", str(out))  # fmt: skip
    assert main(argv) == 2
    message = _error(capsys)
    assert message.startswith("training.compare: error: start='random' was given (--env-kwargs), "
                              "but DDI needs start='ground_station'")  # fmt: skip
    assert not out.exists()


def test_a_user_value_against_the_runs_input_shape_is_refused(capsys):
    assert main(_argv("--baselines", "CS", "--env-kwargs", '{"n_uavs": 3}')) == 2
    message = _error(capsys)
    assert f"n_uavs=3 was given (--env-kwargs), but {RUN} needs n_uavs=2 (its input shape)" in (
        message
    )


@pytest.fixture
def random_start_run(tmp_path):
    """The shipped model's run folder, its config saying it was trained with start='random'."""
    run = tmp_path / "random_start"
    run.mkdir()
    shutil.copy(Path(RUN) / "model.zip", run / "model.zip")
    config = (Path(RUN) / "config.yaml").read_text()
    assert "start: ground_station" in config
    (run / "config.yaml").write_text(config.replace("start: ground_station", "start: random"))
    return str(run)


def test_a_requirement_against_the_training_env_names_the_argument_to_set(
    random_start_run, tmp_path, capsys
):
    assert main([random_start_run, "--runs", "2", "--baselines", "random", "DDI"]) == 2
    message = _error(capsys)
    assert (f"DDI needs start='ground_station', but {random_start_run} was trained with "
            "start='random': give start (--env-kwargs)") in message  # fmt: skip
    out = tmp_path / "chosen.json"
    argv = [random_start_run, "--runs", "2", "--baselines", "random", "DDI",
            "--env-kwargs", '{"start": "ground_station"}', "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["scenario"]["start"] == "ground_station" and "start" not in data["varied"]
    assert data["env_kwargs_override"] == {"start": "ground_station"}
    assert all("start" not in a["env_kwargs"] for a in data["applied"])  # the user's value
    assert data["training_env_kwargs"]["start"] == "random"
    for note in data["applied"]:
        assert note["text"] in printed


def test_a_run_given_twice_is_refused(capsys):
    assert main([RUN, RUN, "--runs", "2"]) == 2
    assert "run folders given more than once" in _error(capsys)
