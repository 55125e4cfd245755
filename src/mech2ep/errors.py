"""The one exception type users see: a problem with their input, stated in one line."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pydantic import ValidationError


class Mech2epError(Exception):
    """A user-facing error: bad input, a file that cannot be read, a failed run.

    The message is one line that names the problem and the file or parameter; the CLI
    prints it without a traceback and exits non-zero.
    """


def first_problem(exc: ValidationError) -> tuple[str, str]:
    """(dotted location, message) of the first error of a pydantic ``ValidationError``, for a
    one-line :class:`Mech2epError` naming the bad key."""
    first = exc.errors()[0]
    return ".".join(str(p) for p in first["loc"]), str(first["msg"])
