"""Annotated ``rgb_array`` frames (legend, step, mission features, quad-tree cells) and episode
videos (:mod:`uavsurv_envs.video`, :mod:`baselines.evaluation.video`)."""

from __future__ import annotations

import importlib.util
import os
import sys

import numpy as np
import pytest

from uavsurv_envs import observation_v0, search_v0, video
from uavsurv_envs._core import render as rd
from uavsurv_envs.multiscale.renderer import ObservationRenderer
from uavsurv_envs.search import renderer as sr
from uavsurv_envs.search.renderer import SearchRenderer

SMALL = dict(grid_shape=(5, 5), n_uavs=2, n_targets=1, max_cycles=30)


def search_env(**kwargs):
    return search_v0.parallel_env(**{**SMALL, "render_mode": "rgb_array", **kwargs})


def stay(env):
    return dict.fromkeys(env.agents, env.stay_action)


def cell_interior(frame, renderer, cell):
    """The pixels of a map cell without its grid lines."""
    s, (r, c) = renderer.cell, cell
    return frame[r * s + 2 : (r + 1) * s - 1, c * s + 2 : (c + 1) * s - 1]


# ------------------------------------------------------------------ search frames
def test_search_frame_is_uint8_rgb_of_fixed_size_with_a_panel():
    env = search_env(flight_time=12, uav_failure_prob=0.2)
    env.reset(seed=0)
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    renderer = env._renderer
    assert first.shape[1] > renderer.map_shape[1]  # the legend panel, right of the map
    while env.agents:
        env.step(stay(env))
        assert env.render().shape == first.shape  # never changes size (videos need that)
    plain = SearchRenderer(env.core, "uav_0", legend=False).frame()
    assert plain.shape[:2] == renderer.map_shape
    assert np.array_equal(plain, env.render()[: plain.shape[0], : plain.shape[1]])


def test_step_count_changes_the_panel_only():
    env = search_env()
    env.reset(seed=0)
    renderer = SearchRenderer(env.core, "uav_0")
    before = renderer.frame()
    env.core.t[0] += 1  # the step alone (the state is otherwise the same)
    after = renderer.frame()
    diff = np.any(before != after, axis=2)
    assert diff.any()
    assert not diff[:, : renderer.map_shape[1]].any()


def test_no_fly_outside_region_and_occluded_cells_are_drawn_distinctly():
    mask = np.ones((5, 5), dtype=bool)
    mask[4, 4] = False
    kwargs = dict(start=[(0, 0), (0, 1)], target_cells=[(0, 4)], ground_station=(0, 0))
    plain = search_env(**kwargs)
    plain.reset(seed=1)
    base = plain.render()
    env = search_env(region_mask=mask, no_fly_cells=[(2, 2)], occluded_cells=[(1, 3)], **kwargs)
    env.reset(seed=1)
    frame, renderer = env.render(), env._renderer
    no_fly = cell_interior(frame, renderer, (2, 2))
    outside = cell_interior(frame, renderer, (4, 4))
    occluded = cell_interior(frame, renderer, (1, 3))
    assert (no_fly == sr.NO_FLY).all(axis=-1).any() and (no_fly == sr.NO_FLY_HATCH).all(-1).any()
    assert (outside == sr.OUTSIDE).all()
    assert not np.array_equal(no_fly, outside)
    assert (occluded == sr.OCCLUDED_HATCH).all(axis=-1).any()
    for cell in [(2, 2), (4, 4), (1, 3)]:
        assert not np.array_equal(
            cell_interior(frame, renderer, cell), cell_interior(base, plain._renderer, cell)
        )
    # a plain cell is the same heat colour in both
    assert np.array_equal(
        cell_interior(frame, renderer, (3, 0)), cell_interior(base, plain._renderer, (3, 0))
    )
    # the legend gets rows for the three kinds: the frame is taller or the panel differs
    assert not np.array_equal(frame[:, renderer.map_shape[1] :], base[:, renderer.map_shape[1] :])


