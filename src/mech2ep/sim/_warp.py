"""Warp set-up shared by the simulator's kernels: initialisation and device choice."""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache
from typing import Any

from mech2ep.errors import Mech2epError


@cache
def warp() -> Any:
    """The initialised ``warp`` module (quiet; kernel cache from ``WARP_CACHE_PATH`` if set)."""
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING  # no start-up greeting
    wp.config.enable_backward = False  # forward kernels only: halves compile time
    with _without_expected_cuda_warning():
        wp.init()
    return wp


@contextmanager
def _without_expected_cuda_warning() -> Iterator[None]:
    """Drop the native "no CUDA driver" line Warp prints on machines without a GPU.

    It is expected there and would be the only stderr output of a clean CLI run; every other
    line written to stderr during initialisation is passed through.
    """
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as capture:
        os.dup2(capture.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            capture.seek(0)
            for line in capture.read().decode(errors="replace").splitlines(keepends=True):
                if "Could not find or load the NVIDIA CUDA driver" not in line:
                    sys.stderr.write(line)


def available_devices() -> list[str]:
    """Warp devices on this machine: ``["cpu"]`` plus ``"cuda:0"``, … where present."""
    return [str(d) for d in warp().get_devices()]


def resolve_device(device: str | None) -> str:
    """``None``/``"auto"`` → CUDA when present, else CPU; otherwise the name, checked."""
    devices = available_devices()
    if device in (None, "auto"):
        return next((d for d in devices if d.startswith("cuda")), "cpu")
    name = "cuda:0" if device == "cuda" else device
    if name not in devices:
        raise Mech2epError(
            f"--device {device}: not available here (available: {', '.join(devices)})"
        )
    return name
