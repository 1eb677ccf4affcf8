"""Ray, started or joined for the ``"ray"`` backend (:func:`init_ray`): without an address a
local Ray with ``jobs`` CPUs, listening on 127.0.0.1 only, is started; ``"auto"`` or an address
joins a running cluster, and a cluster that cannot be joined is :class:`RayUnavailable` within
about half a minute.
"""

from __future__ import annotations

import contextlib
import ipaddress
import os
import socket
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

__all__ = ["RAY_REACH_TIMEOUT", "RayUnavailable", "init_ray"]


class RayUnavailable(ConnectionError):
    """The Ray cluster at ``ray_address`` cannot be joined, or a local Ray cannot be kept on
    the loopback interface (the message says why)."""


RAY_REACH_TIMEOUT = 10.0
"""Seconds to wait for a TCP connection to the cluster's address before Ray is asked to join."""
_RAY_JOIN_ENV = {
    # Ray's attempts to reach the GCS when joining (20 by default, ~1 s apart; node.py).
    "RAY_gcs_server_port_wait_time_s": "1",
    # Ray's wait for the GCS in each attempt (30 s by default; a RayConfig value, read when
    # Ray is first imported: it applies only if Ray was not imported before).
    "RAY_py_gcs_connect_timeout_s": "10",
}
"""Ray's settings while joining a cluster, unless set in the environment: a port that answers
but not as a Ray head is given up on in about 20 s (measured) rather than after minutes of
retries; a head that refuses this driver's token fails in about 3 s."""
_RAY_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
"""Ray's switch for a node on the loopback interface: ``0`` makes Ray take 127.0.0.1 as this
machine's address (the node's address and the one its servers bind to, and what ``localhost``
in a ``HOST:PORT`` becomes). Ray reads it when it is first imported."""
_RAY_SUPPORTED = "Ray 2.60 (the version of the ray extra: pip install 'uavsurv[ray]')"
_LOCALHOST = ("localhost", "127.0.0.1", "::1")
"""The hosts Ray replaces by this machine's address when it joins (``is_localhost``)."""


def init_ray(jobs: int, address: str | None) -> Any:
    """``ray.init``: a new local Ray of ``jobs`` CPUs that listens on the loopback interface only
    (``address=None``; never an existing cluster found through ``RAY_ADDRESS`` or Ray's
    ``/tmp/ray/ray_current_cluster``), or the cluster at ``address`` (``"auto"`` or
    ``host:port``).

    Ray would otherwise bind its servers on every interface even when started for one machine;
    its switch for a loopback-only node is ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, set here
    while the node starts (the processes it starts keep it) and restored afterwards. Ray reads
    it when first imported: if Ray is imported here for the first time, that is all (and Ray
    keeps the switch for the rest of the process); if it was imported before with the switch
    on, the value Ray read is replaced while the node starts (a private name of Ray's, in
    :data:`_RAY_SUPPORTED`; :func:`_loopback_node`). The dashboard is not started.

    Joining: the address is resolved as Ray documents it (:func:`_bootstrap_address`) and a TCP
    connection to it is tried first (:data:`RAY_REACH_TIMEOUT`), so that a closed port, an
    unknown host or a network that drops the packets fails within seconds; Ray's own retries
    are then bounded (:data:`_RAY_JOIN_ENV`), so a server that is not a Ray head, or refuses
    this driver (token authentication), fails in at most about half a minute. ``sys.argv[0]``
    and ``__main__.__file__`` are given strings if they are ``None`` (:func:`_name_the_script`).

    Raises:
        ValueError: Ray is not installed.
        RayUnavailable: the cluster at ``address`` cannot be joined, or ``address`` is not the
            address of one; or a local Ray cannot be kept on the loopback interface with this
            Ray version. The message says why and what to try.
    """
    _name_the_script()
    if address is not None:
        return _join_ray(address)
    with _environ({_RAY_LOOPBACK_ENV: "0"}):
        ray = _import_ray()
        with _loopback_node(ray):
            # "local": a new instance even when RAY_ADDRESS or /tmp/ray/ray_current_cluster
            # names a running one (without it Ray would try to join that and refuse num_cpus)
            ray.init(address="local", num_cpus=jobs, include_dashboard=False, log_to_driver=False)
    return ray


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ValueError("backend 'ray' needs Ray: pip install 'uavsurv[ray]'") from None
    return ray


