"""The search world as data (uavsurv_envs/search/state.py): the core's attributes are the fields
of its SearchState and SearchTables, read and written through."""

from __future__ import annotations

import copy
import pickle

import numpy as np

from uavsurv_envs.search import SearchConfig, SearchCore
from uavsurv_envs.search.core import FORWARDED_STATE_FIELDS, TABLE_FIELDS
from uavsurv_envs.search.state import STATE_FIELDS, SearchState


def test_every_forwarded_field_reads_its_holder():
    core = SearchCore(SearchConfig.create(grid_shape=(3, 4), n_uavs=2, occluded_cells=[(0, 0)]), 3)
    assert FORWARDED_STATE_FIELDS == STATE_FIELDS
    # every attribute of the tables but the two the core holds itself (and its method flat)
    assert set(TABLE_FIELDS) == set(vars(core.tables)) - {"config", "n_envs"}
    for name in (*FORWARDED_STATE_FIELDS, *TABLE_FIELDS):
        assert isinstance(getattr(SearchCore, name), property), name
    for name in FORWARDED_STATE_FIELDS:
        assert getattr(core, name) is getattr(core.search_state, name), name
    for name in TABLE_FIELDS:
        assert getattr(core, name) is getattr(core.tables, name), name


def test_writing_an_attribute_writes_the_state():
    core = SearchCore(SearchConfig.create(grid_shape=(3, 4), n_uavs=2), 2)
    new = np.ones_like(core.logodds)
    core.logodds = new
    assert core.search_state.logodds is new
    assert isinstance(core.search_state, SearchState)
    assert core.pos.shape == (2, 2) and core.logodds.shape == (2, 3, 12)  # A = 2, H = A + 1


def test_copies_hold_their_own_state():
    core = SearchCore(SearchConfig.create(grid_shape=(3, 4), n_uavs=2), 2)
    core.reset([0, 1], [np.random.default_rng(0), np.random.default_rng(1)])
    for twin in (copy.deepcopy(core), pickle.loads(pickle.dumps(core))):
        assert twin.search_state is not core.search_state
        assert np.array_equal(twin.pos, core.pos)
        twin.pos[:] = 0
        assert twin.search_state.pos is twin.pos
