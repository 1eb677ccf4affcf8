"""Write the envs' typed constructor signatures from their parameter tables.

Each env's arguments are defined once, in its ``PARAMS`` (:mod:`uavsurv_envs._core.params`);
at run time the constructors take ``**kwargs`` (validated, with did-you-mean errors) and carry
the signature ``params.signature(PARAMS)``. IDEs and type checkers read the source instead, so
the constructors also have an explicit signature in an ``if TYPE_CHECKING:`` block between two
marker lines::

    # <signature search>: from PARAMS by `python -m uavsurv_envs._core.stubs`
    ...
    # </signature>

``python -m uavsurv_envs._core.stubs`` rewrites every marked block; ``--check`` only lists the stale
ones (exit status 1). ``tests/envs/test_signatures.py`` checks that the written signatures are
the ones the tables give.
"""

from __future__ import annotations
import __future__

import argparse
import ast
import json
import math
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uavsurv_envs._core.params import DEFAULT_KERNEL, Param

ROOT = Path(__file__).resolve().parents[2]  # the repository (or site-packages)

ANNOTATIONS = {"array (L, W) of bool | None": "ArrayLike | None"}
"""Annotations of the parameter tables' types that are prose, not Python (``ArrayLike`` is
``numpy.typing.ArrayLike``)."""


@dataclass(frozen=True)
class Target:
    """One marked block of an env module.

    Attributes:
        path: the source file, relative to the repository root.
        env: ``"search"`` or ``"observation"``, whose ``PARAMS`` the block lists.
        kind: ``"signature"``: the constructor's ``def __init__(self, *, name: type = default,
            ...) -> None: ...``; ``"arguments"``: the ``TypedDict`` of the arguments (no
            defaults), for the constructors that forward them (``**env_kwargs:
            Unpack[SearchArguments]``: the vector and TorchRL envs).
    """

    path: str
    env: str
    kind: str

    @property
    def name(self) -> str:
        return f"{self.env} {self.kind}"

    @property
    def typed_dict(self) -> str:
        """The name of the ``TypedDict`` of an ``"arguments"`` block."""
        return f"{self.env.capitalize()}Arguments"


TARGETS = (
    Target("uavsurv_envs/search/env.py", "search", "signature"),
    Target("uavsurv_envs/search/env.py", "search", "arguments"),
    Target("uavsurv_envs/multiscale/env.py", "observation", "signature"),
    Target("uavsurv_envs/multiscale/env.py", "observation", "arguments"),
)
"""Every marked block (``search_v0``'s and ``observation_v0``'s ``parallel_env``, ``env`` and
``raw_env`` take the env's signature with :func:`uavsurv_envs._core.signature.same_signature`)."""


DOC_MODULES = {"search": "search_v0", "observation": "observation_v0"}
"""The module that documents each env's arguments (the stubs' docstrings name it)."""


def env_params(env: str) -> tuple[Param, ...]:
    """The parameter table of ``env``."""
    if env == "search":
        from uavsurv_envs.search.config import PARAMS
    else:
        from uavsurv_envs.multiscale.config import PARAMS
    return PARAMS


def annotation(param: Param) -> str:
    """The Python annotation of a parameter: its table's type, or :data:`ANNOTATIONS`'s."""
    return ANNOTATIONS.get(param.type, param.type)


def default_source(param: Param) -> str:
    """The source of a parameter's default (``math.inf``, ``DEFAULT_KERNEL`` by name)."""
    value = param.default
    if param.name == "kernel" and value == DEFAULT_KERNEL:
        return "DEFAULT_KERNEL"
    if isinstance(value, float) and math.isinf(value):
        return "math.inf" if value > 0 else "-math.inf"
    text = _literal(value)
    if ast.literal_eval(text) != value:
        raise ValueError(f"no source for the default of {param.name}: {text}")
    return text


