"""Checks the commands make before any work: output places and configuration files.

Every output option goes through :func:`check_output` before a heart is built, a simulation
runs or a network trains, so a bad place fails in a moment with one line and nothing written.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from mech2ep.errors import Mech2epError


def check_output(
    path: str | Path, *, what: str, overwrite: bool | None, folder: bool = False
) -> Path:
    """``path`` as a place to write the output of option ``what`` (e.g. ``"--out"``), or a
    one-line :class:`Mech2epError` naming it and the problem.

    Refused: a file where a folder is needed on the way to ``path``, a folder the process
    cannot write into, ``path`` of the other kind (a folder for a file output, a file for a
    ``folder`` output), and an existing ``path`` when ``overwrite`` is False. ``overwrite``
    None: the output is replaced by design (pictures, videos, reports), so existing is fine.
    """
    path = Path(path)
    _check_ancestors(path, what)
    if path.is_dir() and not folder:
        raise Mech2epError(f"{what} {path}: is a folder; name a file")
    if path.exists() and folder and not path.is_dir():
        raise Mech2epError(f"{what} {path}: is a file, not a folder")
    if path.exists() and overwrite is False:
        raise Mech2epError(f"{what} {path}: exists; choose another {what} or pass --overwrite")
    return path


def _check_ancestors(path: Path, what: str) -> None:
    """The nearest existing folder above ``path`` is a folder this process can write into."""
    for parent in path.parents:
        if not os.path.lexists(parent):
            continue
        if not parent.is_dir():
            raise Mech2epError(
                f"{what} {path}: cannot write there ({parent} is a file, not a folder)"
            )
        if not os.access(parent, os.W_OK | os.X_OK):
            raise Mech2epError(f"{what} {path}: cannot write there ({parent}: permission denied)")
        return


def is_empty_folder(path: Path) -> bool:
    """Whether ``path`` is a folder holding nothing."""
    return path.is_dir() and not any(path.iterdir())


@contextmanager
def made_folder(path: Path, what: str) -> Iterator[Path]:
    """Folder ``path`` (created with its missing parents) for the block; what this created is
    removed again if the block fails, so a failed run leaves no empty folder behind."""
    top = next((p for p in (path, *path.parents) if os.path.lexists(p.parent)), path)
    created = None if os.path.lexists(path) else top
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise Mech2epError(f"{what} {path}: cannot create the folder ({exc.strerror})") from None
    try:
        yield path
    except BaseException:
        if created is not None:
            shutil.rmtree(created, ignore_errors=True)
        raise


def refuse_empty_config(path: Path | None, what: str = "--config") -> None:
    """A one-line error for a configuration file that holds no settings (empty or only
    comments), which would otherwise silently mean "all defaults"; a file that cannot be read
    or parsed is left to the configuration reader's own errors."""
    if path is None or not path.is_file():
        return
    import yaml

    try:
        empty = yaml.safe_load(path.read_text()) is None
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return
    if empty:
        raise Mech2epError(f"{what} {path}: is empty; give settings or leave out {what}")
