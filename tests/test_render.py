"""Off-screen fibre renders: file handling, image size, and that the picture shows fibres."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image

from mech2ep.analysis import render_fibres
from mech2ep.analysis.render import SPLIT, caption, fibre_segments
from mech2ep.errors import Mech2epError
from mech2ep.geometry.heart import Heart, make_heart

SIZE = (900, 600)


@pytest.fixture(scope="module")
def heart() -> Heart:
    """A coarse heart whose helix angles span both signs (−60° epicardium, +60° endocardium)."""
    return make_heart(1, seed=0, dp=5.0, theta_epi=-60.0, theta_endo=60.0)


@pytest.fixture(scope="module")
def picture(heart: Heart, tmp_path_factory: pytest.TempPathFactory) -> NDArray[np.uint8]:
    """The default render of the heart as an (H, W, 3) RGB array."""
    path = render_fibres(heart, tmp_path_factory.mktemp("render") / "fibres.png", window_size=SIZE)
    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"))


def test_writes_png_of_requested_size(heart: Heart, tmp_path: Path) -> None:
    target = tmp_path / "new" / "dir" / "fibres.png"
    written = render_fibres(heart, str(target), window_size=(640, 400))
    assert written == target
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(target) as image:
        assert image.size == (640, 400)
    assert sorted(p.name for p in target.parent.iterdir()) == ["fibres.png"]  # no temp left


def test_replaces_an_existing_file(heart: Heart, tmp_path: Path) -> None:
    target = tmp_path / "fibres.png"
    target.write_bytes(b"not a picture")
    render_fibres(heart, target, window_size=(320, 240))
    with Image.open(target) as image:
        assert image.size == (320, 240)
    assert [p.name for p in tmp_path.iterdir()] == ["fibres.png"]


def test_picture_is_not_blank(picture: NDArray[np.uint8]) -> None:
    assert picture.shape == (SIZE[1], SIZE[0], 3)
    background = picture[0, -1]  # a corner of the top-right view, away from any text
    assert np.array_equal(background, [255, 255, 255])
    drawn = np.any(picture != background, axis=-1)
    assert drawn.mean() > 0.05


def test_picture_uses_the_diverging_colormap(picture: NDArray[np.uint8]) -> None:
    # The two small views, right of the large one: fibres only, no colour bar.
    right = picture[:, round(SPLIT * SIZE[0]) + 5 :].astype(int)
    r, g, b = (right[..., k] for k in range(3))
    reddish = (r > b + 60) & (r > g + 30)
    bluish = (b > r + 60) & (b > g + 20)
    # Both signs of the helix angle show: blue epicardial, red endocardial fibres.
    assert reddish.sum() > 2000
    assert bluish.sum() > 2000


def test_render_prints_nothing(
    heart: Heart, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    render_fibres(heart, tmp_path / "quiet.png", window_size=(320, 240), show_boundary=False)
    out, err = capfd.readouterr()
    assert out == ""
    assert err == ""


@pytest.mark.parametrize("name", ["fibres.jpg", "fibres", "fibres.png.tmp"])
def test_wrong_suffix_raises(heart: Heart, tmp_path: Path, name: str) -> None:
    with pytest.raises(Mech2epError, match="png") as caught:
        render_fibres(heart, tmp_path / name)
    assert "\n" not in str(caught.value)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("length", [0.0, -1.0, float("nan")])
def test_bad_glyph_length_raises(heart: Heart, tmp_path: Path, length: float) -> None:
    with pytest.raises(Mech2epError, match="glyph_length"):
        render_fibres(heart, tmp_path / "fibres.png", glyph_length=length)


def test_bad_window_size_raises(heart: Heart, tmp_path: Path) -> None:
    with pytest.raises(Mech2epError, match="window_size"):
        render_fibres(heart, tmp_path / "fibres.png", window_size=(0, 400))


def test_fibre_segments_are_centred_with_the_given_length() -> None:
    positions = np.array([[0.0, 0.0, 0.0], [10.0, 5.0, -2.0]])
    fiber = np.array([[0.0, 0.0, 2.0], [1.0, 1.0, 0.0]])  # not unit: normalised
    points, lines = fibre_segments(positions, fiber, 3.0)
    assert points.shape == (4, 3)
    np.testing.assert_array_equal(lines, [2, 0, 1, 2, 2, 3])
    np.testing.assert_allclose(0.5 * (points[0::2] + points[1::2]), positions)
    np.testing.assert_allclose(np.linalg.norm(points[1::2] - points[0::2], axis=1), 3.0)
    np.testing.assert_allclose(points[1] - points[0], [0.0, 0.0, 3.0])


def test_caption_names_template_seed_and_particles() -> None:
    text = caption({"template": 1, "seed": 0, "n_particles": 19940}, 19940, 2.0)
    assert text == "template 1, seed 0, 19,940 particles, dp 2 mm"
    assert caption({}, 12, 0.5) == "12 particles, dp 0.5 mm"
