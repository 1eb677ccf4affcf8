"""Renderer of the cooperative search: a numpy ``rgb_array`` frame, shown in a window for
``render_mode="human"``. Separate from the dynamics; reads the core's arrays only."""

from __future__ import annotations

import numpy as np

from uavsurv_envs._core import render as draw
from uavsurv_envs._core.names import agent_name
from uavsurv_envs.search.core import SearchCore


def _rgb(red: int, green: int, blue: int) -> np.ndarray:
    return np.array([red, green, blue], dtype=np.uint8)


GRID, TARGET, DECLARED = _rgb(200, 200, 200), _rgb(20, 20, 20), _rgb(0, 170, 0)
STATION, LINK, OUTSIDE = _rgb(90, 90, 90), _rgb(60, 60, 220), _rgb(25, 25, 25)
NO_FLY, NO_FLY_HATCH = _rgb(75, 75, 75), _rgb(215, 50, 50)  # a no-fly cell: fill, hatch
OCCLUDED, OCCLUDED_HATCH = _rgb(40, 150, 60), _rgb(20, 105, 40)  # an occluded cell
PANEL, TEXT = _rgb(246, 246, 246), _rgb(30, 30, 30)
OCCLUDED_ALPHA = 0.35
MIN_MARKER_PX = draw.MIN_MARKER_PX
"""The least size in pixels of the marks of things, whatever the grid: a UAV's disc (or X) and a
target's cross are at least this wide (at least 1 % of the map's longer side, if more), the
ground station's square 1.6 times it. Marks scale with the cell, 0.44 of it for a UAV; the floor
binds from 26 x 26 cells (a 50 x 50 grid has 12-pixel cells)."""


