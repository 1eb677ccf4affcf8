"""Without a writable numba cache location anywhere, both envs and the baselines still import
and step: their compiled functions are built in memory, with one warning
(uavsurv_envs/_core/jit.py).

The condition is made for real, in a subprocess, for a copy of the packages: numba's three
file-system locations are all unusable -- the in-tree ``__pycache__`` of every package folder
is a regular file, and ``NUMBA_CACHE_DIR`` and the user cache directory (``XDG_CACHE_HOME``)
point at a regular file -- so ``numba.njit(cache=True)`` raises "no locator available" (which
holds for root too, unlike permissions).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from uavsurv_envs._core import jit

pytest.importorskip("numba")

ROOT = Path(__file__).resolve().parents[2]

_PROBE = """
import json, warnings
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    import numpy as np
    from uavsurv_envs import observation_v0, search_v0
    import baselines.planning, baselines.policies
    out = {}
    for kernel in KERNELS:
        for name, module in (("observation", observation_v0), ("search", search_v0)):
            kw = {"grid_shape": (3, 4), "n_uavs": 2} if name == "search" else {}
            env = module.parallel_env(kernel=kernel, **kw)
            obs, _ = env.reset(seed=0)
            rewards = []
            for _ in range(4):
                obs, rew, *_ = env.step({a: 0 for a in env.agents})
                rewards.append([float(rew[a]) for a in sorted(rew)])
            out[name + "/" + kernel] = [rewards, float(np.sum([o.sum() for o in obs.values()]))]
import uavsurv_envs._core.jit as jit
print(json.dumps({
    "results": out,
    "warnings": [[w.category.__name__, str(w.message), w.filename] for w in caught],
    "copy": jit.__file__,
}))
"""


def _run_without_cache(tmp_path: Path, kernels: tuple[str, ...]) -> dict:
    copy = tmp_path / "copy"
    for package in ("uavsurv_envs", "baselines"):
        shutil.copytree(ROOT / package, copy / package,
                        ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    for init in copy.rglob("__init__.py"):
        (init.parent / "__pycache__").touch()  # a file: numba cannot make its cache folder
    blocker = tmp_path / "not_a_directory"
    blocker.touch()
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(NUMBA_CACHE_DIR=str(blocker), XDG_CACHE_HOME=str(blocker),
               PYTHONDONTWRITEBYTECODE="1", PYTHONPATH=str(copy))  # fmt: skip
    code = f"KERNELS = {kernels!r}\n" + _PROBE
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["copy"].startswith(str(copy))  # the copy ran, not the installed tree
    return report


def _the_one_warning(report: dict) -> None:
    cache_warnings = [w for w in report["warnings"] if w[0] == "NumbaCacheWarning"]
    assert len(cache_warnings) == 1, report["warnings"]
    assert "no locator available" in cache_warnings[0][1]
    assert "NUMBA_CACHE_DIR" in cache_warnings[0][1]


def test_without_a_cache_location_everything_imports_and_steps_with_one_warning(tmp_path):
    report = _run_without_cache(tmp_path, ("numpy",))
    _the_one_warning(report)
    assert set(report["results"]) == {"observation/numpy", "search/numpy"}


@pytest.mark.slow
def test_without_a_cache_location_the_compiled_steps_run_in_memory(tmp_path):
    """The compiled steps (compiled in the subprocess, ~20 s) agree with the references."""
    report = _run_without_cache(tmp_path, ("numpy", "numba"))
    _the_one_warning(report)
    results = report["results"]
    for name in ("observation", "search"):
        assert results[f"{name}/numba"] == results[f"{name}/numpy"]


def test_the_decorator_falls_back_only_for_the_missing_cache_location(monkeypatch):
    import numba

    calls = []
    real_njit = numba.njit

    def fake_njit(*args, **options):
        if args:  # numba's own lazy imports decorate with @njit
            return real_njit(*args, **options)
        calls.append(options)
        if options.get("cache"):
            raise RuntimeError("cannot cache function 'f': no locator available for file 'x'")
        return real_njit(**options)

    monkeypatch.setattr(numba, "njit", fake_njit)
    monkeypatch.setattr(jit, "_warned", False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        f = jit.njit(lambda x: x + 1)
        g = jit.njit(nogil=True)(lambda x: 2 * x)
    assert (f(1), g(2)) == (2, 4)
    assert calls == [{"cache": True}, {"cache": False}, {"nogil": True, "cache": True},
                     {"nogil": True, "cache": False}]  # fmt: skip
    assert [w.category for w in caught] == [jit.NumbaCacheWarning]  # once per process

    def other_error(**options):
        raise RuntimeError("something else")

    monkeypatch.setattr(numba, "njit", other_error)
    with pytest.raises(RuntimeError, match="something else"):
        jit.njit(lambda x: x)


def test_every_compiled_function_uses_the_shared_decorator():
    """``numba.njit`` is called in one place (the fallback above covers everything)."""
    direct = []
    for package in ("uavsurv_envs", "baselines", "training"):
        for path in sorted((ROOT / package).rglob("*.py")):
            if path == ROOT / "uavsurv_envs" / "_core" / "jit.py":
                continue
            text = path.read_text(encoding="utf-8")
            for needle in ("numba.njit", "nb.njit", "numba import njit", "numba.jit(", "@jit("):
                if needle in text:
                    direct.append(f"{path.relative_to(ROOT)}: {needle}")
    assert not direct, direct


_CALLER = """
from pkg.jitcopy import njit
from pkg.helper import helper


@njit
def caller(x):
    return helper(x) + 1.0
"""
_HELPER = """
from pkg.jitcopy import njit


@njit(inline="always")
def helper(x):
    return x * {factor}
"""


def test_an_edited_helper_in_another_module_compiles_its_callers_again(tmp_path):
    """numba keys a cache on the function's own file; an inlined helper edited in another
    module would leave the caller's cached code stale. jit.njit's stamp covers the package's
    compiled modules: the caller gives the new helper's value from the cache's second run on."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    shutil.copy(Path(jit.__file__), pkg / "jitcopy.py")
    (pkg / "caller.py").write_text(_CALLER)
    code = ("from pkg.caller import caller; "
            "print(caller(2.0), sum(caller.stats.cache_hits.values()))")  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "NUMBA_CACHE_DIR": str(tmp_path / "cache")}

    def run(factor: int) -> list[str]:
        (pkg / "helper.py").write_text(_HELPER.format(factor=factor))
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True, cwd=tmp_path).stdout  # fmt: skip
        return out.split()

    assert run(10) == ["21.0", "0"]  # compiled and cached
    assert run(10) == ["21.0", "1"]  # from the cache
    value, hits = run(100)
    assert value == "201.0", f"stale compiled code: helper edited, caller gave {value}"
    assert hits == "0"
