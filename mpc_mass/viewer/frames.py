"""Movie files written frame by frame, so an animation holds one frame in memory, not all of them.

`.gif`: one palette of at most 255 colours for every frame (median cut over a few sample frames, no dithering: the
figures are flat colours), each frame stored as the rectangle that changed since the previous one (Pillow's GIF
encoder, `PIL.GifImagePlugin.getheader` / `getdata`). `.mp4`: matplotlib's `FFMpegWriter` piping each frame to
imageio-ffmpeg's ffmpeg binary (`pip install imageio-ffmpeg`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import GifImagePlugin, Image

PALETTE_COLORS = 255
GIF_TRAILER = b";"


def figure_rgb(fig) -> np.ndarray:
    """Return the figure drawn, as an (H, W, 3) uint8 array."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def palette_of(samples: list[np.ndarray], colors: int = PALETTE_COLORS) -> Image.Image:
    """Return a "P" image whose palette (at most `colors`) is the median cut of the sample frames stacked."""
    stacked = Image.fromarray(np.concatenate(samples, axis=0), "RGB")
    return stacked.quantize(colors=colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)


def changed_box(previous: np.ndarray, current: np.ndarray) -> tuple[int, int, int, int] | None:
    """Return the (left, top, right, bottom) pixel box holding every pixel that differs, None if none does."""
    diff = previous != current
    rows, cols = np.flatnonzero(diff.any(axis=1)), np.flatnonzero(diff.any(axis=0))
    if not len(rows):
        return None
    return int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1


class GifWriter:
    """An animated GIF written frame by frame (`add`, then `close`): one global palette, delta rectangles."""

    def __init__(self, path: str | Path, fps: float, palette: Image.Image):
        self.path, self.palette = Path(path), palette
        self.duration_ms = 10 * max(1, round(100.0 / fps))  # GIF frame times are in hundredths of a second
        self.frames = 0
        self._previous: np.ndarray | None = None
        self._fp = open(self.path, "wb")

    def add(self, rgb: np.ndarray) -> None:
        """Append one (H, W, 3) uint8 frame."""
        im = Image.fromarray(rgb, "RGB").quantize(palette=self.palette, dither=Image.Dither.NONE)
        index = np.asarray(im)
        if self._previous is None:
            header, _ = GifImagePlugin.getheader(im, None, {"loop": 0, "duration": self.duration_ms})
            self._fp.write(b"".join(header))
            box = (0, 0, *im.size)
        else:
            if index.shape != self._previous.shape:
                raise ValueError(f"frame {self.frames}: size {index.shape} differs from {self._previous.shape}")
            box = changed_box(self._previous, index) or (0, 0, 1, 1)  # an unchanged frame: one pixel, as it was
        self._fp.write(b"".join(GifImagePlugin.getdata(im.crop(box), offset=box[:2], duration=self.duration_ms)))
        self._previous = index
        self.frames += 1

    def close(self) -> None:
        """End the file (GIF trailer) and close it."""
        if not self._fp.closed:
            self._fp.write(GIF_TRAILER)
            self._fp.close()


def ffmpeg_writer(fps: float):
    """Return matplotlib's FFMpegWriter (H.264, yuv420p) on imageio-ffmpeg's binary; a clear error without it."""
    import matplotlib
    from matplotlib import animation

    try:
        import imageio_ffmpeg
    except ImportError as exc:
        raise RuntimeError("writing .mp4 needs the package imageio-ffmpeg (pip install imageio-ffmpeg);"
                           " or write a .gif") from exc
    matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    return animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])


__all__ = ["GifWriter", "changed_box", "ffmpeg_writer", "figure_rgb", "palette_of"]
