"""One build at a time per dataset directory: an advisory lock the OS drops with its holder.

A second ``dataset build`` on a directory that a running build writes would remove that
build's temporary stores (:meth:`~mech2ep.data.location.LocalDir.remove_leftovers`) and run
the same indices twice, so it is refused with the holder's pid, host and start time. The lock
is ``flock(2)`` on ``DIR/.build.lock``: the kernel releases it when the holding process ends
in any way (SIGKILL included), so a killed client never leaves it stuck and no stale-lock
rule is needed. The file itself stays; only the lock on it matters. On NFS, Linux maps
``flock`` to POSIX byte-range locks, which NFSv4 servers honour across hosts.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from mech2ep.errors import Mech2epError

__all__ = ["LOCK", "build_lock"]

#: The lock file, relative to the dataset's root.
LOCK = ".build.lock"


@contextmanager
def build_lock(root: Path) -> Iterator[None]:
    """Hold the build lock of dataset directory ``root`` (which must exist) for the block.

    Raises
    ------
    Mech2epError
        if another process holds it: one line with that process's pid, host and start time.
    """
    path = root / LOCK
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        raise Mech2epError(f"{path}: cannot open the build lock ({exc.strerror})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise Mech2epError(f"{root}: {_holder(path)}") from None
        holder = {"pid": os.getpid(), "host": socket.gethostname(), "since": time.time()}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(holder).encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock


def _holder(path: Path) -> str:
    """The refusal, naming the running build as far as its lock file says."""
    try:
        holder = json.loads(path.read_text())
        since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(float(holder["since"])))
        who = f"pid {int(holder['pid'])} on {holder['host']}, since {since}"
    except (OSError, ValueError, KeyError, TypeError):
        who = "its holder did not say who it is"
    return (
        f"another dataset build is writing this directory ({who}); "
        "wait for it to finish or stop it, then run the build again"
    )
