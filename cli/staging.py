"""Staged output directories: a command's files appear in ``--out DIR`` all at once or not at all.

A command writes into a fresh stage directory ``.<name>.stage-XXXX`` next to the target
(in the target's parent, so on the same filesystem in the usual case); when it finishes
(verified or not) the files are moved into the target, replacing files of the same name;
when it fails, the stage is removed and the target is left as it was ("nothing written
half-way").

Around that core:

* **Cross-device moves.**  When a rename still crosses filesystems (``os.replace``
  raises ``EXDEV``, e.g. ``DIR`` is a mount point), every remaining file is first copied
  next to its destination as a hidden ``.part`` file and only then renamed into place, so
  a copy that fails (disk full) leaves the target as it was.
* **One run per target.**  Runs into one target are serialised by an exclusive
  ``fcntl.flock`` on ``.<name>.lock`` next to it: a second run waits (saying so on stderr
  after :data:`WAIT_MESSAGE_AFTER` seconds), or gives up with a :class:`SpecError` naming
  ``--out`` after ``lock_timeout`` seconds (``CPGDESIGN_LOCK_TIMEOUT``).  The holder
  removes the lock file when it is done.
* **No stale stages.**  The stage holds a ``.owner`` file with the pid (and, on Linux, the
  start time) of the process that made it.  A SIGTERM while the stage exists removes it
  and exits with status 143 (128 + 15); a stage left by a process that is gone (SIGKILL,
  power loss) is removed by the next run into the same target.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import glob
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

from cpgdesign.design.errors import SpecError

__all__ = ["staged_output", "check_target", "Terminated", "LOCK_TIMEOUT_ENV", "WAIT_MESSAGE_AFTER",
           "TERMINATED_STATUS", "NAME_MAX", "PACKAGES"]

#: Environment variable giving the seconds to wait for another run's lock (unset: wait forever).
LOCK_TIMEOUT_ENV = "CPGDESIGN_LOCK_TIMEOUT"
#: Seconds of waiting for the lock after which the wait is reported on stderr.
WAIT_MESSAGE_AFTER = 1.0
#: Exit status after a SIGTERM (the shell's 128 + signal number).
TERMINATED_STATUS = 128 + signal.SIGTERM
#: Name of the file in a stage directory that records its owner process.
OWNER_FILE = ".owner"
_POLL = 0.05
#: The longest file name, in bytes, of the file systems written to (Linux's NAME_MAX).
NAME_MAX = 255
#: What the stage directory's name adds to the target's: ``.<name>.stage-`` and mkdtemp's 8 characters.
STAGE_EXTRA = len("..stage-") + 8
#: The toolkit's own packages: no ``--out`` may lie inside one (its files would become part of the package).
PACKAGES = ("cpgdesign.cli", "cpgdesign.codegen", "cpgdesign.design", "cpgdesign.templates", "cpgdesign.verification")


class Terminated(SystemExit):
    """Raised by the SIGTERM handler of :func:`staged_output`: the stage is removed, the exit status is 143."""

    def __init__(self):
        super().__init__(TERMINATED_STATUS)


# ----------------------------------------------------------------------------- owner of a stage
def _start_time(pid: int) -> str | None:
    """Start time of process ``pid`` in clock ticks since boot (field 22 of /proc/PID/stat), None if unknown."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # the command name (field 2) is in parentheses and may contain spaces: split after it
    return stat[stat.rfind(")") + 2:].split()[19]


def _owner_record() -> str:
    pid = os.getpid()
    start = _start_time(pid)
    return f"{pid}\n" if start is None else f"{pid} {start}\n"


def _owner_alive(stage: Path) -> bool:
    """Whether the process recorded in ``stage/.owner`` still runs (a stage without a readable owner counts as dead)."""
    try:
        fields = (stage / OWNER_FILE).read_text().split()
        pid = int(fields[0])
    except (OSError, ValueError, IndexError):
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        pass
    # the pid may have been reused by an unrelated process: compare start times where known
    if len(fields) > 1:
        start = _start_time(pid)
        if start is not None and start != fields[1]:
            return False
    return True


