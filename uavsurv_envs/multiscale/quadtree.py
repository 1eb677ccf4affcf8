"""Quad-tree geometry of the multi-scale observation problem (thesis section 6.2, Eq. 6.1, 6.2).

The 3D space above the region is a complete quad-tree of ``depth`` ε levels: the root at depth
``d = 1`` sees the whole region, each node's field of view (FOV) is split into four equal
quarters by its children, and the leaves at ``d = ε`` fly at the lowest altitude ``z0``. The
nodes at depth ``d`` form a ``2**(d-1) x 2**(d-1)`` grid of FOVs that partitions the region.

Conventions (used by every module of the package):

* The region is ``[0, width] x [0, height]`` metres, ``x`` to the east, ``y`` to the south, so
  that row 0 of a grid is its northern edge, as in an image.
* A node is ``(depth, row, column)`` with depth 1-based and row/column 0-based, or a flat index
  ``k = offset(depth) + row * 2**(depth-1) + column`` with ``offset(d) = (4**(d-1) - 1) / 3``;
  the root is ``k = 0`` and there are ``K = (4**ε - 1) / 3`` nodes.
* A point belongs to the node whose FOV contains it; FOVs are half-open ``[x0, x1) x [y0, y1)``
  except on the region's east and south borders, which belong to the last column and row.
* Resolution of a node at depth ``d``: ``s = 1 / 2**(ε - d)`` (Eq. 6.2), altitude
  ``z = 2**(ε - d) * z0`` (Eq. 6.1).

Moves (the 14-neighbourhood of Fig. 6.1b), numbered in the priority order of Algorithm 6's
``temp`` array (line 25-26): the four children first (deeper is preferred), then the current
node and its eight same-level neighbours in anti-clockwise order starting from the east, then
the parent::

    0 child NW   1 child NE   2 child SE   3 child SW
    4 stay
    5 E   6 NE   7 N   8 NW   9 W   10 SW   11 S   12 SE
    13 parent

There is no wrap-around: at the region's border, and at the root and the leaves, some moves are
unavailable (``-1`` in :attr:`QuadTree.neighbours`). Away from the border a node has 14 moves,
the root 5, a depth-2 node 9 and a leaf 10 (section 6.2).
"""

from __future__ import annotations

import functools
from typing import cast

import numpy as np

from uavsurv_envs._core.validation import as_sequence, check_float, check_int, is_sequence

N_MOVES = 14
MOVE_NAMES: tuple[str, ...] = (
    "child_nw", "child_ne", "child_se", "child_sw",
    "stay",
    "e", "ne", "n", "nw", "w", "sw", "s", "se",
    "parent",
)  # fmt: skip
MOVE_CHILD_NW, MOVE_CHILD_NE, MOVE_CHILD_SE, MOVE_CHILD_SW = 0, 1, 2, 3
MOVE_STAY = 4
MOVE_PARENT = 13
# (d_row, d_col) of the children (relative to 2*row, 2*col) and of the same-level neighbours.
CHILD_OFFSETS: tuple[tuple[int, int], ...] = ((0, 0), (0, 1), (1, 1), (1, 0))
NEIGHBOUR_OFFSETS: tuple[tuple[int, int], ...] = (
    (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0), (1, 1),
)  # fmt: skip
MAX_DEPTH = 10


def n_nodes(depth: int) -> int:
    """Number of nodes ``K = (4**ε - 1) / 3`` of a complete quad-tree of ``depth`` levels."""
    return (4**depth - 1) // 3


def depth_offset(d: int) -> int:
    """Flat index of the first node at depth ``d`` (1-based): ``(4**(d-1) - 1) / 3``."""
    return (4 ** (d - 1) - 1) // 3


def resolution(depth: int, d: int | np.ndarray) -> float | np.ndarray:
    """Normalised resolution ``s = 1 / 2**(ε - d)`` of a node at depth ``d`` (Eq. 6.2)."""
    return 1.0 / 2.0 ** (depth - np.asarray(d, dtype=np.float64))


