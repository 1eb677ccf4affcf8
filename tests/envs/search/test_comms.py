"""Communication graph: neighbour sets at the range boundary, topologies, relays, losses."""

import math

import numpy as np

from uavsurv_envs.search import comms


def neighbours(rows, cols, r):
    return comms.in_range(np.array([rows]), np.array([cols]), r)[0]


def test_range_boundary_is_inclusive_and_euclidean():
    # holder 0 at (0, 0); holder 1 at (3, 4): distance exactly 5; holder 2 at (1, 1): sqrt 2
    links = neighbours([0, 3, 1], [0, 4, 1], 5)
    assert links[0, 1] and links[1, 0]
    assert not neighbours([0, 3], [0, 4], 4.999)[0, 1]
    assert not neighbours([0, 1], [0, 1], 1.4)[0, 1]
    assert neighbours([0, 1], [0, 1], math.sqrt(2))[0, 1]
    assert not links.diagonal().any()


def test_range_zero_means_no_communication_even_when_colocated():
    assert not neighbours([2, 2], [3, 3], 0).any()


def test_range_zero_links_colocated_holders_when_asked():
    links = comms.in_range(np.array([[2, 2, 1]]), np.array([[3, 3, 3]]), 0, True)[0]
    assert links[0, 1] and links[1, 0]
    assert not links[0, 2] and not links[2, 1] and not links.diagonal().any()


def test_infinite_range_links_everyone():
    links = neighbours([0, 9, 5], [0, 9, 1], math.inf)
    assert links.sum() == 6


def test_topology_masks():
    uav = comms.topology_mask(3, True, "uav")
    gs = comms.topology_mask(3, True, "ground_station")
    both = comms.topology_mask(3, True, "both")
    assert uav[:3, :3].sum() == 6 and not uav[3].any() and not uav[:, 3].any()
    assert not gs[:3, :3].any() and gs[3, :3].all() and gs[:3, 3].all()
    assert both.sum() == 12 and not both.diagonal().any()
    assert comms.topology_mask(2, False, "uav").shape == (2, 2)


def test_connected_closure_floods_a_chain():
    # chain 0-1-2-3, 4 isolated
    adj = np.eye(5, dtype=bool)
    for a, b in [(0, 1), (1, 2), (2, 3)]:
        adj[a, b] = adj[b, a] = True
    reach = comms.connected_closure(adj[None])[0]
    assert reach[:4, :4].all() and not reach[4, :4].any() and reach[4, 4]


def test_drop_links_is_symmetric_and_seeded():
    links = np.ones((2, 4, 4), dtype=bool)
    links[:, range(4), range(4)] = False
    rngs = [np.random.default_rng(1), np.random.default_rng(2)]
    out = comms.drop_links(links, 0.5, rngs)
    assert np.array_equal(out, out.transpose(0, 2, 1))
    again = comms.drop_links(links, 0.5, [np.random.default_rng(1), np.random.default_rng(2)])
    assert np.array_equal(out, again)
    assert comms.drop_links(links, 0.0, rngs) is links
