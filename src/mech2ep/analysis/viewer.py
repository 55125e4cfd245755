"""The report's interactive 3-D viewer: truth | prediction on the deforming heart's lit surface.

The page works offline and from ``file://``. It draws with three.js (``vendor/``: version,
source and licence in ``vendor/README.md``), written into ``index.html`` as ``data:`` URLs of
an import map because Chromium refuses module imports of files from a ``file://`` page; the
viewer's own module (``viewer.js``) follows inline. Each simulation's data is a small script
``viewer/<name>.js`` that the page loads when the simulation is chosen (a classic script, which
``file://`` allows).

A data file holds the heart's surface, the boundary triangles of the particles' alpha-shape
mesh (:mod:`mech2ep.analysis.particle_mesh`, the surface every PNG and video shows), and for at
most :data:`MAX_FRAMES` evenly spaced predicted frames (fewer where the surface is large, so
that frames × vertices ≤ :data:`MAX_VERTEX_FRAMES`): the surface vertices' positions quantised
to 16 bits over the motion's bounding box (error ≤ extent / 131,070, under 2 µm for a 150 mm
heart), truth and prediction quantised to 0…254 (255: no value), the frame times (ms) and each
frame's MAE over all particles. Arrays are little-endian and base64-encoded.
"""

from __future__ import annotations

import base64
import html
import json
from importlib import resources
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mech2ep._atomic import atomic_path
from mech2ep.analysis.heart_render import NAN_COLOUR, VOLTAGE_SCALE
from mech2ep.analysis.particle_mesh import ParticleMesh, build_particle_mesh
from mech2ep.errors import Mech2epError

__all__ = [
    "FORMAT",
    "MAX_FRAMES",
    "MAX_VERTEX_FRAMES",
    "colour_table",
    "viewer_data",
    "viewer_section",
    "write_viewer_data",
]

#: Version of the data files' layout (1: particles as points; 2: the surface mesh).
FORMAT: Final = 2
MAX_FRAMES: Final = 60
#: Frames × surface vertices at most: bounds a data file near 6 MB (8 bytes per vertex and
#: frame before base64), 60 frames up to 10,000 vertices (a heart at dp 2 mm has about 6,700).
MAX_VERTEX_FRAMES: Final = 600_000
_MISSING: Final = 255
#: The vendored three.js files by the specifier the viewer imports them as.
_MODULES: Final = (
    ("three", "three.module.min.js"),
    ("three/core", "three.core.min.js"),
    ("three/addons/controls/OrbitControls.js", "OrbitControls.js"),
)
#: The one relative import of three.module.min.js, and the specifier it is given instead.
_CORE_IMPORT: Final = ('"./three.core.min.js"', '"three/core"')


