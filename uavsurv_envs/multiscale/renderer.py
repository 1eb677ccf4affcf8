"""``rgb_array`` frames of the multi-scale observation environment (numpy only).

The frame shows the region (north up), the targets' true tracks since reset (grey lines),
the targets (black discs when observed, grey when not), the ground station's last measurement
of each target (a small cross), and each UAV's FOV square shaded in the UAV's colour, darker
the deeper (the lower) the UAV flies, with an outline.
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs._core import render as rd
from uavsurv_envs.multiscale.quadtree import QuadTree


class ObservationRenderer:
    """Draws frames; keeps the target tracks on a persistent layer updated each step."""

    def __init__(self, tree: QuadTree, max_side: int = 512) -> None:
        self.tree = tree
        width, height = tree.region_size
        scale = max_side / max(width, height)
        self.scale = scale
        self.shape = (max(round(height * scale), 1), max(round(width * scale), 1))
        self._tracks = np.full((*self.shape, 3), 255, dtype=np.uint8)
        self._last: np.ndarray | None = None

    def _px(self, xy: np.ndarray) -> np.ndarray:
        """``(..., 2)`` metres ``(x, y)`` to pixel ``(row, col)``."""
        return np.stack([xy[..., 1] * self.scale, xy[..., 0] * self.scale], axis=-1)

    def reset(self, positions: np.ndarray) -> None:
        """Clear the tracks; ``positions`` is ``(B, 2)`` true target ``(x, y)``."""
        self._tracks[:] = 255
        self._last = self._px(positions)

    def record(self, positions: np.ndarray) -> None:
        """Extend the tracks to the targets' new ``(B, 2)`` positions."""
        new = self._px(positions)
        if self._last is not None:
            for p0, p1 in zip(self._last, new, strict=True):
                rd.draw_line(self._tracks, tuple(p0), tuple(p1), (190, 190, 190))
        self._last = new

    def frame(
        self,
        uav_nodes: np.ndarray,
        target_xy: np.ndarray,
        observed: np.ndarray,
        measured_xy: np.ndarray,
    ) -> np.ndarray:
        """Compose an ``(H, W, 3) uint8`` frame.

        Args:
            uav_nodes: ``(A,)`` flat nodes.
            target_xy: ``(B, 2)`` true positions.
            observed: ``(B,)`` bool, observed in the last step.
            measured_xy: ``(B, 2)`` last measurements (NaN when none).
        """
        tree = self.tree
        img = self._tracks.copy()
        eps = tree.depth
        for i, k in enumerate(np.asarray(uav_nodes).tolist()):
            x0, y0, x1, y1 = (tree.fov[k] * self.scale).tolist()
            r0, c0, r1, c1 = round(y0), round(x0), round(y1), round(x1)
            shade = 0.15 + 0.45 * (tree.node_depth[k] - 1) / max(eps - 1, 1)
            rd.blend_rect(img, r0, c0, r1, c1, rd.agent_colour(i), float(shade))
            rd.draw_rect_outline(img, r0, c0, r1, c1, rd.agent_colour(i), width=2)
        radius = max(2.0, 0.006 * max(self.shape))
        for (r, c), seen in zip(self._px(target_xy), np.asarray(observed).tolist(), strict=True):
            rd.draw_disc(img, (r, c), radius, (0, 0, 0) if seen else (150, 150, 150))
        for r, c in self._px(measured_xy):
            if np.isfinite(r) and np.isfinite(c):
                rd.draw_cross(img, (r, c), radius, (214, 39, 40), width=1)
        return img
