"""The lit surface renders split by job (``analysis/surface``): the names callers import from
``heart_render`` are the modules' own, and the helpers shared with the particle pictures
(``analysis/mp4``, ``analysis/frames``) are public."""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np
import pytest

from mech2ep.analysis import frames, heart_render, mp4
from mech2ep.errors import Mech2epError

MODULES = ("cameras", "colours", "cut", "grid", "layout", "panels", "stores", "video")


def test_heart_render_gathers_the_surface_modules_names() -> None:
    owners = {}
    for name in MODULES:
        module = importlib.import_module(f"mech2ep.analysis.surface.{name}")
        for public in module.__all__:
            assert public not in owners, f"{public} in {owners.get(public)} and {name}"
            owners[public] = module
    for public in heart_render.__all__:
        assert getattr(heart_render, public) is getattr(owners[public], public), public
    assert heart_render._Panel is owners["Panel"].Panel  # the former private names
    assert heart_render._render_panels is owners["render_panels"].render_panels


def test_video_frames_are_padded_to_whole_macro_blocks() -> None:
    image = np.zeros((30, 40, 3), np.uint8)
    padded = mp4.pad_to_macro_block(image)
    assert padded.shape == (32, 48, 3) and (padded[30:] == 255).all()
    assert mp4.pad_to_macro_block(padded) is padded
    assert mp4.check_video_output("a.MP4", 5) == Path("a.MP4")
    for name, fps in (("a.avi", 5), ("a.mp4", 0), ("a.mp4", True)):
        with pytest.raises(Mech2epError):
            mp4.check_video_output(name, fps)


def test_the_frames_helpers_the_surface_uses_are_public(tmp_path: Path) -> None:
    assert frames.arrow_scale(2.0, 4.0) == pytest.approx(frames.ARROW_SPACINGS * 2.0 / 4.0)
    assert frames.arrow_scale(2.0, 0.0) == 1.0
    assert frames.check_video_output is mp4.check_video_output
    with pytest.raises(Mech2epError):
        frames.open_with_frames(tmp_path / "missing.zarr")
