"""Geometry of the quad-tree (section 6.2, Eq. 6.1, 6.2, Fig. 6.1b)."""

from __future__ import annotations

import numpy as np
import pytest

from uavsurv_envs.multiscale.quadtree import (
    MOVE_PARENT,
    MOVE_STAY,
    N_MOVES,
    QuadTree,
    n_nodes,
    resolution,
)

# Non-square on purpose: axis mix-ups hide on square regions.
REGION = (300.0, 200.0)


def test_node_counts_and_indexing():
    for eps in range(1, 8):
        tree = QuadTree(eps, REGION)
        assert tree.n_nodes == n_nodes(eps) == (4**eps - 1) // 3
        for d in range(1, eps + 1):
            assert (tree.node_depth == d).sum() == 4 ** (d - 1)
        ks = np.arange(tree.n_nodes)
        assert np.array_equal(tree.index(tree.node_depth, tree.node_row, tree.node_col), ks)
    # Section 6.3 quotes ε = 7 as "4096 leaf nodes and 21845 total nodes"; 4096 leaves are
    # right for ε = 7, but (4**7 - 1)/3 = 5461 nodes; 21845 is the total for ε = 8.
    assert QuadTree(7).n_nodes == 5461 and (QuadTree(7).node_depth == 7).sum() == 4096
    assert QuadTree(8).n_nodes == 21845
    tree = QuadTree(3, REGION)
    assert tree.index(1, 0, 0) == 0
    assert tree.index(2, 1, 0) == 3
    assert tree.index(3, 2, 3) == 5 + 2 * 4 + 3
    assert tree.node(16) == (3, 2, 3)


def test_fov_and_resolution_hand_computed():
    tree = QuadTree(3, REGION)
    # Root sees the region; depth 2 row 1 (south), column 0 (west).
    assert tree.fov[0].tolist() == [0.0, 0.0, 300.0, 200.0]
    assert tree.fov[tree.index(2, 1, 0)].tolist() == [0.0, 100.0, 150.0, 200.0]
    assert tree.fov[tree.index(3, 0, 3)].tolist() == [225.0, 0.0, 300.0, 50.0]
    assert tree.centre[tree.index(3, 0, 3)].tolist() == [262.5, 25.0]
    # Eq. 6.2: s = 1 / 2**(ε - d).
    assert tree.node_resolution[0] == 0.25
    assert tree.node_resolution[tree.index(2, 0, 0)] == 0.5
    assert tree.node_resolution[tree.index(3, 3, 3)] == 1.0
    assert resolution(5, 1) == 1 / 16


@pytest.mark.parametrize("eps", [2, 3, 4])
def test_children_partition_parent(eps):
    tree = QuadTree(eps, REGION)
    internal = np.flatnonzero(tree.node_depth < eps)
    children = tree.neighbours[internal, :4]  # (n, 4)
    assert (children >= 0).all()
    area = lambda f: (f[..., 2] - f[..., 0]) * (f[..., 3] - f[..., 1])  # noqa: E731
    assert np.allclose(area(tree.fov[children]).sum(axis=1), area(tree.fov[internal]))
    parent_fov = tree.fov[internal][:, None]
    child_fov = tree.fov[children]
    assert (child_fov[..., :2] >= parent_fov[..., :2]).all()
    assert (child_fov[..., 2:] <= parent_fov[..., 2:]).all()
    # NW, NE, SE, SW: the four quarters, pairwise disjoint.
    x0, y0, x1, y1 = (parent_fov[..., i][:, 0] for i in range(4))
    xm, ym = (x0 + x1) / 2, (y0 + y1) / 2
    np.testing.assert_allclose(child_fov[:, 0], np.stack([x0, y0, xm, ym], 1))
    np.testing.assert_allclose(child_fov[:, 1], np.stack([xm, y0, x1, ym], 1))
    np.testing.assert_allclose(child_fov[:, 2], np.stack([xm, ym, x1, y1], 1))
    np.testing.assert_allclose(child_fov[:, 3], np.stack([x0, ym, xm, y1], 1))
    # Every depth's FOVs tile the region.
    for d in range(1, eps + 1):
        assert np.isclose(area(tree.fov[tree.node_depth == d]).sum(), REGION[0] * REGION[1])


