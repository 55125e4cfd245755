"""The simulation store: one Zarr v3 group per simulation (docs/architecture.md).

| array | shape | dtype | meaning |
|---|---|---|---|
| reference/positions | (N, 3) | f32 | reference positions, mm |
| reference/fiber, reference/sheet | (N, 3) | f32 | unit fibre and sheet directions |
| reference/scar | (N,) | bool | non-conducting, non-contracting tissue |
| reference/region | (N,) | u8 | 0 LV, 1 RV, 2 septum, 3 base, 255 unknown |
| frames/time | (T,) | f32 | ms |
| frames/positions | (T, N, 3) | f32 | deformed positions, mm (only with mechanics) |
| frames/voltage | (T, N) | f16 | normalised transmembrane voltage |

Attributes hold the full configuration, seed, package version, status and wall time, as
the store's attribute schema declares them (:mod:`mech2ep.data.schema`: versioned; a store
that states its ``schema`` is checked against it before it is kept). A store
is written under a temporary name beside its final one and renamed when complete, so a reader
never sees half a simulation; an existing store is replaced only when asked to, and only once
the new one is complete. The root attributes also record the size and CRC-32 of every file
of the finished store (:mod:`mech2ep.data.integrity`): :func:`open_store` refuses a store
with a recorded file missing or of another size, and a chunk that fails to decode is one line
naming the store, the array and the chunk.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.data.integrity import RECORD_KEY, check_on_open, make_record, read_failure
from mech2ep.data.remote import first_line
from mech2ep.data.schema import check_attrs
from mech2ep.errors import Mech2epError

REFERENCE_ARRAYS = ("positions", "fiber", "sheet", "scar", "region")
_DTYPES = {"positions": "f4", "fiber": "f4", "sheet": "f4", "scar": "bool", "region": "u1"}


def _compressor() -> Any:
    from zarr.codecs import BloscCodec

    return BloscCodec(cname="zstd", clevel=3, shuffle="shuffle")


class StoreWriter:
    """Write one simulation store atomically: ``with StoreWriter(...) as w: w.frame(...)``.

    Parameters
    ----------
    path : final store directory (``*.zarr``)
    reference : arrays of the reference configuration (see the module table)
    n_frames : number of frames that will be written
    attrs : configuration and provenance (JSON-serialisable)
    with_positions : whether frames carry deformed positions (mechanics runs)
    overwrite : replace an existing store at ``path`` once the new one is complete
    """

    def __init__(
        self,
        path: str | Path,
        reference: dict[str, NDArray[Any]],
        n_frames: int,
        attrs: dict[str, Any],
        *,
        with_positions: bool = False,
        overwrite: bool = False,
    ) -> None:
        import zarr

        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise Mech2epError(f"{self.path} exists; choose another --out or pass --overwrite")
        missing = [k for k in REFERENCE_ARRAYS if k not in reference]
        if missing:
            raise Mech2epError(f"store {self.path}: reference arrays missing: {', '.join(missing)}")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.temp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", dir=self.path.parent))
        except OSError as exc:
            raise Mech2epError(
                f"{self.path}: cannot write the store there ({exc.strerror}: {exc.filename})"
            ) from None
        self.started = time.perf_counter()
        self.attrs = dict(attrs)
        n = len(reference["positions"])
        with self._disk_errors():
            self._create(zarr, reference, n_frames, n, with_positions)
        self.n_frames = n_frames
        self.written = 0
        self.finished: Path | None = None

    @contextlib.contextmanager
    def _disk_errors(self) -> Iterator[None]:
        """An OSError while writing (a full disk, a quota, a vanished folder) → one line; the
        temporary store is removed and an older store under the final name is left as it was."""
        try:
            yield
        except OSError as exc:
            self._remove_temp()
            raise Mech2epError(
                f"{self.path}: the store could not be written ({exc.strerror or exc}); "
                "no partial store is left"
            ) from None

    def _remove_temp(self, settle_s: float = 5.0) -> None:
        """Remove the temporary store until it stays gone: zarr writes chunks concurrently, and
        writes in flight when one of them failed can land after a first removal."""
        deadline, absent = time.monotonic() + settle_s, 0
        while absent < 3 and time.monotonic() < deadline:
            shutil.rmtree(self.temp, ignore_errors=True)
            time.sleep(0.02)
            absent = 0 if self.temp.exists() else absent + 1

    def _create(
        self, zarr: Any, reference: dict[str, NDArray[Any]], n_frames: int, n: int, positions: bool
    ) -> None:
        self.group = zarr.open_group(self.temp, mode="w")
        for name in REFERENCE_ARRAYS:
            data = np.asarray(reference[name]).astype(_DTYPES[name])
            arr = self.group.create_array(
                f"reference/{name}", shape=data.shape, dtype=data.dtype, compressors=_compressor()
            )
            arr[...] = data
        self.time = self.group.create_array("frames/time", shape=(n_frames,), dtype="f4")
        self.voltage = self.group.create_array(
            "frames/voltage",
            shape=(n_frames, n),
            chunks=(1, n),
            dtype="f2",
            compressors=_compressor(),
        )
        self.positions = (
            self.group.create_array(
                "frames/positions",
                shape=(n_frames, n, 3),
                chunks=(1, n, 3),
                dtype="f4",
                compressors=_compressor(),
            )
            if positions
            else None
        )

    def frame(
        self, index: int, t: float, voltage: NDArray[Any], positions: NDArray[Any] | None = None
    ) -> None:
        """Write frame ``index`` at time t (ms)."""
        if not 0 <= index < self.n_frames:
            raise IndexError(f"frame {index} outside 0..{self.n_frames - 1}")
        if self.positions is not None and positions is None:
            raise ValueError("this store records positions in every frame")
        with self._disk_errors():
            self.time[index] = t
            self.voltage[index] = np.asarray(voltage, dtype=np.float16)
            if self.positions is not None:
                self.positions[index] = np.asarray(positions, dtype=np.float32)
        self.written = max(self.written, index + 1)

    def extra_frames(self, name: str, data: NDArray[Any]) -> None:
        """Write a whole extra per-frame array ``frames/<name>`` (first axis: the frames).

        For results that belong beside the frames, e.g. ``frames/voltage_pred`` (T, N) of
        ``mech2ep predict``; the data keep their dtype and are chunked one frame per chunk.
        """
        if name in ("time", "voltage", "positions"):
            raise ValueError(f"frames/{name} is written by frame(), not extra_frames()")
        values = np.asarray(data)
        if values.ndim < 1 or values.shape[0] != self.n_frames:
            raise ValueError(f"frames/{name} of shape {values.shape}: need {self.n_frames} frames")
        with self._disk_errors():
            arr = self.group.create_array(
                f"frames/{name}",
                shape=values.shape,
                chunks=(1, *values.shape[1:]),
                dtype=values.dtype,
                compressors=_compressor(),
            )
            arr[...] = values

    def __enter__(self) -> StoreWriter:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if kind is not None:
            if self.finished is None:
                shutil.rmtree(self.temp, ignore_errors=True)
            return
        if self.finished is None:
            self.finish()

    def finish(self, **extra: Any) -> Path:
        """Record status, wall time and what the store holds (the integrity record: size and
        CRC-32 of each file), then move the store to its final name (once)."""
        if self.finished is not None:
            return self.finished
        if self.written != self.n_frames:
            shutil.rmtree(self.temp, ignore_errors=True)
            raise Mech2epError(
                f"{self.path}: only {self.written} of {self.n_frames} frames written"
            )
        attrs = {
            **self.attrs,
            **extra,
            "status": "complete",
            "wall_s": round(time.perf_counter() - self.started, 3),
        }
        if "schema" in attrs:  # the schema's layout (data.schema): checked before it is kept
            try:
                check_attrs(attrs, str(self.path))
            except Mech2epError:
                shutil.rmtree(self.temp, ignore_errors=True)
                raise
        with self._disk_errors():
            self.group.attrs.update({**attrs, RECORD_KEY: make_record(self.temp)})
        old = None
        if self.path.exists():
            old = self.path.with_name(f".{self.path.name}.old-{os.getpid()}")
            os.replace(self.path, old)
        os.replace(self.temp, self.path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        self.finished = self.path
        return self.path


class SimulationStore:
    """Read access to a complete store (local path or fsspec URL).

    ``recorded`` tells whether the store has an integrity record (False: written before
    records were kept, "unverified"). A read that fails (a damaged chunk) is one
    :class:`Mech2epError` naming the store, the array and the chunk.
    """

    def __init__(self, group: Any, where: str, *, recorded: bool = False) -> None:
        self.group = group
        self.where = where
        self.recorded = recorded
        # a complete store does not change: its arrays are opened once (each opening reads
        # their metadata; a training sample's reads took 4x as long with it)
        self._arrays: dict[str, Any] = {}
        self._frames: set[str] | None = None

    def _array(self, name: str) -> Any:
        if name not in self._arrays:
            self._arrays[name] = self.group[name]
        return self._arrays[name]

    def _frame_names(self) -> set[str]:
        if self._frames is None:
            self._frames = set(self.group["frames"].keys())
        return self._frames

    @property
    def attrs(self) -> dict[str, Any]:
        """Configuration and provenance (the integrity record left out)."""
        return {k: v for k, v in self.group.attrs.items() if k != RECORD_KEY}

    def _read(self, name: str, selection: Any = Ellipsis) -> NDArray[Any]:
        """``name``'s values at ``selection``; a read error → one line naming the chunk."""
        try:
            return np.asarray(self._array(name)[selection])
        except (Mech2epError, IndexError):  # IndexError: a frame outside the store
            raise
        except Exception as exc:
            raise Mech2epError(read_failure(self.where, self.group, name, exc)) from None

    def reference(self, name: str) -> NDArray[Any]:
        """A reference array (positions, fiber, sheet, scar, region)."""
        return self._read(f"reference/{name}")

    @property
    def time(self) -> NDArray[np.float32]:
        """(T,) frame times, ms."""
        return self._read("frames/time")

    def voltage(self, frames: slice | int = slice(None)) -> NDArray[np.float16]:
        """Normalised voltage, (T, N) or one frame."""
        return self._read("frames/voltage", frames)

    @property
    def has_positions(self) -> bool:
        """Whether frames carry deformed positions."""
        return "positions" in self._frame_names()

    def positions(self, frames: slice | int = slice(None)) -> NDArray[np.float32]:
        """Deformed positions, mm: (T, N, 3) or one frame's (N, 3).

        Raises :class:`Mech2epError` if the store has none (an electrophysiology-only run).
        """
        if not self.has_positions:
            raise Mech2epError(
                f"{self.where}: the store has no deformed positions (a run without mechanics)"
            )
        return self._read("frames/positions", frames)

    def frames_array(self, name: str, frames: slice | int = slice(None)) -> NDArray[Any]:
        """Any per-frame array ``frames/<name>`` (e.g. ``voltage_pred``), all frames or one.

        Raises :class:`Mech2epError` if the store has no such array.
        """
        if name not in self._frame_names():
            raise Mech2epError(f"{self.where}: the store has no array frames/{name}")
        return self._read(f"frames/{name}", frames)


