"""The report's 3-D viewer: its data (the surface mesh, quantisation bounds, frame bounds, no
values) and the page section (three.js inlined as an import map of data: URLs)."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import numpy as np
import pytest

from mech2ep.analysis import viewer
from mech2ep.analysis.heart_render import NAN_COLOUR
from mech2ep.analysis.particle_mesh import build_particle_mesh
from mech2ep.analysis.viewer import (
    FORMAT,
    MAX_FRAMES,
    colour_table,
    viewer_data,
    viewer_section,
    write_viewer_data,
)
from mech2ep.errors import Mech2epError

DP = 2.0
SIDE = 6  # a 6³ lattice: 216 particles, 152 of them on the surface


def _decode(data: dict, key: str, dtype: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(data[key]), dtype=dtype)


def _motion(frames: int) -> tuple[np.ndarray, ...]:
    """A cube of particles that drifts and swells, with random truth and noisy prediction."""
    rng = np.random.default_rng(0)
    axis = DP * np.arange(SIDE)
    x0 = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3) - 30.0
    grow = 1.0 + 0.02 * np.arange(frames)[:, None, None]
    x = x0 * grow + np.linspace(0, 5, frames)[:, None, None]
    truth = rng.uniform(0, 1, (frames, len(x0)))
    pred = np.clip(truth + rng.normal(0, 0.1, truth.shape), 0, 1)
    pred[:5] = np.nan  # no prediction before the first full window
    return x0, x, truth, pred, 17.0 * np.arange(frames)


def test_the_surface_and_its_voltages_round_trip_within_their_quantisation() -> None:
    x0, x, truth, pred, time = _motion(12)
    data = viewer_data(x, truth, pred, time, label="AP S1", spacing=DP, reference=x0)
    mesh = build_particle_mesh(x0, DP)
    ids = mesh.surface_ids
    assert data["format"] == FORMAT and data["vertices"] == len(ids) == 152
    assert data["frames"] == 7  # only the predicted frames 5..11
    assert data["time"] == pytest.approx(list(time[5:]))
    # the triangles are the mesh's boundary, by index into the surface vertices
    faces = _decode(data, "faces", "<u4").reshape(-1, 3)
    assert data["triangles"] == len(faces) == len(mesh.faces)
    assert np.array_equal(ids[faces], mesh.faces)
    lo, span = np.array(data["lo"]), np.array(data["span"])
    q = _decode(data, "positions", "<u2").reshape(7, len(ids), 3)
    back = lo + span * q / 65535.0
    assert np.abs(back - x[5:][:, ids]).max() <= span.max() / 65535.0  # half a step each way
    v = _decode(data, "truth", "u1").reshape(7, len(ids)) / 254.0
    assert np.abs(v - truth[5:][:, ids]).max() <= 0.5 / 254.0 + 1e-12
    mae = np.abs(pred[5:] - truth[5:]).mean(axis=1)  # over all particles, not the surface only
    assert data["mae"] == pytest.approx(list(mae), abs=1e-5)
    # a mesh built beforehand gives the same data; one of other particles is refused
    assert viewer_data(x, truth, pred, time, label="AP S1", spacing=DP, mesh=mesh) == data
    small = build_particle_mesh(x0[:100], DP)
    with pytest.raises(Mech2epError, match="mesh of 100 particles"):
        viewer_data(x, truth, pred, time, label="x", spacing=DP, mesh=small)


def test_missing_values_are_marked_and_sizes_are_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    _, x, truth, pred, time = _motion(MAX_FRAMES + 40)
    pred[:] = np.nan  # nothing predicted: every frame shown, prediction all "no value"
    data = viewer_data(x, truth, pred, time, label="x", spacing=DP)  # meshed on frame 0
    assert data["frames"] == MAX_FRAMES
    assert (_decode(data, "prediction", "u1") == 255).all()
    assert data["time"][0] == 0.0 and data["time"][-1] == pytest.approx(time[-1])
    assert set(data["mae"]) == {None}
    # a large surface gets fewer frames: frames × vertices stays within the bound
    monkeypatch.setattr(viewer, "MAX_VERTEX_FRAMES", 10 * 152 + 5)
    fewer = viewer_data(x, truth, pred, time, label="x", spacing=DP)
    assert fewer["frames"] == 10 and len(_decode(fewer, "truth", "u1")) == 10 * 152


def test_data_file_and_bad_input(tmp_path: Path) -> None:
    _, x, truth, pred, time = _motion(8)
    data = viewer_data(x, truth, pred, time, label="<b>", spacing=DP)
    text = write_viewer_data(tmp_path, "sim001", data).read_text()
    prefix = 'mech2epViewer.register("sim001", '
    assert text.startswith(prefix) and json.loads(text[len(prefix) : -3]) == data
    with pytest.raises(Mech2epError, match="name"):
        write_viewer_data(tmp_path, "../x", data)
    with pytest.raises(Mech2epError, match="positions"):
        viewer_data(x[0], truth, pred, time, label="x", spacing=DP)


def test_the_colours_are_the_pictures() -> None:
    from matplotlib import colormaps
    from matplotlib.colors import to_rgb

    from mech2ep.analysis.heart_render import VOLTAGE_SCALE

    table = np.array(colour_table())
    assert table.shape == (256, 3) and table.min() >= 0 and table.max() <= 255
    name, low, high = VOLTAGE_SCALE.cmap
    for level in (0, 127, 254):  # the quantised voltage level / 254, in the PNGs' map
        expected = colormaps[name](low + (high - low) * level / 254)[:3]
        assert np.abs(table[level] - 255 * np.array(expected)).max() <= 0.5
    assert np.abs(table[255] - 255 * np.array(to_rgb(NAN_COLOUR))).max() <= 0.5


def test_the_section_inlines_three_and_the_viewer() -> None:
    assert viewer_section([]) == ""
    section = viewer_section([("sim001", "sim001: MS </script> S1")])
    # only the section's own elements end a script: the label, library and code cannot
    assert section.count("</script>") == 3
    (imports,) = re.findall(r"<script type='importmap'>(.*?)</script>", section, re.S)
    urls = json.loads(imports)["imports"]
    assert set(urls) == {"three", "three/core", "three/addons/controls/OrbitControls.js"}
    prefix = "data:text/javascript;base64,"
    source = {k: base64.b64decode(u.removeprefix(prefix)).decode() for k, u in urls.items()}
    assert all(u.startswith(prefix) for u in urls.values())
    assert '"./three.core.min.js"' not in source["three"] and 'from"three/core"' in source["three"]
    assert "WebGLRenderer" in source["three"] and "REVISION" in source["three/core"]
    assert "from 'three'" in source["three/addons/controls/OrbitControls.js"]
    (module,) = re.findall(r"<script type='module'>(.*?)</script>", section, re.S)
    assert 'from "three"' in module and "mech2epViewer" in module
    (config,) = re.findall(r"id='m2e-viewer-config'>(.*?)</script>", section, re.S)
    assert len(json.loads(config)["colours"]) == 256
    assert "sim001: MS &lt;/script&gt; S1" in section
    assert len(section.encode()) < 1.2e6  # the library is most of it


def test_the_vendored_files_are_as_published() -> None:
    """Each vendored file's sha256 is the one its README records from the npm package."""
    import hashlib

    folder = Path(viewer.__file__).parent / "vendor"
    notes = (folder / "README.md").read_text()
    assert (folder / "LICENSE").read_text().startswith("The MIT License")
    for _, name in viewer._MODULES:
        digest = hashlib.sha256((folder / name).read_bytes()).hexdigest()
        assert re.search(rf"\| `{re.escape(name)}` \|[^|]*\| `{digest}` \|", notes), name
