"""Numpy-only raster helpers for ``rgb_array`` frames, and a lazy matplotlib window for ``human``.

Frames are ``(H, W, 3) uint8`` arrays drawn in place. Nothing here imports matplotlib unless a
window or a PNG file is asked for (``render`` extra).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

# Distinct colours for up to 10 agents, then cycled (tab10).
PALETTE = np.array(
    [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
        [188, 189, 34],
        [23, 190, 207],
    ],
    dtype=np.uint8,
)


def agent_colour(i: int) -> np.ndarray:
    """RGB colour of agent ``i``."""
    return PALETTE[i % len(PALETTE)]


def heat_colours(values: np.ndarray) -> np.ndarray:
    """Map values in [0, 1] to RGB uint8: white (0) to dark red (1) through orange."""
    v = np.clip(np.asarray(values, dtype=np.float64), 0.0, 1.0)[..., None]
    low = np.array([255.0, 255.0, 255.0])
    mid = np.array([253.0, 174.0, 97.0])
    high = np.array([165.0, 0.0, 38.0])
    out = np.where(v < 0.5, low + (mid - low) * (v / 0.5), mid + (high - mid) * ((v - 0.5) / 0.5))
    return out.astype(np.uint8)


def fill_rect(frame: np.ndarray, r0: int, c0: int, r1: int, c1: int, colour) -> None:
    """Fill pixel rows ``[r0, r1)`` and columns ``[c0, c1)`` (clipped to the frame)."""
    h, w = frame.shape[:2]
    r0, r1 = max(0, r0), min(h, r1)
    c0, c1 = max(0, c0), min(w, c1)
    if r0 < r1 and c0 < c1:
        frame[r0:r1, c0:c1] = colour


def blend_rect(frame: np.ndarray, r0: int, c0: int, r1: int, c1: int, colour, alpha: float) -> None:
    """Alpha-blend ``colour`` over a rectangle (clipped to the frame)."""
    h, w = frame.shape[:2]
    r0, r1 = max(0, r0), min(h, r1)
    c0, c1 = max(0, c0), min(w, c1)
    if r0 < r1 and c0 < c1:
        region = frame[r0:r1, c0:c1].astype(np.float32)
        region = (1.0 - alpha) * region + alpha * np.asarray(colour, dtype=np.float32)
        frame[r0:r1, c0:c1] = region.astype(np.uint8)


def draw_rect_outline(
    frame: np.ndarray, r0: int, c0: int, r1: int, c1: int, colour, width: int = 1
) -> None:
    """Draw the outline of a rectangle."""
    fill_rect(frame, r0, c0, r0 + width, c1, colour)
    fill_rect(frame, r1 - width, c0, r1, c1, colour)
    fill_rect(frame, r0, c0, r1, c0 + width, colour)
    fill_rect(frame, r0, c1 - width, r1, c1, colour)


def draw_line(
    frame: np.ndarray, p0: tuple[float, float], p1: tuple[float, float], colour, width: int = 1
) -> None:
    """Draw a line between pixel points ``(row, col)`` by dense sampling (vectorised)."""
    (r0, c0), (r1, c1) = p0, p1
    n = int(max(abs(r1 - r0), abs(c1 - c0))) + 2
    t = np.linspace(0.0, 1.0, n)
    rr = np.rint(r0 + (r1 - r0) * t).astype(int)
    cc = np.rint(c0 + (c1 - c0) * t).astype(int)
    h, w = frame.shape[:2]
    half = width // 2
    for dr in range(-half, width - half):
        for dc in range(-half, width - half):
            r, c = rr + dr, cc + dc
            ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
            frame[r[ok], c[ok]] = colour


def draw_disc(frame: np.ndarray, centre: tuple[float, float], radius: float, colour) -> None:
    """Fill a disc of ``radius`` pixels around ``centre`` ``(row, col)``."""
    h, w = frame.shape[:2]
    r0, r1 = int(max(0, np.floor(centre[0] - radius))), int(min(h, np.ceil(centre[0] + radius) + 1))
    c0, c1 = int(max(0, np.floor(centre[1] - radius))), int(min(w, np.ceil(centre[1] + radius) + 1))
    if r0 >= r1 or c0 >= c1:
        return
    rr, cc = np.mgrid[r0:r1, c0:c1]
    mask = (rr - centre[0]) ** 2 + (cc - centre[1]) ** 2 <= radius**2
    frame[r0:r1, c0:c1][mask] = colour


def draw_cross(
    frame: np.ndarray, centre: tuple[float, float], size: float, colour, width: int = 2
) -> None:
    """Draw an X of half-size ``size`` pixels around ``centre``."""
    r, c = centre
    draw_line(frame, (r - size, c - size), (r + size, c + size), colour, width)
    draw_line(frame, (r - size, c + size), (r + size, c - size), colour, width)


class HumanWindow:
    """A matplotlib window that shows frames; warns once and does nothing without a display."""

    def __init__(self, title: str) -> None:
        self.title = title
        self._fig: Any = None  # matplotlib's Figure and AxesImage once a window is open
        self._img: Any = None
        self._disabled = False

    def show(self, frame: np.ndarray) -> None:
        if self._disabled:
            return
        try:
            import matplotlib

            if matplotlib.get_backend().lower() in ("agg", "pdf", "svg", "ps", "cairo", "template"):
                raise RuntimeError(f"matplotlib backend {matplotlib.get_backend()!r} has no window")
            import matplotlib.pyplot as plt
        except (ImportError, RuntimeError) as exc:  # no display or no matplotlib
            warnings.warn(
                f"render_mode='human' cannot open a window ({exc}); nothing is shown", stacklevel=3
            )
            self._disabled = True
            return
        if self._fig is None:
            plt.ion()
            self._fig, ax = plt.subplots(num=self.title)
            ax.set_axis_off()
            self._img = ax.imshow(frame)
        else:
            self._img.set_data(frame)
        self._fig.canvas.draw_idle()
        plt.pause(0.001)

    def close(self) -> None:
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None


def save_png(frame: np.ndarray, path: str) -> None:
    """Write an ``(H, W, 3) uint8`` frame to a PNG file (needs matplotlib, ``render`` extra)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    plt.imsave(path, frame)


