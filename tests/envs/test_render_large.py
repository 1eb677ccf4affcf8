"""Frames of large grids and deep quad-trees: the marks of UAVs, targets and the ground station
keep a visible size in pixels (``MIN_MARKER_PX``, at least 1 % of the map's side), and the
observation env's legend lies beside the map, never over it."""

from __future__ import annotations

import numpy as np
import pytest

from uavsurv_envs import observation_v0, search_v0
from uavsurv_envs._core import render as rd
from uavsurv_envs.multiscale import renderer as mr
from uavsurv_envs.multiscale.renderer import ObservationRenderer
from uavsurv_envs.search import renderer as sr
from uavsurv_envs.search.renderer import SearchRenderer


def longest_run(line: np.ndarray) -> int:
    """The longest run of True in a 1-D bool array."""
    best = run = 0
    for on in line.tolist():
        run = run + 1 if on else 0
        best = max(best, run)
    return best


def blob_size(frame, colour, near, reach) -> tuple[int, int]:
    """``(height, width)`` of the blob of pixels of ``colour`` within ``reach`` pixels of
    ``near`` (row, col): the longest runs along the column and the row through its centroid."""
    r, c = round(near[0]), round(near[1])
    window = frame[max(r - reach, 0) : r + reach + 1, max(c - reach, 0) : c + reach + 1]
    mask = (window == np.asarray(colour, dtype=np.uint8)).all(axis=-1)
    if not mask.any():
        return (0, 0)
    rr, cc = np.rint(np.argwhere(mask).mean(axis=0)).astype(int)
    return longest_run(mask[:, cc]), longest_run(mask[rr, :])


def search_frame(grid, **kwargs):
    env = search_v0.parallel_env(grid_shape=grid, render_mode="rgb_array", max_cycles=20, **kwargs)
    env.reset(seed=0)
    return env, env.render(), env._renderer


