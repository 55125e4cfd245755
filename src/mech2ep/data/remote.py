"""fsspec helpers that know nothing of datasets: open a URL, put an object whole, upload a store.

An object store has no rename, so writes that must never be seen half done are made of whole
objects instead:

- a small file is one whole-object put (:func:`put_whole`, ``fs.pipe_file``), which a reader
  sees entirely or not at all; on a local filesystem it is written beside its target and
  renamed;
- a Zarr v3 store written locally is uploaded by :func:`upload_store`: every file but the
  store's root ``zarr.json`` first, the root ``zarr.json`` last. A store without its root
  ``zarr.json`` is no store at all (:func:`~mech2ep.data.store.open_store` refuses it), so an
  interrupted upload leaves nothing a reader takes for a store.

The dataset layout built on these (``sims/NNNNN.zarr``, ``manifest/NNNNN.json``) is
:mod:`mech2ep.data.location`.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from mech2ep._atomic import atomic_path
from mech2ep.errors import Mech2epError

__all__ = [
    "ROOT",
    "first_line",
    "is_local_fs",
    "is_url",
    "open_url",
    "put_whole",
    "scratch_directory",
    "upload_store",
    "uploaded_files",
]

#: The root metadata of a Zarr v3 store: uploaded last, it is what makes a store exist.
ROOT = "zarr.json"


def is_url(out: str | Path) -> bool:
    """Whether ``out`` names an fsspec URL (``protocol://...``) rather than a local path."""
    return not isinstance(out, Path) and "://" in out


def first_line(exc: BaseException) -> str:
    """``Type: first line of the message``: a backend's exception as one line."""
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
        raise Mech2epError(f"{url}: cannot open ({first_line(exc)})") from None
    except Exception as exc:
        raise Mech2epError(f"{url}: cannot open ({first_line(exc)})") from None


def is_local_fs(fs: Any) -> bool:
    """Whether ``fs`` is fsspec's local filesystem (``file://``), which has directories and
    renames."""
    from fsspec.implementations.local import LocalFileSystem  # type: ignore[import-untyped]

    return isinstance(fs, LocalFileSystem)


def put_whole(fs: Any, path: str, data: bytes) -> None:
    """Write one object at once: a single put (object stores), or write-and-rename (local)."""
    if is_local_fs(fs):
        with atomic_path(Path(path)) as temp:
            temp.write_bytes(data)
    else:
        fs.pipe_file(path, data)


def upload_store(local: Path, fs: Any, root: str) -> None:
    """Copy the complete local store ``local`` to ``root`` on ``fs``, its root zarr.json last.

    Until the last put the remote store has no root ``zarr.json`` and is therefore absent to
    every reader (:func:`~mech2ep.data.store.open_store`). Before that last put the upload is
    listed, and files that vanished meanwhile (a rerun started elsewhere deleted the partial
    store) are put again, so a root ``zarr.json`` is not put over a store with files missing.
    """
    head = local / ROOT
    if not head.is_file():
        raise Mech2epError(f"{local}: not a Zarr v3 store (no {ROOT})")
    body = {p.relative_to(local).as_posix(): p for p in local.rglob("*") if p.is_file()}
    del body[ROOT]
    for attempt in range(3):
        todo = sorted(body) if attempt == 0 else sorted(set(body) - uploaded_files(fs, root))
        if not todo:
            break
        if is_local_fs(fs):  # object stores have no directories; a local filesystem needs them
            for folder in sorted({f"{root}/{r}".rsplit("/", 1)[0] for r in todo}):
                fs.makedirs(folder, exist_ok=True)
        # one call for all files: concurrent puts on asynchronous backends (s3fs, gcsfs)
        fs.put([str(body[r]) for r in todo], [f"{root}/{r}" for r in todo])
    else:
        if set(body) - uploaded_files(fs, root):
            raise Mech2epError(f"{root}: files of the upload keep vanishing; not completed")
    put_whole(fs, f"{root}/{ROOT}", head.read_bytes())


def uploaded_files(fs: Any, root: str) -> set[str]:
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
