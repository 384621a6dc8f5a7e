"""Shared fixtures: spec files written into a temporary directory, the CLI runner, and the
cross-toolchain requirement of the tests that build for / run on the Cortex-M4F.

A test that needs external tools says so with ``@pytest.mark.requires_tools("arm-none-eabi-gcc", ...)``
(also on a ``pytest.param``), or calls :func:`require_tool` itself.  A missing tool skips the test with
a reason naming the tool and its Debian package; with ``CPGDESIGN_REQUIRE_CROSS=1`` (``.ci/run`` sets
it) a missing tool is an error instead, so CI cannot pass with the Arm half skipped.
"""

from __future__ import annotations

import io
import os
import shutil
import textwrap
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
from hypothesis import settings as _hypothesis_settings

# Property-based tests draw the same examples on every run (a passing suite stays passing; a new
# edge case is found by raising max_examples or changing the seed on purpose, not by CI at random).
_hypothesis_settings.register_profile("cpgdesign", derandomize=True, database=None)
_hypothesis_settings.load_profile("cpgdesign")

from cpgdesign.cli.main import main

EXAMPLES = Path(__file__).resolve().parent.parent / "design" / "spec" / "examples"

#: The cross tools the target tests use, each with the Debian package(s) that install it.
CROSS_TOOLS = {
    "arm-none-eabi-gcc": "gcc-arm-none-eabi libnewlib-arm-none-eabi",
    "arm-none-eabi-objdump": "gcc-arm-none-eabi",
    "arm-none-eabi-nm": "gcc-arm-none-eabi",
    "qemu-system-arm": "qemu-system-arm",
}
REQUIRE_CROSS = "CPGDESIGN_REQUIRE_CROSS"


def require_tool(*names: str) -> None:
    """Skip the calling test if one of the tools ``names`` is not on PATH; fail it under CPGDESIGN_REQUIRE_CROSS=1."""
    missing = [n for n in names if shutil.which(n) is None]
    if not missing:
        return
    pkgs = " ".join(dict.fromkeys(p for n in missing for p in CROSS_TOOLS.get(n, n).split()))
    what = f"{', '.join(missing)} not found on PATH (Debian: {pkgs}; `bash tools/setup.sh` installs them)"
    if os.environ.get(REQUIRE_CROSS, "") not in ("", "0"):
        pytest.fail(f"{what}, and {REQUIRE_CROSS}={os.environ[REQUIRE_CROSS]} requires the cross tools",
                    pytrace=False)
    pytest.skip(what)


def pytest_configure(config):
    config.addinivalue_line("markers", "requires_tools(*names): the test needs these executables on PATH "
                                       "(skipped without them; an error under CPGDESIGN_REQUIRE_CROSS=1)")


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    """Apply ``requires_tools`` before the test's fixtures are set up (so a missing tool builds nothing)."""
    for mark in item.iter_markers("requires_tools"):
        require_tool(*mark.args)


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


@pytest.fixture(scope="session")
def run_cli():
    """Run ``cpgdesign ARGS`` in-process; returns status, stdout and stderr (stateless: any scope may use it)."""

    def _run(*args) -> CLIResult:
        out, err = io.StringIO(), io.StringIO()
        with redirect_stdout(out), redirect_stderr(err):
            status = main([str(a) for a in args])
        return CLIResult(status, out.getvalue(), err.getvalue())

    return _run


def assert_bad_input(res, field: str, out_dir: Path | None = None) -> str:
    """Exit 2, exactly one line on stderr naming ``field``, no traceback, nothing written (``res``: run_cli's)."""
    lines = res.err.strip().splitlines()
    assert res.status == 2, (res.status, res.err[-2000:])
    assert len(lines) == 1, res.err[-3000:]
    assert lines[0].startswith("cpgdesign: error: ") and field in lines[0], lines[0]
    assert "Traceback" not in res.err and "np.float" not in res.err
    if out_dir is not None:
        assert not out_dir.exists(), "nothing may be written for bad input"
    return lines[0]