def viewer_data(
    positions: ArrayLike,
    truth: ArrayLike,
    prediction: ArrayLike,
    time: ArrayLike,
    *,
    label: str,
    spacing: float,
    reference: ArrayLike | None = None,
    mesh: ParticleMesh | None = None,
) -> dict[str, Any]:
    """The viewer's data for one simulation (JSON-serialisable).

    Parameters
    ----------
    positions : (T, N, 3) deformed positions, mm
    truth, prediction : (T, N) normalised voltage; NaN where there is none (the prediction's
        first window − 1 frames)
    time : (T,) ms
    label : shown above the viewer
    spacing : particle spacing, mm (the alpha radius of the surface mesh)
    reference : (N, 3) reference positions the surface is meshed on; default the first frame
    mesh : the particles' mesh if already built (e.g. for the report's pictures); default
        built here from ``reference``
    """
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim != 3 or x.shape[2] != 3:
        raise Mech2epError(f"viewer: positions of shape {x.shape}; need (T, N, 3)")
    t_count, n = x.shape[0], x.shape[1]
    if np.shape(truth) != (t_count, n):
        raise Mech2epError(f"viewer: positions {x.shape} and truth {np.shape(truth)} do not match")
    if np.shape(prediction) != (t_count, n) or np.shape(time) != (t_count,):
        raise Mech2epError(f"viewer: prediction {np.shape(prediction)} or time do not match")
    if mesh is None:
        mesh = build_particle_mesh(x[0] if reference is None else reference, spacing)
    if mesh.n_points != n:
        raise Mech2epError(f"viewer: a mesh of {mesh.n_points} particles for {n} particles")
    ids = mesh.surface_ids
    triangles = np.searchsorted(ids, mesh.faces)  # indices into the surface vertices
    pred = np.asarray(prediction, dtype=np.float64)
    true_v = np.asarray(truth, dtype=np.float64)
    frames = _frames(pred, max(1, min(MAX_FRAMES, MAX_VERTEX_FRAMES // len(ids))))
    surface = x[np.ix_(frames, ids)]
    lo = surface.reshape(-1, 3).min(axis=0)
    span = np.maximum(surface.reshape(-1, 3).max(axis=0) - lo, 1e-6)
    q = np.round((surface - lo) / span * 65535.0).astype("<u2")
    mae = [
        round(float(np.mean(np.abs(pred[f] - true_v[f]))), 5)
        if np.isfinite(pred[f]).all()
        else None
        for f in frames
    ]
    return {
        "format": FORMAT,
        "label": label,
        "vertices": len(ids),
        "triangles": len(triangles),
        "frames": len(frames),
        "time": [round(float(np.asarray(time)[f]), 3) for f in frames],
        "mae": mae,
        "lo": [float(v) for v in lo],
        "span": [float(v) for v in span],
        "faces": _b64(triangles.astype("<u4")),
        "positions": _b64(q),
        "truth": _b64(_quantise(true_v[np.ix_(frames, ids)])),
        "prediction": _b64(_quantise(pred[np.ix_(frames, ids)])),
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


def colour_table() -> list[list[int]]:
    """256 RGB colours (0–255): the PNGs' voltage colour map at the 255 levels 0…254 of a
    quantised voltage, then the PNGs' colour of a missing value (level 255)."""
    from matplotlib import colormaps
    from matplotlib.colors import to_rgb

    name, low, high = VOLTAGE_SCALE.cmap
    rgb = colormaps[name](np.linspace(low, high, _MISSING))[:, :3]
    table = np.vstack([rgb, to_rgb(NAN_COLOUR)])
    return np.round(table * 255.0).astype(int).tolist()


def viewer_section(entries: list[tuple[str, str]]) -> str:
    """The report's viewer: a chooser of ``entries`` (data name, label), the canvas with truth
    (left) and prediction (right) on linked cameras, a time slider, a play button and the
    colour bar; "" without entries."""
    if not entries:
        return ""

    options = "".join(
        f"<option value='{html.escape(name)}'>{html.escape(label)}</option>"
        for name, label in entries
    )
    config = {
        "colours": colour_table(),
        "colourLabel": VOLTAGE_SCALE.label,
        "ticks": list(VOLTAGE_SCALE.ticks or (0.0, 1.0)),
    }
    return "\n".join(
        [
            "<h2>Truth and prediction on the deforming heart</h2>",
            "<p class='note'>Left: the simulated (true) voltage; right: the voltage predicted "
            "from the motion alone, on the lit surface of the deforming heart, in the colours "
            "of the pictures below. Drag to turn both hearts, scroll to zoom, right-drag to "
            "pan; grey: no prediction.</p>",
            f"<p><select id='m2e-sim'>{options}</select> <button id='m2e-play'>play</button> "
            "<input id='m2e-frame' type='range' min='0' max='0' value='0' style='width:40%'> "
            "<span id='m2e-info'></span></p>",
            "<p><b id='m2e-label'></b></p>",
            "<div style='display:flex;width:960px'><b style='flex:1'>truth</b>"
            "<b style='flex:1'>prediction</b></div>",
            "<canvas id='m2e-canvas' width='960' height='480' "
            "style='border:1px solid #ccc;cursor:grab;display:block'></canvas>",
            "<canvas id='m2e-colourbar' width='960' height='56' style='display:block'></canvas>",
            "<script type='application/json' id='m2e-viewer-config'>"
            f"{_script_json(config)}</script>",
            f"<script type='importmap'>{_script_json({'imports': _import_map()})}</script>",
            f"<script type='module'>\n{_script_text('viewer.js')}</script>",
        ]
    )


def _frames(prediction: NDArray[np.float64], most: int) -> NDArray[np.int64]:
    """The frames shown: the predicted ones (all, where none is), at most ``most``, spread."""
    predicted = np.flatnonzero(np.isfinite(prediction).all(axis=1))
    frames = predicted if len(predicted) else np.arange(len(prediction))
    if len(frames) > most:
        frames = frames[np.round(np.linspace(0, len(frames) - 1, most)).astype(int)]
    return frames


def _import_map() -> dict[str, str]:
    """Specifier → ``data:`` URL of each vendored three.js file."""
    urls = {}
    for specifier, file in _MODULES:
        text = _script_text(f"vendor/{file}")
        if specifier == "three":
            relative, bare = _CORE_IMPORT
            if relative not in text:
                raise Mech2epError(
                    f"vendor/{file} does not import {relative}: see vendor/README.md"
                )
            text = text.replace(relative, bare)
        urls[specifier] = "data:text/javascript;base64," + _b64(text.encode("utf-8"))
    return urls


def _script_text(name: str) -> str:
    """A file of this package's ``analysis`` folder, checked to be safe inside ``<script>``."""
    text = resources.files("mech2ep.analysis").joinpath(name).read_text("utf-8")
    if "</script" in text.lower():
        raise Mech2epError(f"{name} holds '</script', which would end the page's script early")
    return text


def _script_json(value: Any) -> str:
    """JSON that cannot end the ``<script>`` element it is written into."""
    return json.dumps(value, ensure_ascii=False).replace("<", "\\u003c")


def _quantise(v: NDArray[np.float64]) -> NDArray[np.uint8]:
    out = np.full(v.shape, _MISSING, dtype=np.uint8)
    finite = np.isfinite(v)
    out[finite] = np.round(np.clip(v[finite], 0.0, 1.0) * 254.0).astype(np.uint8)
    return out


def _b64(a: NDArray[Any] | bytes) -> str:
    raw = a if isinstance(a, bytes) else np.ascontiguousarray(a).tobytes()
    return base64.b64encode(raw).decode("ascii")