def test_lost_uav_is_an_x_at_its_cell():
    kwargs = dict(n_uavs=1, start=[(2, 2)], target_cells=[(0, 4)])
    alive = search_env(**kwargs)
    alive.reset(seed=0)
    alive.step(stay(alive))
    lost = search_env(**kwargs)
    lost.reset(seed=0, options={"failures": {"uav_0": 1}})
    lost.step(stay(lost))
    assert not lost.core.alive[0, 0]
    a_frame, l_frame = alive.render(), lost.render()
    s = alive._renderer.cell
    centre = 2.5 * s
    radius = s * 0.22
    colour = rd.agent_colour(0)
    side = (round(centre), round(centre + 0.7 * radius))  # on the disc, off the X's arms
    diag = (round(centre + 0.5 * radius), round(centre + 0.5 * radius))  # on an arm
    assert (a_frame[side] == colour).all() and (a_frame[diag] == colour).all()
    assert not (l_frame[side] == colour).all()
    assert (l_frame[diag] == colour).all()
    assert a_frame.shape == l_frame.shape


def test_battery_gauges_empty_as_the_uavs_fly():
    env = search_env(flight_time=20, start=[(2, 2), (2, 2)], target_cells=[(0, 4)])
    env.reset(seed=0)
    green = np.array([50, 160, 60], dtype=np.uint8)

    def gauge_pixels(frame):
        return int((frame[:, env._renderer.map_shape[1] :] == green).all(axis=-1).sum())

    full = gauge_pixels(env.render())
    assert full > 0
    for _ in range(6):
        env.step({"uav_0": 1, "uav_1": 2} if env.t % 2 == 0 else {"uav_0": 2, "uav_1": 1})
    assert 0 < gauge_pixels(env.render()) < full
    no_battery = search_env(start=[(2, 2), (2, 2)], target_cells=[(0, 4)])
    no_battery.reset(seed=0)
    assert gauge_pixels(no_battery.render()) == 0


def test_text_helpers():
    frame = np.zeros((20, 60, 3), dtype=np.uint8)
    rd.draw_text(frame, (2, 2), "t = 17", (255, 255, 255))
    h, w = rd.text_size("t = 17")
    lit = np.argwhere(frame.any(axis=-1))
    assert lit.min(axis=0).tolist() >= [2, 2]
    assert lit.max(axis=0).tolist() <= [2 + h - 1, 2 + w - 1]
    rd.draw_text(frame, (15, 55), "clipped ~\u00e9", (255, 0, 0), scale=2)  # no error at edges


