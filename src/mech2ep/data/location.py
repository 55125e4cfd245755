"""Where a dataset lives, and its layout: a local directory or an fsspec URL.

The layout of a dataset ``DIR``, written once here::

    DIR/spec.yaml                   the DatasetSpec          (:data:`SPEC`)
    DIR/dataset.json                the build's record       (:data:`RECORD`)
    DIR/sims/<index:05d>.zarr       one simulation store     (:func:`store_name`)
    DIR/manifest/<index:05d>.json   one manifest row         (:func:`row_name`)

:class:`DatasetLocation` declares the few operations a build and ``dataset info`` need;
:func:`dataset_dir` gives a :class:`LocalDir` for a path and a :class:`UrlDir` for a URL
(``s3://``, ``gcs://``, ``file://``), so :mod:`mech2ep.data.build` has one code path for both.
The local one writes small files beside their target and renames them, and its stores are
renamed into place by :class:`~mech2ep.data.store.StoreWriter`.

An object store has no rename, so a URL dataset keeps the same guarantees with whole-object
puts and stores uploaded root ``zarr.json`` last (:mod:`mech2ep.data.remote`): a rerun deletes
a store without its root ``zarr.json`` (an interrupted upload) before simulating that index
again. Under ``file://`` the same URL code runs on a local filesystem.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Container, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from mech2ep._atomic import atomic_path
from mech2ep.config import parse_yaml
from mech2ep.data.remote import ROOT, first_line, is_local_fs, is_url, open_url, put_whole
from mech2ep.data.spec import parse_recorded_spec
from mech2ep.errors import Mech2epError

if TYPE_CHECKING:
    from mech2ep.data.spec import DatasetSpec

__all__ = [
    "MANIFEST",
    "RECORD",
    "SIMS",
    "SPEC",
    "DatasetLocation",
    "LocalDir",
    "UrlDir",
    "dataset_dir",
    "read_spec",
    "row_name",
    "store_index",
    "store_name",
]

#: The dataset's spec, relative to its root.
SPEC = "spec.yaml"
#: The build's record (spec hash, seed, overrides, n, version), relative to the root.
RECORD = "dataset.json"
#: The folder of the simulation stores.
SIMS = "sims"
#: The folder of the manifest rows.
MANIFEST = "manifest"


def store_name(index: int) -> str:
    """Where simulation ``index``'s store lies in a dataset: ``sims/00003.zarr``."""
    return f"{SIMS}/{index:05d}.zarr"


def row_name(index: int) -> str:
    """Where simulation ``index``'s manifest row lies in a dataset: ``manifest/00003.json``."""
    return f"{MANIFEST}/{index:05d}.json"


def store_index(name: str) -> int | None:
    """The index of a store's file name ``00003.zarr`` (None for anything else)."""
    stem, dot, suffix = name.partition(".")
    return int(stem) if dot and suffix == "zarr" and stem.isdigit() else None


class DatasetLocation(Protocol):
    """What a build and ``dataset info`` do with a dataset's root, wherever it lies.

    Names ``rel`` are relative to the root, ``/``-separated (``manifest/00003.json``).
    """

    @property
    def where(self) -> str:
        """The root as the user named it, for messages."""
        ...

    def display(self, rel: str) -> str:
        """The name of a file of the dataset, for messages."""
        ...

    def store_ref(self, index: int) -> Path | str:
        """The store of simulation ``index``, as ``open_store`` and a worker take it."""
        ...

    def prepare(self) -> None:
        """Make the root usable (a file of that name is an error)."""
        ...

    def make_folders(self) -> None:
        """``sims/`` and ``manifest/``, where the filesystem has folders."""
        ...

    def exists(self, rel: str) -> bool:
        """Whether a file or folder of the dataset exists."""
        ...

    def read_text(self, rel: str) -> str:
        """A file's text (FileNotFoundError if missing)."""
        ...

    def write_text(self, rel: str, text: str) -> None:
        """Replace a file at once: a reader sees the old text or the new, never a part."""
        ...

    def remove_leftovers(self) -> None:
        """Remove the temporary stores and rows of an interrupted build."""
        ...

    def store_candidates(self, n: int) -> Container[int]:
        """Indices below ``n`` that may have a store (opening one tells whether it is complete)."""
        ...

    def discard_store(self, index: int) -> None:
        """Remove simulation ``index``'s store if it is partial, before it is simulated again."""
        ...

    def discard_partial(self, indices: list[int]) -> None:
        """Remove the partial stores among ``indices`` (after the build's own workers stopped)."""
        ...

    def manifest_texts(self) -> list[tuple[str, str]]:
        """``(name, text)`` of every manifest row, by index."""
        ...

    def stores(self) -> tuple[set[int], int]:
        """(indices with a complete store, partial or temporary stores left over)."""
        ...

    def disk_bytes(self) -> int:
        """Bytes the dataset occupies."""
        ...


