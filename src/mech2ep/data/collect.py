"""The simulation stores a list of datasets, folders and stores names, local or at a URL.

``mech2ep train``, ``evaluate`` and ``dataset samples`` take the same arguments: a store
itself, a dataset (its ``sims/*.zarr``) or a folder of ``*.zarr`` stores, each a local path
or an fsspec URL (``s3://bucket/ds``, ``file:///data/ds``, ``memory://ds``; the protocol's
backend installed). A store is a folder holding ``frames/``; temporary stores of an
interrupted build (names starting with ``.``) are never collected.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from mech2ep.data.location import SIMS
from mech2ep.data.remote import first_line, is_url, open_url
from mech2ep.errors import Mech2epError

__all__ = ["collect_stores"]

#: The folder every store holds (its frames: time, voltage, positions).
FRAMES = "frames"


def collect_stores(paths: Sequence[str | Path]) -> list[str]:
    """Simulation stores named by ``paths``: a store itself, a dataset directory (its
    ``sims/*.zarr``) or a directory of ``*.zarr`` stores, local or at a URL; in name order
    within each, each store once. A path with no store is a one-line error."""
    found: list[str] = []
    for given in paths:
        found.extend(_url_stores(str(given)) if is_url(given) else _local_stores(Path(given)))
    return list(dict.fromkeys(found))


def _local_stores(path: Path) -> list[str]:
    if not path.exists():
        raise Mech2epError(f"{path}: no such dataset or store")
    if (path / FRAMES).is_dir():
        return [str(path)]
    folder = path / SIMS if (path / SIMS).is_dir() else path
    stores = sorted(
        str(p)
        for p in folder.glob("*.zarr")
        if not p.name.startswith(".") and (p / FRAMES).is_dir()
    )
    if not stores:
        raise Mech2epError(f"{path}: holds no simulation stores (*.zarr)")
    return stores


def _url_stores(url: str) -> list[str]:
    fs, root = open_url(url)
    root = root.rstrip("/")
    try:
        if not fs.exists(root):
            raise Mech2epError(f"{url}: no such dataset or store")
        if fs.isdir(f"{root}/{FRAMES}"):
            return [url]
        sims = fs.isdir(f"{root}/{SIMS}")
        folder, prefix = (f"{root}/{SIMS}", f"{url.rstrip('/')}/{SIMS}") if sims else (root, url)
        entries = [str(e).rstrip("/") for e in fs.ls(folder, detail=False)]
        names = sorted(e.rsplit("/", 1)[-1] for e in entries)
        stores = [
            f"{prefix.rstrip('/')}/{name}"  # spelt as the URL was given
            for name in names
            if name.endswith(".zarr")
            and not name.startswith(".")
            and fs.isdir(f"{folder}/{name}/{FRAMES}")
        ]
    except Mech2epError:
        raise
    except Exception as exc:
        raise Mech2epError(f"{url}: cannot list ({first_line(exc)})") from None
    if not stores:
        raise Mech2epError(f"{url}: holds no simulation stores (*.zarr)")
    return stores
