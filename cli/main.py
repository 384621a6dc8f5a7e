"""``cpgdesign``: the command line of docs/commands.md.

Exit status: 0 done and verified; 3 done but not verified; 2 bad input (one
line naming the field or file); 1 internal error.  Every command that writes
files stages them (:func:`cpgdesign.cli.staging.staged_output`), so a failing
command leaves ``--out`` as it was.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import tempfile
import traceback
from pathlib import Path

from cpgdesign.cli import handlers, parser, table, values
from cpgdesign.cli.handlers import _NOTES
from cpgdesign.cli.parser import build_parser
from cpgdesign.cli.status import ExitCode
from cpgdesign.design.errors import NoDesignError, NumericalError, SpecError

#: The names of the handlers, the parser, the command table's help texts and the option values
#: (cpgdesign.cli.handlers, .parser, .table, .values) are re-exported here, where they were defined
#: before the split: each module's ``__all__``, not retyped.
_REEXPORTED = {"handlers": handlers.__all__, "parser": parser.__all__,
               "table": [n for n in table.__all__ if n.endswith("_HELP")], "values": values.__all__}
globals().update({name: getattr(globals()[module], name) for module, names in _REEXPORTED.items() for name in names})
__all__ = ["main", "entry", "StdoutError", *(name for names in _REEXPORTED.values() for name in names)]


def _check_out(args) -> None:
    """Refuse a bad ``--out`` before the command does anything: empty, or one
    :func:`~cpgdesign.cli.staging.check_target` refuses (a name too long, inside the toolkit's packages, a file).

    The default directories are checked where they are written (:func:`~cpgdesign.cli.staging.staged_output`).
    """
    out = getattr(args, "out", None)
    if out is None:
        return
    if not out:
        raise SpecError("--out: is empty; give a directory, or leave --out out for the default")
    from cpgdesign.cli.staging import check_target

    check_target(Path(out))


class StdoutError(Exception):
    """stdout cannot be written (closed, full, a broken pipe): :func:`main` makes it exit 2 with one line."""


def _stdout_problem(exc: BaseException) -> str:
    """What went wrong writing to stdout, in a few words."""
    if isinstance(exc, AttributeError):  # sys.stdout is None: descriptor 1 was closed when Python started
        return "it is closed"
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return " ".join(str(exc).split()) or type(exc).__name__


class _CheckedStdout:
    """A text stream that passes writes on to ``stream`` (stdout); a failed write or flush raises
    :class:`StdoutError`."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        try:
            return self._stream.write(text)
        except (OSError, ValueError, AttributeError) as exc:  # ValueError: a closed file
            raise StdoutError(_stdout_problem(exc)) from None

    def flush(self):
        try:
            self._stream.flush()
        except (OSError, ValueError, AttributeError) as exc:
            raise StdoutError(_stdout_problem(exc)) from None

    def __getattr__(self, name):
        return getattr(self._stream, name)


@contextlib.contextmanager
def _checked_stdout():
    """While active, ``sys.stdout`` is a :class:`_CheckedStdout` of what it was."""
    stream = sys.stdout
    sys.stdout = _CheckedStdout(stream)
    try:
        yield
    finally:
        sys.stdout = stream


def _drop_stdout() -> None:
    """After a failed write to the process's stdout: point descriptor 1 at /dev/null, so that what its buffer
    still holds is dropped when the interpreter flushes it at exit (instead of failing again: exit 120)."""
    stream = sys.stdout
    if stream is None or stream is not sys.__stdout__:  # a stream of the caller's (main called in-process)
        return
    with contextlib.suppress(OSError, ValueError):
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, stream.fileno())
        os.close(null)


class _LibraryOutputFilter:
    """A text stream that passes writes on to ``stream``, except those CasADi makes.

    CasADi prints its warnings (and SUNDIALS' messages) through ``PySys_WriteStdout`` and
    ``PySys_WriteStderr``, that is into ``sys.stdout`` and ``sys.stderr``; the Python frame
    current at such a write is CasADi's own wrapper (``casadi/casadi.py``), while every
    ``print`` of the toolkit comes from a frame of its own.  The dropped text is kept in
    ``dropped``.
    """

    def __init__(self, stream, dropped: list):
        self._stream = stream
        self._dropped = dropped

    def write(self, text):
        frame = sys._getframe(1)
        if os.sep + "casadi" + os.sep in frame.f_code.co_filename:
            self._dropped.append(text)
            return len(text)
        return self._stream.write(text)

    def __getattr__(self, name):
        return getattr(self._stream, name)


