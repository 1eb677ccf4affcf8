"""One set of modules under two names: ``baselines`` (a checkout's root) and
``uavsurv.baselines`` (installed).

The toolkit is installed as ``uavsurv.baselines`` and ``uavsurv.training`` so that a wheel
never puts a top-level ``baselines`` or ``training`` package into site-packages (other
projects use those names). From a checkout's root, ``python -m baselines.evaluate`` and
``import baselines`` find the same files as the top-level package ``baselines``; the package
then replaces itself by the installed one and :class:`Alias` makes every ``baselines.X`` the
module ``uavsurv.baselines.X``, so each file is one module (one policy registry) under both
names. Without an installation (no ``uavsurv.baselines``) nothing is aliased and the
top-level package works on its own.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from types import ModuleType
from typing import Any


class Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Import ``alias.X`` as the existing module ``target.X``."""

    def __init__(self, alias: str, target: str) -> None:
        self.alias, self.target = alias, target

    def _real(self, fullname: str) -> str:
        return self.target + fullname[len(self.alias) :]

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> Any:
        if not fullname.startswith(self.alias + "."):
            return None
        real = importlib.util.find_spec(self._real(fullname))
        if real is None:
            return None
        # The target's origin: runpy makes it sys.argv[0] and __file__ of ``python -m alias.X``
        # (None without it, which Ray's driver and others cannot take).
        return importlib.util.spec_from_loader(
            fullname, self, origin=real.origin,
            is_package=real.submodule_search_locations is not None,
        )  # fmt: skip

    def create_module(self, spec: Any) -> ModuleType:
        return importlib.import_module(self._real(spec.name))

    def exec_module(self, module: ModuleType) -> None:
        """Nothing: the module is the target's, already executed."""

    def get_code(self, fullname: str) -> Any:
        """The target's code (``python -m alias.X`` runs it)."""
        real = self._real(fullname)
        return importlib.util.find_spec(real).loader.get_code(real)

    def is_package(self, fullname: str) -> bool:
        return importlib.util.find_spec(self._real(fullname)).submodule_search_locations is not None


def alias_to_installed(alias: str, target: str) -> None:
    """If ``target`` is installed, make ``alias`` (being imported) and its submodules be it."""
    try:
        installed = importlib.import_module(target)
    except ImportError:
        return
    if not any(isinstance(f, Alias) and f.alias == alias for f in sys.meta_path):
        sys.meta_path.insert(0, Alias(alias, target))
    sys.modules[alias] = installed


def command_name(module: str, script: str | None = None) -> str:
    """How to run the checkout module ``module`` (``"baselines.evaluate"``) where it is
    installed: its console script ``script`` (``"uavsurv-evaluate"``) or ``python -m
    uavsurv.<module>``, names that work outside a checkout; ``python -m <module>`` only when
    uavsurv is not installed (a bare checkout, where the top-level package is the only one).
    For ``--help``'s usage line and the ``command`` recorded with results."""
    try:
        installed = importlib.util.find_spec(f"uavsurv.{module.split('.')[0]}") is not None
    except ImportError:  # no package uavsurv at all
        installed = False
    if not installed:
        return f"python -m {module}"
    return script or f"python -m uavsurv.{module}"
