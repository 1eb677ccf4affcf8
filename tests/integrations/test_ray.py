"""Ray as the evaluation's distributed engine: the same rows as the local backend, row by row,
on a local Ray and on a real local cluster (``ray start --head`` on 127.0.0.1); a worker that
dies mid-task is retried by Ray and changes no number."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from baselines.evaluation import backends  # noqa: E402
from baselines.evaluation.api import evaluate_settings  # noqa: E402
from baselines.evaluation.runner import Setting  # noqa: E402

SETTINGS = [
    Setting("DDI", {"n_uavs": 2, "grid_shape": (5, 5)}, {}, "search", tags={"label": "DDI"}),
    Setting(
        "sweep",
        {"n_uavs": 3, "grid_shape": (6, 6), "merge": "wiog", "comm_range": 2.0},
        {},
        "search",
        tags={"label": "sweep"},
    ),
    Setting(
        "quadtree-greedy",
        {"n_uavs": 2, "max_cycles": 30},
        {},
        "observation",
        tags={"label": "greedy"},
    ),
]
RUNS = 12


@pytest.fixture(scope="module")
def local_rows():
    return evaluate_settings(SETTINGS, RUNS, seed=3, jobs=1)[1]


def _summaries_without_timing(summaries):
    return [{k: v for k, v in s.items() if "time_all" not in k and "cpu_ms" not in k}
            for s in summaries]  # fmt: skip


def test_ray_started_and_stopped_by_the_backend(local_rows, monkeypatch):
    # a cluster named by RAY_ADDRESS (or /tmp/ray/ray_current_cluster) is not joined: the
    # backend starts its own local Ray (ray.init would otherwise try to join it and fail)
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:1")
    assert not ray.is_initialized()
    rows = backends.run_episodes(SETTINGS, RUNS, seed=3, jobs=2, backend="ray")
    assert rows == local_rows
    assert not ray.is_initialized()  # it started Ray, so it stopped it


def _ray_pids() -> list[int]:
    """Every process of Ray's on this machine (servers and workers)."""
    names = (b"ray::", b"gcs_server", b"raylet", b"ray.util.client", b"ray/")
    pids = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                cmdline = (proc / "cmdline").read_bytes()
            except OSError:
                continue
            if any(name in cmdline.split(b"\0")[0] or cmdline.startswith(name) for name in names):
                pids.append(int(proc.name))
    return pids