def _is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:  # a host name
        return False


@contextlib.contextmanager
def _loopback_node(ray: Any) -> Iterator[None]:
    """While the block runs, Ray takes 127.0.0.1 as this machine's address for a new node.

    Nothing to do when Ray already does (``ray.util.get_node_ip_address``: Ray was first
    imported with ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, or the machine has no other
    address). Else Ray was imported before with the switch on and the value it read then is
    replaced, then restored: Ray has no public option for it (``ray.init(_node_ip_address=
    "127.0.0.1")`` and ``ray start --node-ip-address 127.0.0.1`` turn 127.0.0.1 into the
    machine's address unless the switch is off).

    Raises:
        RayUnavailable: this Ray has no such switch (not :data:`_RAY_SUPPORTED`).
    """
    if _is_loopback(ray.util.get_node_ip_address()):
        yield
        return
    constants = _ray_constants(ray)
    before = constants.ENABLE_RAY_CLUSTER
    constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        constants.ENABLE_RAY_CLUSTER = before


def _ray_constants(ray: Any) -> Any:
    """Ray's module that holds the value of the loopback switch it read at import."""
    try:
        from ray._private import ray_constants

        ray_constants.ENABLE_RAY_CLUSTER  # noqa: B018 (is it there)
    except (ImportError, AttributeError):
        raise RayUnavailable(
            f"Ray {getattr(ray, '__version__', '?')} was imported before the local Ray was "
            "started, and it has no switch (ray._private.ray_constants.ENABLE_RAY_CLUSTER) to "
            "keep a node on 127.0.0.1 once imported; supported: "
            f"{_RAY_SUPPORTED}; or set {_RAY_LOOPBACK_ENV}=0 before Ray is first imported"
        ) from None
    return ray_constants


def _name_the_script() -> None:
    """Give ``sys.argv[0]`` and ``__main__.__file__`` strings if they are ``None``, which
    ``python -m`` through a checkout's alias of the installed package (``baselines/_alias.py``:
    its module specs have no origin) leaves them: Ray's driver takes the script's folder from
    the one (``os.path.realpath``) and its name from the other, and fails on ``None``. ``"-m"``
    is what Python itself puts in ``sys.argv[0]`` while it looks for the module (Ray then adds
    no folder to the workers' path for it); the name is ``python -m <module>``."""
    if sys.argv and not isinstance(sys.argv[0], str):
        sys.argv[0] = "-m"
    main = sys.modules.get("__main__")
    if main is not None and hasattr(main, "__file__") and main.__file__ is None:
        spec = getattr(main, "__spec__", None)
        main.__file__ = f"python -m {spec.name}" if spec is not None else "-m"


