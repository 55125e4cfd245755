"""The report's 3-D viewer data: quantisation bounds, frame and point subsampling, no values."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np
import pytest

from mech2ep.analysis.viewer import MAX_FRAMES, MAX_POINTS, viewer_data, write_viewer_data
from mech2ep.errors import Mech2epError


def _decode(data: dict, key: str, dtype: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(data[key]), dtype=dtype)


def _motion(frames: int, n: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(0)
    x = rng.uniform(-60, 90, (1, n, 3)) + np.linspace(0, 5, frames)[:, None, None]
    truth = rng.uniform(0, 1, (frames, n))
    pred = np.clip(truth + rng.normal(0, 0.1, truth.shape), 0, 1)
    pred[:5] = np.nan  # no prediction before the first full window
    return x, truth, pred, 17.0 * np.arange(frames)


def test_positions_and_voltages_round_trip_within_their_quantisation() -> None:
    x, truth, pred, time = _motion(12, 50)
    data = viewer_data(x, truth, pred, time, label="AP S1", spacing=3.0)
    assert data["frames"] == 7 and data["n"] == 50  # only the predicted frames 5..11
    assert data["time"] == pytest.approx(list(time[5:]))
    lo, span = np.array(data["lo"]), np.array(data["span"])
    q = _decode(data, "positions", "<u2").reshape(7, 50, 3)
    back = lo + span * q / 65535.0
    assert np.abs(back - x[5:]).max() <= span.max() / 65535.0  # half a step each way, at most
    v = _decode(data, "truth", "u1").reshape(7, 50) / 254.0
    assert np.abs(v - truth[5:]).max() <= 0.5 / 254.0 + 1e-12
    mae = np.abs(pred[5:] - truth[5:]).mean(axis=1)
    assert data["mae"] == pytest.approx(list(mae), abs=1e-5)


def test_missing_values_are_marked_and_sizes_are_bounded() -> None:
    x, truth, pred, time = _motion(MAX_FRAMES + 40, MAX_POINTS + 100)
    pred[:] = np.nan  # nothing predicted: every frame shown, prediction all "no value"
    data = viewer_data(x, truth, pred, time, label="x", spacing=3.0)
    assert data["frames"] == MAX_FRAMES and data["n"] == MAX_POINTS
    assert (_decode(data, "prediction", "u1") == 255).all()
    assert data["time"][0] == 0.0 and data["time"][-1] == pytest.approx(time[-1])
    assert set(data["mae"]) == {None}


def test_data_file_and_bad_input(tmp_path: Path) -> None:
    x, truth, pred, time = _motion(8, 10)
    data = viewer_data(x, truth, pred, time, label="<b>", spacing=2.0)
    text = write_viewer_data(tmp_path, "sim001", data).read_text()
    prefix = 'mech2epViewer.register("sim001", '
    assert text.startswith(prefix) and json.loads(text[len(prefix) : -3]) == data
    with pytest.raises(Mech2epError, match="name"):
        write_viewer_data(tmp_path, "../x", data)
    with pytest.raises(Mech2epError, match="positions"):
        viewer_data(x[0], truth, pred, time, label="x", spacing=2.0)