def _remove_stale_stages(parent: Path, name: str) -> list[Path]:
    """Remove the ``.<name>.stage-*`` directories in ``parent`` whose owner process is gone.

    Returns
    -------
    list of Path
        The directories removed.
    """
    removed = []
    prefix = f".{name}.stage-"
    for stage in parent.glob(f"{glob.escape(prefix)}*"):
        if "." in stage.name[len(prefix):]:  # the stage of another target, ".<name>.stage-x.stage-..."
            continue
        if stage.is_dir() and not stage.is_symlink() and not _owner_alive(stage):
            shutil.rmtree(stage, ignore_errors=True)
            removed.append(stage)
    return removed


# ----------------------------------------------------------------------------- lock
def _lock_timeout(value: float | None) -> float | None:
    if value is not None:
        return float(value)
    text = os.environ.get(LOCK_TIMEOUT_ENV, "").strip()
    if not text:
        return None
    try:
        seconds = float(text)
    except ValueError:
        seconds = -1.0
    if not seconds >= 0:  # also refuses nan
        raise SpecError(f"{LOCK_TIMEOUT_ENV}={text!r}: must be a number of seconds >= 0")
    return seconds


def _acquire_lock(path: Path, out: Path, timeout: float | None, log) -> int:
    """Exclusive ``flock`` on ``path`` (created if missing); returns its file descriptor.

    The holder unlinks the file on release, so after locking, the descriptor is checked to
    still be the file at ``path`` (else a waiter would hold a lock on a removed file).
    """
    start = time.monotonic()
    told = False
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise SpecError(f"--out {out}: cannot create the lock file {path} ({exc.strerror})") from None
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                pass
            except BaseException:
                os.close(fd)
                raise
            waited = time.monotonic() - start
            if timeout is not None and waited >= timeout:
                os.close(fd)
                raise SpecError(f"--out {out}: another run is writing there (lock {path}); gave up after "
                                f"{timeout:g} s ({LOCK_TIMEOUT_ENV})")
            if not told and waited >= WAIT_MESSAGE_AFTER:
                print(f"cpgdesign: --out {out}: another run is writing there; waiting for its lock {path}",
                      file=log, flush=True)
                told = True
            try:
                time.sleep(_POLL)
            except BaseException:
                os.close(fd)
                raise
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # the previous holder removed the file we locked: lock the new one


def _release_lock(path: Path, fd: int) -> None:
    with contextlib.suppress(OSError):
        os.unlink(path)
    os.close(fd)


# ----------------------------------------------------------------------------- SIGTERM
@contextlib.contextmanager
def _sigterm_raises():
    """While active, SIGTERM raises :class:`Terminated` (main thread only); the previous handler is restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGTERM)
    if previous == signal.SIG_IGN:  # the process is meant to ignore SIGTERM
        yield
        return

    def handler(signum, frame):
        raise Terminated()

    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)


@contextlib.contextmanager
def _sigterm_deferred():
    """Block SIGTERM (a pending one is delivered on exit, after the files are in place)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


# ----------------------------------------------------------------------------- moving the files in
def _commit(stage: Path, out: Path) -> None:
    """Move the files of ``stage`` into ``out`` (renames; copy + remove where a rename crosses devices)."""
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for src in sorted(stage.rglob("*")):
        rel = src.relative_to(stage)
        if rel == Path(OWNER_FILE):
            continue
        dst = out / rel
        if src.is_dir() and not src.is_symlink():
            dst.mkdir(parents=True, exist_ok=True)
        else:
            files.append((src, dst))
    for i, (src, dst) in enumerate(files):
        dst.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.replace(src, dst)
        except OSError as exc:
            if exc.errno != errno.EXDEV:
                raise
            _copy_in(files[i:])
            return


def _copy_in(files: list) -> None:
    """Cross-device commit: copy every file next to its destination first, then rename them all.

    A failing copy removes the copies made so far, so the destinations are untouched.
    """
    parts = []
    try:
        for src, dst in files:
            fd, part = tempfile.mkstemp(prefix=f".{dst.name}.", suffix=".part", dir=dst.parent)
            os.close(fd)
            parts.append((Path(part), dst))
            shutil.copy2(src, part, follow_symlinks=False)
    except BaseException:
        for part, _ in parts:
            with contextlib.suppress(OSError):
                part.unlink()
        raise
    for (part, dst), (src, _) in zip(parts, files):
        os.replace(part, dst)  # same directory, so the same filesystem
        with contextlib.suppress(OSError):
            src.unlink()