def _literal(value: Any) -> str:
    """``repr(value)`` with strings in double quotes (ruff format's style)."""
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, tuple):
        items = [_literal(v) for v in value]
        return f"({items[0]},)" if len(items) == 1 else f"({', '.join(items)})"
    if isinstance(value, list):
        return f"[{', '.join(_literal(v) for v in value)}]"
    return repr(value)


def block(target: Target, params: Sequence[Param], indent: str) -> list[str]:
    """The lines of a marked block (without the markers)."""
    inner = indent + " " * 4
    if target.kind == "arguments":
        return [
            f"{indent}class {target.typed_dict}(TypedDict, total=False):",
            f'{inner}"""The keyword arguments of the {target.env} env (types only; defaults and'
            " docs: ``PARAMS``),",
            f'{inner}for ``**kwargs: Unpack[{target.typed_dict}]``."""',
            "",
            *(f"{inner}{p.name}: {annotation(p)}" for p in params),
            *[""] * (1 if indent else 2),  # ruff format's blank lines after a class
        ]
    lines = [f"{indent}def __init__(", f"{inner}self,", f"{inner}*,"]
    lines += [f"{inner}{p.name}: {annotation(p)} = {default_source(p)}," for p in params]
    lines.append(f"{indent}) -> None:")
    lines.append(f'{inner}"""Build the env; the arguments are documented in '
                 f':mod:`uavsurv_envs.{DOC_MODULES[target.env]}`."""')  # fmt: skip
    return [*lines, ""]  # ruff format's blank line after a definition


def _marker(target: Target) -> re.Pattern[str]:
    return re.compile(
        rf"^(?P<indent>[ ]*)# <{target.kind} {re.escape(target.env)}>.*\n"
        r"(?P<body>(?:.*\n)*?)"
        rf"(?P=indent)# </{target.kind}>$",
        re.M,
    )


def rewrite(text: str, target: Target) -> str:
    """``text`` with ``target``'s marked block written anew."""
    matches = list(_marker(target).finditer(text))
    if len(matches) != 1:
        raise ValueError(f"{target.path}: {len(matches)} blocks '# <{target.name}>'")
    match = matches[0]
    indent = match["indent"]
    stub = block(target, env_params(target.env), indent)
    start = match.start("body")
    return text[:start] + "\n".join(stub) + "\n" + text[match.end("body") :]


def written(targets: Sequence[Target] = TARGETS) -> dict[str, tuple[str, str]]:
    """``{path: (current text, text with its blocks rewritten)}``."""
    out: dict[str, tuple[str, str]] = {}
    for target in targets:
        if target.path not in out:
            text = (ROOT / target.path).read_text()
            out[target.path] = (text, text)
        current, new = out[target.path]
        out[target.path] = (current, rewrite(new, target))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="list stale blocks, write nothing")
    args = parser.parse_args(argv)
    stale = [path for path, (old, new) in written().items() if old != new]
    if args.check:
        for path in stale:
            print(f"{path}: stale signature (run python -m uavsurv_envs._core.stubs)")
        return int(bool(stale))
    for path, (_, new) in written().items():
        if path in stale:
            (ROOT / path).write_text(new)
            print(f"wrote {path}")
    return 0


def compiled(target: Target, namespace: dict[str, Any]) -> Any:
    """What ``target``'s block defines (the ``__init__`` stub, or the ``TypedDict``), compiled
    as written in the file, in ``namespace`` (the module's globals): what a type checker sees."""
    text = (ROOT / target.path).read_text()
    match = _marker(target).search(text)
    if match is None:
        raise ValueError(f"{target.path}: no block '# <{target.name}>'")
    source = "\n".join(line[len(match["indent"]) :] for line in match["body"].splitlines())
    flags = __future__.annotations.compiler_flag
    code = compile(source, target.path, "exec", flags=flags, dont_inherit=True)
    scope: dict[str, Any] = {}
    exec(code, dict(namespace), scope)
    return scope["__init__" if target.kind == "signature" else target.typed_dict]


if __name__ == "__main__":
    sys.exit(main())
