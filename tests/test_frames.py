"""Pictures and videos of simulation frames: files, sizes, voltage colours, red motion arrows."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import imageio.v2 as imageio
import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image

from mech2ep.analysis import frames, render_frame, write_video
from mech2ep.analysis.frames import Frame, arrow_subsample, caption, particle_spacing
from mech2ep.data import open_store
from mech2ep.errors import Mech2epError
from stores import DP, FRAMES, lattice, write_store

SIZE = (480, 360)


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_store(tmp_path_factory.mktemp("store") / "sim.zarr")


def _rgb(path: Path) -> NDArray[np.int64]:
    with Image.open(path) as image:
        return np.asarray(image.convert("RGB")).astype(np.int64)


def _red(picture: NDArray[np.int64]) -> NDArray[np.bool_]:
    r, g, b = (picture[..., k] for k in range(3))
    return (r > 180) & (g < 80) & (b < 80)


def test_render_frame_writes_a_picture_with_red_arrows(store: Path, tmp_path: Path) -> None:
    target = tmp_path / "new" / "frame.png"
    assert render_frame(store, 2, str(target), window_size=SIZE) == target
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    picture = _rgb(target)
    assert picture.shape == (SIZE[1], SIZE[0], 3)
    assert len(np.unique(picture.reshape(-1, 3), axis=0)) > 20  # not one colour
    assert _red(picture).sum() > 200
    assert [p.name for p in target.parent.iterdir()] == ["frame.png"]  # no temporary left


def test_without_arrows_nothing_is_red_and_voltage_shows(store: Path, tmp_path: Path) -> None:
    picture = _rgb(render_frame(open_store(store), -1, tmp_path / "f.png", arrows=False))
    assert picture.shape == (900, 1200, 3)
    assert _red(picture).sum() == 0
    grey = (np.ptp(picture, axis=-1) < 8) & (picture[..., 0] < 200)
    dark, light = grey & (picture[..., 0] < 90), grey & (picture[..., 0] > 150)
    assert dark.sum() > 1000 and light.sum() > 1000  # both ends of the voltage ramp


def test_render_frame_bad_input(store: Path, tmp_path: Path) -> None:
    with pytest.raises(Mech2epError, match="png"):
        render_frame(store, 0, tmp_path / "frame.jpg")
    with pytest.raises(Mech2epError, match="frame 9"):
        render_frame(store, FRAMES + 5, tmp_path / "frame.png")
    with pytest.raises(Mech2epError, match="not a simulation store"):
        render_frame(tmp_path / "nothing.zarr", 0, tmp_path / "frame.png")
    assert list(tmp_path.iterdir()) == []


def test_write_video_has_every_frame(
    store: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "sim.mp4"
    seen: list[tuple[int, int]] = []
    written = write_video(
        store, target, fps=5, window_size=(331, 251), progress=lambda d, t: seen.append((d, t))
    )
    assert written == target
    assert seen == [(k, FRAMES) for k in range(1, FRAMES + 1)]
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # quiet, even with ffmpeg underneath
    with imageio.get_reader(target) as reader:
        assert reader.get_meta_data()["codec"] == "h264"
        video = [np.asarray(f) for f in reader]
    assert len(video) == FRAMES
    assert video[0].shape == (256, 336, 3)  # padded to multiples of 16 pixels
    assert not np.array_equal(video[0], video[-1])  # the frames differ
    assert [p.name for p in tmp_path.iterdir()] == ["sim.mp4"]


def test_an_interrupted_video_leaves_no_file(
    store: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real_open = frames._open_video_writer

    class Failing:
        def __init__(self, path: Path, fps: int) -> None:
            self.writer = real_open(path, fps)
            self.frames = 0

        def append_data(self, image: Any) -> None:
            self.frames += 1
            if self.frames == 2:
                raise RuntimeError("encoder died")
            self.writer.append_data(image)

        def close(self) -> None:
            self.writer.close()

    monkeypatch.setattr(frames, "_open_video_writer", Failing)
    target = tmp_path / "sim.mp4"
    with pytest.raises(RuntimeError, match="encoder"):
        write_video(store, target, window_size=(160, 120))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("kwargs", "message"), [({"fps": 0}, "fps"), ({"window_size": (0, 10)}, "window_size")]
)
def test_write_video_bad_input(
    store: Path, tmp_path: Path, kwargs: dict[str, Any], message: str
) -> None:
    with pytest.raises(Mech2epError, match=message):
        write_video(store, tmp_path / "sim.mp4", **kwargs)
    with pytest.raises(Mech2epError, match="mp4"):
        write_video(store, tmp_path / "sim.avi")
    assert list(tmp_path.iterdir()) == []


def test_arrow_subsample_keeps_moving_particles_only() -> None:
    step = np.zeros((5000, 3))
    step[::2, 0] = 1.0  # half the particles move 1 mm
    step[1::4, 1] = 0.005  # others by less than 1 % of that
    chosen = arrow_subsample(step, n_max=300)
    assert len(chosen) == 300 and np.all(chosen % 2 == 0)
    np.testing.assert_array_equal(chosen, arrow_subsample(step, n_max=300))  # seeded
    assert len(arrow_subsample(step)) == 1500
    among = np.arange(5000) < 100
    assert set(arrow_subsample(step, among)) == set(range(0, 100, 2))
    assert len(arrow_subsample(np.full((10, 3), 1e-4))) == 0  # below MIN_MOVE_MM


def test_particle_spacing_of_a_lattice() -> None:
    assert particle_spacing(lattice()) == pytest.approx(DP)


def test_caption_names_time_model_and_displacement() -> None:
    shown = Frame(
        index=3,
        time=30.0,
        positions=np.zeros((2, 3), np.float32),
        voltage=np.zeros(2, np.float32),
        step=np.array([[0.0, 0.3, 0.4], [0.0, 0.0, 0.0]], np.float32),
        max_displacement=1.234,
    )
    # the layout of the schema (v1: the SPH configuration's groups), read through read_attrs
    v1 = {"config": {"electrophysiology": {"model": "AP", "protocol": "S1S2"}}}
    text = caption(v1, shown, 4)
    assert text == (
        "t = 30 ms, frame 3 of 4, AP S1S2\n"
        "max displacement 1.23 mm, 0.50 mm since the previous frame"
    )
    assert caption({}, shown, 4).startswith("t = 30 ms, frame 3 of 4\n")
