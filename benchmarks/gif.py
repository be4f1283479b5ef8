"""An animated-GIF writer for matplotlib that streams each frame to the file as it is drawn.

matplotlib's ``PillowWriter`` keeps every frame as an RGBA image until the end and Pillow's
multi-frame GIF encoder collects them again, so a 600 s episode held gigabytes. This writer
holds one frame: the first frame fixes a 256-colour palette (the figure's colours: the
legend shows every artist's colour from the start), every frame is mapped onto it and
written with Pillow's GIF encoder as soon as matplotlib has drawn it, and the trailer closes
the file at the end. Memory stays that of one frame whatever the number of frames.

The GIF blocks are Pillow's own (:func:`PIL.GifImagePlugin.getheader` for the screen
descriptor, global palette and loop extension, :func:`PIL.GifImagePlugin.getdata` for each
frame's control extension and LZW data); only their order is written here, as the GIF 89a
format lays it out (header, frames, ``;``).
"""

from __future__ import annotations

from typing import IO, Any

from matplotlib.animation import AbstractMovieWriter

__all__ = ["StreamingGifWriter"]

_TRAILER = b";"
"""The byte that ends a GIF file."""


class StreamingGifWriter(AbstractMovieWriter):
    """Write an animation as a looping GIF, one frame at a time (see the module docstring)."""

    def __init__(self, fps: int = 10) -> None:
        super().__init__(fps=fps)
        self._file: IO[bytes] | None = None
        self._figure_dpi = 100.0
        self._palette: Any = None
        self.frames_written = 0
        """Frames written so far."""

    def setup(self, fig: Any, outfile: Any, dpi: float | None = None) -> None:
        """Open ``outfile`` for writing the frames of ``fig`` at ``dpi``."""
        super().setup(fig, outfile, dpi=dpi)
        # The frames are read from the canvas itself (one draw a frame; savefig drew it twice
        # more), so the figure is drawn at the GIF's resolution until finish().
        self._figure_dpi = fig.dpi
        fig.set_dpi(self.dpi)
        self._file = open(outfile, "wb")  # noqa: SIM115 - closed in finish()
        self._palette = None
        self.frames_written = 0

    def grab_frame(self, **savefig_kwargs: Any) -> None:
        """Render the figure's current state and append it to the file.

        ``savefig_kwargs`` are not used: the frame is the canvas as drawn.
        """
        import numpy as np
        from PIL import GifImagePlugin, Image

        if self._file is None:
            raise RuntimeError("grab_frame() before setup()")
        canvas = self.fig.canvas
        canvas.draw()
        # The Agg canvas (the project's figures draw with Agg) holds the drawn frame as RGBA.
        rgb = Image.fromarray(np.asarray(canvas.buffer_rgba())).convert("RGB")  # type: ignore[attr-defined]
        duration_ms = round(1000 / self.fps)
        if self._palette is None:
            # The adaptive palette Pillow's GIF encoder gives an RGB image (exact where the
            # figure has at most 256 colours, as a plot of lines and patches on white has).
            self._palette = rgb.convert("P", palette=Image.Palette.ADAPTIVE, colors=256)
            # No palette optimisation: the later frames' indices refer to this palette as it is.
            header, _ = GifImagePlugin.getheader(self._palette, info={"loop": 0, "optimize": False,
                                                                        "duration": duration_ms})
            self._file.write(b"".join(header))
        frame = _on_palette(rgb, self._palette)
        for chunk in GifImagePlugin.getdata(frame, duration=duration_ms):
            self._file.write(chunk)
        self.frames_written += 1

    def finish(self) -> None:
        """Close the file with the GIF trailer."""
        if self._file is None:
            return
        try:
            self._file.write(_TRAILER)
            self._file.flush()
        finally:
            self._file.close()
            self._file = None
            self.fig.set_dpi(self._figure_dpi)


def _on_palette(rgb: Any, palette: Any) -> Any:
    """``rgb`` as a palette image of ``palette``'s colours, each pixel its nearest colour.

    Written out rather than Pillow's ``quantize(palette=...)``: that one looks colours up
    through a reduced-precision cache and drew the figure's white as (252, 252, 252). Here
    each distinct colour of the frame (a few hundred in a plot) is matched exactly.
    """
    import numpy as np
    from PIL import Image

    pixels = np.asarray(rgb, dtype=np.int32).reshape(-1, 3)
    packed = (pixels[:, 0] << 16) | (pixels[:, 1] << 8) | pixels[:, 2]
    colours, inverse = np.unique(packed, return_inverse=True)
    rgb_colours = np.stack([colours >> 16, (colours >> 8) & 255, colours & 255], axis=1)
    table = np.asarray(palette.getpalette()[: 3 * 256], dtype=np.int32).reshape(-1, 3)
    nearest = np.argmin(((rgb_colours[:, None, :] - table[None, :, :]) ** 2).sum(axis=2), axis=1)
    frame = Image.frombytes("P", rgb.size, nearest.astype(np.uint8)[inverse.ravel()].tobytes())
    frame.putpalette(palette.getpalette())
    return frame
