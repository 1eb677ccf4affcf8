"""The toolkit installs from a wheel and works outside the repository, in a fresh venv,
without putting a top-level ``baselines`` or ``training`` package into site-packages."""

from __future__ import annotations

import json
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def run(cmd: list[str], cwd: Path, timeout: int = 600) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def test_wheel_in_a_fresh_venv(tmp_path):
    wheels = tmp_path / "wheels"
    built = run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels),
                 str(ROOT)], tmp_path)  # fmt: skip
    assert built.returncode == 0, built.stderr
    (wheel,) = wheels.glob("uavsurv-*.whl")
    env = tmp_path / "venv"
    venv.create(env, with_pip=True)
    bin_dir = env / "bin"
    installed = run([str(bin_dir / "pip"), "install", "-q", f"{wheel}[eval]"], tmp_path)
    assert installed.returncode == 0, installed.stderr
    work = tmp_path / "elsewhere"
    work.mkdir()
    argv = ["--algos", "random,US", "--runs", "2", "--grid", "4x5", "--out", "results"]
    out = run([str(bin_dir / "uavsurv-evaluate"), *argv, "--no-progress", "--no-plot"], work)
    assert out.returncode == 0, out.stderr
    summary = json.loads((work / "results" / "evaluate.json").read_text())
    assert [s["label"] for s in summary["summaries"]] == ["random", "US"]
    # the recorded command is one that runs outside a checkout
    assert summary["command"].startswith("uavsurv-evaluate --algos random,US "), summary
    assert (bin_dir / "uavsurv-train").is_file() and (bin_dir / "uavsurv-rllib").is_file()
    assert run([str(bin_dir / "uavsurv-reproduce"), "--help"], work).returncode == 0
    # no top-level `baselines`/`training` in site-packages: other projects use those names
    for name in ("baselines", "training"):
        probe = run([str(bin_dir / "python"), "-c", f"import {name}"], work)
        assert probe.returncode != 0 and "No module named" in probe.stderr
    api = run([str(bin_dir / "python"), "-c", "from uavsurv.baselines import make_policy; "
               "print(make_policy('DDI').name)"], work)  # fmt: skip
    assert api.stdout.strip() == "DDI", api.stderr
    _installed_commands(bin_dir, work)


def _installed_commands(bin_dir: Path, work: Path) -> None:
    """What the installed commands say and write outside a checkout."""
    helped = run([str(bin_dir / "uavsurv-evaluate"), "--help"], work)
    assert helped.returncode == 0 and helped.stdout.startswith("usage: uavsurv-evaluate")
    assert "python -m baselines" not in helped.stdout
    # configs shipped in the wheel, by name (needs no torch: --list-configs reads the files)
    listed = run([str(bin_dir / "uavsurv-train"), "--list-configs"], work)
    assert listed.returncode == 0, listed.stderr
    assert "search_fast" in listed.stdout and "search" in listed.stdout.split()
    # the reproduction's default output is a neutral folder of the current one
    repro = run([str(bin_dir / "uavsurv-reproduce"), "fig4_7", "--runs", "1", "--jobs", "1"],
                work)  # fmt: skip
    assert repro.returncode == 0, repro.stderr
    assert (work / "results" / "reproduction").is_dir() and not (work / "docs").exists()
    # a planner on an env built with the defaults: the error names the way in
    probe = ("from uavsurv.baselines import make_policy; from uavsurv_envs import search_v0\n"
             "p = make_policy('DDI')\n"
             "try:\n    p.check_env(search_v0.parallel_env())\n"
             "except ValueError as e:\n    print(e)\n"
             "env = search_v0.parallel_env(**p.env_kwargs({'n_uavs': 3})); p.check_env(env)\n"
             "print('ok')")  # fmt: skip
    checked = run([str(bin_dir / "python"), "-c", probe], work)
    assert checked.returncode == 0, checked.stderr
    assert "policy.env_kwargs(your_kwargs)" in checked.stdout and checked.stdout.endswith("ok\n")