class SearchRenderer:
    """Draws episode ``slot`` (the env's batch of one: 0) of a :class:`SearchCore`.

    The map (left) shows the occupancy map of one holder (``render_map``) as a heat map (white
    P = 0, orange 0.5, dark red 1), the true targets (black crosses), cells declared by the team
    (green outline), the ground station (grey square), communication links of this step (blue
    lines) and the UAVs (coloured discs, ``uav_i`` in colour ``i``; a lost UAV is an X at the
    cell where it was lost). With the missions' features: cells outside ``region_mask`` are
    near-black, ``no_fly_cells`` dark grey hatched in red, ``occluded_cells`` tinted and
    hatched in green. The marks of UAVs, targets and the ground station scale with the cell but
    are never smaller than :data:`MIN_MARKER_PX` (``marker``: that floor for this grid, at
    least 1 % of the map's longer side), so on large grids they outgrow their cell, centred
    on it.

    With ``legend`` (default) a panel on the right gives the step (``t = 17``), whose map is
    shown, a key of every kind of mark drawn, and each UAV's battery (``flight_time``) as a
    gauge and ``remaining/flight_time``, or the step it was lost at. The frame's size is fixed
    for a renderer (the map's cells keep their pixels: cell ``(r, c)`` is rows
    ``[r * cell, (r + 1) * cell)`` and columns ``[c * cell, (c + 1) * cell)``).
    """

    def __init__(
        self, core: SearchCore, render_map: str, legend: bool = True, slot: int = 0
    ) -> None:
        self.core = core
        self.slot = int(slot)
        self.legend = bool(legend)
        cfg = core.config
        rows, cols = core.rows, core.cols
        self.cell = s = int(max(6, min(48, 640 // max(rows, cols))))
        self.holder = (
            core.n_uavs if render_map == "ground_station" else int(render_map.split("_")[1])
        )
        self.render_map = render_map
        self.window: draw.HumanWindow | None = None
        self.map_shape = (rows * s, cols * s)
        # Cells that cannot be entered: outside the region, or no-fly inside it.
        outside = np.zeros(rows * cols, dtype=bool)
        if cfg.region_mask is not None:
            outside = ~np.array(cfg.region_mask, dtype=np.bool_).reshape(-1)
        no_fly = ~np.asarray(core.enterable, dtype=np.bool_) & ~outside
        occluded = np.asarray(core.occluded, dtype=np.bool_)
        self.kinds = {"outside": outside.any(), "no_fly": no_fly.any(), "occluded": occluded.any()}
        hatch_w = max(1, s // 12)
        self._outside_px = self._pixels(outside)
        self._no_fly_px = self._pixels(no_fly)
        self._no_fly_hatch = self._no_fly_px & draw.hatch_mask(
            self.map_shape, max(4, s // 4), hatch_w
        )
        self._occ_px = self._pixels(occluded)
        self._occ_hatch = self._occ_px & draw.hatch_mask(
            self.map_shape, max(4, s // 3), hatch_w, anti=True
        )
        self.scale = 2 if self.map_shape[0] >= 200 else 1
        # The floor of the marks' size (pixels), and a UAV disc's radius: 0.22 of the cell, or
        # the floor's half and half a pixel (a disc at a sub-pixel centre spans 2r - 1 pixels).
        self.marker = max(MIN_MARKER_PX, round(0.01 * max(self.map_shape)))
        self.uav_radius = max(s * 0.22, (self.marker + 1) / 2)
        self._entries = self._legend_entries() if self.legend else []
        self.shape = self._frame_shape()

    # ------------------------------------------------------------------ geometry
    def _pixels(self, cells: np.ndarray) -> np.ndarray:
        """``(C,)`` bool cells as an ``(H, W)`` bool mask of the map's pixels."""
        grid = cells.reshape(self.core.rows, self.core.cols)
        return np.repeat(np.repeat(grid, self.cell, axis=0), self.cell, axis=1)

    def _uav_label(self, i: int, lost_at: int, battery: float | None) -> str:
        if lost_at > 0:
            return f"{agent_name(i)} lost t={lost_at}"
        if battery is None:
            return agent_name(i)
        return f"{agent_name(i)} {_number(battery)}/{self.core.config.flight_time}"

    def _legend_entries(self) -> list[tuple[str, object]]:
        """The static rows of the key: ``(label, swatch)``."""
        core, cfg, u = self.core, self.core.config, self.scale
        entries: list[tuple[str, object]] = [
            ("P(target) 0 -> 1", _heat_swatch),
            ("target", lambda f, r0, c0, r1, c1: draw.draw_cross(
                f, ((r0 + r1) / 2, (c0 + c1) / 2), (r1 - r0) * 0.3, TARGET, u)),
            ("declared cell", lambda f, r0, c0, r1, c1: draw.draw_rect_outline(
                f, r0, c0, r1, c1, DECLARED, max(1, u))),
        ]  # fmt: skip
        if core.gs_cell >= 0:
            entries.append(("ground station", lambda f, r0, c0, r1, c1: draw.draw_rect_outline(
                f, r0, c0, r1, c1, STATION, 2 * u)))  # fmt: skip
        if core.n_holders > 1 and cfg.merge != "none" and cfg.comm_range > 0:
            entries.append(("comm link", lambda f, r0, c0, r1, c1: draw.draw_line(
                f, ((r0 + r1) / 2, c0), ((r0 + r1) / 2, c1 - 1), LINK, u)))  # fmt: skip
        if self.kinds["outside"]:
            entries.append(("outside region", lambda f, r0, c0, r1, c1: draw.fill_rect(
                f, r0, c0, r1, c1, OUTSIDE)))  # fmt: skip
        if self.kinds["no_fly"]:
            entries.append(("no-fly cell", _no_fly_swatch))
        if self.kinds["occluded"]:
            entries.append(("occluded cell", _occluded_swatch))
        return entries

    def _frame_shape(self) -> tuple[int, int]:
        if not self.legend:
            return self.map_shape
        u, cfg = self.scale, self.core.config
        # The widest label any UAV row can take, so that the frame's size never changes.
        ft = cfg.flight_time or 0
        widest = [
            max((f"{agent_name(i)} lost t={cfg.max_cycles}", f"{agent_name(i)} {ft}.5/{ft}"),
                key=len)
            for i in range(self.core.n_uavs)
        ]  # fmt: skip
        labels = [label for label, _ in self._entries] + widest
        gauge = (4 + 30) * u if self.core.battery is not None else 0
        legend_h, legend_w = draw.legend_size(labels, u, gauge)
        # The gauges start 4u right of the longest label (draw.legend_size's layout).
        self._gauge_col = legend_w - gauge
        title_w = max(
            draw.text_size(f"t = {cfg.max_cycles}", 2 * u)[1],
            draw.text_size(f"map: {self.render_map}", u)[1],
        )
        self._legend_top = 4 * u + draw.text_size("t", 2 * u)[0] + 4 * u + 7 * u + 2 * u
        panel_w = max(legend_w, title_w + 8 * u) + 2 * u
        height = max(self.map_shape[0], self._legend_top + legend_h)
        return (height, self.map_shape[1] + panel_w)

    # ------------------------------------------------------------------ drawing
    def frame(self) -> np.ndarray:
        """The ``(H, W, 3) uint8`` frame of the current state."""
        core, s, b = self.core, self.cell, self.slot
        rows, cols = core.rows, core.cols
        prob = core.probabilities()[b, self.holder].reshape(rows, cols)
        heat = draw.heat_colours(prob)  # (rows, cols, 3)
        view = np.repeat(np.repeat(heat, s, axis=0), s, axis=1)
        if self.kinds["occluded"]:
            tint = view[self._occ_px].astype(np.float32)
            tint = (1.0 - OCCLUDED_ALPHA) * tint + OCCLUDED_ALPHA * OCCLUDED.astype(np.float32)
            view[self._occ_px] = tint.astype(np.uint8)
            view[self._occ_hatch] = OCCLUDED_HATCH
        if self.kinds["outside"]:
            view[self._outside_px] = OUTSIDE
        if self.kinds["no_fly"]:
            view[self._no_fly_px] = NO_FLY
            view[self._no_fly_hatch] = NO_FLY_HATCH
        view[::s, :] = GRID
        view[:, ::s] = GRID
        declared = core.team_declared[b].reshape(rows, cols)
        for r, c in zip(*np.nonzero(declared), strict=True):
            draw.draw_rect_outline(
                view, r * s, c * s, (r + 1) * s, (c + 1) * s, DECLARED, max(1, s // 10)
            )
        cross = max(s * 0.3, self.marker / 2)  # a target's half-size
        cross_w = max(1, s // 12, self.marker // 5)
        for k in np.flatnonzero(core.targets[b]):
            r, c = divmod(int(k), cols)
            draw.draw_cross(view, ((r + 0.5) * s, (c + 0.5) * s), cross, TARGET, cross_w)
        if core.gs_cell >= 0:
            r, c = divmod(core.gs_cell, cols)
            # The cell less a pixel each side, or the floor's square centred on the cell.
            grow = max(0, (round(1.6 * self.marker) - (s - 2) + 1) // 2)
            draw.draw_rect_outline(
                view,
                r * s + 1 - grow,
                c * s + 1 - grow,
                (r + 1) * s - 1 + grow,
                (c + 1) * s - 1 + grow,
                STATION,
                max(2, s // 8),
            )
        centres = [((k // cols + 0.5) * s, (k % cols + 0.5) * s) for k in core.pos[b].tolist()]
        if core.gs_cell >= 0:
            centres.append(((core.gs_cell // cols + 0.5) * s, (core.gs_cell % cols + 0.5) * s))
        links = core.links[b]
        for h, u in zip(*np.nonzero(np.triu(links, 1)), strict=True):
            draw.draw_line(view, centres[h], centres[u], LINK, max(1, s // 16))
        radius = self.uav_radius
        offsets = _offsets(core.n_uavs, radius * (0.18 / 0.22))
        alive = core.alive[b].tolist()
        for i, (rc, cc) in enumerate(centres[: core.n_uavs]):
            dr, dc = offsets[i]
            centre = (rc + dr, cc + dc)
            if alive[i]:
                draw.draw_disc(view, centre, radius, draw.agent_colour(i))
            else:
                _lost_marker(view, centre, radius, draw.agent_colour(i), s)
        if not self.legend:
            return view
        frame = np.empty((*self.shape, 3), dtype=np.uint8)
        frame[:] = PANEL
        frame[: view.shape[0], : view.shape[1]] = view
        if self.shape[0] > view.shape[0]:
            frame[view.shape[0] :, : view.shape[1]] = 255
        self._draw_panel(frame)
        return frame

    def _draw_panel(self, frame: np.ndarray) -> None:
        core, b, u = self.core, self.slot, self.scale
        left = self.map_shape[1]
        frame[:, left : left + u] = GRID
        x = left + 2 * u
        draw.draw_text(frame, (4 * u, x + 4 * u), f"t = {int(core.t[b])}", TEXT, 2 * u)
        map_row = 4 * u + draw.text_size("t", 2 * u)[0] + 4 * u
        draw.draw_text(frame, (map_row, x + 4 * u), f"map: {self.render_map}", TEXT, u)
        lost_at = core.lost_at[b].tolist()
        battery = None if core.battery is None else core.battery[b].tolist()
        entries = list(self._entries)
        for i in range(core.n_uavs):
            label = self._uav_label(i, lost_at[i], None if battery is None else battery[i])
            entries.append((label, _uav_swatch(i, lost_at[i] > 0)))
        ends = draw.draw_legend(frame, (self._legend_top, x), entries, u, TEXT)
        if battery is None:
            return
        full = float(core.config.flight_time)
        c0 = x + self._gauge_col
        for i, (r, _) in enumerate(ends[len(self._entries) :]):
            frac = battery[i] / full
            colour = _gauge_colour(frac) if lost_at[i] == 0 else (150, 150, 150)
            draw.draw_bar(frame, r + u, c0, r + 8 * u, c0 + 30 * u, frac, colour)

    def show(self) -> None:
        if self.window is None:
            self.window = draw.HumanWindow("uavsurv search")
        self.window.show(self.frame())

    def close(self) -> None:
        if self.window is not None:
            self.window.close()
            self.window = None


def _gauge_colour(fraction: float) -> tuple[int, int, int]:
    """Green above half, orange above a fifth, red below."""
    if fraction > 0.5:
        return (50, 160, 60)
    return (240, 150, 30) if fraction > 0.2 else (215, 40, 40)


def _number(x: float) -> str:
    """A battery level: an integer when whole, else one decimal."""
    return str(round(x)) if abs(x - round(x)) < 1e-9 else f"{x:.1f}"


def _lost_marker(frame: np.ndarray, centre, radius: float, colour, s: int) -> None:
    """An X in the UAV's colour, outlined in black."""
    width = max(2, s // 10)
    draw.draw_cross(frame, centre, radius, (0, 0, 0), width + 2)
    draw.draw_cross(frame, centre, radius, colour, width)


def _uav_swatch(i: int, lost: bool):
    colour = draw.agent_colour(i)

    def swatch(f, r0, c0, r1, c1):
        centre, radius = ((r0 + r1 - 1) / 2, (c0 + c1 - 1) / 2), (r1 - r0) * 0.4
        if lost:
            draw.draw_cross(f, centre, radius, (0, 0, 0), 4)
            draw.draw_cross(f, centre, radius, colour, 2)
        else:
            draw.draw_disc(f, centre, radius, colour)

    return swatch


def _heat_swatch(f, r0, c0, r1, c1):
    ramp = draw.heat_colours(np.linspace(0.0, 1.0, c1 - c0))
    f[r0:r1, c0:c1] = ramp[None]
    draw.draw_rect_outline(f, r0, c0, r1, c1, GRID)


def _no_fly_swatch(f, r0, c0, r1, c1):
    draw.fill_rect(f, r0, c0, r1, c1, NO_FLY)
    hatch = draw.hatch_mask((r1 - r0, c1 - c0), 4, 1)
    f[r0:r1, c0:c1][hatch] = NO_FLY_HATCH


def _occluded_swatch(f, r0, c0, r1, c1):
    draw.blend_rect(f, r0, c0, r1, c1, OCCLUDED, OCCLUDED_ALPHA + 0.1)
    hatch = draw.hatch_mask((r1 - r0, c1 - c0), 4, 1, anti=True)
    f[r0:r1, c0:c1][hatch] = OCCLUDED_HATCH


def _offsets(n: int, radius: float) -> list[tuple[float, float]]:
    """Small offsets (``radius`` pixels from the cell's centre) so that UAVs sharing a cell stay
    visible."""
    if n == 1:
        return [(0.0, 0.0)]
    angles = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return [(float(radius * np.sin(a)), float(radius * np.cos(a))) for a in angles]
