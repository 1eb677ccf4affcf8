"""How the Ray backend starts and joins Ray: the address to join resolved as Ray documents it
(``HOST:PORT``, ``[IPv6]:PORT``, ``auto`` from ``RAY_ADDRESS`` or the last head's file), the
same ``HOST:PORT`` as Ray's own resolution, bad addresses refused naming the value and what is
allowed; a local Ray on 127.0.0.1 only (its node's address, its listening sockets, no
dashboard), through Ray's environment switch when Ray is first imported by the backend, and
through the switch's value in Ray when Ray was imported before; a Ray without that value is
refused naming the supported version."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from baselines.evaluation import backends, ray_setup  # noqa: E402
from baselines.evaluation.backends import RayUnavailable  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
HERE = "192.0.2.7"  # this machine's address in the tests of the resolution (TEST-NET-1)


def here() -> str:
    return HERE


@pytest.fixture()
def no_ray_env(tmp_path, monkeypatch):
    """No RAY_ADDRESS, and Ray's temporary folder in ``tmp_path`` (no last head's file)."""
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    monkeypatch.setenv("RAY_TMPDIR", str(tmp_path))
    return tmp_path / "ray"


def write_last_head(folder: Path, address: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "ray_current_cluster").write_text(address + "\n")


# -- the address to join -----------------------------------------------------------------------

RESOLVED = [
    ("10.1.2.3:6379", "10.1.2.3:6379"),
    ("head.example.org:6379", "head.example.org:6379"),
    ("[2001:db8::1]:6379", "[2001:db8::1]:6379"),
    ("127.0.0.1:6379", f"{HERE}:6379"),  # Ray joins this machine at its address
    ("localhost:6380", f"{HERE}:6380"),
    ("[::1]:6381", f"{HERE}:6381"),
]


@pytest.mark.parametrize(("address", "target"), RESOLVED)
def test_a_concrete_address_is_joined_as_given_or_at_this_machines_address(
    no_ray_env, monkeypatch, address, target
):
    monkeypatch.setenv("RAY_ADDRESS", "10.0.0.1:1")  # read for "auto" only
    assert ray_setup._bootstrap_address(address, here) == target


def test_auto_is_ray_address_then_the_last_head_started_here(no_ray_env, monkeypatch):
    assert ray_setup._bootstrap_address("auto", here) is None  # nothing named: Ray looks itself
    write_last_head(no_ray_env, "10.9.9.9:6379")
    assert ray_setup._bootstrap_address("auto", here) == "10.9.9.9:6379"
    monkeypatch.setenv("RAY_ADDRESS", "localhost:7000")
    assert ray_setup._bootstrap_address("auto", here) == f"{HERE}:7000"
    monkeypatch.setenv("RAY_ADDRESS", "auto")  # as Ray: RAY_ADDRESS=auto looks further
    assert ray_setup._bootstrap_address("auto", here) == "10.9.9.9:6379"


BAD = ["head", "head:", ":6379", "head:abc", "head:0", "head:65536", "::1:6379", "[::1]6379",
       "ray://head:10001", "local", "head:６３７９"]  # fmt: skip


@pytest.mark.parametrize("address", BAD)
def test_a_malformed_address_is_refused_naming_it_and_the_allowed_forms(no_ray_env, address):
    with pytest.raises(RayUnavailable) as caught:
        ray_setup._bootstrap_address(address, here)
    message = str(caught.value)
    assert f"--ray-address {address!r}" in message
    assert "HOST:PORT (a port from 1 to 65535), [IPv6]:PORT or auto" in message


def test_a_malformed_ray_address_variable_or_head_file_is_named(no_ray_env, monkeypatch):
    write_last_head(no_ray_env, "no port")
    with pytest.raises(RayUnavailable, match=r"'no port' in .*ray_current_cluster"):
        ray_setup._bootstrap_address("auto", here)
    monkeypatch.setenv("RAY_ADDRESS", "ray://head:10001")
    with pytest.raises(RayUnavailable, match=r"RAY_ADDRESS='ray://head:10001' \(read for"):
        ray_setup._bootstrap_address("auto", here)


def test_the_same_host_and_port_as_rays_own_resolution(no_ray_env, monkeypatch):
    """Ray's resolution (a private function of Ray's, compared where it exists)."""
    services = pytest.importorskip("ray._private.services")
    resolve = getattr(services, "canonicalize_bootstrap_address", None)
    if resolve is None:
        pytest.skip("this Ray has no canonicalize_bootstrap_address")
    ip = ray.util.get_node_ip_address
    for address, _ in RESOLVED:
        assert ray_setup._bootstrap_address(address, ip) == resolve(address)
    write_last_head(no_ray_env, "localhost:6390")  # "auto" is compared where a file names it
    assert ray_setup._bootstrap_address("auto", ip) == resolve("auto")
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:6391")
    assert ray_setup._bootstrap_address("auto", ip) == resolve("auto")


def test_auto_with_nothing_to_join_says_so(no_ray_env, monkeypatch):
    def no_instance(**kwargs):  # what ray.init(address="auto") raises when it finds none
        raise ConnectionError("Could not find any running Ray instance.")

    monkeypatch.setattr(ray, "init", no_instance)
    with pytest.raises(RayUnavailable, match="auto: no Ray cluster to join"):
        backends.init_ray(1, "auto")


# -- a local Ray on the loopback interface only ---------------------------------------------


def _node_address() -> str:
    (node,) = ray.nodes()
    return node["NodeManagerAddress"]


def test_a_local_ray_after_ray_was_imported_is_on_127_0_0_1_only(monkeypatch):
    from ray._private import ray_constants

    from tests.integrations.test_ray import assert_ray_listens_on_loopback_only

    monkeypatch.delenv("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", raising=False)
    before = ray_constants.ENABLE_RAY_CLUSTER  # read when Ray was imported, at the top
    assert not ray.is_initialized()
    backends.init_ray(1, None)
    try:
        assert _node_address() == "127.0.0.1"
        if sys.platform == "linux":
            assert_ray_listens_on_loopback_only()  # the dashboard among them, were it started
    finally:
        ray.shutdown()
    assert ray_constants.ENABLE_RAY_CLUSTER == before
    assert "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER" not in os.environ


FIRST_IMPORT = """
import json, os, sys
from baselines.evaluation import backends, ray_setup

