"""Where a dataset lives: a local directory or an fsspec URL (``s3://``, ``gcs://``, ``file://``).

:func:`dataset_dir` gives a :class:`LocalDir` for a path and a :class:`UrlDir` for a URL; both
offer the few operations a build and ``dataset info`` need, so :mod:`mech2ep.data.build` has
one code path for both. The local one is what a local build always did (files written beside
their target and renamed, stores renamed into place by
:class:`~mech2ep.data.store.StoreWriter`).

An object store has no rename, so a URL dataset keeps its guarantees differently:

- a small file (``spec.yaml``, ``dataset.json``, a manifest row) is one whole-object put
  (``fs.pipe_file``), which a reader sees entirely or not at all;
- a simulation store is written to a local scratch directory on the worker and then uploaded by
  :func:`upload_store`: every file but the store's root ``zarr.json`` first, the root
  ``zarr.json`` (which carries ``status: complete``) last. A store without its root
  ``zarr.json`` is no store at all (:func:`~mech2ep.data.store.open_store` refuses it), so an
  interrupted upload leaves nothing that a reader or a rerun takes for a simulation; a rerun
  deletes such a partial store before simulating that index again.

Under ``file://`` the same URL code runs on a local filesystem; its small files and the root
``zarr.json`` are then written beside their target and renamed, as a local build does.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Container, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mech2ep._atomic import atomic_path
from mech2ep.errors import Mech2epError

if TYPE_CHECKING:
    from mech2ep.data.spec import DatasetSpec

#: The root metadata of a Zarr v3 store: uploaded last, it is what makes a store exist.
ROOT = "zarr.json"


def is_url(out: str | Path) -> bool:
    """Whether ``out`` names an fsspec URL (``protocol://...``) rather than a local path."""
    return not isinstance(out, Path) and "://" in out


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {lines[0]}" if lines else type(exc).__name__


def open_url(url: str) -> tuple[Any, str]:
    """``(filesystem, root path)`` of an fsspec URL; a one-line error for an unusable one.

    An unknown protocol and a protocol whose backend package is not installed (``s3://``
    without ``s3fs``) are :class:`Mech2epError` naming the URL (and the package to install).
    """
    from fsspec.core import url_to_fs  # type: ignore[import-untyped]
    from fsspec.registry import known_implementations  # type: ignore[import-untyped]

    protocol = url.split("://", 1)[0]
    try:
        return url_to_fs(url)
    except ImportError:
        spec = known_implementations.get(protocol, {})
        package = str(spec.get("class", protocol)).split(".")[0]
        raise Mech2epError(
            f"{url}: the fsspec backend of {protocol}:// is not installed "
            f"(pip install {package}, on the client and on every worker)"
        ) from None
    except ValueError as exc:
        if "Protocol not known" in str(exc):
            raise Mech2epError(
                f"{url}: unsupported URL protocol {protocol!r} (not an fsspec protocol; "
                "use a local path, file://, s3://, gcs://, az://, ...)"
            ) from None
        raise Mech2epError(f"{url}: cannot open ({_first_line(exc)})") from None
    except Exception as exc:
        raise Mech2epError(f"{url}: cannot open ({_first_line(exc)})") from None


def _is_local(fs: Any) -> bool:
    from fsspec.implementations.local import LocalFileSystem  # type: ignore[import-untyped]

    return isinstance(fs, LocalFileSystem)


def put_whole(fs: Any, path: str, data: bytes) -> None:
    """Write one object at once: a single put (object stores), or write-and-rename (local)."""
    if _is_local(fs):
        with atomic_path(Path(path)) as temp:
            temp.write_bytes(data)
    else:
        fs.pipe_file(path, data)


def upload_store(local: Path, fs: Any, root: str) -> None:
    """Copy the complete local store ``local`` to ``root`` on ``fs``, its root zarr.json last.

    Until the last put the remote store has no root ``zarr.json`` and is therefore absent to
    every reader (:func:`~mech2ep.data.store.open_store`) and to a rerun, which deletes it.
    Before that last put the upload is listed, and files that vanished meanwhile (a rerun
    started elsewhere deleted the partial store) are put again, so a root ``zarr.json`` is
    not put over a store with files missing.
    """
    head = local / ROOT
    if not head.is_file():
        raise Mech2epError(f"{local}: not a Zarr v3 store (no {ROOT})")
    body = {p.relative_to(local).as_posix(): p for p in local.rglob("*") if p.is_file()}
    del body[ROOT]
    for attempt in range(3):
        todo = sorted(body) if attempt == 0 else sorted(set(body) - _uploaded(fs, root))
        if not todo:
            break
        if _is_local(fs):  # object stores have no directories; a local filesystem needs them
            for folder in sorted({f"{root}/{r}".rsplit("/", 1)[0] for r in todo}):
                fs.makedirs(folder, exist_ok=True)
        # one call for all files: concurrent puts on asynchronous backends (s3fs, gcsfs)
        fs.put([str(body[r]) for r in todo], [f"{root}/{r}" for r in todo])
    else:
        if set(body) - _uploaded(fs, root):
            raise Mech2epError(f"{root}: files of the upload keep vanishing; not completed")
    put_whole(fs, f"{root}/{ROOT}", head.read_bytes())


def _uploaded(fs: Any, root: str) -> set[str]:
    """Relative names of the files under ``root`` (fresh: any listing cache is dropped)."""
    fs.invalidate_cache(root)
    try:
        found = fs.find(root)
    except FileNotFoundError:
        return set()
    prefix = f"{root.rstrip('/')}/"
    return {str(f)[len(prefix) :] for f in found if str(f).startswith(prefix)}


@contextmanager
def scratch_directory() -> Iterator[Path]:
    """A local temporary directory for one store, removed on exit.

    On a Dask worker it lies in the worker's local directory, which Dask purges when a dead
    worker left it behind.
    """
    base = None
    try:
        from distributed import get_worker

        base = get_worker().local_directory
    except Exception:  # not on a worker
        base = None
    folder = Path(tempfile.mkdtemp(prefix="mech2ep-sim-", dir=base))
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def store_name(index: int) -> str:
    """Where simulation ``index``'s store lies in a dataset: ``sims/00003.zarr``."""
    return f"sims/{index:05d}.zarr"


def row_name(index: int) -> str:
    """Where simulation ``index``'s manifest row lies in a dataset: ``manifest/00003.json``."""
    return f"manifest/{index:05d}.json"


def _index(name: str) -> int | None:
    """The index of a store name ``00003.zarr`` (None for anything else)."""
    stem, dot, suffix = name.partition(".")
    return int(stem) if dot and suffix == "zarr" and stem.isdigit() else None


class LocalDir:
    """A dataset directory on a local (or shared, POSIX) filesystem."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.where = str(path)

    def display(self, rel: str) -> str:
        """The name of a file of the dataset, for messages."""
        return str(self.path / rel)

    def store_ref(self, index: int) -> Path:
        """The store of simulation ``index``, as ``open_store`` and a worker take it."""
        return self.path / store_name(index)

    def prepare(self) -> None:
        """Create the directory (a file of that name is an error)."""
        if self.path.exists() and not self.path.is_dir():
            raise Mech2epError(f"--out {self.path}: exists and is not a directory")
        self.path.mkdir(parents=True, exist_ok=True)

    def make_folders(self) -> None:
        """``sims/`` and ``manifest/``."""
        (self.path / "sims").mkdir(exist_ok=True)
        (self.path / "manifest").mkdir(exist_ok=True)

    def exists(self, rel: str) -> bool:
        return (self.path / rel).exists()

    def read_text(self, rel: str) -> str:
        """A file's text (FileNotFoundError if missing, OSError if unreadable)."""
        return (self.path / rel).read_text()

    def write_text(self, rel: str, text: str) -> None:
        """Replace a file atomically (written beside it, then renamed)."""
        with atomic_path(self.path / rel) as temp:
            temp.write_text(text)

    def load_spec(self, rel: str) -> DatasetSpec:
        from mech2ep.data.spec import load_spec

        return load_spec(self.path / rel)

    def remove_leftovers(self) -> None:
        """Temporary stores and rows of an interrupted build (their names start with a dot)."""
        for folder in (self.path / "sims", self.path / "manifest"):
            if folder.is_dir():
                for entry in folder.iterdir():
                    if entry.name.startswith("."):
                        if entry.is_dir():
                            shutil.rmtree(entry, ignore_errors=True)
                        else:
                            entry.unlink(missing_ok=True)

    def store_candidates(self, n: int) -> Container[int]:
        """Indices that may have a store (here: every one; opening tells)."""
        return range(n)

    def discard_store(self, index: int) -> None:
        """Nothing: a local store under its final name is complete (renamed when it was)."""

    def discard_partial(self, indices: list[int]) -> None:
        """Nothing: partial local stores are temporary names, see :meth:`remove_leftovers`."""

    def manifest_texts(self) -> list[tuple[str, str]]:
        """``(name, text)`` of every manifest row, by index."""
        folder = self.path / "manifest"
        rows = []
        for path in sorted(folder.glob("[0-9]*.json")):
            try:
                rows.append((str(path), path.read_text()))
            except OSError as exc:
                raise Mech2epError(f"{path}: not a manifest row ({exc})") from None
        return rows

    def stores(self) -> tuple[set[int], int]:
        """(indices with a store under its final name, temporary stores left over)."""
        folder = self.path / "sims"
        if not folder.is_dir():
            return set(), 0
        present: set[int] = set()
        leftovers = 0
        for entry in folder.iterdir():
            if entry.name.startswith("."):
                leftovers += 1
            elif (i := _index(entry.name)) is not None and entry.is_dir():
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
            raise Mech2epError(f"{self.url}: cannot {what} ({_first_line(exc)})") from None

    def prepare(self) -> None:
        with self._errors("open the dataset"):
            if self.fs.isfile(self.root):
                raise Mech2epError(f"--out {self.url}: exists and is not a directory")
            if _is_local(self.fs):
                self.fs.makedirs(self.root, exist_ok=True)

    def make_folders(self) -> None:
        if _is_local(self.fs):
            for rel in ("sims", "manifest"):
                self.fs.makedirs(self._path(rel), exist_ok=True)

    def exists(self, rel: str) -> bool:
        with self._errors(f"read {rel}"):
            return bool(self.fs.exists(self._path(rel)))

    def read_text(self, rel: str) -> str:
        with self._errors(f"read {rel}"):
            data: bytes = self.fs.cat_file(self._path(rel))
        return data.decode()

    def write_text(self, rel: str, text: str) -> None:
        with self._errors(f"write {rel}"):
            put_whole(self.fs, self._path(rel), text.encode())

    def load_spec(self, rel: str) -> DatasetSpec:
        import yaml

        from mech2ep.data.spec import parse_spec

        name = self.display(rel)
        try:
            data = yaml.safe_load(self.read_text(rel))
        except FileNotFoundError:
            raise Mech2epError(f"{name}: no such spec file") from None
        except yaml.YAMLError as exc:
            raise Mech2epError(f"{name}: not valid YAML ({str(exc).splitlines()[0]})") from None
        if not isinstance(data, dict):
            raise Mech2epError(f"{name}: the spec must be a mapping of keys to values")
        return parse_spec(data, name)

    def _names(self, rel: str) -> list[str]:
        """Names in a folder, fresh (a backend's listing cache is dropped first)."""
        path = self._path(rel)
        with self._errors(f"list {rel}"):
            self.fs.invalidate_cache(path)
            try:
                entries = self.fs.ls(path, detail=False)
            except FileNotFoundError:
                return []
        return sorted({str(e).rstrip("/").rsplit("/", 1)[-1] for e in entries})

    def remove_leftovers(self) -> None:
        """Dot-named leftovers (``file://`` temporary files); lists ``sims/`` for the scan."""
        for rel in ("sims", "manifest"):
            for name in self._names(rel):
                if name.startswith("."):
                    with self._errors(f"remove {rel}/{name}"):
                        self.fs.rm(self._path(f"{rel}/{name}"), recursive=True)
        self._listed = set(self._names("sims"))

    def store_candidates(self, n: int) -> Container[int]:
        """Indices with anything under their store's name (one listing, not n requests)."""
        names = self._listed if self._listed is not None else set(self._names("sims"))
        return {i for name in names if (i := _index(name)) is not None and i < n}

    def discard_store(self, index: int) -> None:
        """Delete a partial store (no root zarr.json: an interrupted upload) before a retry."""
        rel = store_name(index)
        with self._errors(f"remove the partial store {rel}"):
            try:
                self.fs.rm(self._path(rel), recursive=True)
            except FileNotFoundError:
                pass

    def discard_partial(self, indices: list[int]) -> None:
        """Delete the partial stores among ``indices`` (after our own workers were stopped)."""
        for index in indices:
            rel = store_name(index)
            if self.exists(rel) and not self.exists(f"{rel}/{ROOT}"):
                self.discard_store(index)

    def manifest_texts(self) -> list[tuple[str, str]]:
        names = [n for n in self._names("manifest") if n[:1].isdigit() and n.endswith(".json")]
        paths = [self._path(f"manifest/{name}") for name in names]
        if not paths:
            return []
        with self._errors("read the manifest"):
            data = self.fs.cat(paths)  # concurrent on asynchronous backends
        rows = []
        for name, path in zip(names, paths, strict=True):
            raw = data.get(path)
            if raw is None:  # a backend that keys the result by another spelling of the path
                raw = next(v for k, v in data.items() if str(k).endswith(f"/manifest/{name}"))
            rows.append((self.display(f"manifest/{name}"), raw.decode()))
        return rows

    def stores(self) -> tuple[set[int], int]:
        """(indices whose store has its root zarr.json, partial or temporary stores)."""
        present: set[int] = set()
        leftovers = 0
        for name in self._names("sims"):
            i = _index(name)
            if i is not None and self.exists(f"sims/{name}/{ROOT}"):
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


def dataset_dir(out: str | Path) -> LocalDir | UrlDir:
    """The dataset at ``out``: a local path, or an fsspec URL (``protocol://...``)."""
    return UrlDir(str(out)) if is_url(out) else LocalDir(Path(out))
