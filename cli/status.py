"""Exit status of every ``cpgdesign`` command: the one place the numbers are defined."""

from __future__ import annotations

import enum

__all__ = ["ExitCode", "verdict"]


class ExitCode(enum.IntEnum):
    """Exit status of a command (docs/commands.md)."""

    #: Done, and the design or check verified.
    OK = 0
    #: Internal error or numerical failure (the message says what failed and what to try).
    INTERNAL = 1
    #: Bad input: one line naming the field or file; nothing written.
    BAD_INPUT = 2
    #: Done, but the design or check did not verify (the output says which condition failed).
    NOT_VERIFIED = 3
    #: Interrupted (Ctrl-C).
    INTERRUPTED = 130


def verdict(ok: bool) -> ExitCode:
    """:attr:`ExitCode.OK` when ``ok``, else :attr:`ExitCode.NOT_VERIFIED`."""
    return ExitCode.OK if ok else ExitCode.NOT_VERIFIED
