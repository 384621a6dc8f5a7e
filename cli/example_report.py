"""The report and the progress of ``cpgdesign example`` (:mod:`cpgdesign.cli.example`): the pieces every stage shares.

:class:`StageProgress` writes one line per stage on a stream (a tqdm bar for the long stages, on a
terminal only); :class:`_Run` holds what the stages of one example share (the spec, the output
directory, the targets) and collects ``report.md``'s numbered sections; the helpers below format
its numbers and markdown tables.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["StageProgress"]


class StageProgress:
    """Progress of :func:`run_example` on a stream: one line per stage, a tqdm bar for the long ones.

    Each stage ends with one line, ``example: NAME ... done in T s (RESULT)``, whether or not
    the stream is a terminal.  A stage that reports its sub-steps (:meth:`steps`, :meth:`step`)
    shows a tqdm bar while it runs, on a terminal only (the contract: long work shows a bar on
    a terminal and no bar otherwise); the bar is removed when the stage's line is written.

    Parameters
    ----------
    stream : text stream, optional
        Default ``sys.stderr`` at construction.
    bar : bool, optional
        Show bars; default: when ``stream`` is a terminal.
    clock : callable, optional
        Seconds (default :func:`time.perf_counter`).
    """

    def __init__(self, stream=None, bar: bool | None = None, clock=time.perf_counter):
        self.stream = sys.stderr if stream is None else stream
        if bar is None:
            try:
                bar = bool(self.stream.isatty())
            except (AttributeError, ValueError, OSError):
                bar = False
        self.bar = bar
        self.clock = clock
        self.name = None
        self.started = None
        self.times: dict = {}
        self._bar = None

    def start(self, name: str) -> None:
        """Start the stage ``name``."""
        self.name, self.started = name, self.clock()

    def steps(self, total: int, unit: str = "run") -> None:
        """The running stage has ``total`` sub-steps: a bar on a terminal."""
        if self.bar and total > 0:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=f"example: {self.name}", unit=unit, leave=False, file=self.stream)

    def step(self, what: str = "") -> None:
        """One sub-step of the running stage is done (``what``: shown next to the bar)."""
        if self._bar is not None:
            self._bar.set_postfix_str(what, refresh=False)
            self._bar.update(1)

    def skipped(self, name: str, why: str) -> None:
        """The line of a stage that does not run."""
        self.stream.write(f"example: {name} ... skipped ({why})\n")
        self.stream.flush()

    def done(self, result: str) -> float:
        """End the running stage with its line; returns its time in seconds."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elapsed = self.clock() - self.started
        self.times[self.name] = elapsed
        self.stream.write(f"example: {self.name} ... done in {elapsed:.1f} s ({result})\n")
        self.stream.flush()
        return elapsed


@dataclass
class _Run:
    """What the stages of one example share: the spec, the output directory, the report and the progress."""

    spec: object
    out: Path
    targets: tuple
    progress: StageProgress = field(default_factory=StageProgress)
    lines: list = field(default_factory=list)
    sections: int = 0

    def heading(self, title: str) -> None:
        """Start the next numbered stage section of the report."""
        self.sections += 1
        self.lines += [f"## {self.sections}. {title}", ""]

    def quote(self, text: str) -> None:
        """Append ``text`` as an indented (code) block."""
        self.lines += [f"    {ln.rstrip()}" for ln in text.strip().splitlines() if ln.strip()]
        self.lines.append("")

    def image(self, alt: str, rel: str) -> None:
        """Append the image ``rel`` (relative to ``report.md``) when the stage wrote it."""
        if (self.out / rel).is_file():
            self.lines += [f"![{alt}]({rel})", ""]


def _num(v, fmt: str = "g") -> str:
    """``v`` formatted with ``fmt``; ``n/a`` for None (an amplitude of a collapsed oscillation, a multiplier
    not computed) and ``str(v)`` for what ``fmt`` does not apply to."""
    if v is None:
        return "n/a"
    try:
        return format(v, fmt)
    except (TypeError, ValueError):
        return str(v)


def _at(seq, i: int):
    """``seq[i]``, None when ``seq`` is None or shorter (a per-mode list a failed design left out)."""
    try:
        return None if seq is None else seq[i]
    except (IndexError, TypeError):
        return None


def _ok(conditions: dict) -> str:
    """``name ok`` / ``name **FAILS**`` for each condition."""
    return ", ".join(f"{k} {'ok' if v else '**FAILS**'}" for k, v in (conditions or {}).items())


def _row(*cells) -> str:
    """One markdown table row."""
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _table(header, rows) -> list:
    """A markdown table (header, rule, rows) and a blank line, as report lines."""
    return [_row(*header), _row(*("---" for _ in header)), *(_row(*r) for r in rows), ""]