# -- text, hatching, legends ------------------------------------------------------------------
# A 5 x 7 bitmap font of printable ASCII (one glyph per character: seven rows of five pixels,
# ``#`` on), so that frames carry text without a font library; unknown characters draw as "?".
_GLYPHS = {
    " ": "..... ..... ..... ..... ..... ..... .....",
    "!": "..#.. ..#.. ..#.. ..#.. ..#.. ..... ..#..",
    '"': ".#.#. .#.#. ..... ..... ..... ..... .....",
    "#": ".#.#. .#.#. ##### .#.#. ##### .#.#. .#.#.",
    "$": "..#.. .#### #.#.. .###. ..#.# ####. ..#..",
    "%": "##... ##..# ...#. ..#.. .#... #..## ...##",
    "&": ".##.. #..#. #.#.. .#... #.#.# #..#. .##.#",
    "'": "..#.. ..#.. ..... ..... ..... ..... .....",
    "(": "...#. ..#.. .#... .#... .#... ..#.. ...#.",
    ")": ".#... ..#.. ...#. ...#. ...#. ..#.. .#...",
    "*": "..... ..#.. #.#.# .###. #.#.# ..#.. .....",
    "+": "..... ..#.. ..#.. ##### ..#.. ..#.. .....",
    ",": "..... ..... ..... ..... .##.. ..#.. .#...",
    "-": "..... ..... ..... ##### ..... ..... .....",
    ".": "..... ..... ..... ..... ..... .##.. .##..",
    "/": "..... ....# ...#. ..#.. .#... #.... .....",
    "0": ".###. #...# #..## #.#.# ##..# #...# .###.",
    "1": "..#.. .##.. ..#.. ..#.. ..#.. ..#.. .###.",
    "2": ".###. #...# ....# ...#. ..#.. .#... #####",
    "3": "##### ...#. ..#.. ...#. ....# #...# .###.",
    "4": "...#. ..##. .#.#. #..#. ##### ...#. ...#.",
    "5": "##### #.... ####. ....# ....# #...# .###.",
    "6": "..##. .#... #.... ####. #...# #...# .###.",
    "7": "##### ....# ...#. ..#.. .#... .#... .#...",
    "8": ".###. #...# #...# .###. #...# #...# .###.",
    "9": ".###. #...# #...# .#### ....# ...#. .##..",
    ":": "..... .##.. .##.. ..... .##.. .##.. .....",
    ";": "..... .##.. .##.. ..... .##.. ..#.. .#...",
    "<": "...#. ..#.. .#... #.... .#... ..#.. ...#.",
    "=": "..... ..... ##### ..... ##### ..... .....",
    ">": ".#... ..#.. ...#. ....# ...#. ..#.. .#...",
    "?": ".###. #...# ....# ...#. ..#.. ..... ..#..",
    "@": ".###. #...# ....# .##.# #.#.# #.#.# .###.",
    "A": ".###. #...# #...# ##### #...# #...# #...#",
    "B": "####. #...# #...# ####. #...# #...# ####.",
    "C": ".###. #...# #.... #.... #.... #...# .###.",
    "D": "###.. #..#. #...# #...# #...# #..#. ###..",
    "E": "##### #.... #.... ####. #.... #.... #####",
    "F": "##### #.... #.... ####. #.... #.... #....",
    "G": ".###. #...# #.... #.### #...# #...# .####",
    "H": "#...# #...# #...# ##### #...# #...# #...#",
    "I": ".###. ..#.. ..#.. ..#.. ..#.. ..#.. .###.",
    "J": "..### ...#. ...#. ...#. ...#. #..#. .##..",
    "K": "#...# #..#. #.#.. ##... #.#.. #..#. #...#",
    "L": "#.... #.... #.... #.... #.... #.... #####",
    "M": "#...# ##.## #.#.# #.#.# #...# #...# #...#",
    "N": "#...# #...# ##..# #.#.# #..## #...# #...#",
    "O": ".###. #...# #...# #...# #...# #...# .###.",
    "P": "####. #...# #...# ####. #.... #.... #....",
    "Q": ".###. #...# #...# #...# #.#.# #..#. .##.#",
    "R": "####. #...# #...# ####. #.#.. #..#. #...#",
    "S": ".#### #.... #.... .###. ....# ....# ####.",
    "T": "##### ..#.. ..#.. ..#.. ..#.. ..#.. ..#..",
    "U": "#...# #...# #...# #...# #...# #...# .###.",
    "V": "#...# #...# #...# #...# #...# .#.#. ..#..",
    "W": "#...# #...# #...# #.#.# #.#.# #.#.# .#.#.",
    "X": "#...# #...# .#.#. ..#.. .#.#. #...# #...#",
    "Y": "#...# #...# .#.#. ..#.. ..#.. ..#.. ..#..",
    "Z": "##### ....# ...#. ..#.. .#... #.... #####",
    "[": ".###. .#... .#... .#... .#... .#... .###.",
    "\\": "..... #.... .#... ..#.. ...#. ....# .....",
    "]": ".###. ...#. ...#. ...#. ...#. ...#. .###.",
    "^": "..#.. .#.#. #...# ..... ..... ..... .....",
    "_": "..... ..... ..... ..... ..... ..... #####",
    "`": ".#... ..#.. ..... ..... ..... ..... .....",
    "a": "..... ..... .###. ....# .#### #...# .####",
    "b": "#.... #.... #.##. ##..# #...# #...# ####.",
    "c": "..... ..... .###. #.... #.... #...# .###.",
    "d": "....# ....# .##.# #..## #...# #...# .####",
    "e": "..... ..... .###. #...# ##### #.... .###.",
    "f": "..##. .#..# .#... ###.. .#... .#... .#...",
    "g": "..... ..... .#### #...# .#### ....# .###.",
    "h": "#.... #.... #.##. ##..# #...# #...# #...#",
    "i": "..#.. ..... .##.. ..#.. ..#.. ..#.. .###.",
    "j": "...#. ..... ..##. ...#. ...#. #..#. .##..",
    "k": "#.... #.... #..#. #.#.. ##... #.#.. #..#.",
    "l": ".##.. ..#.. ..#.. ..#.. ..#.. ..#.. .###.",
    "m": "..... ..... ##.#. #.#.# #.#.# #...# #...#",
    "n": "..... ..... #.##. ##..# #...# #...# #...#",
    "o": "..... ..... .###. #...# #...# #...# .###.",
    "p": "..... ..... ####. #...# ####. #.... #....",
    "q": "..... ..... .##.# #..## .#### ....# ....#",
    "r": "..... ..... #.##. ##..# #.... #.... #....",
    "s": "..... ..... .###. #.... .###. ....# ####.",
    "t": ".#... .#... ###.. .#... .#... .#..# ..##.",
    "u": "..... ..... #...# #...# #...# #..## .##.#",
    "v": "..... ..... #...# #...# #...# .#.#. ..#..",
    "w": "..... ..... #...# #...# #.#.# #.#.# .#.#.",
    "x": "..... ..... #...# .#.#. ..#.. .#.#. #...#",
    "y": "..... ..... #...# #...# .#### ....# .###.",
    "z": "..... ..... ##### ...#. ..#.. .#... #####",
    "{": "...#. ..#.. ..#.. .#... ..#.. ..#.. ...#.",
    "|": "..#.. ..#.. ..#.. ..#.. ..#.. ..#.. ..#..",
    "}": ".#... ..#.. ..#.. ...#. ..#.. ..#.. .#...",
    "~": "..... ..... .#... #.#.# ...#. ..... .....",
}
GLYPH_H, GLYPH_W = 7, 5
_FONT: dict[str, np.ndarray] = {}


