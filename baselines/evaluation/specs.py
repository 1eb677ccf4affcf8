"""The algorithm mini-language of the evaluation: ``NAME`` or ``NAME[key=value,...]``."""

from __future__ import annotations

import ast
import inspect
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..base import make_policy

__all__ = ["AlgoSpec", "accepts", "check_names", "parse_algo", "parse_algos"]


@dataclass(frozen=True)
class AlgoSpec:
    """An algorithm as given on the command line: ``NAME`` or ``NAME[key=value,...]``.

    Attributes:
        label: the item as written (the algorithm's name in tables and plots).
        name: the :func:`~baselines.make_policy` name.
        kwargs: the policy's keyword arguments.
    """

    label: str
    name: str
    kwargs: Mapping[str, Any] = field(default_factory=dict)


def _literal(text: str) -> Any:
    """A bracket value: a Python literal where possible (``inf`` is a float), else the string."""
    lowered = text.strip().lower()
    if lowered in ("inf", "+inf", "infinity"):
        return math.inf
    if lowered in ("true", "false"):
        return lowered == "true"
    if lowered == "none":
        return None
    try:
        return ast.literal_eval(text.strip())
    except (ValueError, SyntaxError):
        return text.strip()


def _split_top_level(text: str) -> list[str]:
    """Split on commas that are not inside brackets."""
    parts, depth, current = [], 0, []
    for char in text:
        if char == "[":
            depth += 1
        elif char == "]":
            depth -= 1
            if depth < 0:
                raise ValueError(f"unbalanced ']' in {text!r}")
        if char == "," and depth == 0:
            parts.append("".join(current))
            current = []
        else:
            current.append(char)
    if depth != 0:
        raise ValueError(f"unbalanced '[' in {text!r}")
    parts.append("".join(current))
    return [p.strip() for p in parts if p.strip()]


def parse_algo(item: str) -> AlgoSpec:
    """Parse ``NAME`` or ``NAME[key=value,...]`` (see the module docstring); the keyword
    ``label`` names the row instead of the item as written (``DDI[theta_minus=0.1,label=DDI
    low]``).

    Raises:
        ValueError: malformed brackets or keyword arguments.
    """
    item = item.strip()
    if "[" not in item:
        if "]" in item or not item:
            raise ValueError(f"malformed algorithm {item!r}")
        return AlgoSpec(item, item, {})
    if not item.endswith("]") or item.index("[") == 0:
        raise ValueError(f"malformed algorithm {item!r}; expected NAME or NAME[key=value,...]")
    name, inner = item[:-1].split("[", 1)
    kwargs: dict[str, Any] = {}
    for pair in (p for p in inner.split(",") if p.strip()):
        key, sep, value = pair.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise ValueError(f"malformed keyword argument {pair!r} in {item!r}; expected key=value")
        if key in kwargs:
            raise ValueError(f"keyword argument {key!r} given twice in {item!r}")
        kwargs[key] = _literal(value)
    label = kwargs.pop("label", None)  # NAME[label=...] names the row; it is no argument
    return AlgoSpec(item if label is None else str(label), name.strip(), kwargs)


def parse_algos(items: Iterable[str]) -> list[AlgoSpec]:
    """Parse ``--algos`` items (each may hold several algorithms separated by commas).

    Raises:
        ValueError: malformed items or a label given twice.
    """
    specs = [parse_algo(part) for item in items for part in _split_top_level(item)]
    labels = [s.label for s in specs]
    duplicates = sorted({label for label in labels if labels.count(label) > 1})
    if duplicates:
        raise ValueError(f"algorithms given more than once: {duplicates}")
    if not specs:
        raise ValueError("no algorithm given")
    return specs


def accepts(name: str, parameter: str) -> bool:
    """Whether the registered policy ``name`` takes the keyword argument ``parameter``."""
    if ":" in name:  # learned models: their loader decides; global options are not passed
        return False
    policy = make_policy(name)
    return parameter in inspect.signature(type(policy).__init__).parameters


def check_names(specs: Iterable[AlgoSpec], known: Iterable[str]) -> None:
    """Refuse unknown algorithm names (saved policies ``PREFIX:PATH`` are checked by their
    loader), suggesting the closest known one, whatever its case.

    Raises:
        ValueError: one line naming the unknown algorithm and the closest names.
    """
    import difflib

    known = list(known)
    lower = {k.lower(): k for k in known}
    for spec in specs:
        if ":" in spec.name or spec.name in known:
            continue
        hint = lower.get(spec.name.lower())
        if hint is None:
            close = difflib.get_close_matches(spec.name.lower(), list(lower), n=1)
            hint = lower[close[0]] if close else None
        text = f"unknown algorithm {spec.name!r}"
        text += f" (did you mean {hint!r}?)" if hint else ""
        raise ValueError(f"{text}; available: {', '.join(known)}")
