"""Export a simulation store as a ParaView time series: one VTU per frame and a PVD index.

``export_vtu(store, out_dir)`` writes ``out_dir/<stem>.pvd`` and ``out_dir/<stem>_<frame>.vtu``
(five-digit frame number). Each VTU holds one VTK_VERTEX cell per particle at that frame's
positions (deformed, or the reference ones without mechanics) with point data

| array | shape | dtype | meaning |
|---|---|---|---|
| voltage | (N,) | f32 | normalised transmembrane voltage |
| displacement | (N, 3) | f32 | frame positions − reference positions, mm |
| scar | (N,) | u8 | 1 in scar tissue |
| region | (N,) | u8 | 0 LV, 1 RV, 2 septum, 3 base, 255 unknown |
| fiber | (N, 3) | f32 | unit fibre direction in the reference configuration |
| voltage_pred | (N,) | f32 | predicted voltage (`mech2ep predict` stores; NaN before frame 5) |

The PVD lists every VTU with ``timestep`` = frame time, ms. The directory is built under a
temporary name beside ``out_dir`` and renamed when complete.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.data.store import SimulationStore, open_store
from mech2ep.errors import Mech2epError
from mech2ep.progress import Progress


def export_vtu(
    store_path: str | Path | SimulationStore,
    out_dir: str | Path,
    *,
    every: int = 1,
    overwrite: bool = False,
    progress: Progress | None = None,
) -> Path:
    """Write a simulation store as a ParaView time series (VTU per frame + PVD).

    Parameters
    ----------
    store_path : a complete simulation store (path or fsspec URL), or an opened one
    out_dir : output directory; created, or replaced when ``overwrite`` (an existing empty
        directory is replaced without asking)
    every : write every ``every``-th saved frame, starting with the first
    overwrite : replace a non-empty ``out_dir`` once the new one is complete
    progress : called as ``progress(done, total)`` after each frame

    Returns
    -------
    Path
        The ``.pvd`` file written.

    Raises
    ------
    Mech2epError
        If the store cannot be read or is incomplete, ``every`` < 1, or ``out_dir`` exists
        (and is not empty) without ``overwrite``.
    """
    store = store_path if isinstance(store_path, SimulationStore) else open_store(store_path)
    if isinstance(every, bool) or not isinstance(every, int | np.integer) or every < 1:
        raise Mech2epError(f"every = {every!r}: must be a whole number of frames ≥ 1")
    out_dir = Path(out_dir)
    _check_out_dir(out_dir, overwrite)
    stem = Path(store.where.rstrip("/")).stem or "simulation"
    times = store.time
    chosen = range(0, len(times), int(every))

    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        temp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    except OSError as exc:
        raise Mech2epError(f"{out_dir}: cannot write ({exc.strerror})") from None
    try:
        reference = store.reference("positions").astype(np.float32)
        static: dict[str, NDArray[Any]] = {
            "scar": store.reference("scar").astype(np.uint8),
            "region": store.reference("region").astype(np.uint8),
            "fiber": store.reference("fiber").astype(np.float32),
        }
        predicted = "voltage_pred" in store.group["frames"]
        entries = []
        for done, frame in enumerate(chosen, 1):
            positions = store.positions(frame) if store.has_positions else reference
            name = f"{stem}_{frame:05d}.vtu"
            grid = vertex_grid(
                positions,
                {
                    "voltage": store.voltage(frame).astype(np.float32),
                    "displacement": (positions - reference).astype(np.float32),
                    **static,
                    **(
                        {"voltage_pred": store.frames_array("voltage_pred", frame).astype("f4")}
                        if predicted
                        else {}
                    ),
                },
            )
            grid.save(temp / name, binary=True)
            entries.append((float(times[frame]), name))
            if progress is not None:
                progress(done, len(chosen))
        pvd = temp / f"{stem}.pvd"
        write_pvd(pvd, entries)
        _replace_dir(temp, out_dir)
    except BaseException as exc:
        shutil.rmtree(temp, ignore_errors=True)
        if isinstance(exc, OSError):
            raise Mech2epError(f"{out_dir}: cannot write ({exc.strerror})") from None
        raise
    return out_dir / pvd.name


def vertex_grid(positions: NDArray[Any], point_data: dict[str, NDArray[Any]]) -> Any:
    """A pyvista UnstructuredGrid of one VTK_VERTEX cell per point (positions in mm)."""
    import pyvista as pv

    points = np.ascontiguousarray(positions, dtype=np.float32)
    cells = np.arange(len(points), dtype=np.int64)[:, None]
    grid = pv.UnstructuredGrid({pv.CellType.VERTEX: cells}, points)
    for key, values in point_data.items():
        grid.point_data[key] = values
    return grid


def write_pvd(path: Path, entries: list[tuple[float, str]]) -> None:
    """A ParaView collection file listing (time in ms, file name relative to ``path``)."""
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    collection = ET.SubElement(root, "Collection")
    for t, name in entries:
        ET.SubElement(collection, "DataSet", timestep=repr(t), group="", part="0", file=name)
    ET.indent(root)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)


def _check_out_dir(out_dir: Path, overwrite: bool) -> None:
    """Refuse a file, or a non-empty directory unless ``overwrite``."""
    if not out_dir.exists():
        return
    if not out_dir.is_dir():
        raise Mech2epError(f"{out_dir} exists and is not a directory; choose another --vtu")
    if not overwrite and any(out_dir.iterdir()):
        raise Mech2epError(
            f"{out_dir} exists and is not empty; choose another --vtu or pass --overwrite"
        )


def _replace_dir(temp: Path, out_dir: Path) -> None:
    """Move the finished ``temp`` directory to ``out_dir``, replacing any old one."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(temp, 0o777 & ~umask)  # mkdtemp makes the directory private; use the usual mode
    old = None
    if out_dir.exists():
        old = out_dir.with_name(f".{out_dir.name}.old-{os.getpid()}")
        os.replace(out_dir, old)
    os.replace(temp, out_dir)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