def _listening_addresses(pids: list[int]) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp*) of the listening TCP sockets of ``pids``."""
    inodes = set()
    for pid in pids:
        try:
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                target = os.readlink(fd)
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
        except OSError:
            continue
    addresses = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:  # 0A: LISTEN
                addresses.add(fields[1].rsplit(":", 1)[0])
    return addresses


LOOPBACK = {"0100007F", "0000000000000000FFFF00000100007F", "00000000000000000000000001000000"}


def assert_ray_listens_on_loopback_only() -> None:
    addresses = _listening_addresses(_ray_pids())
    assert addresses, "no listening socket of Ray found"
    assert addresses <= LOOPBACK, f"Ray listens beyond 127.0.0.1: {addresses - LOOPBACK}"


def _ray_task_pids() -> list[int]:
    """Processes executing our task (Ray names them ``ray::run_chunk``)."""
    pids = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                cmdline = (proc / "cmdline").read_bytes().replace(b"\0", b" ")
            except OSError:
                continue
            if cmdline.startswith(b"ray::run_chunk"):
                pids.append(int(proc.name))
    return pids


@pytest.fixture(scope="class")
def ray_session():
    """One local Ray (2 CPUs) for the tests of a class: starting Ray takes seconds."""
    backends.init_ray(2, None)
    yield
    ray.shutdown()


@pytest.mark.usefixtures("ray_session")
class TestOnALocalRay:
    def test_the_rows_and_summaries_of_the_local_backend(self, local_rows):
        summaries, rows = evaluate_settings(SETTINGS, RUNS, seed=3, jobs=2, backend="ray")
        assert rows == local_rows
        local = evaluate_settings(SETTINGS, RUNS, seed=3, jobs=2)[0]
        assert _summaries_without_timing(summaries) == _summaries_without_timing(local)
        assert ray.is_initialized()  # a session the backend did not start stays up
        if sys.platform == "linux":
            assert_ray_listens_on_loopback_only()

    def test_a_worker_that_dies_mid_task_is_retried_and_changes_no_number(
        self, tmp_path, local_rows, monkeypatch
    ):
        marker = tmp_path / "died-once"
        real = backends.run_chunk

        def dies_on_its_first_attempt(chunk):  # pickled by value into the Ray worker
            if not marker.exists():
                marker.write_text(str(os.getpid()))
                os._exit(1)  # the worker process dies in the middle of the task
            return real(chunk)

        monkeypatch.setattr(backends, "run_chunk", dies_on_its_first_attempt)
        rows = backends.run_episodes(SETTINGS, RUNS, seed=3, jobs=2, backend="ray")
        assert marker.exists()
        assert rows == local_rows

    def test_the_reproduction_on_ray_gives_the_local_numbers(self, tmp_path):
        from baselines.reproduce import clear_cache, run_experiment

        small = {"runs": 4, "sweep": {"team": (2,), "ranges": (2,)}, "progress": False}
        clear_cache()
        local = run_experiment("table4_2", out_dir=str(tmp_path / "local"), **small)
        clear_cache()  # run again, on Ray, not from the cache of this process
        on_ray = run_experiment("table4_2", out_dir=str(tmp_path / "ray"), backend="ray", **small)
        clear_cache()
        assert not any(s["reused"] for s in on_ray["summaries"])
        assert on_ray["table"] == local["table"]
        drop = ("cpu_ms_per_episode",)
        assert [{k: v for k, v in s.items() if k not in drop} for s in on_ray["summaries"]] == [
            {k: v for k, v in s.items() if k not in drop} for s in local["summaries"]
        ]

    @pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")
    def test_sigkill_of_a_ray_worker_loses_no_episode(self):
        many = SETTINGS[:2]
        reference = evaluate_settings(many, 60, seed=3, jobs=2)[1]
        killed: list[int] = []

        def killer() -> None:
            deadline = time.monotonic() + 60
            while not killed and time.monotonic() < deadline:
                pids = _ray_task_pids()
                if pids:
                    os.kill(pids[0], signal.SIGKILL)
                    killed.append(pids[0])
                time.sleep(0.02)

        thread = threading.Thread(target=killer)
        thread.start()
        rows = evaluate_settings(many, 60, seed=3, jobs=2, backend="ray")[1]
        thread.join()
        assert killed, "no Ray worker was seen running a task"
        assert rows == reference


@pytest.fixture()
def local_cluster(tmp_path, monkeypatch):
    """A real Ray cluster on this machine, bound to 127.0.0.1, stopped at the end. The driver
    (this process) joins it on the loopback too: Ray's switch, read at import, is patched."""
    from ray._private import ray_constants

    monkeypatch.setenv(ray_constants.ENABLE_RAY_CLUSTERS_ENV_VAR, "0")
    monkeypatch.setattr(ray_constants, "ENABLE_RAY_CLUSTER", False)
    exe = shutil.which("ray", path=os.path.dirname(sys.executable)) or shutil.which("ray")
    if exe is None:
        pytest.skip("the ray command is not installed")
    # a node on the loopback interface only (Ray's switch for it; see backends.init_ray)
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
    start = [exe, "start", "--head", "--node-ip-address", "127.0.0.1", "--port", "0",
             "--num-cpus", "2", "--include-dashboard", "false",
             "--disable-usage-stats"]  # fmt: skip
    subprocess.run(start, check=True, capture_output=True, env=env, timeout=120)
    try:
        if sys.platform == "linux":
            assert_ray_listens_on_loopback_only()
        yield
    finally:
        subprocess.run([exe, "stop", "--force"], capture_output=True, env=env, timeout=120)


def test_a_real_local_cluster_joined_with_auto(local_cluster, local_rows, tmp_path):
    rows = backends.run_episodes(SETTINGS, RUNS, seed=3, jobs=2, backend="ray",
                                 ray_address="auto")  # fmt: skip
    assert rows == local_rows
    # the command line too: --backend ray --ray-address auto, the local backend's CSV
    from baselines.evaluation import cli

    argv = ["--algos", "DDI", "CS", "--grid", "5x5", "--n-uavs", "2", "--runs", "8",
            "--no-progress", "--no-plot"]  # fmt: skip
    assert cli.main([*argv, "--out", str(tmp_path / "local")]) == 0
    ray_argv = [*argv, "--out", str(tmp_path / "ray"), "--backend", "ray", "--ray-address", "auto"]
    assert cli.main(ray_argv) == 0
    local_csv = (tmp_path / "local" / "evaluate.csv").read_bytes()
    assert (tmp_path / "ray" / "evaluate.csv").read_bytes() == local_csv
