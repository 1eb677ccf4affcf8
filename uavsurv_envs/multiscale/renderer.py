"""``rgb_array`` frames of the multi-scale observation environment (numpy only).

The frame shows the region (north up) with the quad-tree's cells (thin grey lines, darker for
the coarser levels, down to the finest level whose cells are still 6 pixels wide), the
targets' true tracks since reset (grey lines), the targets (black discs when observed, grey
when not), the ground station's last measurement of each target (a small red cross), and each
UAV's node as the square of the region it observes (the node's FOV at its depth), shaded in the
UAV's colour, darker the deeper (the lower) the UAV flies, outlined and numbered. A UAV whose
square is narrower than :data:`MIN_MARKER_PX` also gets a disc of that width at the square's
centre, and the targets' discs are at least that wide, so that they stay visible whatever the
depth.

The map is ``max_side`` pixels along the region's longer side (``map_shape``), at the frame's
top-left corner. With ``legend`` (default) a panel right of the map, outside it, gives the step
(``t = 17``), each UAV's node ``(depth, row, column)`` and a key of the marks: the frame
(``shape``) is the map and the panel (taller than the map if the key is), and nothing covers the
map. Its size depends on the region and the number of UAVs only.
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs._core import render as rd
from uavsurv_envs._core.names import agent_name
from uavsurv_envs.multiscale.quadtree import QuadTree

TRACK = (190, 190, 190)
SEEN = (0, 0, 0)
UNSEEN = (150, 150, 150)
MEASURED = (214, 39, 40)
TEXT = (30, 30, 30)
PANEL = (246, 246, 246)
SEPARATOR = (200, 200, 200)
MIN_CELL_PX = 6
"""Quad-tree levels whose cells are narrower than this many pixels are not drawn."""
MIN_MARKER_PX = rd.MIN_MARKER_PX
"""The least width in pixels of a target's disc and of a UAV's mark (the search renderer's
floor too): a UAV's square narrower than this gets a disc this wide at its centre."""


