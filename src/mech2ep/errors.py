"""The one exception type users see: a problem with their input, stated in one line."""

from __future__ import annotations


class Mech2epError(Exception):
    """A user-facing error: bad input, a file that cannot be read, a failed run.

    The message is one line that names the problem and the file or parameter; the CLI
    prints it without a traceback and exits non-zero.
    """