# ------------------------------------------------------------------ search frames
@pytest.mark.parametrize("grid", [(50, 50), (60, 35), (120, 80)])
def test_search_marks_are_at_least_the_floor_wide_on_large_grids(grid):
    rows, cols = grid
    starts = [(3, 4), (rows // 2, cols // 3), (rows - 5, cols - 6)]
    target, station = (rows // 3, cols - 10), (rows - 10, 8)
    _, frame, renderer = search_frame(grid, n_uavs=3, start=starts, target_cells=[target],
                                      ground_station=station, comm_range=0.0)  # fmt: skip
    s = renderer.cell
    floor = max(sr.MIN_MARKER_PX, round(0.01 * max(renderer.map_shape)))
    assert renderer.marker == floor and s * 0.44 < floor  # the floor binds on these grids
    for i, (r, c) in enumerate(starts):
        centre = ((r + 0.5) * s, (c + 0.5) * s)
        height, width = blob_size(frame, rd.agent_colour(i), centre, 2 * floor)
        assert min(height, width) >= floor, (i, height, width, floor)
        assert max(height, width) <= floor + 2  # a disc of the floor's size, not more
    # the target's cross and the ground station's square span at least the floor too
    lit = (frame == sr.TARGET).all(axis=-1)
    near = lit[(target[0] - 2) * s : (target[0] + 3) * s, (target[1] - 2) * s : (target[1] + 3) * s]
    spans = np.ptp(np.argwhere(near), axis=0) + 1
    assert spans.min() >= floor
    lit = (frame == sr.STATION).all(axis=-1)
    near = lit[: renderer.map_shape[0], : renderer.map_shape[1]]
    spans = np.ptp(np.argwhere(near), axis=0) + 1
    assert spans.min() >= 1.5 * floor


def test_search_marks_scale_with_the_cell_above_the_floor():
    _, _, small = search_frame((10, 10), n_uavs=2)
    assert small.uav_radius == pytest.approx(0.22 * small.cell) and 0.44 * small.cell > 10
    _, _, large = search_frame((50, 50), n_uavs=1, start=[(20, 20)])
    assert large.uav_radius == (large.marker + 1) / 2 > 0.22 * large.cell


def test_search_uavs_sharing_a_cell_stay_apart_on_large_grids():
    _, frame, renderer = search_frame((50, 50), n_uavs=2, start=[(20, 20), (20, 20)])
    s = renderer.cell
    centre = (20.5 * s, 20.5 * s)
    h, w = renderer.map_shape
    masks = [(frame[:h, :w] == rd.agent_colour(i)).all(axis=-1) for i in range(2)]
    for mask in masks:
        assert mask.sum() > 0.25 * np.pi * (renderer.marker / 2) ** 2  # neither hidden
    # their offsets grow with the discs: the two centres are most of a disc's width apart
    pts = [np.argwhere(mask).mean(axis=0) for mask in masks]
    assert np.linalg.norm(pts[0] - pts[1]) > 0.5 * renderer.marker
    assert np.linalg.norm(np.mean(pts, axis=0) - np.array(centre)) < s


def test_search_legend_stays_right_of_the_map_on_large_grids():
    env, frame, renderer = search_frame((50, 50), n_uavs=3)
    plain = SearchRenderer(env.core, env.config.render_map, legend=False).frame()
    h, w = renderer.map_shape
    assert plain.shape[:2] == (h, w) and frame.shape[1] > w
    assert np.array_equal(frame[:h, :w], plain)


# ------------------------------------------------------------------ observation frames
def observation_env(**kwargs):
    env = observation_v0.parallel_env(render_mode="rgb_array", max_cycles=6, **kwargs)
    env.reset(seed=0)
    env.step(dict.fromkeys(env.agents, 4))
    return env


def frame_args(env):
    return (env.uav_nodes(), env.core.targets[0][:, ::2], env.core.observed[0],
            env.measurements()[0])  # fmt: skip


@pytest.mark.parametrize(
    "kwargs",
    [
        {"depth": 3, "n_uavs": 2, "start": [(3, 0, 0), (1, 0, 0)]},  # both over the corner
        {"depth": 5, "n_uavs": 3, "region_size": (400.0, 200.0)},
        {"depth": 4, "n_uavs": 12, "region_size": (600.0, 150.0)},  # the panel taller than it
    ],
)
def test_observation_legend_covers_no_pixel_of_the_map(kwargs):
    env = observation_env(**kwargs)
    frame, renderer = env.render(), env._renderer
    h, w = renderer.map_shape
    assert frame.shape == (*renderer.shape, 3) == (*renderer.frame_shape(env.num_agents), 3)
    assert frame.shape[0] >= h and frame.shape[1] > w
    # the same scene with and without the legend: the map's pixels (its top-left corner
    # included) are the same, so nothing of the legend is on them
    for args in (frame_args(env), EMPTY):
        with_legend, plain = (
            ObservationRenderer(env.tree),
            ObservationRenderer(env.tree, legend=False),
        )
        for r in (with_legend, plain):
            r.reset(args[1])
        framed, bare = with_legend.frame(*args), plain.frame(*args)
        assert bare.shape[:2] == (h, w) and framed.shape[1] > w
        assert np.array_equal(framed[:h, :w], bare)
        text = np.argwhere((framed == np.asarray(mr.TEXT, np.uint8)).all(axis=-1))
        assert text.size and text[:, 1].min() >= w  # the legend's text, right of the map


EMPTY = (np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros(0, bool), np.zeros((0, 2)))
"""No UAVs, no targets, no measurements."""


def test_observation_frames_keep_their_size_through_an_episode():
    env = observation_env(depth=4, n_uavs=3)
    shape = env.render().shape
    while env.agents:
        env.step(dict.fromkeys(env.agents, 0))
        assert env.render().shape == shape


def test_observation_marks_of_deep_nodes_and_targets_keep_the_floor():
    depth = 8  # leaves of 512 / 128 = 4 pixels
    env = observation_env(depth=depth, n_uavs=2, start=[(depth, 40, 50), (depth, 90, 20)])
    frame, renderer, tree = env.render(), env._renderer, env.tree
    floor = mr.MIN_MARKER_PX
    for i, k in enumerate(env.uav_nodes().tolist()):
        x0, y0, x1, y1 = (tree.fov[k] * renderer.scale).tolist()
        assert x1 - x0 < floor
        centre = ((y0 + y1 - 1) / 2, (x0 + x1 - 1) / 2)
        height, width = blob_size(frame, rd.agent_colour(i), centre, 2 * floor)
        assert min(height, width) >= floor, (i, height, width)
    px = renderer._px(env.core.targets[0][:, ::2])
    colours = np.where(env.core.observed[0][:, None], mr.SEEN, mr.UNSEEN)
    h, w = renderer.map_shape
    inside = [j for j, (r, c) in enumerate(px) if floor <= r < h - floor and floor <= c < w - floor]
    assert inside
    # a target's disc is at least the floor wide (unless another mark is drawn over it)
    sizes = [min(blob_size(frame, colours[j], px[j], 2 * floor)) for j in inside]
    assert max(sizes) >= floor