class ObservationRenderer:
    """Draws frames; keeps the target tracks on a persistent layer updated each step, and
    counts the steps (:meth:`reset` sets 0, :meth:`record` adds one).

    ``scale`` is the map's pixels per metre and ``map_shape`` its ``(H, W)`` (``(x, y)``
    metres are pixel ``(y * scale, x * scale)``); :meth:`frame_shape` is the frame's size for a
    number of UAVs (the panel has a row per UAV; one env's frames are all of one size), and
    ``shape`` that of the last frame drawn."""

    def __init__(self, tree: QuadTree, max_side: int = 512, legend: bool = True) -> None:
        self.tree = tree
        width, height = tree.region_size
        scale = max_side / max(width, height)
        self.scale = scale
        self.map_shape = (max(round(height * scale), 1), max(round(width * scale), 1))
        self.legend = bool(legend)
        self.text_scale = 1 if max(self.map_shape) < 768 else 2
        self.shape = self.frame_shape(0)
        self._base = self._grid_layer()
        self._tracks = self._base.copy()
        self._last: np.ndarray | None = None
        self.t = 0

    def _grid_layer(self) -> np.ndarray:
        """White, with the cell borders of every quad-tree level wide enough to see."""
        img = np.full((*self.map_shape, 3), 255, dtype=np.uint8)
        h, w = self.map_shape
        eps = self.tree.depth
        for d in range(eps, 1, -1):  # finest first, so that coarser (darker) lines win
            n = 2 ** (d - 1)
            if min(h, w) / n < MIN_CELL_PX:
                continue
            grey = int(165 + 70 * (d - 2) / max(eps - 2, 1))
            for k in range(1, n):
                img[round(k * h / n), :] = grey
                img[:, round(k * w / n)] = grey
        return img

    def _px(self, xy: np.ndarray) -> np.ndarray:
        """``(..., 2)`` metres ``(x, y)`` to pixel ``(row, col)``."""
        return np.stack([xy[..., 1] * self.scale, xy[..., 0] * self.scale], axis=-1)

    def reset(self, positions: np.ndarray) -> None:
        """Clear the tracks and the step count; ``positions`` is ``(B, 2)`` true target
        ``(x, y)``."""
        self._tracks[:] = self._base
        self._last = self._px(positions)
        self.t = 0

    def record(self, positions: np.ndarray) -> None:
        """Count a step and extend the tracks to the targets' new ``(B, 2)`` positions."""
        new = self._px(positions)
        if self._last is not None:
            for p0, p1 in zip(self._last, new, strict=True):
                rd.draw_line(self._tracks, tuple(p0), tuple(p1), TRACK)
        self._last = new
        self.t += 1

    def frame(
        self,
        uav_nodes: np.ndarray,
        target_xy: np.ndarray,
        observed: np.ndarray,
        measured_xy: np.ndarray,
        t: int | None = None,
    ) -> np.ndarray:
        """Compose an ``(H, W, 3) uint8`` frame.

        Args:
            uav_nodes: ``(A,)`` flat nodes.
            target_xy: ``(B, 2)`` true positions.
            observed: ``(B,)`` bool, observed in the last step.
            measured_xy: ``(B, 2)`` last measurements (NaN when none).
            t: the step shown in the legend (default: the steps recorded since reset).
        """
        tree = self.tree
        img = self._tracks.copy()
        eps = tree.depth
        nodes = np.asarray(uav_nodes).tolist()
        boxes = []
        for i, k in enumerate(nodes):
            x0, y0, x1, y1 = (tree.fov[k] * self.scale).tolist()
            r0, c0, r1, c1 = round(y0), round(x0), round(y1), round(x1)
            boxes.append((r0, c0, r1, c1))
            shade = 0.15 + 0.45 * (tree.node_depth[k] - 1) / max(eps - 1, 1)
            rd.blend_rect(img, r0, c0, r1, c1, rd.agent_colour(i), float(shade))
        u = self.text_scale
        before: dict[int, int] = {}  # UAVs drawn so far at each node: nested outlines, labels
        for i, (k, (r0, c0, r1, c1)) in enumerate(zip(nodes, boxes, strict=True)):
            j = before.get(k, 0)
            before[k] = j + 1
            inset = 2 * j if min(r1 - r0, c1 - c0) > 8 * (j + 1) else 0
            rd.draw_rect_outline(
                img, r0 + inset, c0 + inset, r1 - inset, c1 - inset, rd.agent_colour(i), width=2
            )
            th, tw = rd.text_size(str(i), u)
            col = c0 + 3 * u + j * (tw + 2 * u)
            if r1 - r0 >= th + 6 * u and c1 - col >= tw + 3 * u:
                rd.draw_text(img, (r0 + 3 * u, col), str(i), _dark(rd.agent_colour(i)), u)
            if min(r1 - r0, c1 - c0) < MIN_MARKER_PX:  # too small to see: a disc at its centre
                centre = ((r0 + r1 - 1) / 2, (c0 + c1 - 1) / 2)
                rd.draw_disc(img, centre, (MIN_MARKER_PX + 1) / 2, rd.agent_colour(i))
        # Half the floor and half a pixel: a disc at a sub-pixel centre spans 2r - 1 pixels.
        radius = max((MIN_MARKER_PX + 1) / 2, 0.006 * max(self.map_shape))
        for (r, c), seen in zip(self._px(target_xy), np.asarray(observed).tolist(), strict=True):
            rd.draw_disc(img, (r, c), radius, SEEN if seen else UNSEEN)
        for r, c in self._px(measured_xy):
            if np.isfinite(r) and np.isfinite(c):
                rd.draw_cross(img, (r, c), radius, MEASURED, width=1)
        self.shape = self.frame_shape(len(nodes))
        if not self.legend:
            return img
        frame = np.empty((*self.shape, 3), dtype=np.uint8)
        frame[:] = PANEL
        h, w = self.map_shape
        frame[:h, :w] = img
        frame[h:, :w] = 255  # below the map, when the panel is taller
        self._draw_panel(frame, nodes, self.t if t is None else int(t), radius)
        return frame

    def _panel_layout(self, n_uavs: int) -> tuple[int, int, int]:
        """``(height, width, legend_top)`` in pixels of the panel for ``n_uavs`` UAVs, sized for
        the widest node of every UAV and a step of six digits, so that it never changes size."""
        u, tree = self.text_scale, self.tree
        last = tree.n_leaf_side - 1
        widest = [f"{agent_name(i)} ({tree.depth},{last},{last})" for i in range(n_uavs)]
        legend_h, legend_w = rd.legend_size(_KEYS + widest, u)
        title_h, title_w = rd.text_size("t = 000000", 2 * u)
        legend_top = 4 * u + title_h + 4 * u
        width = 2 * u + max(legend_w, 4 * u + title_w + 4 * u)
        return legend_top + legend_h, width, legend_top

    def frame_shape(self, n_uavs: int) -> tuple[int, int]:
        """``(H, W)`` of the frames of ``n_uavs`` UAVs: the map, and with ``legend`` the panel
        right of it (the frame as tall as the taller of the two)."""
        if not self.legend:
            return self.map_shape
        height, width, _ = self._panel_layout(n_uavs)
        return (max(self.map_shape[0], height), self.map_shape[1] + width)

    def _draw_panel(self, frame: np.ndarray, nodes: list[int], t: int, radius: float) -> None:
        u, tree = self.text_scale, self.tree
        _, _, legend_top = self._panel_layout(len(nodes))
        left = self.map_shape[1]
        frame[:, left : left + u] = SEPARATOR
        x = left + 2 * u
        rd.draw_text(frame, (4 * u, x + 4 * u), f"t = {t}", TEXT, 2 * u)
        mark = max(2.0, min(radius, 4.0 * u))
        entries: list[tuple[str, object]] = [
            ("target (seen)", lambda f, r0, c0, r1, c1: rd.draw_disc(
                f, ((r0 + r1 - 1) / 2, (c0 + c1 - 1) / 2), mark, SEEN)),
            ("target (not seen)", lambda f, r0, c0, r1, c1: rd.draw_disc(
                f, ((r0 + r1 - 1) / 2, (c0 + c1 - 1) / 2), mark, UNSEEN)),
            ("last measurement", lambda f, r0, c0, r1, c1: rd.draw_cross(
                f, ((r0 + r1 - 1) / 2, (c0 + c1 - 1) / 2), mark, MEASURED, 1)),
            ("track", lambda f, r0, c0, r1, c1: rd.draw_line(
                f, ((r0 + r1) / 2, c0), ((r0 + r1) / 2, c1 - 1), (130, 130, 130), u)),
        ]  # fmt: skip
        for i, k in enumerate(nodes):
            d, r, c = tree.node(k)
            entries.append((f"{agent_name(i)} ({d},{r},{c})", _uav_swatch(i, d, tree.depth)))
        rd.draw_legend(frame, (legend_top, x), entries, u, TEXT)


_KEYS = ["target (seen)", "target (not seen)", "last measurement", "track"]
"""The labels of the key's fixed rows (for the panel's size)."""


def _uav_swatch(i: int, d: int, depth: int):
    colour = rd.agent_colour(i)
    shade = 0.15 + 0.45 * (d - 1) / max(depth - 1, 1)

    def swatch(f, r0, c0, r1, c1):
        rd.blend_rect(f, r0, c0, r1, c1, colour, shade)
        rd.draw_rect_outline(f, r0, c0, r1, c1, colour, 2)

    return swatch


def _dark(colour) -> tuple[int, int, int]:
    r, g, b = (int(x * 0.6) for x in colour)
    return r, g, b
