"""Faults of the evaluation command, each one line and no traceback, the journal intact: Ctrl-C
stops a pool run within seconds (exit 130) and --resume finishes it to the uninterrupted rows; a
damaged journal is refused naming the file and the line (exit 2), a cut last line is dropped; a
full disk names the file (exit 74) and --resume continues; a second run on the same outputs is
refused naming the lock and the other process (exit 2); a Ray cluster that cannot be joined
fails within seconds and leaves no journal (exit 1)."""

from __future__ import annotations

import errno
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from baselines.evaluation import backends, cli
from baselines.evaluation.backends import Journal
from baselines.evaluation.io import atomic_write
from tests.evaluation.failing import fail_after_chunks
from tests.helpers import alive_process as _alive
from tests.helpers import child_pids as _children

ROOT = Path(__file__).resolve().parents[2]
SMALL = ["--algos", "DDI", "CS", "--n-uavs", "2", "3", "--grid", "5x5", "--no-progress",
         "--no-plot"]  # fmt: skip
RUNS = 20
# a run of real processes: three settings of DDI on 8x8, two workers
LONG = ["--algos", "DDI", "--n-uavs", "2", "3", "4", "--grid", "8x8", "--jobs", "2",
        "--no-progress", "--no-plot"]  # fmt: skip
COMMAND = [sys.executable, "-m", "baselines.evaluate"]


def run_cli(out: Path, *extra: str, runs: int = RUNS) -> int:
    return cli.main([*SMALL, "--runs", str(runs), "--out", str(out), *extra])


def journal_of(out: Path, argv: list[str], runs: int) -> Journal:
    """The journal of ``argv``'s run in ``out``, to read it back as the command does."""
    settings = cli.build_comparison(cli.build_parser().parse_args(argv)).settings
    return Journal(out / "evaluate.journal.jsonl", settings, runs, 0)


def error_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.strip()]


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> bytes:
    """The CSV of an uninterrupted run of SMALL."""
    out = tmp_path_factory.mktemp("reference")
    assert run_cli(out) == 0
    return (out / "evaluate.csv").read_bytes()


@pytest.fixture()
def interrupted(tmp_path, monkeypatch, capsys) -> Path:
    """The journal of a run of SMALL stopped by Ctrl-C after three chunks (30 episodes)."""
    real = fail_after_chunks(monkeypatch, 3, KeyboardInterrupt)
    assert run_cli(tmp_path, "--jobs", "1") == 130
    monkeypatch.setattr(backends, "run_chunk", real)
    capsys.readouterr()
    path = tmp_path / "evaluate.journal.jsonl"
    assert len(path.read_bytes().splitlines()) == 1 + 30
    return path


# -- Ctrl-C -----------------------------------------------------------------------------------