@contextlib.contextmanager
def _native_output_captured():
    """Send what C/C++ libraries (CasADi, SUNDIALS) write to file descriptors 1 and 2 into a temporary file.

    Python's own ``sys.stdout`` and ``sys.stderr`` keep writing where they did: a stream on
    descriptor 1 or 2 is replaced for the duration by one on a duplicate of the original
    descriptor.  What CasADi writes through the Python streams is dropped as well
    (:class:`_LibraryOutputFilter`).  Yields the temporary file; with ``CPGDESIGN_DEBUG`` set
    everything captured is replayed on stderr afterwards.
    """
    streams = {1: "stdout", 2: "stderr"}
    try:
        saved = {fd: os.dup(fd) for fd in streams}
    except OSError:  # no descriptors 1 and 2 (embedded use): nothing to capture
        yield None
        return
    swapped = {}
    _flush_c_streams()
    with tempfile.TemporaryFile() as sink:
        for fd, name in streams.items():
            stream = getattr(sys, name)
            try:
                own = stream.fileno() == fd
            except (AttributeError, OSError, ValueError):
                own = False
            stream.flush()
            if own:
                swapped[name] = stream
                setattr(sys, name, open(saved[fd], "w", encoding=stream.encoding, errors=stream.errors,
                                        closefd=False, buffering=1))
            os.dup2(sink.fileno(), fd)
        dropped: list = []
        filtered = {name: getattr(sys, name) for name in streams.values()}
        for name, stream in filtered.items():
            setattr(sys, name, _LibraryOutputFilter(stream, dropped))
        raised, failed = True, None
        try:
            yield sink
            raised = False
        finally:
            for name, stream in filtered.items():
                setattr(sys, name, stream)
            _flush_c_streams()  # C stdio buffers what it writes to a file (SUNDIALS' messages on stdout)
            for fd, name in streams.items():
                try:
                    getattr(sys, name).flush()
                except (OSError, ValueError) as exc:  # stdout closed or full: the descriptors are restored first
                    if name != "stdout":
                        raise
                    failed = _stdout_problem(exc)
                if name in swapped:
                    with contextlib.suppress(OSError, ValueError):  # closes even when its last flush fails
                        getattr(sys, name).close()  # closefd=False: saved[fd] stays open
                    setattr(sys, name, swapped[name])
                os.dup2(saved[fd], fd)
                os.close(saved[fd])
            if os.environ.get("CPGDESIGN_DEBUG"):
                sink.seek(0)
                text = "".join(dropped) + sink.read().decode("utf-8", errors="replace")
                if text:
                    sys.stderr.write(f"cpgdesign: native output:\n{text}")
            if failed is not None and not raised:
                raise StdoutError(failed)


def _flush_c_streams() -> None:
    """``fflush(NULL)``: write out what the C libraries' stdio streams hold in their buffers."""
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):  # no C library to ask (not on a POSIX system)
        pass


def _one_line(exc: BaseException, last: int | None = None) -> str:
    """The message of ``exc`` on one line: its lines joined, or only the ``last`` ones (CasADi's
    exceptions are several lines of C++ call sites, the last of which says what failed)."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    lines = lines[-last:] if last else lines
    return " | ".join(lines) if lines else type(exc).__name__


@functools.lru_cache(maxsize=1)
def _parser():
    """:func:`build_parser`, built once per process (parsing does not change it; about 20 ms to build)."""
    return build_parser()


def main(argv=None) -> int:
    """Run the command line; returns the exit status.

    Bad input (:class:`SpecError`) is exit 2 with one line on stderr; what the numerical
    libraries print is captured (:func:`_native_output_captured`), so a failure is one line.
    A stdout that cannot be written (closed, full, a broken pipe: :class:`StdoutError`) is exit 2
    with one line, "cannot write to stdout: ...", for every command.
    The spec's notes (:attr:`Spec.notes`) are printed when the command did not fail on bad input.
    """
    _NOTES.clear()
    try:
        with _checked_stdout():
            try:
                args = _parser().parse_args(argv)
            except SystemExit:  # --help, --version: their text is checked as any other output
                sys.stdout.flush()
                raise
            _check_out(args)
            with _native_output_captured(), _checked_stdout():
                status = int(args.func(args))
            sys.stdout.flush()
        for note in _NOTES:
            print(f"cpgdesign: note: {note}", file=sys.stderr)
        return status
    except StdoutError as exc:
        _drop_stdout()
        print(f"cpgdesign: error: cannot write to stdout: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except SpecError as exc:
        print(f"cpgdesign: error: {_one_line(exc)}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except NoDesignError as exc:
        print(f"cpgdesign: no design: {_one_line(exc)}", file=sys.stderr)
        return ExitCode.NOT_VERIFIED
    except NumericalError as exc:
        print(f"cpgdesign: numerical failure: {_one_line(exc)}", file=sys.stderr)
        return ExitCode.INTERNAL
    except KeyboardInterrupt:
        print("cpgdesign: interrupted", file=sys.stderr)
        return ExitCode.INTERRUPTED
    except Exception as exc:  # pragma: no cover - last resort
        if os.environ.get("CPGDESIGN_DEBUG"):
            traceback.print_exc()
        print(f"cpgdesign: internal error: {type(exc).__name__}: {_one_line(exc, last=2)} (set CPGDESIGN_DEBUG=1 for a "
              "traceback)", file=sys.stderr)
        return ExitCode.INTERNAL


def _hold_closed_stdout() -> None:
    """A process started with descriptor 1 closed: put /dev/null there (``sys.stdout`` stays None, so a write still
    exits 2 naming the closed stdout), so no file, pipe or library the run opens is given descriptor 1 and then
    written to as if it were stdout (a run of ``rio conditions`` so started hung once in six)."""
    try:
        os.fstat(1)
    except OSError:
        fd = os.open(os.devnull, os.O_WRONLY)
        if fd != 1:  # descriptor 1 was taken meanwhile: leave it
            os.close(fd)


def entry() -> None:
    """Console-script entry point."""
    _hold_closed_stdout()
    sys.exit(main())


if __name__ == "__main__":
    entry()
