"""Every failure a user can cause is an IblkitError; the CLI prints it as one line."""

from __future__ import annotations


class IblkitError(Exception):
    """A user-facing failure: bad input, missing GPU, unusable cache entry.

    ``what`` names the thing (usually a file path); ``why`` says what is wrong with it.
    ``str(err)`` is ``"<what>: <why>"``.
    """

    def __init__(self, what: object, why: str | None = None) -> None:
        self.what = str(what)
        self.why = why
        super().__init__(f"{self.what}: {why}" if why is not None else self.what)


class InputError(IblkitError):
    """An input file is missing, unreadable, truncated, corrupt or out of range."""


class FormatError(InputError):
    """A container (KTX2, alias table, ...) violates its format's rules."""


class GpuError(IblkitError):
    """No usable adapter, a missing feature, or a failure reported by the GPU."""


class CacheError(IblkitError):
    """The cache root or an entry cannot be used."""


class UsageError(IblkitError):
    """Arguments that cannot work together; the CLI exits with code 2."""