def open_store(path: str | Path) -> SimulationStore:
    """Open a complete simulation store for reading; a half-written one is refused, and so is
    a damaged one: a recorded file missing or of another size, metadata that is not valid
    JSON, a dtype other than numbers or a codec a store never uses (see
    :mod:`mech2ep.data.integrity`; one ``stat`` per file locally, one listing for a URL)."""
    import zarr

    try:
        group = zarr.open_group(str(path), mode="r")
        attrs = dict(group.attrs)
    except Exception as exc:
        why = " (its zarr.json is not valid JSON)" if isinstance(exc, json.JSONDecodeError) else ""
        raise Mech2epError(f"{path}: not a simulation store{why}") from None
    if attrs.get("status") != "complete":
        raise Mech2epError(f"{path}: the store is incomplete (status {attrs.get('status')!r})")
    recorded = check_on_open(path, attrs)
    try:
        _check_numeric(group, path)
    except Mech2epError:
        raise
    except Exception as exc:
        raise Mech2epError(f"{path}: cannot be read ({first_line(exc)})") from None
    return SimulationStore(group, str(path), recorded=recorded)


#: The dtype kinds a store's arrays may have: bool, signed and unsigned integers, floats.
NUMERIC_KINDS = "biuf"


def _check_numeric(group: Any, path: str | Path) -> None:
    """Refuse a store holding arrays of strings, objects or other non-numeric dtypes (a
    store written elsewhere: object arrays would need a codec that unpickles)."""
    for folder in ("reference", "frames"):
        if folder not in group:
            continue
        for name, array in group[folder].arrays():
            try:
                kind = np.dtype(array.dtype).kind
            except TypeError:
                kind = "?"
            if kind not in NUMERIC_KINDS:
                raise Mech2epError(
                    f"{path}: array {folder}/{name} has dtype {array.dtype}; "
                    "a simulation store holds only numbers and booleans"
                )
