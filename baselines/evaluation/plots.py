"""Figures of the evaluation (matplotlib, the ``eval`` extra; imported only when drawing)."""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["comparison_title", "dodge_offsets", "plot_comparison", "pyplot"]

TITLE_SKIPPED = ("scenario", "render_mode")
"""Arguments :func:`comparison_title` never lists as differences (the preset is named itself;
rendering changes no number)."""


def pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _text(value: Any) -> str:
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    if (
        isinstance(value, (tuple, list))
        and len(value) > 2
        and all(isinstance(v, (tuple, list)) for v in value)
    ):
        return f"[{len(value)} cells]"
    return repr(value) if isinstance(value, str) else str(value)


def comparison_title(env: str, shared: Mapping[str, Any], width: int = 110) -> str:
    """The figure's title: the scenario by its preset's name and only the shared arguments that
    differ from that preset (from the env's defaults without a preset).

    ``shared`` is the resolved scenario every row shares (the results JSON's ``scenario``); its
    ``scenario`` entry names the preset. Arguments the rows do not share (the team sizes, each
    algorithm's information sharing) are not in it and not in the title: the axes and the
    legend show them. ``sensors`` is left out when it is every UAV's ``(p, q)``.

    Returns:
        ``"search: scenario 'ch5', start='ground_station'"``, ``"search: scenario 'ch5'"``
        (the preset as it is), ``"search: env defaults, grid_shape=(8, 8)"``; wrapped into
        lines of ``width`` characters.

    Raises:
        ValueError: an unknown ``env`` or preset.
    """
    from .scenario import resolve

    if env not in ("search", "observation"):
        raise ValueError(f"env must be 'search' or 'observation', got {env!r}")
    preset = shared.get("scenario")
    base = resolve(env, {"scenario": preset} if preset else {})
    uniform = "sensors" in shared and all(
        tuple(pq) == (shared.get("p"), shared.get("q")) for pq in shared["sensors"]
    )
    changed = [
        f"{k}={_text(v)}"
        for k, v in shared.items()
        if k not in TITLE_SKIPPED
        and not (k == "sensors" and uniform)
        and _plain(v) != _plain(base.get(k))
    ]
    head = f"{env}: scenario {preset!r}" if preset else f"{env}: env defaults"
    return "\n".join(textwrap.wrap(", ".join([head, *changed]), width))


def _plain(value: Any) -> Any:
    """``value`` with tuples as lists (a JSON-read scenario compares equal to a resolved one)."""
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


def dodge_offsets(n_labels: int, team_sizes: Sequence[int]) -> np.ndarray:
    """Horizontal offsets of the algorithms' points at one team size, so that their error bars
    do not overlap: spread symmetrically over at most 30 % of the smallest gap between team
    sizes (one team size, or one algorithm: no offset).

    Returns:
        ``(n_labels,)`` offsets in team-size units, increasing, centred on 0.
    """
    sizes = sorted(set(team_sizes))
    if n_labels < 2 or len(sizes) < 2:
        return np.zeros(n_labels)
    gap = float(np.min(np.diff(sizes)))
    step = 0.3 * gap / (n_labels - 1)
    return (np.arange(n_labels) - (n_labels - 1) / 2.0) * step


def _errors(mine: Sequence[Mapping[str, Any]], key: str, ci_key: str, scale: float) -> np.ndarray:
    """``(2, n)`` lower and upper error-bar lengths: a rate's Wilson bounds (``<ci_key>_low``,
    ``<ci_key>_high``) where the summaries have them, else the symmetric half-width."""
    if all(f"{ci_key}_low" in s and f"{ci_key}_high" in s for s in mine):
        values = np.array([s[key] for s in mine], dtype=float)
        low = values - np.array([s[f"{ci_key}_low"] for s in mine], dtype=float)
        high = np.array([s[f"{ci_key}_high"] for s in mine], dtype=float) - values
        err = np.vstack([low, high]) * scale
    else:
        half = np.array([s.get(ci_key, math.nan) for s in mine], dtype=float) * scale
        err = np.vstack([half, half])
    return np.where(np.isfinite(err), np.maximum(err, 0.0), 0.0)


def plot_comparison(
    summaries: Sequence[Mapping[str, Any]], path: str, env: str = "search", title: str = ""
) -> str:
    """Per algorithm against the team size A: T with its 95% Student-t CI and e with its 95%
    Wilson score interval (search env) or g, Υ, Ψ, C (observation env). Writes a PNG to
    ``path`` (atomically) and returns ``path``.

    Long labels (algorithm specs with arguments) are wrapped; with several team sizes the
    algorithms' points are dodged sideways (:func:`dodge_offsets`), so that error bars do not
    hide each other, and the legend sits to the right of the panels; ``title`` (the scenario,
    :func:`comparison_title`) is wrapped above them."""
    from .io import atomic_write

    plt = pyplot()
    if env == "search":
        panels = [
            ("mean_time", "time_ci95", "mean search time T (steps)", 1.0),
            ("error_rate", "error_ci95", "error rate e (%)", 100.0),
        ]
    else:
        panels = [(k, f"{k}_ci", k, 1.0) for k in ("g", "upsilon", "psi", "cost")]
    labels = list(dict.fromkeys(s["label"] for s in summaries))
    wrapped = {label: "\n".join(textwrap.wrap(label, 28)) or label for label in labels}
    team_sizes = sorted({s["n_uavs"] for s in summaries})
    offsets = dodge_offsets(len(labels), team_sizes)
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels), 3.8), squeeze=False)
    for ax, (key, ci_key, ylabel, scale) in zip(axes[0], panels, strict=True):
        for k, label in enumerate(labels):
            mine = sorted((s for s in summaries if s["label"] == label), key=lambda s: s["n_uavs"])
            xs = np.array([s["n_uavs"] for s in mine], dtype=float) + offsets[k]
            if len(team_sizes) == 1:  # a categorical comparison: spread the points
                xs = np.array([k], dtype=float)
            ys = np.array([s[key] for s in mine]) * scale
            err = _errors(mine, key, ci_key, scale)
            ax.errorbar(xs, ys, yerr=err, marker="o", capsize=3, label=wrapped[label])
        if len(team_sizes) == 1:
            ticks = [wrapped[label] for label in labels]
            ax.set_xticks(range(len(labels)), ticks, rotation=30, ha="right", fontsize=8)
            ax.set_xlabel(f"algorithm (A = {team_sizes[0]})")
        else:
            ax.set_xticks(team_sizes)
            ax.set_xlabel("number of UAVs A")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    if len(team_sizes) > 1:
        handles, names = axes[0][-1].get_legend_handles_labels()
        fig.legend(handles, names, fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    if title:
        fig.suptitle(title, fontsize=8)
    fig.tight_layout()
    with atomic_write(path, "wb") as handle:
        fig.savefig(handle, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path
