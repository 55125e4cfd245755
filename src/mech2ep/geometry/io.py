"""Heart files: a VTU point cloud of particles and a VTP of its labelled surface beside it.

``heart.vtu`` holds one vertex cell per particle with point arrays ``fiber``, ``sheet``,
``phi``, ``region``, ``volume`` and ``surface`` (flags), and field data ``mech2ep`` (JSON:
dp, long axis, provenance). ``heart.vtp`` holds the closed surface with cell array ``label``.
Both are written under a temporary name and renamed, so a reader never sees half a file.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pyvista as pv

from mech2ep._atomic import atomic_path
from mech2ep.errors import Mech2epError
from mech2ep.geometry.heart import Heart
from mech2ep.geometry.surface import LabelledSurface

POINT_ARRAYS = ("fiber", "sheet", "phi", "region", "volume", "surface")


def surface_path(vtu: str | Path) -> Path:
    """The surface file written beside a heart file: ``heart.vtu`` → ``heart.vtp``."""
    return Path(vtu).with_suffix(".vtp")


def check_heart_path(path: str | Path) -> Path:
    """Refuse an output name that is not a .vtu file (one-line :class:`Mech2epError`)."""
    path = Path(path)
    if path.suffix.lower() != ".vtu":
        raise Mech2epError(f"--out {path}: a heart is written as a .vtu file")
    return path


def save_heart(heart: Heart, path: str | Path) -> Path:
    """Write ``path`` (.vtu) and its surface beside it (.vtp); returns the .vtu path."""
    path = check_heart_path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cells = {pv.CellType.VERTEX: np.arange(heart.n_particles).reshape(-1, 1)}
    grid = pv.UnstructuredGrid(cells, heart.positions.astype(np.float32))
    grid.point_data["fiber"] = heart.fiber.astype(np.float32)
    grid.point_data["sheet"] = heart.sheet.astype(np.float32)
    grid.point_data["phi"] = heart.phi.astype(np.float32)
    grid.point_data["region"] = heart.region
    grid.point_data["volume"] = heart.volume.astype(np.float32)
    grid.point_data["surface"] = heart.surface
    meta = {"dp": heart.dp, "long_axis": heart.long_axis.tolist(), "info": heart.info}
    grid.field_data["mech2ep"] = [json.dumps(meta, default=_jsonable)]
    _atomic_save(heart.boundary.to_pyvista(), surface_path(path))
    _atomic_save(grid, path)
    return path


@contextmanager
def quiet_vtk() -> Iterator[None]:
    """VTK's error and warning output (and pyvista's reader warnings) silenced for the block,
    so a file VTK cannot read fails with our one-line error alone, not dozens of VTK lines."""
    from vtkmodules.vtkCommonCore import vtkObject

    shown = vtkObject.GetGlobalWarningDisplay()
    vtkObject.GlobalWarningDisplayOff()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        vtkObject.SetGlobalWarningDisplay(shown)


def load_heart(path: str | Path) -> Heart:
    """Read a heart written by :func:`save_heart` (the .vtp must lie beside the .vtu)."""
    path = Path(path)
    if not path.is_file():
        raise Mech2epError(f"heart file not found: {path}")
    if path.stat().st_size == 0:
        raise Mech2epError(f"{path}: the heart file is empty")
    try:
        with quiet_vtk():
            grid = pv.read(path)
            mesh = pv.read(surface_path(path)) if surface_path(path).is_file() else None
        meta = json.loads(str(grid.field_data["mech2ep"][0]))
        if mesh is None:
            raise FileNotFoundError(surface_path(path))
        if not isinstance(mesh, pv.PolyData):
            raise TypeError("a surface")
        surface = LabelledSurface.from_pyvista(mesh)
        arrays = {k: np.asarray(grid.point_data[k]) for k in POINT_ARRAYS}
    except FileNotFoundError:
        raise Mech2epError(f"{path}: its surface {surface_path(path)} is missing") from None
    except (KeyError, ValueError, TypeError) as exc:
        raise Mech2epError(f"{path}: not a mech2ep heart file (missing {exc})") from None
    return Heart(
        positions=np.asarray(grid.points, dtype=np.float64),
        volume=arrays["volume"].astype(np.float64),
        region=arrays["region"].astype(np.uint8),
        surface=arrays["surface"].astype(np.uint8),
        phi=arrays["phi"].astype(np.float64),
        fiber=arrays["fiber"].astype(np.float64),
        sheet=arrays["sheet"].astype(np.float64),
        dp=float(meta["dp"]),
        long_axis=np.asarray(meta["long_axis"], dtype=np.float64),
        boundary=surface,
        info=dict(meta["info"]),
    )


def _atomic_save(mesh: pv.DataSet, path: Path) -> None:
    with atomic_path(path) as temp:
        mesh.save(temp)


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot store {type(value).__name__} in heart metadata")