def read_spec(location: DatasetLocation) -> DatasetSpec:
    """The dataset's ``spec.yaml``, with one-line errors naming it."""
    name = location.display(SPEC)
    try:
        text = location.read_text(SPEC)
    except FileNotFoundError:
        raise Mech2epError(f"{name}: no such spec file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise Mech2epError(f"{name}: cannot be read ({exc})") from None
    return parse_recorded_spec(parse_yaml(text, name), name)


class LocalDir:
    """A dataset directory on a local (or shared, POSIX) filesystem."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.where = str(path)

    def display(self, rel: str) -> str:
        return str(self.path / rel)

    def store_ref(self, index: int) -> Path:
        return self.path / store_name(index)

    def prepare(self) -> None:
        if self.path.exists() and not self.path.is_dir():
            raise Mech2epError(f"--out {self.path}: exists and is not a directory")
        self.path.mkdir(parents=True, exist_ok=True)

    def make_folders(self) -> None:
        (self.path / SIMS).mkdir(exist_ok=True)
        (self.path / MANIFEST).mkdir(exist_ok=True)

    def exists(self, rel: str) -> bool:
        return (self.path / rel).exists()

    def read_text(self, rel: str) -> str:
        return (self.path / rel).read_text()

    def write_text(self, rel: str, text: str) -> None:
        """Written beside the file, then renamed over it."""
        with atomic_path(self.path / rel) as temp:
            temp.write_text(text)

    def remove_leftovers(self) -> None:
        """Temporary stores and rows (their names start with a dot)."""
        for folder in (self.path / SIMS, self.path / MANIFEST):
            if folder.is_dir():
                for entry in folder.iterdir():
                    if entry.name.startswith("."):
                        if entry.is_dir():
                            shutil.rmtree(entry, ignore_errors=True)
                        else:
                            entry.unlink(missing_ok=True)

    def store_candidates(self, n: int) -> Container[int]:
        """Every index."""
        return range(n)

    def discard_store(self, index: int) -> None:
        """Nothing: a local store under its final name is complete (renamed when it was)."""

    def discard_partial(self, indices: list[int]) -> None:
        """Nothing: partial local stores are temporary names, see :meth:`remove_leftovers`."""

    def manifest_texts(self) -> list[tuple[str, str]]:
        folder = self.path / MANIFEST
        rows = []
        for path in sorted(folder.glob("[0-9]*.json")):
            try:
                rows.append((str(path), path.read_text()))
            except OSError as exc:
                raise Mech2epError(f"{path}: not a manifest row ({exc})") from None
        return rows

    def stores(self) -> tuple[set[int], int]:
        """(indices with a store under its final name, temporary stores left over)."""
        folder = self.path / SIMS
        if not folder.is_dir():
            return set(), 0
        present: set[int] = set()
        leftovers = 0
        for entry in folder.iterdir():
            if entry.name.startswith("."):
                leftovers += 1
            elif (i := store_index(entry.name)) is not None and entry.is_dir():
                present.add(i)
        return present, leftovers

    def disk_bytes(self) -> int:
        total = 0
        for root, _dirs, files in os.walk(self.path):
            for name in files:
                try:
                    total += os.lstat(os.path.join(root, name)).st_size
                except OSError:
                    pass
        return total


class UrlDir:
    """A dataset under an fsspec URL: an object store (``s3://``, ``gcs://``) or ``file://``."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.where = url
        self.fs, self.root = open_url(url)
        self.root = self.root.rstrip("/")
        self._listed: set[str] | None = None

    def _path(self, rel: str) -> str:
        return f"{self.root}/{rel}" if rel else self.root

    def display(self, rel: str) -> str:
        return f"{self.url.rstrip('/')}/{rel}"

    def store_ref(self, index: int) -> str:
        return str(self.fs.unstrip_protocol(self._path(store_name(index))))

    @contextmanager
    def _errors(self, what: str) -> Iterator[None]:
        """A backend's exception (no credentials, no bucket) as one line naming the URL."""
        try:
            yield
        except (Mech2epError, FileNotFoundError):
            raise
        except Exception as exc:
            raise Mech2epError(f"{self.url}: cannot {what} ({first_line(exc)})") from None

    def prepare(self) -> None:
        with self._errors("open the dataset"):
            if self.fs.isfile(self.root):
                raise Mech2epError(f"--out {self.url}: exists and is not a directory")
            if is_local_fs(self.fs):
                self.fs.makedirs(self.root, exist_ok=True)

    def make_folders(self) -> None:
        if is_local_fs(self.fs):
            for rel in (SIMS, MANIFEST):
                self.fs.makedirs(self._path(rel), exist_ok=True)

    def exists(self, rel: str) -> bool:
        with self._errors(f"read {rel}"):
            return bool(self.fs.exists(self._path(rel)))

    def read_text(self, rel: str) -> str:
        with self._errors(f"read {rel}"):
            data: bytes = self.fs.cat_file(self._path(rel))
        return data.decode()

    def write_text(self, rel: str, text: str) -> None:
        """One whole-object put (written and renamed under ``file://``)."""
        with self._errors(f"write {rel}"):
            put_whole(self.fs, self._path(rel), text.encode())

    def _names(self, rel: str) -> list[str]:
        """Names in a folder, fresh (a backend's listing cache is dropped first)."""
        path = self._path(rel)
        with self._errors(f"list {rel}"):
            self.fs.invalidate_cache(path)
            try:
                entries = self.fs.ls(path, detail=False)
            except FileNotFoundError:
                return []
        names = {str(e).rstrip("/").rsplit("/", 1)[-1] for e in entries}
        return sorted(names - {"", ".", ".."})  # a listed ".." must never reach rm

    def remove_leftovers(self) -> None:
        """Dot-named leftovers (``file://`` temporary files); lists ``sims/`` for the scan."""
        for rel in (SIMS, MANIFEST):
            for name in self._names(rel):
                if name.startswith("."):
                    with self._errors(f"remove {rel}/{name}"):
                        self.fs.rm(self._path(f"{rel}/{name}"), recursive=True)
        self._listed = set(self._names(SIMS))

    def store_candidates(self, n: int) -> Container[int]:
        """Indices with anything under their store's name (one listing, not n requests)."""
        names = self._listed if self._listed is not None else set(self._names(SIMS))
        return {i for name in names if (i := store_index(name)) is not None and i < n}

    def discard_store(self, index: int) -> None:
        """Delete a partial store (no root zarr.json: an interrupted upload) before a retry."""
        rel = store_name(index)
        with self._errors(f"remove the partial store {rel}"):
            try:
                self.fs.rm(self._path(rel), recursive=True)
            except FileNotFoundError:
                pass

    def discard_partial(self, indices: list[int]) -> None:
        for index in indices:
            rel = store_name(index)
            if self.exists(rel) and not self.exists(f"{rel}/{ROOT}"):
                self.discard_store(index)

    def manifest_texts(self) -> list[tuple[str, str]]:
        names = [n for n in self._names(MANIFEST) if n[:1].isdigit() and n.endswith(".json")]
        paths = [self._path(f"{MANIFEST}/{name}") for name in names]
        if not paths:
            return []
        with self._errors("read the manifest"):
            data = self.fs.cat(paths)  # concurrent on asynchronous backends
        rows = []
        for name, path in zip(names, paths, strict=True):
            raw = data.get(path)
            if raw is None:  # a backend that keys the result by another spelling of the path
                raw = next(v for k, v in data.items() if str(k).endswith(f"/{MANIFEST}/{name}"))
            rows.append((self.display(f"{MANIFEST}/{name}"), raw.decode()))
        return rows

    def stores(self) -> tuple[set[int], int]:
        """(indices whose store has its root zarr.json, partial or temporary stores)."""
        present: set[int] = set()
        leftovers = 0
        for name in self._names(SIMS):
            i = store_index(name)
            if i is not None and self.exists(f"{SIMS}/{name}/{ROOT}"):
                present.add(i)
            else:
                leftovers += 1
        return present, leftovers

    def disk_bytes(self) -> int:
        with self._errors("measure the dataset"):
            try:
                return int(self.fs.du(self.root))
            except FileNotFoundError:
                return 0


def dataset_dir(out: str | Path) -> DatasetLocation:
    """The dataset at ``out``: a local path, or an fsspec URL (``protocol://...``)."""
    return UrlDir(str(out)) if is_url(out) else LocalDir(Path(out))
