"""Figures of the evaluation (matplotlib, the ``eval`` extra; imported only when drawing)."""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["plot_comparison", "pyplot"]


def pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_comparison(
    summaries: Sequence[Mapping[str, Any]], path: str, env: str = "search", title: str = ""
) -> str:
    """Per algorithm against the team size A: T with 95% CI and e (search env) or g, Υ, Ψ, C
    (observation env). Writes a PNG to ``path`` (atomically) and returns ``path``.

    Long labels (algorithm specs with arguments) are wrapped; with several team sizes the
    legend sits to the right of the panels, so no curve is hidden; ``title`` (the scenario) is
    wrapped above them."""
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
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels), 3.8), squeeze=False)
    for ax, (key, ci_key, ylabel, scale) in zip(axes[0], panels, strict=True):
        for k, label in enumerate(labels):
            mine = sorted((s for s in summaries if s["label"] == label), key=lambda s: s["n_uavs"])
            xs = np.array([s["n_uavs"] for s in mine], dtype=float)
            if len(team_sizes) == 1:  # a categorical comparison: spread the points
                xs = np.array([k], dtype=float)
            ys = np.array([s[key] for s in mine]) * scale
            err = np.array([s.get(ci_key, math.nan) for s in mine], dtype=float) * scale
            err = np.where(np.isfinite(err), err, 0.0)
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