def _start(out: Path, runs: int) -> subprocess.Popen:
    """The command in its own process group (a terminal's Ctrl-C reaches the whole group), once
    its pool runs and the journal holds an episode."""
    proc = subprocess.Popen([*COMMAND, *LONG, "--runs", str(runs), "--out", str(out)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    journal = out / "evaluate.journal.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if journal.exists() and len(journal.read_bytes().splitlines()) > 1:
            return proc
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    raise AssertionError(f"the evaluation did not start: {proc.communicate()[1]}")


@pytest.mark.skipif(sys.platform != "linux", reason="uses /proc and pgrep")
@pytest.mark.parametrize("target", ["group", "parent"])
def test_ctrl_c_stops_a_pool_run_within_seconds_and_keeps_the_journal(tmp_path, target):
    # 12000 episodes, about 45 s of two workers: waiting for the queued chunks would take long
    runs = 4000
    proc = _start(tmp_path, runs)
    workers = _children(proc.pid)
    start = time.monotonic()
    if target == "group":
        os.killpg(proc.pid, signal.SIGINT)
    else:
        os.kill(proc.pid, signal.SIGINT)
    try:
        _out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    elapsed = time.monotonic() - start
    assert proc.returncode == 130, err
    assert elapsed < 10, f"Ctrl-C took {elapsed:.1f} s"
    assert "--resume" in err and "Traceback" not in err
    deadline = time.monotonic() + 5
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers)
    saved = journal_of(tmp_path, LONG, runs).done()  # every line checks out
    assert f"interrupted: {len(saved)} finished episodes are saved" in err
    assert 0 < len(saved) < 3 * runs
    assert not (tmp_path / "evaluate.csv").exists()


@pytest.mark.skipif(sys.platform != "linux", reason="process groups")
def test_resume_after_ctrl_c_gives_the_rows_of_an_uninterrupted_run(tmp_path):
    runs = 300
    fresh = tmp_path / "fresh"
    subprocess.run([*COMMAND, *LONG, "--runs", str(runs), "--out", str(fresh)], cwd=ROOT,
                   check=True, capture_output=True)  # fmt: skip
    out = tmp_path / "stopped"
    proc = _start(out, runs)
    os.killpg(proc.pid, signal.SIGINT)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "--resume" in err, err
    resumed = subprocess.run([*COMMAND, *LONG, "--runs", str(runs), "--out", str(out),
                              "--resume"], cwd=ROOT, capture_output=True, text=True)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    assert (out / "evaluate.csv").read_bytes() == (fresh / "evaluate.csv").read_bytes()
    assert not (out / "evaluate.journal.jsonl").exists()


# -- a damaged journal ------------------------------------------------------------------------


def _edit_row(line: bytes, **changes) -> bytes:
    entry = json.loads(line)
    for key, value in changes.items():
        if key in entry:
            entry[key] = value
        else:
            entry["row"][key] = value
    return json.dumps(entry).encode()


def _set(index: int, line: bytes):
    return lambda lines: lines.__setitem__(index, line)


def _insert(index: int, line: bytes):
    return lambda lines: lines.insert(index, line)


# (name, the edit of the journal's lines (31: the header and 30 rows), whether the file then ends
# with a newline, the line named, what the message says)
DAMAGE = [
    ("an object that is not a row", _insert(2, b'{"index": 0}'), True, 3, "not an episode row"),
    ("a JSON array", _insert(2, b"[1, 2, 3]"), True, 3, "not an episode row"),
    (
        "an index out of range",
        lambda ls: _set(1, _edit_row(ls[1], index=99))(ls),
        True,
        2,
        "index 99 is not a setting of this run (0 to 3)",
    ),
    (
        "a run out of range",
        lambda ls: _set(4, _edit_row(ls[4], run=RUNS))(ls),
        True,
        5,
        f"run {RUNS} is not a run of this evaluation (0 to {RUNS - 1})",
    ),
    (
        "a bool for an index",
        lambda ls: _set(1, _edit_row(ls[1], index=True))(ls),
        True,
        2,
        "index True is not a setting",
    ),
    (
        "a hand-edited row",
        lambda ls: _set(7, _edit_row(ls[7], search_time=1))(ls),
        True,
        8,
        "its checksum does not match",
    ),
    (
        "a cut header",
        lambda ls: ls.__setitem__(slice(None), [ls[0][:25]]),
        False,
        1,
        "the header is cut short",
    ),
    (
        "binary garbage",
        _insert(3, b"\x00\xff\xfe\x89PNG garbage"),
        True,
        4,
        "not text (binary data)",
    ),
    (
        "binary garbage as a last line without newline",
        lambda ls: ls.append(b"\xff\x00garbage"),
        False,
        32,
        "not text (binary data)",
    ),
    ("a line that is not JSON", _insert(5, b"hello"), True, 6, "not a JSON line"),
    ("an empty line", _insert(2, b""), True, 3, "not a JSON line"),
    (
        "another run's header",
        _set(0, b'{"fingerprint": "0000", "version": 2}'),
        True,
        None,
        "belongs to another run",
    ),
]


@pytest.mark.parametrize(("edit", "newline", "number", "message"), [d[1:] for d in DAMAGE],
                         ids=[d[0] for d in DAMAGE])  # fmt: skip
def test_a_damaged_journal_is_refused_naming_the_file_and_the_line(
    interrupted, capsys, edit, newline, number, message
):
    lines = interrupted.read_bytes().split(b"\n")
    assert lines.pop() == b""
    edit(lines)
    data = b"\n".join(lines) + (b"\n" if newline else b"")
    interrupted.write_bytes(data)
    with pytest.raises(SystemExit) as info:
        run_cli(interrupted.parent, "--resume")
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert "Traceback" not in err
    assert len(error_lines(err)) == 1, err  # one line
    assert str(interrupted) in err and message in err, err
    if number is not None:
        assert f"line {number}:" in err, err
    assert interrupted.read_bytes() == data  # untouched
    assert not (interrupted.parent / "evaluate.csv").exists()


def test_a_journal_of_the_old_format_is_refused(interrupted, capsys):
    lines = interrupted.read_bytes().split(b"\n")
    head = json.loads(lines[0])
    lines[0] = json.dumps({**head, "version": 1}).encode()
    interrupted.write_bytes(b"\n".join(lines))
    with pytest.raises(SystemExit) as info:
        run_cli(interrupted.parent, "--resume")
    err = capsys.readouterr().err
    assert info.value.code == 2 and "older version" in err and str(interrupted) in err


@pytest.mark.parametrize("tail", ["cut mid-row", "a whole row without its newline"])
def test_a_cut_last_line_is_dropped_with_a_note_and_the_run_resumes(
    interrupted, reference, capsys, tail
):
    data = interrupted.read_bytes()
    if tail == "cut mid-row":
        last = data[:-1].rsplit(b"\n", 1)[1]
        interrupted.write_bytes(data[: -len(last) - 1] + last[: len(last) // 2])  # no newline
    else:
        interrupted.write_bytes(data[:-1])
    assert run_cli(interrupted.parent, "--resume") == 0
    err = capsys.readouterr().err
    if tail == "cut mid-row":
        assert f"{interrupted} line 31 is cut short" in err and "run again" in err
    else:
        assert "cut short" not in err
    assert (interrupted.parent / "evaluate.csv").read_bytes() == reference
    assert not interrupted.exists()


# -- a full disk ------------------------------------------------------------------------------


def test_a_full_disk_while_journaling_stops_with_one_line_and_resume_continues(
    tmp_path, monkeypatch, capsys, reference
):
    real = Journal._write
    calls = []

    def fill_up(self, data):
        calls.append(1)
        if len(calls) == 3:  # the third chunk: half of it fits, then the disk is full
            real(self, data[: len(data) // 2 + 7])
            raise OSError(errno.ENOSPC, "No space left on device")
        real(self, data)

    monkeypatch.setattr(Journal, "_write", fill_up)
    assert run_cli(tmp_path, "--jobs", "2") == cli.EXIT_DISK_FULL == 74
    err = capsys.readouterr().err
    journal = tmp_path / "evaluate.journal.jsonl"
    assert "Traceback" not in err and len(error_lines(err)) == 1, err
    assert f"the disk is full (writing {journal})" in err and "--resume" in err
    saved = journal.read_bytes().count(b"\n") - 1  # whole rows (the last one is cut)
    assert f"{saved} finished episodes are saved in {journal}" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["evaluate.journal.jsonl"]
    monkeypatch.setattr(Journal, "_write", real)
    assert run_cli(tmp_path, "--resume") == 0
    assert "cut short" in capsys.readouterr().err
    assert (tmp_path / "evaluate.csv").read_bytes() == reference


def test_a_full_disk_while_writing_the_results_names_the_file_and_resume_writes_them(
    tmp_path, monkeypatch, capsys, reference
):
    def full(path, data):
        with atomic_write(path) as handle:
            handle.write("{")
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(cli, "write_json", full)
    assert run_cli(tmp_path) == 74
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(error_lines(err)) == 1, err
    assert f"the disk is full (writing {tmp_path / 'evaluate.json'})" in err
    assert f"{4 * RUNS} finished episodes are saved" in err and "--resume" in err
    # no result in part, no temporary file: the journal only
    assert sorted(p.name for p in tmp_path.iterdir()) == ["evaluate.journal.jsonl"]
    monkeypatch.undo()

    def no_episode(chunk):
        raise AssertionError("every episode is in the journal")

    monkeypatch.setattr(backends, "run_chunk", no_episode)
    assert run_cli(tmp_path, "--resume") == 0
    assert (tmp_path / "evaluate.csv").read_bytes() == reference


# -- two runs on the same outputs -------------------------------------------------------------


@pytest.mark.skipif(sys.platform != "linux", reason="process groups")
def test_a_second_run_on_the_same_outputs_is_refused_naming_the_lock_and_the_process(tmp_path):
    runs = 2000
    first = _start(tmp_path, runs)
    try:
        start = time.monotonic()
        for extra in ([], ["--resume"]):
            second = subprocess.run([*COMMAND, *LONG, "--runs", str(runs), "--out",
                                     str(tmp_path), *extra], cwd=ROOT, capture_output=True,
                                    text=True, timeout=120)  # fmt: skip
            assert second.returncode == 2, second.stderr
            err = second.stderr
            assert "Traceback" not in err and len(error_lines(err)) == 1, err
            assert f"holds the lock {tmp_path / 'evaluate.lock'}" in err
            assert f"pid {first.pid} on {socket.gethostname()}" in err
            assert f"{cli.PROG} --algos DDI" in err  # its command
        assert time.monotonic() - start < 60
    finally:
        os.killpg(first.pid, signal.SIGINT)
        _out, err = first.communicate(timeout=60)
    assert first.returncode == 130, err
    # the journal is the first run's alone: every line checks out
    saved = journal_of(tmp_path, LONG, runs).done()
    assert f"interrupted: {len(saved)} finished episodes" in err
    assert not (tmp_path / "evaluate.lock").exists()


# -- a Ray cluster that cannot be joined ------------------------------------------------------


def _closed_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


# Ray keeps 127.0.0.1 as given (else it joins the machine's external address instead)
LOOPBACK = {**os.environ, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}


def _evaluate_on_ray(out: Path, address: str) -> tuple[subprocess.CompletedProcess, float]:
    start = time.monotonic()
    proc = subprocess.run([*COMMAND, *SMALL, "--runs", "2", "--out", str(out), "--backend", "ray",
                           "--ray-address", address], cwd=ROOT, capture_output=True, text=True,
                          env=LOOPBACK, timeout=180)  # fmt: skip
    return proc, time.monotonic() - start


def test_an_unreachable_ray_address_fails_at_once_and_leaves_no_journal(tmp_path):
    pytest.importorskip("ray")
    (tmp_path / "evaluate.csv").write_text("an earlier run's result\n")
    port = _closed_port()
    proc, elapsed = _evaluate_on_ray(tmp_path, f"127.0.0.1:{port}")
    assert proc.returncode == 1, proc.stderr
    assert elapsed < 60
    assert "Traceback" not in proc.stderr and len(error_lines(proc.stderr)) == 1, proc.stderr
    assert f"cannot reach the Ray cluster at 127.0.0.1:{port}: Connection refused" in proc.stderr
    # nothing was started: no journal, the earlier result kept, no lock left
    assert sorted(p.name for p in tmp_path.iterdir()) == ["evaluate.csv"]
    assert (tmp_path / "evaluate.csv").read_text() == "an earlier run's result\n"
    # the next run is not told of an unfinished run
    again, _ = _evaluate_on_ray(tmp_path, f"127.0.0.1:{port}")
    assert "unfinished run" not in again.stderr and again.returncode == 1


def test_a_port_that_answers_but_is_no_ray_head_fails_within_half_a_minute(tmp_path):
    pytest.importorskip("ray")
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(16)
    accepted: list[socket.socket] = []
    stop = threading.Event()

    def accept() -> None:  # take connections and never answer
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                accepted.append(server.accept()[0])
            except OSError:
                continue

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    try:
        port = server.getsockname()[1]
        proc, elapsed = _evaluate_on_ray(tmp_path, f"127.0.0.1:{port}")
    finally:
        stop.set()
        thread.join()
        for conn in accepted:
            conn.close()
        server.close()
    assert proc.returncode == 1, proc.stderr
    assert elapsed < 45, f"{elapsed:.0f} s"  # Ray alone retries for minutes
    assert "Traceback" not in proc.stderr
    assert f"error: cannot join the Ray cluster at 127.0.0.1:{port}" in proc.stderr
    assert not (tmp_path / "evaluate.journal.jsonl").exists()


def test_the_reproduction_on_an_unreachable_ray_address_fails_in_one_line(tmp_path):
    """baselines.reproduce joins Ray through the same probe: one line, exit 1, nothing
    written."""
    pytest.importorskip("ray")
    port = _closed_port()
    root = Path(__file__).resolve().parents[2]
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "baselines.reproduce", "fig4_5", "--runs", "2", "--backend", "ray",
         "--ray-address", f"127.0.0.1:{port}", "--out", str(tmp_path / "out")],
        cwd=root, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert time.perf_counter() - start < 60
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and len(error_lines(proc.stderr)) == 1, proc.stderr
    assert f"127.0.0.1:{port}" in proc.stderr
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
