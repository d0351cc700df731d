"""A small braille rasteriser over a Rich :class:`~rich.text.Text` (no dependency).

Each terminal cell holds a 2 x 4 grid of dots (Unicode braille, U+2800 + a dot bit mask), so a
canvas of ``w x h`` cells has ``2w x 4h`` pixels; with a cell about twice as tall as wide the
pixels are square.  Pixel ``(0, 0)`` is the top-left; :class:`Viewport` maps world metres (y up)
onto pixels.  Colour is per cell (the last stroke that touched a cell wins): that is what a
terminal can show.  Drawing a frame is a few thousand integer operations, cheap at UI rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rich.text import Text

__all__ = ["BRAILLE_BASE", "BrailleCanvas", "Viewport"]

BRAILLE_BASE = 0x2800
"""Unicode code point of the empty braille pattern (Unicode 3.0, block U+2800-U+28FF)."""

_DOT_BITS = ((0x01, 0x08), (0x02, 0x10), (0x04, 0x20), (0x40, 0x80))
"""Bit of the dot at row ``py % 4`` (0 top), column ``px % 2`` (0 left), as Unicode numbers dots 1-8."""


class BrailleCanvas:
    """A ``width x height`` cell canvas of braille dots with per-cell colour and text overlays.

    Parameters
    ----------
    width, height
        Size in terminal cells (pixels: ``2 width x 4 height``).
    """

    def __init__(self, width: int, height: int) -> None:
        self.width = max(1, width)
        self.height = max(1, height)
        self._bits = [0] * (self.width * self.height)
        self._style: list[str] = [""] * (self.width * self.height)
        self._chars: dict[int, tuple[str, str]] = {}

    @property
    def px_width(self) -> int:
        """Width in pixels."""
        return 2 * self.width

    @property
    def px_height(self) -> int:
        """Height in pixels."""
        return 4 * self.height

    def dot(self, px: int, py: int, style: str = "") -> None:
        """Set the pixel ``(px, py)`` (ignored outside the canvas)."""
        if 0 <= px < 2 * self.width and 0 <= py < 4 * self.height:
            i = (py >> 2) * self.width + (px >> 1)
            self._bits[i] |= _DOT_BITS[py & 3][px & 1]
            if style:
                self._style[i] = style

    def is_set(self, px: int, py: int) -> bool:
        """Whether pixel ``(px, py)`` is set (False outside the canvas)."""
        if not (0 <= px < 2 * self.width and 0 <= py < 4 * self.height):
            return False
        return bool(self._bits[(py >> 2) * self.width + (px >> 1)] & _DOT_BITS[py & 3][px & 1])

    def line(self, x0: float, y0: float, x1: float, y1: float, style: str = "") -> None:
        """A straight line between two pixel positions (rounded; DDA, both ends included)."""
        if not all(math.isfinite(v) for v in (x0, y0, x1, y1)):
            return
        ix0, iy0, ix1, iy1 = round(x0), round(y0), round(x1), round(y1)
        n = max(abs(ix1 - ix0), abs(iy1 - iy0))
        lim = 4 * (self.width + self.height)
        if n > 8 * lim:  # absurd coordinates: clip crudely rather than loop for ever
            return
        if n == 0:
            self.dot(ix0, iy0, style)
            return
        for k in range(n + 1):
            t = k / n
            self.dot(round(ix0 + (ix1 - ix0) * t), round(iy0 + (iy1 - iy0) * t), style)

    def text(self, col: int, row: int, label: str, style: str = "") -> None:
        """Write ``label`` over the cells from ``(col, row)`` on (clipped)."""
        if not 0 <= row < self.height:
            return
        for k, ch in enumerate(label):
            c = col + k
            if 0 <= c < self.width:
                self._chars[row * self.width + c] = (ch, style)

    def row_text(self, row: int) -> Text:
        """One row of cells as a styled Text (runs of equal style share a span)."""
        out = Text(no_wrap=True, overflow="crop")
        run: list[str] = []
        run_style = ""
        for c in range(self.width):
            i = row * self.width + c
            over = self._chars.get(i)
            if over is not None:
                ch, style = over
            else:
                ch, style = chr(BRAILLE_BASE + self._bits[i]), self._style[i] if self._bits[i] else ""
            if style != run_style and run:
                out.append("".join(run), style=run_style or None)
                run = []
            run_style = style
            run.append(ch)
        if run:
            out.append("".join(run), style=run_style or None)
        return out

    def rows(self) -> list[Text]:
        """All rows, top first."""
        return [self.row_text(r) for r in range(self.height)]


@dataclass(frozen=True, slots=True)
class Viewport:
    """World metres to canvas pixels: ``u`` to the right, ``v`` up, the same scale on both.

    Attributes
    ----------
    u_min_m, v_max_m
        World coordinates of the top-left pixel's corner.
    m_per_px
        Metres per pixel on both axes (braille pixels are about square).
    """

    u_min_m: float
    v_max_m: float
    m_per_px: float

    @classmethod
    def fit(cls, canvas: BrailleCanvas, u_range_m: tuple[float, float], v_range_m: tuple[float, float]) -> Viewport:
        """The largest common scale that shows both ranges, centred in the canvas."""
        du = u_range_m[1] - u_range_m[0]
        dv = v_range_m[1] - v_range_m[0]
        scale = max(du / canvas.px_width, dv / canvas.px_height)
        u_min = 0.5 * (u_range_m[0] + u_range_m[1]) - 0.5 * scale * canvas.px_width
        v_max = 0.5 * (v_range_m[0] + v_range_m[1]) + 0.5 * scale * canvas.px_height
        return cls(u_min, v_max, scale)

    def px(self, u_m: float, v_m: float) -> tuple[float, float]:
        """Pixel coordinates (not rounded) of world point ``(u, v)``; pixel centres at integers."""
        return (u_m - self.u_min_m) / self.m_per_px - 0.5, (self.v_max_m - v_m) / self.m_per_px - 0.5

    def pixel(self, u_m: float, v_m: float) -> tuple[int, int]:
        """The pixel that contains world point ``(u, v)``."""
        x, y = self.px(u_m, v_m)
        return round(x), round(y)

    def world(self, px: float, py: float) -> tuple[float, float]:
        """World coordinates of the centre of pixel ``(px, py)``."""
        return self.u_min_m + (px + 0.5) * self.m_per_px, self.v_max_m - (py + 0.5) * self.m_per_px
