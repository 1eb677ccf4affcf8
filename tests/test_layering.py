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


PACKAGES = ("uavsurv_envs", "baselines", "training")
MAX_MODULE_LINES = 600
"""The longest a module may grow before it is split along its seams (one concern a module)."""


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(root: Path = ROOT, packages: tuple[str, ...] = PACKAGES) -> dict[str, set[str]]:
    """Module -> the project's modules it imports (lazy imports inside functions included).

    ``from pkg import name`` counts as an import of ``pkg.name`` where that is a module and of
    ``pkg`` (its ``__init__``) otherwise; ``uavsurv.x`` (the wheel's alias) counts as ``x``."""
    files = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            files[_module_name(path, root)] = path
    graph: dict[str, set[str]] = {name: set() for name in files}
    for name, path in files.items():
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = name.split(".") if is_package else name.split(".")[:-1]
                    base = base[: len(base) - node.level + 1]
                    module = ".".join(base + ([node.module] if node.module else []))
                else:
                    module = node.module or ""
                subs = [f"{module}.{a.name}" for a in node.names if f"{module}.{a.name}" in files]
                targets = subs if len(subs) == len(node.names) else [module, *subs]
            else:
                continue
            for target in targets:
                target = target.removeprefix("uavsurv.")
                if target in files and target != name:
                    graph[name].add(target)
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in sorted(graph[node]):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                other = stack.pop()
                on_stack.discard(other)
                component.append(other)
                if other == node:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return cycles


def test_no_import_cycle():
    cycles = import_cycles(import_graph())
    assert not cycles, f"import cycles (lazy imports included): {cycles}"


def test_the_cycle_finder_sees_a_lazy_cycle_through_a_package(tmp_path):
    pkg = tmp_path / "baselines"
    (pkg / "policies").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "base.py").write_text("def load():\n    from .policies import sweep\n")
    (pkg / "policies" / "__init__.py").write_text("")
    (pkg / "policies" / "sweep.py").write_text("from ..base import Policy\n")
    (pkg / "policies" / "leaf.py").write_text("from . import sweep\nimport numpy\n")
    graph = import_graph(tmp_path, ("baselines",))
    assert graph["baselines.policies.leaf"] == {"baselines.policies.sweep"}
    assert import_cycles(graph) == [["baselines.base", "baselines.policies.sweep"]]
    (pkg / "base.py").write_text("Policy = object\n")
    assert import_cycles(import_graph(tmp_path, ("baselines",))) == []


def test_no_module_over_the_size_limit():
    long = {}
    for package in (*PACKAGES, "tests", "benchmarks"):
        for path in sorted((ROOT / package).rglob("*.py")):
            n = len(path.read_text(encoding="utf-8").splitlines())
            if n > MAX_MODULE_LINES:
                long[str(path.relative_to(ROOT))] = n
    assert not long, f"modules over {MAX_MODULE_LINES} lines (split them on their seams): {long}"


def test_every_package_folder_is_in_the_wheel():
    """``[tool.setuptools] packages`` lists every folder with an ``__init__.py`` (a package
    split into a folder would be missing from the wheel, and the import would fail there only);
    the toolkit's folders under the ``uavsurv`` namespace."""
    import tomllib

    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    folders = set()
    for package in PACKAGES:
        for init in (ROOT / package).rglob("__init__.py"):
            name = _module_name(init, ROOT)
            folders.add(name if package == "uavsurv_envs" else f"uavsurv.{name}")
    assert folders == listed, {
        "missing": sorted(folders - listed),
        "extra": sorted(listed - folders),
    }