@contextlib.contextmanager
def _environ(values: dict[str, str]) -> Iterator[None]:
    """``os.environ`` with ``values`` set while the block runs (earlier values restored)."""
    before = {key: os.environ.get(key) for key in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for key, value in before.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _ray_temp_dir() -> Path:
    """Ray's folder for the files of its sessions: ``$RAY_TMPDIR/ray``, on Linux
    ``$TMPDIR/ray``, else ``/tmp/ray`` (Linux, macOS) or the system's temporary folder."""
    if "RAY_TMPDIR" in os.environ:
        return Path(os.environ["RAY_TMPDIR"], "ray")
    if sys.platform.startswith("linux") and "TMPDIR" in os.environ:
        return Path(os.environ["TMPDIR"], "ray")
    if sys.platform.startswith(("linux", "darwin")):
        return Path("/tmp/ray")
    return Path(tempfile.gettempdir(), "ray")


def _split_address(address: str) -> tuple[str, int] | None:
    """``(host, port)`` of ``HOST:PORT`` or ``[IPv6]:PORT``, else ``None``."""
    if address.startswith("["):
        host, close, port = address[1:].partition("]:")
        if not close:
            return None
    else:
        host, _, port = address.rpartition(":")
        if ":" in host:  # an IPv6 address needs its brackets
            return None
    if not host or "/" in host or not port.isascii() or not port.isdigit():
        return None
    if not 1 <= int(port) <= 65535:
        return None
    return host, int(port)


def _bootstrap_address(address: str, local_ip: Callable[[], str]) -> str | None:
    """The ``HOST:PORT`` that ``ray.init(address=address)`` connects to, as Ray documents it.

    ``"auto"`` is ``RAY_ADDRESS`` if it is set, else the address of the last head started on
    this machine (``ray_current_cluster`` in :func:`_ray_temp_dir`); ``None`` when neither
    names one (Ray then looks for the processes of a running head itself). A host that is this
    machine by name (``localhost``, ``127.0.0.1``, ``::1``) becomes ``local_ip()``, as in Ray
    (which joins it at the machine's address: 127.0.0.1 only with the loopback switch,
    :data:`_RAY_LOOPBACK_ENV`).

    Raises:
        RayUnavailable: the address (or ``RAY_ADDRESS``) is not ``HOST:PORT``,
            ``[IPv6]:PORT`` or ``auto``.
    """
    given, named = address, f"--ray-address {address!r}"
    if address == "auto":
        if os.environ.get("RAY_ADDRESS"):
            given = os.environ["RAY_ADDRESS"]
            named = f"RAY_ADDRESS={given!r} (read for --ray-address auto)"
        if given == "auto":
            head = _ray_temp_dir() / "ray_current_cluster"
            try:
                given = head.read_text().strip()
            except OSError:  # no head was started here (or the file cannot be read)
                return None
            named = f"the address {given!r} in {head} (read for --ray-address auto)"
            if not given:
                return None
    parsed = _split_address(given)
    if parsed is None:
        raise RayUnavailable(f"{named} is not the address of a Ray cluster: HOST:PORT (a port "
                             "from 1 to 65535), [IPv6]:PORT or auto")  # fmt: skip
    host, port = parsed
    if host in _LOCALHOST:
        host = local_ip()
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def _join_ray(address: str) -> Any:
    """``ray.init(address)``, failing fast with :class:`RayUnavailable` (see :func:`init_ray`)."""
    with _environ({k: v for k, v in _RAY_JOIN_ENV.items() if k not in os.environ}):
        ray = _import_ray()
        target = _bootstrap_address(address, ray.util.get_node_ip_address)
        named = address if target is None or target == address else (
            f"{target} (--ray-address {address})")  # fmt: skip
        if target is not None:
            _reach(target, address, named)
        try:
            ray.init(address=address, log_to_driver=False)
        except Exception as exc:  # ConnectionError, RuntimeError, Ray's AuthenticationError
            text = " ".join(str(e) for e in (exc, exc.__cause__, exc.__context__) if e)
            if any(word in text for word in ("InvalidAuthToken", "Unauthenticated",
                                             "authentication token")):  # fmt: skip
                why = (
                    "the cluster uses token authentication and refused this driver: set "
                    "RAY_AUTH_MODE=token and the cluster's token (RAY_AUTH_TOKEN, "
                    "RAY_AUTH_TOKEN_PATH or ~/.ray/auth_token; docs/scale-out.md)"
                )
            elif target is None and isinstance(exc, ConnectionError):
                raise RayUnavailable(f"--ray-address {address}: no Ray cluster to join "
                                     "(RAY_ADDRESS is not set and no head was started on this "
                                     "machine)") from None  # fmt: skip
            else:
                why = (f"{_first_line(exc)} (its port answers, but not as a Ray head that "
                       "accepts this driver)")  # fmt: skip
            raise RayUnavailable(f"cannot join the Ray cluster at {named}: {why}") from None
    return ray


def _reach(target: str, address: str, named: str) -> None:
    """A TCP connection to ``target`` (``HOST:PORT``), else :class:`RayUnavailable`."""
    host, _, port = target.rpartition(":")
    try:
        socket.create_connection((host.strip("[]"), int(port)), RAY_REACH_TIMEOUT).close()
    except OSError as exc:
        reason = exc.strerror or str(exc) or "timed out"
        hint = "is a Ray head (ray start --head) running there?"
        given = address.rpartition(":")[0].strip("[]")
        if given in _LOCALHOST and host.strip("[]") != given:
            hint += (f" Ray joins {given} as this machine's address {host}: a head started "
                     f"with {_RAY_LOOPBACK_ENV}=0 listens on 127.0.0.1 only and is joined with "
                     "that variable set here too")  # fmt: skip
        raise RayUnavailable(f"cannot reach the Ray cluster at {named}: {reason}; "
                             f"{hint}") from None  # fmt: skip


def _first_line(exc: BaseException) -> str:
    return str(exc).splitlines()[0] if str(exc).strip() else type(exc).__name__