def _glyph(ch: str) -> np.ndarray:
    """The ``(7, 5)`` bool bitmap of a character (built once per character)."""
    glyph = _FONT.get(ch)
    if glyph is None:
        rows = _GLYPHS.get(ch, _GLYPHS["?"]).split()
        glyph = np.array([[x == "#" for x in row] for row in rows], dtype=bool)
        _FONT[ch] = glyph
    return glyph


def text_size(text: str, scale: int = 1) -> tuple[int, int]:
    """``(height, width)`` in pixels of ``text`` drawn by :func:`draw_text` (one line)."""
    if not text:
        return (GLYPH_H * scale, 0)
    return (GLYPH_H * scale, (len(text) * (GLYPH_W + 1) - 1) * scale)


def draw_text(
    frame: np.ndarray, top_left: tuple[int, int], text: str, colour, scale: int = 1
) -> None:
    """Draw one line of ``text`` with its top-left corner at pixel ``(row, col)`` (clipped);
    ``scale`` enlarges the 5 x 7 font by an integer factor."""
    h, w = frame.shape[:2]
    r0, c0 = int(top_left[0]), int(top_left[1])
    step = (GLYPH_W + 1) * scale
    for i, ch in enumerate(text):
        if ch == " ":
            continue
        glyph = _glyph(ch)
        if scale > 1:
            glyph = np.repeat(np.repeat(glyph, scale, axis=0), scale, axis=1)
        gr, gc = r0, c0 + i * step
        rr0, cc0 = max(gr, 0), max(gc, 0)
        rr1, cc1 = min(gr + glyph.shape[0], h), min(gc + glyph.shape[1], w)
        if rr0 >= rr1 or cc0 >= cc1:
            continue
        mask = glyph[rr0 - gr : rr1 - gr, cc0 - gc : cc1 - gc]
        frame[rr0:rr1, cc0:cc1][mask] = colour