def private_switch(ray):
    raise AssertionError("Ray's private switch was used")

ray_setup._ray_constants = private_switch
assert "ray" not in sys.modules
ray = backends.init_ray(1, None)
try:
    from tests.integrations.test_ray import assert_ray_listens_on_loopback_only
    if sys.platform == "linux":
        assert_ray_listens_on_loopback_only()
    (node,) = ray.nodes()
    print(json.dumps({"node": node["NodeManagerAddress"],
                      "switch_left_set": "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER" in os.environ}))
finally:
    ray.shutdown()
"""


def test_a_local_ray_first_imported_by_the_backend_needs_only_rays_environment_switch():
    env = {k: v for k, v in os.environ.items() if k != "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"}
    env["RAY_USAGE_STATS_ENABLED"] = "0"
    proc = subprocess.run([sys.executable, "-c", FIRST_IMPORT], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result == {"node": "127.0.0.1", "switch_left_set": False}


def test_a_ray_without_the_switch_is_refused_naming_the_supported_version(monkeypatch):
    from ray._private import ray_constants

    monkeypatch.setattr(ray.util, "get_node_ip_address", lambda: "192.0.2.1")
    monkeypatch.delattr(ray_constants, "ENABLE_RAY_CLUSTER")
    monkeypatch.delenv("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", raising=False)
    with pytest.raises(RayUnavailable) as caught:
        backends.init_ray(1, None)
    message = str(caught.value)
    assert f"Ray {ray.__version__} was imported before" in message
    assert "supported: Ray 2.60" in message
    assert "set RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 before Ray is first imported" in message
    assert not ray.is_initialized()
    assert "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER" not in os.environ
