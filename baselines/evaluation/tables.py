"""Plain-text tables of the evaluation's summaries.

Each table ends with a footer that names its intervals (:data:`SEARCH_FOOTER`,
:data:`OBSERVATION_FOOTER`): means with a 95 % Student-t interval (``mean ± half-width``), rates
with a 95 % Wilson score interval (``rate [low, high]``, asymmetric, not empty at 0 %).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from .stats import percent_gain

__all__ = [
    "OBSERVATION_FOOTER",
    "SEARCH_FOOTER",
    "format_table",
    "observation_table",
    "search_table",
]

SEARCH_FOOTER = "means: 95 % Student-t; rates: 95 % Wilson score"
"""The last line of :func:`search_table`: how its intervals are computed."""

OBSERVATION_FOOTER = "means: 95 % Student-t"
"""The last line of :func:`observation_table`."""


def _fmt_time(summary: Mapping[str, Any]) -> str:
    ci = summary.get("time_ci95", math.nan)
    ci_text = "n/a" if not math.isfinite(ci) else f"{ci:.1f}"
    return f"{summary['mean_time']:.1f} ± {ci_text}"


def _fmt_rate(summary: Mapping[str, Any]) -> str:
    """``e`` in percent with its Wilson interval, ``"5.0% [2.2, 11.2]"`` (without the bounds
    for summaries that do not have them, e.g. from before they were recorded)."""
    text = f"{100 * summary['error_rate']:.1f}%"
    low, high = summary.get("error_ci95_low"), summary.get("error_ci95_high")
    if low is None or high is None:
        return text
    return f"{text} [{100 * low:.1f}, {100 * high:.1f}]"


def format_table(rows: Sequence[Sequence[Any]], header: Sequence[str]) -> str:
    """A plain-text table with right-aligned columns (the first left-aligned)."""
    cells = [[str(h) for h in header]] + [[str(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]

    def line(row: Sequence[str]) -> str:
        pairs = enumerate(zip(row, widths, strict=True))
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in pairs)

    out = [line(cells[0]), "  ".join("-" * w for w in widths)]
    out.extend(line(r) for r in cells[1:])
    return "\n".join(out)


def search_table(summaries: Sequence[Mapping[str, Any]], reference: str | None) -> str:
    """The comparison table: algorithm, A, T ± 95% CI, e [95% CI], FDR, gain over ``reference``,
    truncated share, solver; the last line is :data:`SEARCH_FOOTER`."""
    ref_time = {
        s["n_uavs"]: s["mean_time"] for s in summaries if reference and s["label"] == reference
    }
    rows = []
    for s in summaries:
        gain = percent_gain(ref_time.get(s["n_uavs"], math.nan), s["mean_time"])
        rows.append(
            [
                s["label"],
                s["n_uavs"],
                _fmt_time(s),
                _fmt_rate(s),
                f"{s['fdr']:.3f}",
                "n/a" if math.isnan(gain) else f"{gain:+.1f}",
                f"{100 * s['truncated_rate']:.1f}%",
                s["solver"] or "-",
            ]
        )
    header = [
        "algorithm",
        "A",
        "T ± 95% CI",
        "e [95% CI]",
        "FDR",
        "gain %",
        "trunc",
        "solver",
    ]
    return format_table(rows, header) + "\n" + SEARCH_FOOTER


def observation_table(summaries: Sequence[Mapping[str, Any]]) -> str:
    """The observation-env table: algorithm, A, g, Υ, Ψ, C (means ± 95% CI); the last line is
    :data:`OBSERVATION_FOOTER`."""

    def cell(s: Mapping[str, Any], key: str) -> str:
        ci = s.get(f"{key}_ci", math.nan)
        return f"{s[key]:.4g}" + ("" if not math.isfinite(ci) else f" ± {ci:.2g}")

    rows = [
        [s["label"], s["n_uavs"], *(cell(s, k) for k in ("g", "upsilon", "psi", "cost"))]
        for s in summaries
    ]
    header = ["algorithm", "A", "g", "Υ/(B·E)", "Ψ/(B·E)", "C"]
    return format_table(rows, header) + "\n" + OBSERVATION_FOOTER