# ----------------------------------------------------------------------------- the context manager
def _package_dirs() -> list[Path]:
    """The directories of :data:`PACKAGES` as installed (the source tree of an editable install)."""
    import importlib.util

    dirs = []
    for name in PACKAGES:
        spec = importlib.util.find_spec(name)
        if spec is not None:
            dirs += [Path(d).resolve() for d in spec.submodule_search_locations or ()]
    return dirs


def check_target(out: Path) -> None:
    """Refuse an ``--out`` that cannot take the files: :class:`SpecError` naming ``--out``.

    Refused: a path component longer than :data:`NAME_MAX` bytes, a last component too long for
    its stage directory (:data:`STAGE_EXTRA` more bytes), a directory inside the toolkit's own
    packages (:data:`PACKAGES`), a dangling symbolic link and an existing file.  Nothing is written.
    """
    out = Path(out)
    for part in out.parts:
        if len(os.fsencode(part)) > NAME_MAX:
            raise SpecError(f"--out {out}: a path component is {len(os.fsencode(part))} bytes, longer than the "
                            f"file-name limit of {NAME_MAX}")
    name = Path(os.path.abspath(out)).name
    if len(os.fsencode(name)) > NAME_MAX - STAGE_EXTRA:
        raise SpecError(f"--out {out}: the directory name is {len(os.fsencode(name))} bytes; at most "
                        f"{NAME_MAX - STAGE_EXTRA}, so that its stage directory .<name>.stage-XXXXXXXX fits the "
                        f"file-name limit of {NAME_MAX}")
    try:
        target = out.resolve()
        for d in _package_dirs():
            if target == d or d in target.parents:
                raise SpecError(f"--out {out}: is inside the toolkit's own package directory {d}; write elsewhere")
        if out.is_symlink() and not out.exists():
            raise SpecError(f"--out {out}: is a symbolic link to {os.readlink(out)}, which does not exist")
        if out.exists() and not out.is_dir():
            raise SpecError(f"--out {out}: exists and is not a directory")
    except OSError as exc:  # a loop of symbolic links, a component that is not searchable
        raise SpecError(f"--out {out}: cannot be used ({exc.strerror or exc.__class__.__name__})") from None


@contextlib.contextmanager
def staged_output(out_dir: str | Path, lock_timeout: float | None = None, log=None):
    """Context manager yielding a stage directory whose files are moved into ``out_dir`` on success.

    Parameters
    ----------
    out_dir : str or Path
        Target directory (created if missing).  A symbolic link to a directory is written
        through (the stage and the lock are next to the link's target).
    lock_timeout : float, optional
        Seconds to wait for another run holding the target's lock; default the
        environment variable ``CPGDESIGN_LOCK_TIMEOUT``, and without it, wait forever.
    log : file, optional
        Where the "waiting for the lock" message goes (default ``sys.stderr``).

    Yields
    ------
    Path
        Stage directory to write into.

    Raises
    ------
    SpecError
        If ``out_dir`` is refused by :func:`check_target` (exists and is not a directory, is a
        dangling symbolic link, lies inside the toolkit's packages, has too long a name) or cannot
        be created, if ``CPGDESIGN_LOCK_TIMEOUT`` is not a number >= 0, or if another run
        holds the lock longer than ``lock_timeout``.  All before the body runs.
    Terminated
        On SIGTERM while the stage exists (after removing it): a ``SystemExit`` with status 143.
    """
    out = Path(out_dir)
    check_target(out)
    timeout = _lock_timeout(lock_timeout)
    target = out.resolve()
    parent, name = target.parent, target.name
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SpecError(f"--out {out}: cannot create ({exc.strerror})") from None
    lock_path = parent / f".{name}.lock"
    lock_fd = _acquire_lock(lock_path, out, timeout, log or sys.stderr)
    try:
        with _sigterm_raises():
            _remove_stale_stages(parent, name)
            stage = None
            try:
                try:
                    stage = Path(tempfile.mkdtemp(prefix=f".{name}.stage-", dir=parent))
                    (stage / OWNER_FILE).write_text(_owner_record())
                except OSError as exc:
                    raise SpecError(f"--out {out}: cannot create ({exc.strerror})") from None
                yield stage
                with _sigterm_deferred():
                    _commit(stage, out)
                    shutil.rmtree(stage, ignore_errors=True)
            except BaseException:
                if stage is not None:
                    shutil.rmtree(stage, ignore_errors=True)
                raise
    finally:
        _release_lock(lock_path, lock_fd)