class QuadTree:
    """Precomputed tables of a complete quad-tree over a rectangular region.

    All tables are read-only numpy arrays indexed by the flat node index ``k``.

    Attributes:
        depth: ε, the number of levels (root at 1, leaves at ε).
        region_size: ``(width, height)`` in metres.
        n_nodes: ``K``.
        n_leaf_side: ``2**(ε-1)``, leaves per row and per column.
        node_depth: ``(K,)`` int64, depth ``d`` of each node (1-based).
        node_row, node_col: ``(K,)`` int64, row and column in the depth's grid.
        fov: ``(K, 4)`` float64, ``(x0, y0, x1, y1)`` of each node's FOV in metres.
        centre: ``(K, 2)`` float64, ``(x, y)`` of each FOV's centre.
        node_resolution: ``(K,)`` float64, ``s`` of each node (Eq. 6.2).
        depth_resolution: ``(ε + 1,)`` float64, ``s`` by depth (index 0 unused, 0.0).
        offsets: ``(ε + 2,)`` int64, :func:`depth_offset` for ``d = 0 .. ε + 1`` (``offsets[d]``).
        neighbours: ``(K, 14)`` int64, the node reached by each move, ``-1`` if unavailable.
        masks: ``(K, 14)`` int8, ``neighbours >= 0``.
    """

    def __init__(self, depth: int, region_size: tuple[float, float] = (1.0, 1.0)) -> None:
        self.depth = check_int("depth", depth, 1, MAX_DEPTH)
        width = check_float("region_size[0]", region_size[0], 0.0, low_open=True)
        height = check_float("region_size[1]", region_size[1], 0.0, low_open=True)
        self.region_size = (width, height)
        eps = self.depth
        self.n_nodes = n_nodes(eps)
        self.n_leaf_side = 2 ** (eps - 1)
        self._leaf_scale = np.array([self.n_leaf_side / width, self.n_leaf_side / height])
        self.offsets = np.array([0] + [depth_offset(d) for d in range(1, eps + 2)], dtype=np.int64)

        d_list, r_list, c_list = [], [], []
        for d in range(1, eps + 1):
            n = 2 ** (d - 1)
            rr, cc = np.divmod(np.arange(n * n, dtype=np.int64), n)
            d_list.append(np.full(n * n, d, dtype=np.int64))
            r_list.append(rr)
            c_list.append(cc)
        self.node_depth = np.concatenate(d_list)
        self.node_row = np.concatenate(r_list)
        self.node_col = np.concatenate(c_list)

        side = 2.0 ** (self.node_depth - 1)
        cell_w, cell_h = width / side, height / side
        x0, y0 = self.node_col * cell_w, self.node_row * cell_h
        self.fov = np.stack([x0, y0, x0 + cell_w, y0 + cell_h], axis=1)
        self.centre = np.stack([x0 + cell_w / 2, y0 + cell_h / 2], axis=1)
        self.node_resolution = cast(np.ndarray, resolution(eps, self.node_depth))  # (K,)
        self.depth_resolution = np.concatenate([[0.0], resolution(eps, np.arange(1, eps + 1))])

        self.neighbours = self._neighbour_table()
        self.masks = (self.neighbours >= 0).astype(np.int8)
        for name in ("node_depth", "node_row", "node_col", "fov", "centre", "node_resolution",
                     "depth_resolution", "offsets", "neighbours", "masks"):  # fmt: skip
            getattr(self, name).flags.writeable = False

    # -- indexing -------------------------------------------------------------------------------

    def index(self, d, row, col):
        """Flat index of node(s) ``(d, row, col)``; arrays broadcast. No range check."""
        d = np.asarray(d, dtype=np.int64)
        out = self.offsets[d] + np.asarray(row, dtype=np.int64) * (2 ** (d - 1)) + np.asarray(col)
        return int(out) if out.ndim == 0 else out

    @functools.cached_property
    def node_tuples(self) -> list[tuple[int, int, int]]:
        """``(depth, row, col)`` of every flat node, as Python ints (the infos' ``node``)."""
        return list(zip(self.node_depth.tolist(), self.node_row.tolist(),
                        self.node_col.tolist(), strict=True))  # fmt: skip

    def node(self, k: int) -> tuple[int, int, int]:
        """``(depth, row, column)`` of flat index ``k``."""
        k = check_int("node index", k, 0, self.n_nodes - 1)
        return (int(self.node_depth[k]), int(self.node_row[k]), int(self.node_col[k]))

    def check_node(self, name: str, value) -> int:
        """Validate a ``(depth, row, column)`` triple and return its flat index."""
        if not is_sequence(value) or len(value) != 3:
            raise ValueError(f"{name} must be a (depth, row, column) triple, got {value!r}")
        value = as_sequence(value)
        d = check_int(f"{name} depth", value[0], 1, self.depth)
        n = 2 ** (d - 1)
        r = check_int(f"{name} row", value[1], 0, n - 1)
        c = check_int(f"{name} column", value[2], 0, n - 1)
        return self.index(d, r, c)

    # -- points ---------------------------------------------------------------------------------

    def leaf_cells(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Leaf ``(row, col)`` of points (any shape); points outside are clipped to the border."""
        n = self.n_leaf_side
        # np.minimum/np.maximum: np.clip is several times slower on small arrays.
        col = np.minimum(
            np.maximum((np.asarray(x) * self._leaf_scale[0]).astype(np.int64), 0), n - 1
        )
        row = np.minimum(
            np.maximum((np.asarray(y) * self._leaf_scale[1]).astype(np.int64), 0), n - 1
        )
        return row, col

    def leaf_cells_xy(self, xy: np.ndarray) -> np.ndarray:
        """Leaf ``(column, row)`` of points given as ``(..., 2)`` ``(x, y)``; ``(..., 2)`` int64.

        The same cells as :meth:`leaf_cells` in one pass (faster on small arrays).
        """
        cells = (np.asarray(xy) * self._leaf_scale).astype(np.int64)
        return np.minimum(np.maximum(cells, 0, out=cells), self.n_leaf_side - 1, out=cells)

    def nodes_of_points(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Flat index of the node containing each point at every depth.

        Args:
            x, y: point coordinates in metres, same shape ``S``.

        Returns:
            int64 array of shape ``S + (ε,)``; entry ``[..., d - 1]`` is the depth-``d`` node.
        """
        row, col = self.leaf_cells(x, y)
        shift = self.depth - np.arange(1, self.depth + 1)  # (ε,)
        d = np.arange(1, self.depth + 1)
        return (
            self.offsets[d] + (row[..., None] >> shift) * (2 ** (d - 1)) + (col[..., None] >> shift)
        )

    def contains(self, k: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether node(s) ``k`` see point(s) ``(x, y)`` (Eq. 3.5); arrays broadcast.

        Computed from the points' leaf cells by bit shifts, never by scanning nodes.
        """
        k = np.asarray(k)
        row, col = self.leaf_cells(x, y)
        shift = self.depth - self.node_depth[k]
        return ((row >> shift) == self.node_row[k]) & ((col >> shift) == self.node_col[k])

    def leaf_coverage(self, nodes: np.ndarray) -> np.ndarray:
        """Boolean ``(n_leaf_side, n_leaf_side)`` grid of leaves inside any of ``nodes``' FOVs."""
        n = self.n_leaf_side
        covered = np.zeros((n, n), dtype=bool)
        for k in np.asarray(nodes).ravel():
            span = 2 ** (self.depth - int(self.node_depth[k]))
            r0, c0 = int(self.node_row[k]) * span, int(self.node_col[k]) * span
            covered[r0 : r0 + span, c0 : c0 + span] = True
        return covered

    # -- construction ---------------------------------------------------------------------------

    def _neighbour_table(self) -> np.ndarray:
        eps = self.depth
        d, r, c = self.node_depth, self.node_row, self.node_col
        n = 2 ** (d - 1)
        table = np.full((self.n_nodes, N_MOVES), -1, dtype=np.int64)
        has_children = d < eps
        for m, (dr, dc) in enumerate(CHILD_OFFSETS):
            child = self.offsets[np.minimum(d + 1, eps + 1)] + (2 * r + dr) * (2 * n) + 2 * c + dc
            table[:, m] = np.where(has_children, child, -1)
        table[:, MOVE_STAY] = np.arange(self.n_nodes)
        for m, (dr, dc) in enumerate(NEIGHBOUR_OFFSETS, start=MOVE_STAY + 1):
            rr, cc = r + dr, c + dc
            ok = (rr >= 0) & (rr < n) & (cc >= 0) & (cc < n)
            table[:, m] = np.where(ok, self.offsets[d] + rr * n + cc, -1)
        parent = self.offsets[np.maximum(d - 1, 0)] + (r // 2) * np.maximum(n // 2, 1) + c // 2
        table[:, MOVE_PARENT] = np.where(d > 1, parent, -1)
        return table
