"""The report's interactive 3-D viewer: truth | prediction on the deforming heart (issue 13.3).

The page works offline and from ``file://``: the viewer (``viewer.js``, written for this
package, plain WebGL, no library) is inlined in ``index.html``, and each simulation's data is a
small script ``viewer/<name>.js`` that the page loads when the simulation is chosen. A data file
holds, for at most ``MAX_FRAMES`` evenly spaced predicted frames and ``MAX_POINTS`` particles (a
seeded subsample): the positions quantised to 16 bits over the motion's bounding box (error ≤
extent / 131,070, under 2 µm for a 150 mm heart), truth and prediction quantised to 0…254 (255:
no value), the frame times (ms) and each frame's MAE over all particles.
"""

from __future__ import annotations

import base64
import html
import json
from importlib import resources
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from mech2ep._atomic import atomic_path
from mech2ep.errors import Mech2epError

__all__ = ["MAX_FRAMES", "MAX_POINTS", "viewer_data", "viewer_section", "write_viewer_data"]

MAX_FRAMES: Final = 60
MAX_POINTS: Final = 8000
_MISSING: Final = 255


def viewer_data(
    positions: NDArray[Any],
    truth: NDArray[Any],
    prediction: NDArray[Any],
    time: NDArray[Any],
    *,
    label: str,
    spacing: float,
    seed: int = 0,
) -> dict[str, Any]:
    """The viewer's data for one simulation (JSON-serialisable).

    Parameters
    ----------
    positions : (T, N, 3) deformed positions, mm
    truth, prediction : (T, N) normalised voltage; NaN where there is none (the prediction's
        first window − 1 frames)
    time : (T,) ms
    label : shown above the viewer
    spacing : particle spacing, mm (sets the drawn point size)
    """
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim != 3 or x.shape[2] != 3:
        raise Mech2epError(f"viewer: positions of shape {x.shape}; need (T, N, 3)")
    t_count, n = x.shape[0], x.shape[1]
    if np.shape(truth) != (t_count, n):
        raise Mech2epError(f"viewer: positions {x.shape} and truth {np.shape(truth)} do not match")
    if np.shape(prediction) != (t_count, n) or np.shape(time) != (t_count,):
        raise Mech2epError(f"viewer: prediction {np.shape(prediction)} or time do not match")
    pred = np.asarray(prediction, dtype=np.float64)
    predicted = np.flatnonzero(np.isfinite(pred).all(axis=1))
    frames = predicted if len(predicted) else np.arange(t_count)
    if len(frames) > MAX_FRAMES:
        frames = frames[np.round(np.linspace(0, len(frames) - 1, MAX_FRAMES)).astype(int)]
    points = np.arange(n)
    if n > MAX_POINTS:
        points = np.sort(np.random.default_rng(seed).choice(n, MAX_POINTS, replace=False))
    x = x[np.ix_(frames, points)]
    lo = x.reshape(-1, 3).min(axis=0)
    span = np.maximum(x.reshape(-1, 3).max(axis=0) - lo, 1e-6)
    q = np.round((x - lo) / span * 65535.0).astype("<u2")
    true_v = np.asarray(truth, dtype=np.float64)
    mae = [
        round(float(np.mean(np.abs(pred[f] - true_v[f]))), 5)
        if np.isfinite(pred[f]).all()
        else None
        for f in frames
    ]
    return {
        "label": label,
        "n": len(points),
        "frames": len(frames),
        "time": [round(float(time[f]), 3) for f in frames],
        "mae": mae,
        "lo": [float(v) for v in lo],
        "span": [float(v) for v in span],
        "spacing": float(spacing),
        "positions": _b64(q),
        "truth": _b64(_quantise(true_v[np.ix_(frames, points)])),
        "prediction": _b64(_quantise(pred[np.ix_(frames, points)])),
    }


def write_viewer_data(folder: str | Path, name: str, data: dict[str, Any]) -> Path:
    """``folder/viewer/<name>.js``: the script that hands ``data`` to the page's viewer."""
    if not name.replace("-", "").replace("_", "").isalnum():
        raise Mech2epError(f"viewer data name {name!r}: use letters, digits, - and _")
    path = Path(folder) / "viewer" / f"{name}.js"
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as temp:
        temp.write_text(
            f"mech2epViewer.register({json.dumps(name)}, {json.dumps(data)});\n", encoding="utf-8"
        )
    return path


def viewer_section(entries: list[tuple[str, str]]) -> str:
    """The report's viewer: a chooser of ``entries`` (data name, label), the canvas with truth
    (left) and prediction (right), a time slider and a play button; "" without entries."""
    if not entries:
        return ""
    script = resources.files("mech2ep.analysis").joinpath("viewer.js").read_text("utf-8")
    options = "".join(
        f"<option value='{html.escape(name)}'>{html.escape(label)}</option>"
        for name, label in entries
    )
    return "\n".join(
        [
            "<h2>Truth and prediction on the deforming heart</h2>",
            "<p class='note'>Left: the simulated (true) voltage; right: the voltage predicted "
            "from the motion alone. Drag to turn the heart, scroll to zoom; dark blue: rest, "
            "red: upstroke, pale yellow: plateau; grey: no prediction.</p>",
            f"<p><select id='m2e-sim'>{options}</select> <button id='m2e-play'>play</button> "
            "<input id='m2e-frame' type='range' min='0' max='0' value='0' style='width:40%'> "
            "<span id='m2e-info'></span></p>",
            "<p><b id='m2e-label'></b></p>",
            "<div style='display:flex;width:960px'><b style='flex:1'>truth</b>"
            "<b style='flex:1'>prediction</b></div>",
            "<canvas id='m2e-canvas' width='960' height='480' "
            "style='border:1px solid #ccc;cursor:grab'></canvas>",
            f"<script>\n{script}</script>",
        ]
    )


def _quantise(v: NDArray[np.float64]) -> NDArray[np.uint8]:
    out = np.full(v.shape, _MISSING, dtype=np.uint8)
    finite = np.isfinite(v)
    out[finite] = np.round(np.clip(v[finite], 0.0, 1.0) * 254.0).astype(np.uint8)
    return out


def _b64(a: NDArray[Any]) -> str:
    return base64.b64encode(np.ascontiguousarray(a).tobytes()).decode("ascii")
