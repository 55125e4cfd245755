"""H.264 MP4 output shared by the particle videos (:mod:`mech2ep.analysis.frames`) and the
surface videos (:mod:`mech2ep.analysis.surface.video`): the file name and frame-rate check,
padding frames to whole macro blocks, and the encoder."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError

__all__ = ["MACRO_BLOCK", "check_video_output", "open_video_writer", "pad_to_macro_block"]

#: Video frames are padded (with the background colour) to multiples of this, pixels, which
#: H.264 encoders and players expect.
MACRO_BLOCK: Final = 16


def check_video_output(mp4: str | Path, fps: int) -> Path:
    """The video's path, or a one-line error for a name not ending in ``.mp4`` or an ``fps``
    (frames per second) that is not a whole number ≥ 1."""
    path = Path(mp4)
    if path.suffix.lower() != ".mp4":
        raise Mech2epError(f"{path}: the video is written as MP4; use a .mp4 file name")
    if isinstance(fps, bool) or not isinstance(fps, int | np.integer) or fps < 1:
        raise Mech2epError(f"fps = {fps!r}: must be a whole number ≥ 1")
    return path


def pad_to_macro_block(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Pad an (H, W, 3) image with white to multiples of :data:`MACRO_BLOCK` pixels."""
    height, width = image.shape[:2]
    pad_h, pad_w = -height % MACRO_BLOCK, -width % MACRO_BLOCK
    if pad_h == pad_w == 0:
        return image
    return np.pad(image, ((0, pad_h), (0, pad_w), (0, 0)), constant_values=255)


def open_video_writer(path: Path, fps: int) -> Any:
    """imageio's ffmpeg writer at ``path``: H.264, yuv420p, ``fps`` frames per second, no
    resizing (frames come padded, :func:`pad_to_macro_block`), quiet."""
    import imageio.v2 as imageio

    options: dict[str, Any] = {
        "format": "FFMPEG",  # the imageio-ffmpeg plugin, whichever others are installed
        "mode": "I",
        "fps": fps,
        "codec": "libx264",
        "pixelformat": "yuv420p",
        "macro_block_size": 1,
        "ffmpeg_log_level": "error",
    }
    return imageio.get_writer(path, **options)
