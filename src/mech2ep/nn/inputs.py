"""Motion to predict from: a simulation store, an NPZ, a directory of VTU files or a PVD.

``read_motion(path)`` returns a :class:`Motion` — the positions of the same N points in T
frames (mm), and the frame times (ms) when the input has them — after checking that the input
can be predicted from. Accepted inputs:

* a simulation store (a ``*.zarr`` directory, or an fsspec URL) with deformed positions; its
  voltage (ground truth) and reference arrays come along;
* an ``.npz`` holding ``positions`` (T, N, 3) in mm and optionally ``time`` (T,) in ms,
  ``reference`` (N, 3) mm (the tracked points at rest: the configuration ``--points`` are
  given in; default frame 0) and ``mask`` (N,) or (T, N) (which points were observed, bool);
* a directory of ``*.vtu`` files, one frame per file, taken in natural name order
  (``f2.vtu`` before ``f10.vtu``); no times;
* a ``.pvd`` collection (as ``mech2ep export --vtu`` writes): its ``DataSet`` files in order,
  times from their ``timestep``.

Every problem is one :class:`Mech2epError` line naming the file and what is wrong.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.data.observation import Observation
from mech2ep.data.store import REFERENCE_ARRAYS, open_store
from mech2ep.errors import Mech2epError
from mech2ep.registry import WINDOW

__all__ = [
    "MAX_EXTENT_MM",
    "MIN_EXTENT_MM",
    "Motion",
    "check_frames",
    "read_motion",
    "read_points",
]

#: Plausible extent (largest bounding-box edge of frame 0) of a heart given in mm.
MIN_EXTENT_MM = 1.0
MAX_EXTENT_MM = 10_000.0


@dataclass
class Motion:
    """Positions of the same points over time, and what else the input held.

    Attributes
    ----------
    positions : (T, N, 3) float32, mm
    time : (T,) float32 frame times, ms, or None when the input gives none
    voltage : (T, N) normalised voltage (ground truth), only from simulation stores
    reference : reference arrays (positions, fiber, sheet, scar, region), only from stores
    source : what was read, e.g. ``"store runs/sim.zarr"``
    attrs : the store's attributes (configuration, seed, ...), only from stores
    rest : (N, 3) the tracked points at rest, mm (an .npz's ``reference``; a store's reference
        positions), or None: frame 0
    mask : (N,) or (T, N) which points were observed (an .npz's ``mask``), or None: all
    """

    positions: NDArray[np.float32]
    time: NDArray[np.float32] | None
    voltage: NDArray[Any] | None
    reference: dict[str, NDArray[Any]] | None
    source: str
    attrs: dict[str, Any] | None = None
    rest: NDArray[np.float32] | None = None
    mask: NDArray[np.bool_] | None = None

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_points(self) -> int:
        return int(self.positions.shape[1])

    def observation(self) -> Observation:
        """What the motion observed (:class:`~mech2ep.data.observation.Observation`): every
        point (or the masked ones) in every frame, at the frame times when the input has
        them, with their rest positions."""
        return Observation(self.positions, self.time, self.mask, reference=self.rest)


def read_motion(path: str | Path, *, min_frames: int = WINDOW) -> Motion:
    """Read and check the motion at ``path`` (see the module docstring for the kinds).

    Parameters
    ----------
    path : a store (``*.zarr`` or fsspec URL), an ``.npz``, a directory of ``*.vtu``, a ``.pvd``
    min_frames : frames needed (a model's window)

    Raises
    ------
    Mech2epError
        If the path is missing or of an unknown kind, the file lacks positions (T, N, 3), has
        fewer than ``min_frames`` frames, different points in different frames, non-finite
        values, positions that do not look like mm, or times that do not increase.
    """
    text = str(path)
    if "://" in text:
        motion = _read_store(text)
    else:
        where = Path(path)
        if not where.exists():
            raise Mech2epError(f"{where}: no such file or directory")
        if where.is_dir() and (where.suffix == ".zarr" or (where / "zarr.json").is_file()):
            motion = _read_store(str(where))
        elif where.is_dir():
            motion = _read_vtu_dir(where)
        elif where.suffix.lower() == ".npz":
            motion = _read_npz(where)
        elif where.suffix.lower() == ".pvd":
            motion = _read_pvd(where)
        else:
            raise Mech2epError(
                f"{where}: unknown input kind; give a simulation store (*.zarr), an .npz with "
                "positions (T, N, 3) in mm, a directory of .vtu files or a .pvd file"
            )
    _check(motion, text, min_frames)
    return motion


def _read_store(where: str) -> Motion:
    store = open_store(where)
    if not store.has_positions:
        raise Mech2epError(
            f"{where}: the store has no deformed positions (a run without mechanics); "
            "prediction needs motion"
        )
    return Motion(
        positions=np.asarray(store.positions(), dtype=np.float32),
        time=np.asarray(store.time, dtype=np.float32),
        voltage=store.voltage(),
        reference={name: store.reference(name) for name in REFERENCE_ARRAYS},
        source=f"store {where}",
        attrs=store.attrs,
        rest=np.asarray(store.reference("positions"), dtype=np.float32),
    )


def _npz_arrays(where: Path) -> dict[str, NDArray[Any]]:
    """Every array of an .npz (no pickled objects), or a one-line error."""
    try:
        with np.load(where, allow_pickle=False) as npz:
            return {key: np.asarray(npz[key]) for key in npz.files}
    except Exception as exc:  # zipfile, OSError, ValueError (pickled object arrays)
        raise Mech2epError(f"{where}: not a readable .npz ({type(exc).__name__})") from None


def _read_npz(where: Path) -> Motion:
    arrays = _npz_arrays(where)
    if "positions" not in arrays:
        found = ", ".join(sorted(arrays)) or "none"
        raise Mech2epError(
            f"{where}: no array 'positions' (need positions (T, N, 3) in mm; found: {found})"
        )
    positions = arrays["positions"]
    if positions.ndim != 3 or positions.shape[2] != 3 or positions.shape[1] == 0:
        raise Mech2epError(
            f"{where}: positions of shape {positions.shape}; need (T, N, 3) in mm "
            "(T frames of the same N points)"
        )
    if not np.issubdtype(positions.dtype, np.number) or np.iscomplexobj(positions):
        raise Mech2epError(f"{where}: positions of dtype {positions.dtype}; need real numbers")
    time = None
    if "time" in arrays:
        t = arrays["time"]
        if t.shape != (positions.shape[0],) or not np.issubdtype(t.dtype, np.number):
            raise Mech2epError(
                f"{where}: time of shape {t.shape}; need ({positions.shape[0]},) in ms, "
                "one per frame of positions"
            )
        time = t.astype(np.float32)
    return Motion(
        positions=positions.astype(np.float32),
        time=time,
        voltage=None,
        reference=None,
        source=f"npz {where}",
        rest=_npz_rest(arrays, where, positions.shape[1]),
        mask=_npz_mask(arrays, where, positions.shape[:2]),
    )


def _npz_rest(arrays: dict[str, NDArray[Any]], where: Path, n: int) -> NDArray[np.float32] | None:
    """An .npz's ``reference`` (N, 3) mm, checked; None when it has none."""
    if "reference" not in arrays:
        return None
    rest = arrays["reference"]
    if rest.shape != (n, 3) or not np.issubdtype(rest.dtype, np.number):
        raise Mech2epError(
            f"{where}: reference of shape {rest.shape}; need ({n}, 3) mm, the {n} tracked "
            "points at rest"
        )
    if not np.isfinite(rest).all():
        raise Mech2epError(f"{where}: reference has non-finite positions (NaN or infinity)")
    return rest.astype(np.float32)


def _npz_mask(
    arrays: dict[str, NDArray[Any]], where: Path, shape: tuple[int, ...]
) -> NDArray[np.bool_] | None:
    """An .npz's ``mask`` (N,) or (T, N) of booleans (or 0/1), checked; None when absent."""
    if "mask" not in arrays:
        return None
    mask = arrays["mask"]
    t, n = shape
    if mask.shape not in ((n,), (t, n)):
        raise Mech2epError(
            f"{where}: mask of shape {mask.shape}; need ({n},) or ({t}, {n}): which of the "
            f"{n} points were observed"
        )
    if mask.dtype != bool and not np.isin(mask, (0, 1)).all():
        raise Mech2epError(f"{where}: mask holds values other than true/false (0/1)")
    observed = mask.astype(bool)
    if not observed.any():
        raise Mech2epError(f"{where}: the mask observes no point (an empty observation)")
    return observed


def read_points(path: str | Path) -> NDArray[np.float64]:
    """Points to predict at, (M, 3) mm: a mesh's points (``.vtu``, ``.vtk``, ``.ply``, ...,
    what pyvista reads) or an ``.npz`` with ``points`` (M, 3); one-line errors."""
    where = Path(path)
    if not where.is_file():
        raise Mech2epError(f"{where}: no such file (--points: a mesh or an .npz with points)")
    if where.suffix.lower() == ".npz":
        arrays = _npz_arrays(where)
        if "points" not in arrays:
            found = ", ".join(sorted(arrays)) or "none"
            raise Mech2epError(f"{where}: no array 'points' (M, 3) mm (found: {found})")
        points = arrays["points"]
    else:
        import pyvista as pv

        try:
            points = np.asarray(pv.read(where).points)
        except Exception as exc:
            raise Mech2epError(f"{where}: not a readable mesh ({type(exc).__name__})") from None
    if points.ndim != 2 or points.shape[1:] != (3,) or len(points) == 0:
        raise Mech2epError(f"{where}: points of shape {points.shape}; need (M, 3) mm, M ≥ 1")
    if not np.issubdtype(points.dtype, np.number) or not np.isfinite(points).all():
        raise Mech2epError(f"{where}: the points must be finite numbers (mm)")
    return points.astype(np.float64)


def _natural_key(name: str) -> list[Any]:
    """Sort key treating digit runs as numbers: ``f2`` < ``f10``."""
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", name)]


def _read_vtu_dir(where: Path) -> Motion:
    files = sorted(
        (p for p in where.iterdir() if p.suffix.lower() == ".vtu" and p.is_file()),
        key=lambda p: _natural_key(p.name),
    )
    if not files:
        raise Mech2epError(
            f"{where}: a directory without .vtu files; give a simulation store (*.zarr), "
            "an .npz, a directory of .vtu files or a .pvd file"
        )
    return Motion(
        positions=_read_vtu_frames(where, files),
        time=None,
        voltage=None,
        reference=None,
        source=f"vtu {where}",
    )


def _read_pvd(where: Path) -> Motion:
    try:
        root = ET.parse(where).getroot()
    except (ET.ParseError, OSError) as exc:
        raise Mech2epError(f"{where}: not a readable .pvd ({exc})") from None
    datasets = root.findall("./Collection/DataSet")
    if root.tag != "VTKFile" or not datasets:
        raise Mech2epError(f"{where}: not a ParaView collection (no Collection/DataSet entries)")
    files, times = [], []
    for k, entry in enumerate(datasets):
        name = entry.get("file")
        if not name:
            raise Mech2epError(f"{where}: DataSet {k} has no file")
        try:
            times.append(float(entry.get("timestep", "nan")))
        except ValueError:
            raise Mech2epError(
                f"{where}: DataSet {k} has timestep {entry.get('timestep')!r}, not a number"
            ) from None
        file = where.parent / name
        if not file.is_file():
            raise Mech2epError(f"{where}: frame {k} file {name} does not exist")
        files.append(file)
    return Motion(
        positions=_read_vtu_frames(where, files),
        time=np.asarray(times, dtype=np.float32),
        voltage=None,
        reference=None,
        source=f"pvd {where}",
    )


def _read_vtu_frames(where: Path, files: list[Path]) -> NDArray[np.float32]:
    """(T, N, 3) point positions of VTU files, checked to hold the same number of points."""
    import pyvista as pv

    frames: list[NDArray[np.float32]] = []
    for k, file in enumerate(files):
        try:
            points = np.asarray(pv.read(file).points, dtype=np.float32)
        except Exception as exc:  # VTK reports a bad file in several ways
            raise Mech2epError(
                f"{where}: frame {k} ({file.name}) is not a readable VTU ({type(exc).__name__})"
            ) from None
        if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
            raise Mech2epError(f"{where}: frame {k} ({file.name}) holds no points")
        if frames and len(points) != len(frames[0]):
            raise Mech2epError(
                f"{where}: frame {k} ({file.name}) has {len(points)} points, frame 0 has "
                f"{len(frames[0])}; prediction needs the same points in every frame"
            )
        frames.append(points)
    return np.stack(frames)


def check_frames(motion: Motion, where: str | Path, min_frames: int) -> None:
    """Refuse a motion with fewer than ``min_frames`` frames (a model's window)."""
    if motion.n_frames < min_frames:
        raise Mech2epError(
            f"{where}: {motion.n_frames} frames; prediction needs at least {min_frames} "
            "(the model's window)"
        )


def _check(motion: Motion, where: str, min_frames: int) -> None:
    """Frames, finiteness, units and time of a motion just read."""
    x = motion.positions
    check_frames(motion, where, min_frames)
    finite = np.isfinite(x).all(axis=(1, 2))
    if not finite.all():
        k = int(np.argmin(finite))
        raise Mech2epError(f"{where}: frame {k} has non-finite positions (NaN or infinity)")
    extent = float(np.ptp(x[0], axis=0).max())
    if extent < MIN_EXTENT_MM:
        raise Mech2epError(
            f"{where}: frame 0 spans only {extent:.3g} across; the positions look like metres, "
            "give them in mm"
        )
    if extent > MAX_EXTENT_MM:
        raise Mech2epError(
            f"{where}: frame 0 spans {extent:,.0f} mm across; the positions look like µm? "
            "give them in mm"
        )
    if motion.time is not None:
        t = motion.time
        if not np.isfinite(t).all():
            raise Mech2epError(
                f"{where}: frame {int(np.argmin(np.isfinite(t)))} has no finite time"
            )
        steps = np.diff(t.astype(np.float64))
        if (steps <= 0).any():
            k = int(np.argmax(steps <= 0)) + 1
            raise Mech2epError(
                f"{where}: time is not strictly increasing (frame {k} at {t[k]:g} ms after "
                f"{t[k - 1]:g} ms)"
            )