def test_available_moves_per_depth():
    eps = 5
    tree = QuadTree(eps)
    counts = tree.masks.sum(axis=1)
    d, r, c = tree.node_depth, tree.node_row, tree.node_col
    n = 2 ** (d - 1)
    interior = (r > 0) & (c > 0) & (r < n - 1) & (c < n - 1)
    assert counts[0] == 5  # root: stay + 4 children
    assert (counts[d == 2] == 9).all()  # stay + 3 neighbours + parent + 4 children
    assert (counts[(d == eps) & interior] == 10).all()  # stay + 8 neighbours + parent
    assert (counts[(d > 2) & (d < eps) & interior] == 14).all()
    assert (counts[(d > 2) & (d < eps) & ~interior] < 14).all()
    assert (tree.masks[:, MOVE_STAY] == 1).all()
    assert QuadTree(1).masks.sum() == 1


def test_border_neighbours_hand_computed():
    tree = QuadTree(4, REGION)
    k = tree.index(3, 0, 0)  # north-west corner at depth 3
    nb = tree.neighbours[k]
    assert nb[:4].tolist() == [
        tree.index(4, 0, 0), tree.index(4, 0, 1), tree.index(4, 1, 1), tree.index(4, 1, 0)
    ]  # fmt: skip
    assert nb[MOVE_STAY] == k
    # E, NE, N, NW, W, SW, S, SE
    assert nb[5:13].tolist() == [
        tree.index(3, 0, 1), -1, -1, -1, -1, -1, tree.index(3, 1, 0), tree.index(3, 1, 1)
    ]  # fmt: skip
    assert nb[MOVE_PARENT] == tree.index(2, 0, 0)
    # South-east corner of the leaves: only N, NW, W, stay and the parent.
    k = tree.index(4, 7, 7)
    nb = tree.neighbours[k]
    assert (nb[:4] == -1).all()
    assert nb[5:13].tolist() == [
        -1, -1, tree.index(4, 6, 7), tree.index(4, 6, 6), tree.index(4, 7, 6), -1, -1, -1
    ]  # fmt: skip
    assert nb[MOVE_PARENT] == tree.index(3, 3, 3)
    # An interior node at depth 3 in the middle: all 14, parent of (3, 2, 1) is (2, 1, 0).
    k = tree.index(3, 2, 1)
    assert (tree.neighbours[k] >= 0).sum() == N_MOVES
    assert tree.neighbours[k, MOVE_PARENT] == tree.index(2, 1, 0)
    assert tree.neighbours[k, 6] == tree.index(3, 1, 2)  # NE: one row north, one column east


def test_points_to_nodes_match_fov_scan():
    tree = QuadTree(4, REGION)
    rng = np.random.default_rng(1)
    pts = rng.random((200, 2)) * REGION
    pts[:4] = [[0.0, 0.0], [300.0, 200.0], [150.0, 100.0], [299.999, 0.0]]
    nodes = tree.nodes_of_points(pts[:, 0], pts[:, 1])  # (200, ε)
    f = tree.fov
    for p, ks in zip(pts, nodes, strict=True):
        inside = (
            (p[0] >= f[:, 0])
            & ((p[0] < f[:, 2]) | ((f[:, 2] == REGION[0]) & (p[0] == REGION[0])))
            & (p[1] >= f[:, 1])
            & ((p[1] < f[:, 3]) | ((f[:, 3] == REGION[1]) & (p[1] == REGION[1])))
        )
        assert sorted(np.flatnonzero(inside).tolist()) == sorted(ks.tolist())
        assert tree.contains(ks, p[0], p[1]).all()
    assert np.array_equal(tree.node_depth[nodes], np.broadcast_to(np.arange(1, 5), nodes.shape))


def test_leaf_coverage():
    tree = QuadTree(3, REGION)
    cov = tree.leaf_coverage(np.array([tree.index(2, 0, 1), tree.index(3, 3, 0)]))
    expected = np.zeros((4, 4), dtype=bool)
    expected[0:2, 2:4] = True
    expected[3, 0] = True
    assert np.array_equal(cov, expected)


def test_tables_are_read_only():
    tree = QuadTree(2)
    with pytest.raises(ValueError):
        tree.neighbours[0, 0] = 3


@pytest.mark.parametrize("depth", [0, 11, 2.5, True])
def test_invalid_depth(depth):
    with pytest.raises(ValueError, match="depth"):
        QuadTree(depth)
