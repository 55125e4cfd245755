"""The one exception type users see: a problem with their input, stated in one line."""

from __future__ import annotations


class Mech2epError(Exception):
    """A user-facing error: bad input, a file that cannot be read, a failed run.

    The message is one line that names the problem and the file or parameter; the CLI
    prints it without a traceback and exits non-zero.
    """


class WallLimitReached(Mech2epError):
    """The run stopped at its wall-time limit (``max_wall``, s) at time ``t`` of ``duration``
    (ms).

    Simulator-neutral: any simulator raises it (``mech2ep.sim``'s loop, ``mech2ep.fem``), the
    CLI and the dataset build recognise it (a build counts it as transient).
    """

    def __init__(self, limit: float, t: float, duration: float) -> None:
        self.limit, self.t, self.duration = limit, t, duration
        super().__init__(f"max_wall {limit:g} s reached at t = {t:.0f} of {duration:g} ms")


#: Top-level modules that only an extra installs: module → (what to name, the extra).
EXTRA_MODULES = {
    "torch": ("PyTorch", "nn"),
    "torchvision": ("torchvision", "nn"),
    "ocnn": ("ocnn", "nn"),
    "tensorboard": ("TensorBoard", "nn"),
}


def missing_extra(exc: ImportError, command: str) -> str | None:
    """The one line that names the extra to install, when ``exc`` failed to import a module of
    :data:`EXTRA_MODULES`; None for any other import error.

    >>> error = ModuleNotFoundError("No module named 'torch'", name="torch")
    >>> missing_extra(error, "mech2ep train")
    'mech2ep train needs PyTorch: pip install "mech2ep[nn]"'
    """
    found = EXTRA_MODULES.get((exc.name or "").partition(".")[0])
    if found is None:
        return None
    what, extra = found
    if isinstance(exc, ModuleNotFoundError):
        return f'{command} needs {what}: pip install "mech2ep[{extra}]"'
    reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return f"{command} needs {what}, which is installed but does not import: {reason}"