# ------------------------------------------------------------------ observation frames
def test_observation_frame_draws_each_uav_node_square_and_the_quadtree():
    env = observation_v0.parallel_env(
        render_mode="rgb_array", depth=3, n_uavs=2, start=[(3, 3, 3), (2, 1, 0)], max_cycles=4
    )
    env.reset(seed=0)
    frame = env.render()
    tree, renderer = env.tree, env._renderer
    assert renderer.map_shape == (512, 512) and frame.dtype == np.uint8
    assert frame.shape == (*renderer.shape, 3) and frame.shape[1] > 512  # the panel, right
    for i, k in enumerate(env.uav_nodes().tolist()):
        x0, y0, x1, y1 = (tree.fov[k] * renderer.scale).round().astype(int).tolist()
        # the outline of the node's square, in the UAV's colour, on its four sides
        colour = rd.agent_colour(i)
        for r, c in [(y0, (x0 + x1) // 2), (y1 - 1, (x0 + x1) // 2), ((y0 + y1) // 2, x1 - 1)]:
            assert (frame[r, c] == colour).all(), (i, r, c)
    # a depth-2 cell border away from the UAVs, the legend and the targets: grey
    plain = ObservationRenderer(tree, legend=False)
    plain.reset(np.zeros((0, 2)))
    empty = plain.frame(np.zeros(0, dtype=np.int64), np.zeros((0, 2)), np.zeros(0, bool),
                        np.zeros((0, 2)))  # fmt: skip
    assert (empty[256, 400] < 255).all() and (empty[100, 400] == 255).all()


def test_observation_step_count_changes_the_legend_box_only():
    env = observation_v0.parallel_env(render_mode="rgb_array", depth=3, max_cycles=5)
    env.reset(seed=0)
    env.step(dict.fromkeys(env.agents, 4))
    r = env._renderer
    assert r.t == 1
    args = (env.uav_nodes(), env.core.targets[0][:, ::2], env.core.observed[0],
            env.measurements()[0])  # fmt: skip
    a, b = r.frame(*args, t=3), r.frame(*args, t=4)
    assert np.array_equal(env.render(), r.frame(*args, t=1))
    rows, cols = np.nonzero(np.any(a != b, axis=2))
    assert rows.size and rows.max() < 40 and cols.min() >= r.map_shape[1]  # in the panel


def test_observation_frame_keeps_the_region_shape():
    env = observation_v0.parallel_env(
        render_mode="rgb_array", region_size=(400.0, 200.0), max_cycles=5
    )
    env.reset(seed=0)
    assert env._renderer.map_shape == (256, 512) and env.render().shape[0] == 256


# ------------------------------------------------------------------ videos
HAVE_IMAGEIO = importlib.util.find_spec("imageio") is not None
needs_imageio = pytest.mark.skipif(not HAVE_IMAGEIO, reason="imageio is not installed")
needs_ffmpeg = pytest.mark.skipif(
    not HAVE_IMAGEIO or importlib.util.find_spec("imageio_ffmpeg") is None,
    reason="imageio-ffmpeg is not installed",
)


def frames_of(n, shape=(24, 30)):
    out = []
    for i in range(n):
        f = np.full((*shape, 3), 255, dtype=np.uint8)
        f[2:10, 2 + i : 8 + i] = (200, 30, 30)
        out.append(f)
    return out


def mp4_first_frame(path, shape):
    """The first frame of an MP4 of frames of ``shape`` (ffmpeg decodes it to raw RGB)."""
    import subprocess

    import imageio_ffmpeg

    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-i", str(path), "-frames:v", "1",
           "-f", "rawvideo", "-pix_fmt", "rgb24", "-"]  # fmt: skip
    raw = subprocess.run(cmd, capture_output=True, check=True).stdout
    assert len(raw) == shape[0] * shape[1] * 3
    return np.frombuffer(raw, dtype=np.uint8).reshape(*shape, 3)


def read_all(path):
    import imageio.v3

    return np.asarray(imageio.v3.imread(path, index=None))


@needs_imageio
def test_gif_round_trip(tmp_path):
    frames = frames_of(5)
    path = video.write_video(frames, tmp_path / "a.gif", fps=10)
    back = read_all(path)
    assert back.shape[0] == 5 and back.shape[1:3] == (24, 30)
    assert np.array_equal(back[..., :3], np.stack(frames))  # few colours: exact
    assert os.listdir(tmp_path) == ["a.gif"]


@needs_ffmpeg
def test_mp4_round_trip_pads_odd_sizes(tmp_path):
    frames = frames_of(6, shape=(25, 31))
    path = video.write_video(iter(frames), tmp_path / "a.mp4", fps=5)
    import imageio_ffmpeg

    n, _seconds = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert n == 6
    first = mp4_first_frame(path, (26, 32)).astype(int)  # padded to even sizes
    padded = np.pad(frames[0], ((0, 1), (0, 1), (0, 0)), mode="edge").astype(int)
    assert np.abs(first - padded).mean() < 8  # lossy, but the same picture
    assert os.listdir(tmp_path) == ["a.mp4"]


@needs_imageio
@pytest.mark.parametrize(
    ("frames", "name", "match"),
    [
        (frames_of(2), "a.avi", "must end in one of"),
        ([], "a.gif", "no frames"),
        (iter([]), "a.gif", "no frames"),
        ([np.zeros((4, 4), np.uint8)], "a.gif", r"\(H, W, 3\) uint8"),
        ([np.zeros((4, 4, 3))], "a.gif", r"\(H, W, 3\) uint8"),
        (frames_of(2) + frames_of(1, shape=(10, 10)), "a.gif", "same size"),
    ],
)
def test_write_video_errors_keep_the_old_file_and_leave_no_temp(tmp_path, frames, name, match):
    (tmp_path / name).write_bytes(b"old")
    with pytest.raises(ValueError, match=match):
        video.write_video(frames, tmp_path / name)
    assert os.listdir(tmp_path) == [name] and (tmp_path / name).read_bytes() == b"old"


@needs_ffmpeg
def test_mp4_error_mid_stream_leaves_no_temp(tmp_path):
    def frames():
        yield from frames_of(3)
        raise RuntimeError("the env broke")

    with pytest.raises(RuntimeError, match="env broke"):
        video.write_video(frames(), tmp_path / "b.mp4")
    assert os.listdir(tmp_path) == []


@needs_imageio
def test_write_video_argument_errors(tmp_path):
    with pytest.raises(ValueError, match="fps"):
        video.write_video(frames_of(2), tmp_path / "a.gif", fps=0)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        video.write_video(frames_of(2), tmp_path / "nowhere" / "a.gif")
    with pytest.raises(ValueError, match="render_mode"):
        video.record_episode(search_v0.parallel_env(**SMALL), stay, 0, tmp_path / "a.gif")


def test_missing_imageio_says_what_to_install(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "imageio", None)
    with pytest.raises(ImportError, match=r"pip install 'uavsurv\[video\]'"):
        video.write_video(frames_of(2), tmp_path / "a.gif")
    assert os.listdir(tmp_path) == []


@needs_imageio
def test_record_episode_search_policy_is_the_evaluated_episode(tmp_path):
    from baselines.base import make_policy
    from baselines.evaluation.runner import run_episode

    kwargs = {"grid_shape": (5, 5), "n_uavs": 2}
    row = run_episode("DDI", kwargs, 3)
    policy = make_policy("DDI")
    env = search_v0.parallel_env(**policy.env_kwargs(kwargs), render_mode="rgb_array")
    rec = video.record_episode(env, policy, 3, tmp_path / "ddi.gif")
    assert rec.path == tmp_path / "ddi.gif" and rec.n_frames == row["search_time"] + 1
    assert env.last_episode["search_time"] == row["search_time"]
    assert read_all(rec.path).shape[0] == rec.n_frames
    cut = video.record_episode(env, policy, 3, tmp_path / "cut.gif", max_frames=3)
    assert cut.n_frames == 3 and read_all(cut.path).shape[0] == 3


@needs_imageio
def test_record_episode_with_a_callable(tmp_path):
    env = observation_v0.parallel_env(render_mode="rgb_array", depth=3, max_cycles=4)
    rec = video.record_episode(env, lambda obs, infos: dict.fromkeys(obs, 0), 0, tmp_path / "o.gif")
    assert rec.n_frames == 5 and read_all(rec.path).shape == (5, *env._renderer.shape, 3)


@needs_imageio
def test_record_setting_search_and_observation(tmp_path):
    from baselines.evaluation.runner import Setting
    from baselines.evaluation.video import record_setting

    search = Setting("DDI", {"grid_shape": (5, 5), "n_uavs": 2}, tags={"label": "DDI"})
    paths = record_setting(search, range(7, 9), tmp_path / "videos")
    assert [p.name for p in paths] == ["DDI_A2_seed7.gif", "DDI_A2_seed8.gif"]
    assert all(p.stat().st_size > 0 for p in paths)
    obs = Setting(
        "quadtree-greedy",
        {"max_cycles": 5, "depth": 3, "n_targets": 3},
        env="observation",
        tags={"label": "greedy [w=0.5]/x"},
    )
    (path,) = record_setting(obs, [0], tmp_path / "videos")
    assert path.name.startswith("greedy-w-0.5-x-") and path.name.endswith("_A3_seed0.gif")
    assert read_all(path).shape[0] == 6
    assert sorted(os.listdir(tmp_path / "videos")) == sorted(p.name for p in [*paths, path])
    with pytest.raises(ValueError, match="fmt"):
        record_setting(search, [0], tmp_path, fmt="avi")


@needs_ffmpeg
def test_record_setting_mp4(tmp_path):
    from baselines.evaluation.runner import Setting
    from baselines.evaluation.video import record_setting

    setting = Setting("sweep", {"grid_shape": (4, 4), "n_uavs": 1, "max_cycles": 8})
    (path,) = record_setting(setting, [0], tmp_path, fmt="mp4")
    assert path.name == "sweep_A1_seed0.mp4" and path.stat().st_size > 0


def test_record_episode_stride_keeps_the_first_every_kth_and_the_last_frame(monkeypatch):
    kept = {}

    def fake_write(frames, path, fps=5):
        kept[str(path)] = list(frames)
        return path

    monkeypatch.setattr(video, "write_video", fake_write)
    monkeypatch.setattr(video, "check_video_support", lambda fmt: None)

    def hover(observations, infos):
        return dict.fromkeys(observations, 0)

    kwargs = {**SMALL, "render_mode": "rgb_array", "max_cycles": 10, "n_targets": 0}
    every = video.record_episode(search_v0.parallel_env(**kwargs), hover, 0, "all.gif")
    thinned = video.record_episode(search_v0.parallel_env(**kwargs), hover, 0, "k.gif", stride=4)
    frames = kept["all.gif"]
    assert every.n_frames == len(frames) == 11  # the reset and 10 steps
    # steps 0, 4, 8 and the last (10)
    assert thinned.n_frames == 4
    pairs = zip(kept["k.gif"], (0, 4, 8, 10), strict=True)
    assert all(np.array_equal(frame, frames[i]) for frame, i in pairs)
    with pytest.raises(ValueError, match="stride must be an integer >= 1, got 0"):
        video.record_episode(search_v0.parallel_env(**kwargs), hover, 0, "x.gif", stride=0)