def hatch_mask(shape: tuple[int, int], spacing: int, width: int = 1, anti: bool = False):
    """``(H, W)`` bool mask of diagonal lines every ``spacing`` pixels (``anti``: the other
    diagonal), to combine with a region mask for hatching."""
    rr, cc = np.ogrid[: shape[0], : shape[1]]
    diag = (rr - cc) if anti else (rr + cc)
    return (diag % max(int(spacing), 2)) < max(int(width), 1)


def draw_bar(
    frame: np.ndarray, r0: int, c0: int, r1: int, c1: int, fraction: float, colour
) -> None:
    """A horizontal gauge: a light box filled to ``fraction`` (clipped to [0, 1])."""
    fill_rect(frame, r0, c0, r1, c1, (235, 235, 235))
    f = float(np.clip(fraction, 0.0, 1.0)) if np.isfinite(fraction) else 0.0
    inner = c0 + 1 + round((c1 - c0 - 2) * f)
    fill_rect(frame, r0 + 1, c0 + 1, r1 - 1, inner, colour)
    draw_rect_outline(frame, r0, c0, r1, c1, (90, 90, 90))


def legend_size(labels: list[str], scale: int = 1, extra_width: int = 0) -> tuple[int, int]:
    """``(height, width)`` of a :func:`draw_legend` box of ``labels`` (``extra_width``: pixels
    added to the right of the longest label, e.g. for a gauge)."""
    pad, line = 4 * scale, LEGEND_LINE * scale
    text_w = max((text_size(label, scale)[1] for label in labels), default=0)
    width = pad + LEGEND_SWATCH * scale + 3 * scale + text_w + extra_width + pad
    height = 2 * pad + line * (len(labels) - 1) + (LEGEND_SWATCH - 1) * scale
    return (height, width)


MIN_MARKER_PX = 10
"""The least width in pixels of the marks of things in both envs' frames (a UAV's disc or
mark, a target's cross or disc), whatever the grid or the quad-tree depth."""

LEGEND_LINE = 12
"""Pixels (times the scale) from one legend row to the next."""
LEGEND_SWATCH = 11
"""Side in pixels (times the scale) of a legend row's swatch box."""


def draw_legend(
    frame: np.ndarray,
    top_left: tuple[int, int],
    entries: list[tuple[str, Any]],
    scale: int = 1,
    text_colour=(30, 30, 30),
) -> list[tuple[int, int]]:
    """Draw legend rows from ``top_left`` (no background): each entry is ``(label, swatch)``
    with ``swatch(frame, r0, c0, r1, c1)`` drawing the key into its box (or None for a text-only
    row). Returns each row's ``(row, col)`` just right of its label (for gauges)."""
    pad, line, sw = 4 * scale, LEGEND_LINE * scale, LEGEND_SWATCH * scale
    r, c = int(top_left[0]) + pad, int(top_left[1]) + pad
    ends = []
    for label, swatch in entries:
        if swatch is not None:
            swatch(frame, r - scale, c, r - scale + sw, c + sw)
        tc = c + sw + 3 * scale
        draw_text(frame, (r + scale, tc), label, text_colour, scale)
        ends.append((r, tc + text_size(label, scale)[1]))
        r += line
    return ends
