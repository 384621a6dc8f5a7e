"""Shared fixtures: spec files written into a temporary directory, and the CLI runner."""

from __future__ import annotations

import io
import textwrap
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

from cpgdesign.cli.main import main

EXAMPLES = Path(__file__).resolve().parent.parent / "design" / "spec" / "examples"


@pytest.fixture
def write_spec(tmp_path):
    """Write a TOML spec (dedented text) to a file and return its path."""

    def _write(text: str, name: str = "spec.toml") -> Path:
        p = tmp_path / name
        p.write_text(textwrap.dedent(text))
        return p

    return _write


class CLIResult:
    def __init__(self, status, out, err):
        self.status, self.out, self.err = status, out, err


@pytest.fixture
def run_cli():
    """Run ``cpgdesign ARGS`` in-process; returns status, stdout and stderr."""

    def _run(*args) -> CLIResult:
        out, err = io.StringIO(), io.StringIO()
        with redirect_stdout(out), redirect_stderr(err):
            status = main([str(a) for a in args])
        return CLIResult(status, out.getvalue(), err.getvalue())

    return _run
