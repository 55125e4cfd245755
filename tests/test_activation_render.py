"""Activation maps on the lit surface: the first beat's times, grey where never activated, one
colour scale, focal origins marked in the views that face them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image

from mech2ep.analysis.activation_render import first_beat, render_activation_comparison
from mech2ep.analysis.particle_mesh import build_particle_mesh
from mech2ep.errors import Mech2epError
from stores import DP, lattice

DT = 2.0  # ms between frames
VIEW = (120, 120)  # one view, pixels


def ramp_voltage(activation: NDArray[np.float64], time: NDArray[np.float64]) -> NDArray:
    """(T, N) voltage rising through 0.5 at each point's ``activation`` (ms; NaN: never) in a
    10 ms linear upstroke, back at rest 200 ms later; frames 2 ms apart sample the ramp on
    both sides of 0.5, so the linear crossing is exact."""
    a = np.nan_to_num(activation, nan=np.inf)[None, :]
    t = time[:, None]
    v = np.clip((t - a) / 10.0 + 0.5, 0.0, 1.0)
    return np.where(t < a + 200.0, v, 0.0)


def two_beats(n: int, shift: float = 0.0) -> tuple[NDArray, NDArray, NDArray]:
    """Time (ms) and the voltage of two beats 400 ms apart: point i activates at 20 + 2i ms
    (+ ``shift``) and again 400 ms later; also the first beat's times."""
    time = DT * np.arange(400)
    first = 20.0 + 2.0 * np.arange(n) + shift
    voltage = np.maximum(ramp_voltage(first, time), ramp_voltage(first + 400.0, time))
    return time, voltage, first


def test_the_first_beat_gives_each_point_its_upstroke() -> None:
    """Two beats: the maps are the first beat's (not the second's, 400 ms later), exact to
    the linear crossing; points the prediction never activates are NaN."""
    n = 40
    time, truth, expected = two_beats(n)
    _, guess, _ = two_beats(n, shift=4.0)
    never = np.arange(n) % 5 == 0
    guess[:, never] = 0.0
    guess[:5] = np.nan  # unpredicted frames (the window's first)
    beat = first_beat(truth, guess, time)
    np.testing.assert_allclose(beat.truth, expected, atol=1e-6)
    assert np.isnan(beat.prediction[never]).all()
    np.testing.assert_allclose(beat.prediction[~never], expected[~never] + 4.0, atol=1e-6)
    assert beat.start == -np.inf and 140.0 < beat.end < 420.0  # the gap's middle
    assert beat.correlation() == pytest.approx(1.0)
    assert beat.rms_ms() == pytest.approx(4.0)


def test_no_true_upstroke_leaves_the_true_map_empty() -> None:
    n = 30
    time, guess, expected = two_beats(n)
    beat = first_beat(np.zeros_like(guess), guess, time)
    assert np.isnan(beat.truth).all()
    np.testing.assert_allclose(beat.prediction, expected, atol=1e-6)
    with pytest.raises(Mech2epError, match="no frame has a prediction"):
        first_beat(guess, np.full_like(guess, np.nan), time)


def _grey(image: NDArray[np.uint8]) -> NDArray[np.bool_]:
    """Lit grey (never activated): neutral, neither the white background nor the dark rim."""
    rgb = image.astype(int)
    spread = rgb.max(axis=-1) - rgb.min(axis=-1)
    return (spread < 12) & (rgb.mean(axis=-1) > 90) & (rgb.mean(axis=-1) < 235)


def test_never_activated_tissue_is_grey_and_the_origins_are_marked(tmp_path: Path) -> None:
    """A wave along x; the prediction never activates the half x > middle: grey there only;
    the picture holds both panels; the ring of each origin lies on the heart in the views
    that face it."""
    from mech2ep.analysis.heart_render import ColourScale, _Panel, _render_panels

    x = lattice()
    mesh = build_particle_mesh(x, DP)
    time = DT * np.arange(60)
    arrival = 10.0 + 8.0 * x[:, 0]  # ms: from x = 0 (10 ms) to x = 10 mm (90 ms)
    truth = ramp_voltage(arrival, time)
    guess = ramp_voltage(np.where(x[:, 0] <= 5.0, arrival, np.nan), time)
    path = render_activation_comparison(
        x, time, truth, guess, tmp_path / "act.png", mesh=mesh, title="t", view_size=VIEW
    )
    with Image.open(path) as opened:
        picture = np.asarray(opened.convert("RGB"))
    left, top, panel = 120, 34 + 40, 3 * VIEW[0]  # the layout's strips, pixels
    rows = slice(top, top + VIEW[1])
    true_panel = picture[rows, left : left + panel]
    guessed_panel = picture[rows, left + panel : left + 2 * panel]
    assert _grey(true_panel).mean() < 0.03  # the truth activates every point (edges aside)
    assert _grey(guessed_panel).mean() > 0.2
    assert [p.name for p in tmp_path.iterdir()] == ["act.png"]

    # a marker at the −y face's centre: in the view from −y (on the heart), not from +y
    point = np.array([5.0, 0.0, 5.0])
    scale = ColourScale("", ("viridis", 0.0, 1.0), (0.0, 1.0))
    panel_ = _Panel(x.astype(np.float32), np.zeros(len(x)), scale, point)
    image, (pixels,) = _render_panels(mesh, [panel_], 1, reference=x, view_size=VIEW)
    from_minus_y, from_plus_y, cut = pixels
    assert from_plus_y is None and cut is None  # y = 0 lies on the side cut away
    assert from_minus_y is not None
    u, v = (round(c) for c in from_minus_y)
    assert 0.3 * VIEW[0] < u < 0.7 * VIEW[0] and 0.3 * VIEW[1] < v < 0.7 * VIEW[1]
    assert image[v, u].mean() < 235  # the heart, not the background


def test_a_bad_name_is_a_one_line_error(tmp_path: Path) -> None:
    x = lattice()
    time, voltage, _ = two_beats(len(x))
    with pytest.raises(Mech2epError, match="png"):
        render_activation_comparison(x, time, voltage, voltage, tmp_path / "a.jpg", dp=DP)
    assert list(tmp_path.iterdir()) == []
