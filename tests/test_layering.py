"""Dependencies point one way: ``uavsurv_envs`` <- ``baselines`` <- ``training``.

Every import statement of every module (also the lazy ones inside functions) is read from the
source, so a cycle cannot hide behind a function-level import."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# package folder -> the top-level names its modules must never import
FORBIDDEN = {
    "uavsurv_envs": {"baselines", "training", "uavsurv"},
    "baselines": {"training", "uavsurv"},
}


def _imported(path: Path, package: str, root: Path = ROOT) -> set[str]:
    """The top-level package of every import in ``path`` (relative ones resolved)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    depth = len(path.relative_to(root).parts) - 1  # folders below the repository root
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                names.add((node.module or "").split(".")[0])
            elif node.level > depth:  # climbs out of the package: ..training from baselines/x
                names.add((node.module or "").split(".")[0])
            else:
                names.add(package)
    return names


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_import_against_the_direction(package):
    bad = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        found = _imported(path, package) & FORBIDDEN[package]
        if found:
            bad[str(path.relative_to(ROOT))] = sorted(found)
    assert not bad, f"imports against uavsurv_envs <- baselines <- training: {bad}"


def test_the_checker_sees_lazy_and_relative_imports(tmp_path):
    probe = tmp_path / "baselines" / "policies" / "probe.py"
    probe.parent.mkdir(parents=True)
    probe.write_text("def f():\n    from ...training import policy\n    from . import common\n")
    assert _imported(probe, "baselines", tmp_path) == {"training", "baselines"}
    probe.write_text("import numpy\n\n\ndef f():\n    import training.train\n")
    assert _imported(probe, "baselines", tmp_path) == {"numpy", "training"}


def test_python_dash_m_of_an_aliased_module_has_its_file_as_argv0(tmp_path):
    """``python -m baselines.evaluate`` from a checkout runs the installed
    ``uavsurv.baselines.evaluate`` through the alias; runpy takes sys.argv[0] and __file__ from
    the alias's spec, which carries the target's origin (None before: Ray's driver failed)."""
    import subprocess
    import sys

    code = ("import importlib.util, baselines; "
            "s = importlib.util.find_spec('baselines.evaluate'); print(s.origin)")  # fmt: skip
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True,
                         check=True).stdout.strip()  # fmt: skip
    assert out.endswith("evaluate.py") and Path(out).is_file(), out
