"""Renderer of the cooperative search: a numpy ``rgb_array`` frame, shown in a window for
``render_mode="human"``. Separate from the dynamics; reads the core's arrays only."""

from __future__ import annotations

import numpy as np

from uavsurv_envs._core import render as draw
from uavsurv_envs.search.core import SearchCore

GRID = np.array([200, 200, 200], dtype=np.uint8)
TARGET = np.array([20, 20, 20], dtype=np.uint8)
DECLARED = np.array([0, 170, 0], dtype=np.uint8)
STATION = np.array([90, 90, 90], dtype=np.uint8)
LINK = np.array([60, 60, 220], dtype=np.uint8)


class SearchRenderer:
    """Draws episode ``0`` of a :class:`SearchCore`.

    The frame shows the occupancy map of one holder (``render_map``) as a heat map (white
    P = 0, orange 0.5, dark red 1), the true targets (black crosses), cells declared by the team
    (green outline), the ground station (grey square), communication links of this step (blue
    lines) and the UAVs (coloured discs, ``uav_i`` in colour ``i``).
    """

    def __init__(self, core: SearchCore, render_map: str) -> None:
        self.core = core
        rows, cols = core.rows, core.cols
        self.cell = int(max(6, min(48, 640 // max(rows, cols))))
        self.holder = (
            core.n_uavs if render_map == "ground_station" else int(render_map.split("_")[1])
        )
        self.window: draw.HumanWindow | None = None

    def frame(self) -> np.ndarray:
        core, s = self.core, self.cell
        rows, cols = core.rows, core.cols
        prob = core.probabilities()[0, self.holder].reshape(rows, cols)
        heat = draw.heat_colours(prob)  # (rows, cols, 3)
        frame = np.repeat(np.repeat(heat, s, axis=0), s, axis=1)
        frame[::s, :] = GRID
        frame[:, ::s] = GRID
        declared = core.team_declared[0].reshape(rows, cols)
        for r, c in zip(*np.nonzero(declared), strict=True):
            draw.draw_rect_outline(
                frame, r * s, c * s, (r + 1) * s, (c + 1) * s, DECLARED, max(1, s // 10)
            )
        for k in np.flatnonzero(core.targets[0]):
            r, c = divmod(int(k), cols)
            draw.draw_cross(frame, ((r + 0.5) * s, (c + 0.5) * s), s * 0.3, TARGET, max(1, s // 12))
        if core.gs_cell >= 0:
            r, c = divmod(core.gs_cell, cols)
            draw.draw_rect_outline(
                frame,
                r * s + 1,
                c * s + 1,
                (r + 1) * s - 1,
                (c + 1) * s - 1,
                STATION,
                max(2, s // 8),
            )
        centres = [((k // cols + 0.5) * s, (k % cols + 0.5) * s) for k in core.pos[0].tolist()]
        if core.gs_cell >= 0:
            centres.append(((core.gs_cell // cols + 0.5) * s, (core.gs_cell % cols + 0.5) * s))
        links = core.links[0]
        for h, u in zip(*np.nonzero(np.triu(links, 1)), strict=True):
            draw.draw_line(frame, centres[h], centres[u], LINK, max(1, s // 16))
        offsets = _offsets(core.n_uavs, s)
        for i, (rc, cc) in enumerate(centres[: core.n_uavs]):
            dr, dc = offsets[i]
            draw.draw_disc(frame, (rc + dr, cc + dc), max(2.0, s * 0.22), draw.agent_colour(i))
        return frame

    def show(self) -> None:
        if self.window is None:
            self.window = draw.HumanWindow("uavsurv search")
        self.window.show(self.frame())

    def close(self) -> None:
        if self.window is not None:
            self.window.close()
            self.window = None


def _offsets(n: int, s: int) -> list[tuple[float, float]]:
    """Small offsets so that UAVs sharing a cell stay visible."""
    if n == 1:
        return [(0.0, 0.0)]
    angles = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    radius = s * 0.18
    return [(float(radius * np.sin(a)), float(radius * np.cos(a))) for a in angles]
