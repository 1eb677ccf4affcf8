"""The multi-scale observation stages on their own, numpy reference and compiled twin alike, on
hand-computed values: a depth-2 tree over a 100 m x 100 m region (the root sees everything at
resolution 1/2, the four leaves (2, r, c) a 50 m square each at resolution 1), two UAVs and two
targets; and the state's copy."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from uavsurv_envs.multiscale import (
    MultiScaleConfig,
    MultiScaleCore,
    MultiScaleState,
    MultiScaleTables,
    ObservationConfig,
    ObservationCore,
    features,
    kernels,
    reward,
    stages,
)
from uavsurv_envs.multiscale.compiled import CompiledStep

ROOT, NW, NE = 0, 1, 2  # flat nodes: the root, leaves (2, 0, 0) and (2, 0, 1)
MOVE_CHILD_NW, MOVE_STAY, MOVE_E, MOVE_PARENT = 0, 4, 5, 13


def world(kernel: str = "numpy", **kwargs):
    kwargs = {"depth": 2, "region_size": (100.0, 100.0), "n_uavs": 2, "n_targets": 2,
              "alpha": 0.5, "max_cycles": 10, "obs_noise": 0.0, "process_noise": 0.0,
              "kernel": kernel, **kwargs}  # fmt: skip
    config = MultiScaleConfig.create(**kwargs)
    return MultiScaleTables(config, 1), MultiScaleState.zeros(config, 1)


def place(state, nodes, xy, t=3):
    state.uav_node[0] = nodes
    state.targets[0] = [[x, 0.0, y, 0.0] for x, y in xy]
    state.t[0] = t


def test_the_old_names_are_aliases():
    assert ObservationConfig is MultiScaleConfig
    assert ObservationCore is MultiScaleCore
    assert MultiScaleConfig.__name__ == "MultiScaleConfig"


def move_uavs(kernel, tables, state, actions):
    if kernel == "numpy":
        stages.move_uavs(tables, state, actions)
    else:
        kernels.move_uavs(actions, state.uav_node, CompiledStep(tables).ntab)


def move_targets(kernel, tables, state, normal):
    if kernel == "numpy":
        stages.move_targets(tables, state, normal.reshape(1, -1, 4))
    else:
        compiled = CompiledStep(tables)
        kernels.move_targets(state.targets, normal, compiled.fp, compiled.ip)


@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_moves_follow_the_tree_and_unavailable_ones_stay(kernel):
    tables, state = world(kernel)
    place(state, [ROOT, NW], [(0.0, 0.0)] * 2)
    move_uavs(kernel, tables, state, np.array([[MOVE_CHILD_NW, MOVE_E]]))
    assert state.uav_node.tolist() == [[NW, NE]]
    move_uavs(kernel, tables, state, np.array([[MOVE_PARENT, MOVE_CHILD_NW]]))  # a leaf has
    assert state.uav_node.tolist() == [[ROOT, NE]]  # no child: it stays


@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_targets_move_at_constant_velocity_and_reflect(kernel):
    """x' = x + ẋ, then the mirror at the border: 98 + 5 = 103 -> 97 (ẋ flips), 10 - 12 = -2
    -> 2 (ẏ flips); with q = 4 the noise 2 * (1, 0, -1, 0.5) is added before the mirror."""
    tables, state = world(kernel)
    state.targets[0] = [[98.0, 5.0, 10.0, -12.0], [50.0, 0.0, 50.0, 1.0]]
    move_targets(kernel, tables, state, np.zeros((1, 8)))
    assert state.targets[0].tolist() == [[97.0, -5.0, 2.0, 12.0], [50.0, 0.0, 51.0, 1.0]]
    tables, state = world(kernel, process_noise=4.0)
    state.targets[0] = [[98.0, 5.0, 10.0, -12.0], [50.0, 0.0, 50.0, 1.0]]
    move_targets(kernel, tables, state, np.array([[1.0, 0.0, -1.0, 0.5, 0.0, 0.0, 0.0, 0.0]]))
    assert state.targets[0].tolist() == [[95.0, -5.0, 4.0, 11.0], [50.0, 0.0, 51.0, 1.0]]


@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_sensing_takes_the_best_observer(kernel):
    """UAV 0 on leaf NW sees target 0 at (10, 10) at resolution 1; UAV 1 at the root sees both
    at 1/2: target 0's best observer is UAV 0, target 1's (at (60, 10)) UAV 1; measurements
    without noise are the true positions, stamped with t = 3."""
    tables, state = world(kernel)
    place(state, [NW, ROOT], [(10.0, 10.0), (60.0, 10.0)])
    normal, uniform = np.zeros((1, 2 * 2 * 2)), np.zeros((1, 0))
    if kernel == "numpy":
        stages.sense(tables, state, np.array([0]), normal.reshape(1, 2, 2, 2), uniform)
    else:
        CompiledStep(tables).sense(state, np.array([0]), normal, uniform)
    assert state.seen[0].tolist() == [[True, False], [True, True]]
    assert state.observed[0].tolist() == [True, True]
    assert state.best_resolution[0].tolist() == [1.0, 0.5]
    assert state.best_uav[0].tolist() == [0, 1]
    assert state.team_z[0].tolist() == [[10.0, 10.0], [60.0, 10.0]]
    assert state.team_t[0].tolist() == [3, 3]


@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_score_hand_computed(kernel):
    """g = (1/B) Σ_j (α O_j + (1 - α) ŝ_j) = ((0.5 + 0.5) + (0.5 + 0.25)) / 2 = 0.875;
    C adds ε A - Σ_i d_i = 4 - 3 = 1; each depth histogram gains one count."""
    tables, state = world(kernel)
    place(state, [NW, ROOT], [(10.0, 10.0), (60.0, 10.0)], t=1)
    state.observed[0] = [True, True]
    state.best_resolution[0] = [1.0, 0.5]
    state.best_uav[0] = [0, 1]
    if kernel == "numpy":
        rewards = reward.score(tables, state)
    else:
        c, s = CompiledStep(tables), state
        kernels.score(s.uav_node, s.observed, s.best_resolution, s.best_uav, c.ntab, c.fp, c.ip,
                      s.upsilon, s.psi, s.cost, s.obs_counts, s.uav_depth, c.rewards)  # fmt: skip
        rewards = c.rewards
    assert rewards.tolist() == [0.875]
    assert (state.upsilon[0], state.psi[0], state.cost[0]) == (2.0, 1.5, 1)
    assert state.uav_depth[0].tolist() == [[0, 1], [1, 0]]  # UAV 0 at depth 2, UAV 1 at 1
    assert state.obs_counts[0].tolist() == [[0, 1], [1, 0]]  # by the best observer's depth
    stats = reward.episode_stats(tables, state, 0)
    assert (stats["g"], stats["upsilon"], stats["psi"]) == (0.875, 1.0, 0.75)
    assert stats["cost_per_uav_step"] == 0.5


def test_picture_hand_computed():
    """Target 0 measured at (10, 20) at t = 1, seen at t = 3 of E = 10: known, x/width 0.1,
    y/height 0.2, age 2/10; target 1 never measured: zeros."""
    tables, state = world()
    place(state, [NW, ROOT], [(0.0, 0.0)] * 2)
    state.team_z[0, 0] = [10.0, 20.0]
    state.team_t[0] = [1, -1]
    np.testing.assert_array_equal(
        features.picture(tables, state, state.team_z, state.team_t)[0],
        np.array([[1.0, 0.1, 0.2, 0.2], [0.0, 0.0, 0.0, 0.0]], dtype=np.float32),
    )


@pytest.mark.parametrize("comm_range", [np.inf, 10.0])
def test_a_copied_state_keeps_its_views(comm_range):
    _, state = world(comm_range=comm_range)
    for other in (copy.deepcopy(state), pickle.loads(pickle.dumps(state))):
        other.team_t[0, 1] = 7
        other.obs_counts[0, 1, 0] = 5
        assert other.obs_counts_flat[2] == 5 and state.obs_counts[0, 1, 0] == 0
        if np.isinf(comm_range):  # every UAV's picture is a view of the team's
            assert other.uav_t[0, 1, 1] == 7 and state.uav_t[0, 1, 1] == -1
        else:
            assert other.uav_t.flags.writeable and other.uav_t[0, 1, 1] == -1
