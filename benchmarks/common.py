"""What the benchmark scripts share: the start of their command line.

Every script is run as ``python -m benchmarks.<name>``; its description is the first paragraph
of its docstring, and the options several scripts take (``--quick``, ``--seed``, ``--seconds``)
mean the same everywhere.
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np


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


def add_search_setting(parser: argparse.ArgumentParser) -> None:
    """The options that name a search setting: ``--grid``, ``--n-uavs``, ``--comm-range``,
    ``--packet-loss`` and ``--scenario`` (a preset instead of the grid); goal 1's sensor (p = 0.9,
    q = 0.2), one target, BU merging, starting at the ground station."""
    parser.add_argument("--grid", default="8x8", help="rows x columns (8x8)")
    parser.add_argument("--n-uavs", type=int, default=2, help="the team size A (2)")
    parser.add_argument("--comm-range", type=float, default=None,
                        help="communication range in cells (the env's or preset's)")  # fmt: skip
    parser.add_argument("--packet-loss", type=float, default=None,
                        help="probability that a link fails in a step (the env's)")  # fmt: skip
    parser.add_argument("--scenario", default=None, help="a preset, e.g. fig5_6")


def search_setting(args: argparse.Namespace, parser: argparse.ArgumentParser) -> dict:
    """The search env's keyword arguments of the options of :func:`add_search_setting`."""
    link = {k: v for k, v in (("comm_range", args.comm_range),
                              ("packet_loss", args.packet_loss)) if v is not None}  # fmt: skip
    if args.scenario:  # the preset's values, the team size and the UAVs' links
        return {"scenario": args.scenario, "n_uavs": args.n_uavs, "merge": "bu",
                "comm_topology": "uav", **link}  # fmt: skip
    try:
        rows, cols = (int(v) for v in args.grid.lower().split("x"))
    except ValueError:
        parser.error(f"--grid must be ROWSxCOLS, e.g. 12x12; got {args.grid!r}")
    return {"grid_shape": (rows, cols), "n_uavs": args.n_uavs, "n_targets": 1, "p": 0.9,
            "q": 0.2, "merge": "bu", "comm_topology": "uav", "start": "ground_station",
            **link}  # fmt: skip


def describe_setting(args: argparse.Namespace) -> str:
    """A one-line name of the setting of :func:`add_search_setting`'s options."""
    where = f"scenario {args.scenario}" if args.scenario else args.grid
    out = f"{where}, A = {args.n_uavs}"
    if args.comm_range is not None:
        out += f", r = {args.comm_range:g}"
    if args.packet_loss is not None:
        out += f", packet loss {args.packet_loss:g}"
    return out


def print_policy_rows(
    parser: argparse.ArgumentParser, algos: list[str], measure: Callable[[str], dict]
) -> None:
    """One line ``algo: name value, ...`` per policy of ``measure(algo)``'s figures; a policy or
    setting the measure refuses (``ValueError``) ends the command with its message."""
    for algo in algos:
        try:
            stats = measure(algo)
        except ValueError as exc:
            parser.error(str(exc))
        print(f"{algo}: " + ", ".join(f"{k} {v:.3f}" for k, v in stats.items()))


def make_search_policy(algo: Any) -> Any:
    """The policy of an ``--algos`` string (``"DDI"``, ``"mappo:DIR[deterministic=False]"``),
    or ``algo`` itself when it is already a policy object of the baselines' interface."""
    if not isinstance(algo, str):
        return algo
    from baselines.base import EnvShiftWarning, make_policy
    from baselines.evaluation.specs import parse_algo

    spec = parse_algo(algo)
    with warnings.catch_warnings():  # a learned policy off its training env, on purpose
        warnings.simplefilter("ignore", EnvShiftWarning)
        return make_policy(spec.name, **spec.kwargs)


def search_policy_env(algo: Any, env_kwargs: dict, episodes: Any) -> tuple[Any, Any]:
    """``(policy, env)``: :func:`make_search_policy` of ``algo`` and the search ParallelEnv of
    ``env_kwargs`` with the policy's requirements, for ``episodes`` episodes.

    Raises:
        ValueError: ``episodes`` is not an integer >= 1, or the policy refuses the setting.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int | np.integer) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    from baselines.base import EnvShiftWarning
    from uavsurv_envs import search_v0

    policy = make_search_policy(algo)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EnvShiftWarning)
        return policy, search_v0.parallel_env(**policy.env_kwargs(env_kwargs))
