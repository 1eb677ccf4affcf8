"""Episode videos: ``rgb_array`` frames written as an animated GIF or an MP4 file.

Needs imageio (GIF through its pillow plugin, MP4 through imageio-ffmpeg), imported only when a
video is written: ``pip install 'uavsurv[video]'``::

    from uavsurv_envs import search_v0
    from uavsurv_envs.video import record_episode

    env = search_v0.parallel_env(grid_shape=(5, 5), render_mode="rgb_array")
    rec = record_episode(env, lambda obs, infos: {a: 4 for a in obs}, seed=0, path="ep.gif")
    print(rec.path, rec.n_frames)

A file is written atomically: to a hidden temporary file beside it, renamed over ``path`` once
complete, so that ``path`` is either the whole video or untouched (an earlier file included).
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

__all__ = ["FORMATS", "Recording", "check_video_support", "record_episode", "write_video"]

FORMATS = (".gif", ".mp4")
"""The file extensions :func:`write_video` writes."""

_INSTALL = "pip install 'uavsurv[video]'"


class Recording(NamedTuple):
    """What :func:`record_episode` wrote: the file and its number of frames (the reset frame
    and one per step taken)."""

    path: Path
    n_frames: int


def _imageio(ext: str) -> Any:
    """``imageio`` (and, for MP4, a check that imageio-ffmpeg is there), or a clear error."""
    try:
        import imageio
    except ImportError as exc:
        raise ImportError(f"writing {ext} videos needs imageio: {_INSTALL}") from exc
    if ext == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError as exc:
            raise ImportError(f"writing .mp4 videos needs imageio-ffmpeg: {_INSTALL}") from exc
    else:
        try:
            import PIL  # noqa: F401
        except ImportError as exc:
            raise ImportError(f"writing .gif videos needs pillow: {_INSTALL}") from exc
    return imageio


def check_video_support(fmt: str) -> None:
    """Check that videos of ``fmt`` (``"gif"``, ``"mp4"``, with or without the dot) can be
    written here, before a long run (the evaluation CLI's ``--record``).

    Raises:
        ValueError: an unknown format.
        ImportError: a library it needs is missing (the message says what to install).
    """
    ext = fmt.lower() if fmt.startswith(".") else f".{fmt.lower()}"
    if ext not in FORMATS:
        raise ValueError(f"video format must be one of {FORMATS}, got {fmt!r}")
    _imageio(ext)


def _checked(frames: Iterable[np.ndarray]) -> Iterator[np.ndarray]:
    """The frames, each checked to be an ``(H, W, 3) uint8`` array of the first one's size."""
    shape = None
    for i, frame in enumerate(frames):
        frame = np.asarray(frame)
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(
                f"frame {i} must be an (H, W, 3) uint8 array, got {frame.dtype} {frame.shape}"
            )
        if shape is None:
            shape = frame.shape
        elif frame.shape != shape:
            raise ValueError(f"frame {i} has shape {frame.shape}, frame 0 {shape}: a video's "
                             "frames must all have the same size")  # fmt: skip
        yield frame


def _even(frame: np.ndarray) -> np.ndarray:
    """Pad to even height and width (H.264 in yuv420p needs them), repeating the edge."""
    h, w = frame.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return frame
    return np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


def write_video(frames: Iterable[np.ndarray], path: str | os.PathLike, fps: float = 5) -> Path:
    """Write ``frames`` to ``path`` as a GIF (``.gif``, looping) or an MP4 (``.mp4``, H.264).

    The frames are consumed one at a time (an MP4 streams to ffmpeg, so a generator keeps the
    memory small; a GIF is assembled by pillow at the end). MP4 frames of odd height or width
    get one row/column repeated (H.264 needs even sizes). In a GIF, pillow merges a frame
    identical to the previous one into it (a longer display, same look).

    Args:
        frames: ``(H, W, 3) uint8`` arrays, all of one size (``env.render()`` frames).
        path: the file; its extension chooses the format; its folder must exist.
        fps: frames per second (> 0).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        ValueError: an unknown extension, ``fps <= 0``, no frames, or a malformed frame
            (nothing is written, an existing ``path`` is kept).
        ImportError: imageio (or imageio-ffmpeg for MP4) is missing.
        FileNotFoundError: the folder of ``path`` does not exist.
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in FORMATS:
        raise ValueError(f"video path must end in one of {FORMATS}, got {str(path)!r}")
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not np.isfinite(fps):
        raise ValueError(f"fps must be a positive number, got {fps!r}")
    if fps <= 0:
        raise ValueError(f"fps must be > 0, got {fps!r}")
    imageio = _imageio(ext)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"folder {str(path.parent)!r} of the video does not exist")
    # Hidden, unique, beside the target (same file system for os.replace), same extension.
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp{ext}")
    try:
        write = _write_gif if ext == ".gif" else _write_mp4
        n = write(imageio, tmp, frames, fps)
        if n == 0:
            raise ValueError("no frames to write: frames is empty")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _write_gif(imageio: Any, tmp: Path, frames: Iterable[np.ndarray], fps: float) -> int:
    from imageio import v3

    n = 0
    with v3.imopen(tmp, "w", plugin="pillow", extension=".gif") as file:
        for frame in _checked(frames):
            # pillow takes the duration of a frame in milliseconds; loop=0: forever.
            # (pillow's keywords; imageio's typed plugin base names none of them)
            file.write(frame, is_batch=False, duration=1000.0 / fps, loop=0)  # type: ignore[call-arg]
            n += 1
    return n  # the plugin saves the file on closing (nothing when there is no frame)


def _write_mp4(imageio: Any, tmp: Path, frames: Iterable[np.ndarray], fps: float) -> int:
    n = 0
    writer = imageio.v2.get_writer(
        tmp,
        format="FFMPEG",
        mode="I",
        fps=fps,
        codec="libx264",
        pixelformat="yuv420p",
        macro_block_size=1,  # frames are padded to even sizes here, never rescaled
        ffmpeg_log_level="error",
    )
    try:
        for frame in _checked(frames):
            writer.append_data(_even(frame))
            n += 1
    finally:
        writer.close()
    return n


def record_episode(
    env: Any,
    act: Callable[[dict, dict], dict] | Any,
    seed: int | None,
    path: str | os.PathLike,
    fps: float | None = None,
    max_frames: int | None = None,
    stride: int = 1,
) -> Recording:
    """Play one episode of a ParallelEnv and write its frames as a video.

    The env (built with ``render_mode="rgb_array"``) is reset with ``seed`` and stepped with
    ``act(observations, infos) -> actions`` until no agent is left (or ``max_frames`` frames
    are taken); the frame of the reset and one after every step go to :func:`write_video`.
    Rendering does not change the episode: it is the one the same seed and actions give
    without rendering.

    Args:
        env: a ``search_v0`` or ``observation_v0`` ParallelEnv (any ParallelEnv whose
            ``render()`` gives ``(H, W, 3) uint8`` frames).
        act: the actions of a step, as a callable, or a policy object with ``reset(env,
            seed=...)`` and ``act(observations, infos)`` (a :mod:`baselines` policy), which is
            reset after the env, as the evaluation does.
        seed: the episode's seed (``env.reset(seed=seed)``).
        path: ``.gif`` or ``.mp4`` file (see :func:`write_video`).
        fps: frames per second; default ``env.metadata["render_fps"]`` (else 5).
        max_frames: stop after this many steps' frames (``None``: the whole episode).
        stride: keep the frame of the reset, of every ``stride``-th step and of the last step
            (1: every frame); only kept frames are rendered. The video plays ``stride`` times
            faster at the same ``fps``.

    Returns:
        :class:`Recording` ``(path, n_frames)``.

    Raises:
        ValueError: the env's ``render_mode`` is not ``"rgb_array"``, ``max_frames < 1``, or
            an invalid ``path``/``fps`` (checked before the episode starts).
    """
    path = Path(path)
    if getattr(env, "render_mode", None) != "rgb_array":
        raise ValueError("record_episode needs an env built with render_mode='rgb_array', got "
                         f"render_mode={getattr(env, 'render_mode', None)!r}")  # fmt: skip
    if max_frames is not None and (
        isinstance(max_frames, bool) or not isinstance(max_frames, (int, np.integer))
        or max_frames < 1
    ):  # fmt: skip
        raise ValueError(f"max_frames must be an integer >= 1 or None, got {max_frames!r}")
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or stride < 1:
        raise ValueError(f"stride must be an integer >= 1, got {stride!r}")
    if fps is None:
        fps = (getattr(env, "metadata", None) or {}).get("render_fps") or 5
    if path.suffix.lower() not in FORMATS:
        raise ValueError(f"video path must end in one of {FORMATS}, got {str(path)!r}")
    check_video_support(path.suffix)  # a missing library fails before the episode is played
    policy = act if hasattr(act, "act") and hasattr(act, "reset") else None
    if policy is None and not callable(act):
        raise TypeError(f"act must be callable or a policy with act() and reset(), got {act!r}")
    step_actions = act if policy is None else policy.act
    count = [0]

    def frames() -> Iterator[np.ndarray]:
        observations, infos = env.reset(seed=seed)
        if policy is not None:
            policy.reset(env, seed=seed)
        steps = 0
        count[0] = 1
        yield env.render()
        while env.agents and (max_frames is None or steps + 1 < max_frames):
            observations, _r, _te, _tr, infos = env.step(step_actions(observations, infos))
            steps += 1
            if steps % stride == 0 or not env.agents or steps + 1 == max_frames:
                count[0] += 1
                yield env.render()  # every stride-th step, and the last (how it ended)

    written = write_video(frames(), path, fps)
    return Recording(written, count[0])
