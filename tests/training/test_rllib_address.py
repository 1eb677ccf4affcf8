"""``python -m training.rllib --ray-address`` with no Ray cluster there: one line within
seconds (exit 1), no traceback, no run folder. Needs RLlib (the ``rllib`` extra), not a cluster."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("ray.rllib")

ROOT = Path(__file__).resolve().parents[2]


def _closed_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_an_unreachable_ray_address_fails_at_once_with_one_line(tmp_path):
    port = _closed_port()
    out = tmp_path / "run"
    # Ray keeps 127.0.0.1 as given (else it joins the machine's external address instead)
    env = {**os.environ, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}
    start = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "training.rllib", "--ray-address", f"127.0.0.1:{port}",
         "--iterations", "1", "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, env=env, timeout=180,
    )  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    assert time.monotonic() - start < 60
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert f"cannot reach the Ray cluster at 127.0.0.1:{port}: Connection refused" in lines[0]
    assert not out.exists()
