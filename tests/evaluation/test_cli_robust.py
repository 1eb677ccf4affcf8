"""The evaluation command never loses or fakes results: atomic outputs, stale outputs removed,
a journal that a killed run resumes from to the same numbers, workers that die retried (or
reported) and never outliving the parent, arguments checked before any episode."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from baselines.evaluation import backends, cli
from baselines.evaluation.io import atomic_write, file_digest, row_scenario
from tests.evaluation.failing import fail_after_chunks
from tests.helpers import alive_process as _alive
from tests.helpers import child_pids as _children

ROOT = Path(__file__).resolve().parents[2]
SMALL = ["--algos", "DDI", "CS", "--n-uavs", "2", "3", "--grid", "5x5", "--no-progress"]


def run_cli(tmp_path: Path, *extra: str, runs: int = 6, name: str = "evaluate") -> int:
    return cli.main([*SMALL, "--runs", str(runs), "--out", str(tmp_path), "--name", name,
                     "--no-plot", *extra])  # fmt: skip


def summaries(path: Path) -> list[dict]:
    data = json.loads(path.read_text())
    drop = ("cpu_ms_per_episode",)
    return [{k: v for k, v in s.items() if k not in drop} for s in data["summaries"]]


def test_outputs_are_consistent_and_no_temporary_file_is_left(tmp_path):
    assert run_cli(tmp_path, "--jobs", "2") == 0
    data = json.loads((tmp_path / "evaluate.json").read_text())
    assert data["csv_sha256"] == file_digest(tmp_path / "evaluate.csv")  # of this run's file
    lines = (tmp_path / "evaluate.csv").read_text().splitlines()
    assert data["rows"] == len(lines) - 1 == 4 * 6
    assert sorted(p.name for p in tmp_path.iterdir()) == ["evaluate.csv", "evaluate.json"]
    # the full resolved scenario: every env argument, shared ones at the top, each row's own
    assert data["scenario"]["grid_shape"] == [5, 5] and data["scenario"]["p"] == 0.9
    assert "n_uavs" in data["varied"]
    assert set(row_scenario(data, data["summaries"][0])) >= {"comm_range", "merge", "q",
                                                               "packet_loss"}  # fmt: skip


def test_atomic_write_keeps_the_old_file_when_writing_fails(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("old\n")
    with pytest.raises(RuntimeError), atomic_write(path) as handle:
        handle.write("half a new fi")
        raise RuntimeError("crash mid-write")
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["x.csv"]


def test_a_failed_run_removes_stale_outputs_and_keeps_the_finished_episodes(
    tmp_path, monkeypatch, capsys
):
    for ext in ("csv", "json", "png"):
        (tmp_path / f"evaluate.{ext}").write_text("from an earlier run\n")
    fail_after_chunks(
        monkeypatch, 2, backends.WorkerDied("a worker process died 3 times (simulated)")
    )
    assert run_cli(tmp_path, "--jobs", "1", runs=20) == 3
    err = capsys.readouterr().err
    assert "simulated" in err and "--resume" in err
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["evaluate.journal.jsonl"]  # no stale csv/json/png beside it
    saved = (tmp_path / "evaluate.journal.jsonl").read_text().splitlines()
    assert len(saved) > 1 and f"{len(saved) - 1} finished episodes" in err


def test_resume_gives_the_numbers_of_an_uninterrupted_run(tmp_path, monkeypatch, capsys):
    fresh = tmp_path / "fresh"
    assert run_cli(fresh, runs=20) == 0
    killed = tmp_path / "killed"
    real = fail_after_chunks(monkeypatch, 3, KeyboardInterrupt)
    assert run_cli(killed, "--jobs", "1", runs=20) == 130
    assert "--resume" in capsys.readouterr().err
    monkeypatch.setattr(backends, "run_chunk", real)
    with pytest.raises(SystemExit) as info:  # a journal is never silently overwritten
        run_cli(killed, runs=20)
    assert info.value.code == 2 and "--resume" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:  # nor resumed with other settings
        run_cli(killed, "--resume", runs=21)
    assert info.value.code == 2 and "another run" in capsys.readouterr().err
    assert run_cli(killed, "--resume", runs=20) == 0
    assert (killed / "evaluate.csv").read_bytes() == (fresh / "evaluate.csv").read_bytes()
    assert summaries(killed / "evaluate.json") == summaries(fresh / "evaluate.json")
    assert not (killed / "evaluate.journal.jsonl").exists()


def _dies_in_a_worker(chunk):
    # the parent's pid from the environment: workers inherit it whatever the start method
    if str(os.getpid()) != os.environ["UAVSURV_TEST_PARENT"]:
        os._exit(9)
    return backends.run_chunk(chunk)


def test_worker_death_is_reported_with_what_was_saved(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("UAVSURV_TEST_PARENT", str(os.getpid()))
    monkeypatch.setattr(backends, "RESTARTS", 0)
    monkeypatch.setattr(backends, "run_chunk", _dies_in_a_worker)
    assert run_cli(tmp_path, "--jobs", "2", runs=20) == 3
    err = capsys.readouterr().err
    assert "worker process died" in err and "0 finished episodes" in err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--algos", "ddi"], "did you mean 'DDI'"),
        (["--algos", "ppo:/no/such/model.zip"], "ppo:/no/such/model.zip"),
        (["--out", "FILE"], "is a file, not a folder"),
        (["--ray-address", "auto"], "--ray-address needs --backend ray"),
        (["--name", "../x"], "--name"),
    ],
)
def test_arguments_are_checked_before_any_episode(tmp_path, capsys, extra, message):
    (tmp_path / "FILE").write_text("")
    extra = [str(tmp_path / "FILE") if e == "FILE" else e for e in extra]
    argv = [*SMALL, "--runs", "1", "--out", str(tmp_path / "out"), *extra]
    with pytest.raises(SystemExit) as info:
        cli.main(argv)
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_help_names_the_algorithms_and_abbreviations(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    for name, meaning in cli.ABBREVIATIONS.items():
        assert name in out and meaning in out
    assert "quadtree-greedy" in out and "rllib:PATH" in out


# -- real processes: SIGKILL a worker, SIGKILL the parent ---------------------------------------

LONG = [sys.executable, "-m", "baselines.evaluate", "--algos", "DDI", "--n-uavs", "2", "3", "4",
        "--grid", "8x8", "--jobs", "2", "--no-progress", "--no-plot"]  # fmt: skip


def _start(out: Path, runs: int) -> tuple[subprocess.Popen, list[int]]:
    proc = subprocess.Popen([*LONG, "--runs", str(runs), "--out", str(out)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    journal = out / "evaluate.journal.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # wait until the pool runs and a chunk has finished
        workers = _children(proc.pid)
        if len(workers) >= 2 and journal.exists() and len(journal.read_text().splitlines()) > 1:
            return proc, workers
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("the evaluation did not start")


@pytest.mark.skipif(sys.platform != "linux", reason="uses /proc and pgrep")
def test_sigkill_of_a_worker_loses_nothing_and_changes_no_number(tmp_path):
    reference = tmp_path / "reference"
    subprocess.run([*LONG, "--runs", "60", "--out", str(reference)], cwd=ROOT, check=True,
                   capture_output=True)  # fmt: skip
    proc, workers = _start(tmp_path / "killed", 60)
    os.kill(workers[0], signal.SIGKILL)
    _out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert "a worker process died; running its" in err and "Traceback" not in err
    killed = tmp_path / "killed" / "evaluate.csv"
    assert killed.read_bytes() == (reference / "evaluate.csv").read_bytes()


@pytest.mark.skipif(sys.platform != "linux", reason="uses /proc and pgrep")
def test_workers_do_not_outlive_a_killed_parent_and_the_run_resumes(tmp_path):
    proc, workers = _start(tmp_path, 60)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=30)
    deadline = time.monotonic() + 10
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers)
    assert not (tmp_path / "evaluate.csv").exists()
    resumed = subprocess.run([*LONG, "--runs", "60", "--out", str(tmp_path), "--resume"], cwd=ROOT,
                             capture_output=True, text=True)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    reference = tmp_path / "reference"
    subprocess.run([*LONG, "--runs", "60", "--out", str(reference)], cwd=ROOT, check=True,
                   capture_output=True)  # fmt: skip
    assert (tmp_path / "evaluate.csv").read_bytes() == (reference / "evaluate.csv").read_bytes()
