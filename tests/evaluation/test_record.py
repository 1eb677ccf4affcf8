"""Videos of evaluated episodes (``--record K``): the frame stride (every N-th frame and the
last; ``auto`` thins only long episodes), the format (GIF or MP4), the progress bar, and the
refusal of bad values, on tiny grids."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np
import pytest

import uavsurv_envs.video as env_video
from baselines.evaluation import cli, video
from baselines.evaluation.runner import Setting

pytest.importorskip("imageio")

SWEEP = Setting("sweep", {"grid_shape": (3, 4), "n_uavs": 1}, tags={"label": "sweep"})
ARGV = ["--algos", "sweep", "CS", "--grid", "3x4", "--n-uavs", "1", "--runs", "3",
        "--jobs", "1", "--no-plot", "--no-progress"]  # fmt: skip


@pytest.fixture
def written(monkeypatch):
    """The frames record_setting hands to the video writer, per file (nothing is encoded)."""
    frames: dict[str, list[np.ndarray]] = {}

    def fake_write(it, path, fps=5):
        frames[path.name] = [np.array(f) for f in it]
        path.write_bytes(b"video")
        return path

    monkeypatch.setattr(env_video, "write_video", fake_write)
    return frames


def _kept(n: int, stride: int) -> list[int]:
    idx = list(range(0, n, stride))
    return idx if idx[-1] == n - 1 else [*idx, n - 1]


def test_stride_keeps_the_first_every_nth_and_the_last_frame(tmp_path, written):
    (path,) = video.record_setting(SWEEP, [4], tmp_path, stride=1)
    every = written.pop(path.name)
    assert len(every) > 7  # the reset frame and one per step
    for stride in (2, 3, len(every) - 1, len(every) + 5):
        video.record_setting(SWEEP, [4], tmp_path, stride=stride)
        thinned = written.pop(path.name)
        assert len(thinned) == len(_kept(len(every), stride))
        for frame, k in zip(thinned, _kept(len(every), stride), strict=True):
            assert np.array_equal(frame, every[k])


def test_auto_stride_keeps_short_episodes_whole_and_thins_long_ones(tmp_path, written,
                                                                    monkeypatch):  # fmt: skip
    (path,) = video.record_setting(SWEEP, [0], tmp_path, stride=1)
    every = written.pop(path.name)
    video.record_setting(SWEEP, [0], tmp_path)  # default "auto", a short episode
    assert len(written.pop(path.name)) == len(every)
    monkeypatch.setattr(video, "AUTO_MAX_FRAMES", 4)
    video.record_setting(SWEEP, [0], tmp_path)
    thinned = written.pop(path.name)
    assert 2 <= len(thinned) <= 4
    assert np.array_equal(thinned[0], every[0]) and np.array_equal(thinned[-1], every[-1])


@pytest.mark.parametrize("n", [1, 2, 299, 300, 301, 599, 1141, 10_000])
def test_auto_stride_keeps_at_most_the_limit(n):
    stride = video.auto_stride(n)
    assert len(_kept(n, stride)) <= video.AUTO_MAX_FRAMES
    assert stride == 1 or len(_kept(n, stride - 1)) > video.AUTO_MAX_FRAMES  # the smallest
    assert video.auto_stride(300) == 1 and video.auto_stride(301) == 2
    assert video.auto_stride(1141) == 4


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"stride": 0}, "stride must be 'auto' or an integer >= 1, got 0"),
        ({"stride": "2"}, "stride must be 'auto' or an integer >= 1, got '2'"),
        ({"max_frames": 0}, "max_frames must be an integer >= 1 or None, got 0"),
        ({"fps": -1.0}, "fps must be a positive number or None, got -1.0"),
    ],
)
def test_record_setting_refuses_bad_values_by_name(tmp_path, kwargs, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        video.record_setting(SWEEP, [0], tmp_path, **kwargs)
    with pytest.raises(ValueError, match="limit must be >= 2"):
        video.auto_stride(10, limit=1)


def test_cli_record_writes_gifs_of_the_first_k_episodes(tmp_path, capsys):
    argv = [*ARGV, "--out", str(tmp_path), "--record", "2", "--record-stride", "2"]
    assert cli.main(argv) == 0
    names = sorted(p.name for p in (tmp_path / "evaluate_videos").iterdir())
    assert names == ["CS_A1_seed0.gif", "CS_A1_seed1.gif", "sweep_A1_seed0.gif",
                     "sweep_A1_seed1.gif"]  # fmt: skip
    assert "4 videos in" in capsys.readouterr().out
    assert json.loads((tmp_path / "evaluate.json").read_text())["rows"] == 2 * 3


def test_cli_record_mp4(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    argv = [*ARGV, "--algos", "sweep", "--out", str(tmp_path), "--record", "1",
            "--record-format", "mp4"]  # fmt: skip
    assert cli.main(argv) == 0
    (path,) = (tmp_path / "evaluate_videos").iterdir()
    assert path.name == "sweep_A1_seed0.mp4" and path.stat().st_size > 0


def test_cli_record_mp4_without_imageio_ffmpeg_says_what_to_install(tmp_path, capsys,
                                                                     monkeypatch):  # fmt: skip
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    argv = [*ARGV, "--out", str(tmp_path), "--record", "1", "--record-format", "mp4"]
    with pytest.raises(SystemExit) as exit_:
        cli.main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "--record-format mp4: writing .mp4 videos needs imageio-ffmpeg" in err
    assert "pip install 'uavsurv[video]'" in err
    assert not (tmp_path / "evaluate.json").exists()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--record", "1", "--record-stride", "0"],
         "argument --record-stride: must be 'auto' or an integer >= 1, got '0'"),
        (["--record", "1", "--record-stride", "x"],
         "argument --record-stride: must be 'auto' or an integer >= 1, got 'x'"),
        (["--record", "1", "--record-format", "avi"], "argument --record-format: invalid choice"),
        (["--record-stride", "2"], "--record-stride needs --record K"),
        (["--record-format", "mp4"], "--record-format needs --record K"),
        (["--record", "-1"], "--record must be >= 0"),
    ],
)  # fmt: skip
def test_cli_refuses_bad_record_options(tmp_path, capsys, extra, message):
    with pytest.raises(SystemExit) as exit_:
        cli.main([*ARGV, "--out", str(tmp_path), *extra])
    assert exit_.value.code == 2
    assert message in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_record_progress_bar_counts_videos(tmp_path, capsys, written):
    pytest.importorskip("tqdm")
    args = argparse.Namespace(seed=0, record=2, runs=3, record_format="gif", record_stride=1)
    settings = [SWEEP, Setting("CS", SWEEP.env_kwargs, tags={"label": "CS"})]
    paths = cli._record(args, settings, tmp_path / "evaluate", progress=True)
    assert len(paths) == 4
    err = capsys.readouterr().err
    # the bar over the 4 videos (its later counts are drawn at tqdm's own refresh interval, so
    # only its first state is certain to be printed)
    assert "videos" in err and "0/4" in err
