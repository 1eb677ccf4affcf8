"""What the benchmark scripts share: the start of their command line.

Every script is run as ``python -m benchmarks.<name>``; its description is the first paragraph
of its docstring, and the options several scripts take (``--quick``, ``--seed``, ``--seconds``)
mean the same everywhere.
"""

from __future__ import annotations

import argparse


def parser(
    doc: str | None,
    *,
    quick: str | None = None,
    seed: bool = False,
    seconds: float | None = None,
    prog: str | None = None,
) -> argparse.ArgumentParser:
    """An argument parser described by ``doc``'s first paragraph, with the common options asked
    for: ``quick`` (the help of ``--quick``, a short run), ``seed`` (``--seed``, default 0),
    ``seconds`` (the default of ``--seconds``, the time of each measurement)."""
    out = argparse.ArgumentParser(prog=prog, description=(doc or "").split("\n\n")[0])
    if quick is not None:
        out.add_argument("--quick", action="store_true", help=quick)
    if seed:
        out.add_argument("--seed", type=int, default=0, help="the random seed (0)")
    if seconds is not None:
        out.add_argument("--seconds", type=float, default=seconds,
                         help=f"per measurement ({seconds:g})")  # fmt: skip
    return out
