"""The cross-tool requirement of conftest.py: a missing tool skips, or fails under CPGDESIGN_REQUIRE_CROSS=1."""

from __future__ import annotations

import shutil

import pytest

from conftest import REQUIRE_CROSS, pytest_runtest_setup, require_tool


@pytest.fixture
def no_tools(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)


def test_missing_tool_fails_when_cross_is_required(no_tools, monkeypatch):
    monkeypatch.setenv(REQUIRE_CROSS, "1")
    with pytest.raises(pytest.fail.Exception, match="qemu-system-arm not found") as exc:
        require_tool("qemu-system-arm")
    assert REQUIRE_CROSS in str(exc.value)


@pytest.mark.parametrize("value", [None, "", "0"])
def test_missing_tool_skips_otherwise(no_tools, monkeypatch, value):
    if value is None:
        monkeypatch.delenv(REQUIRE_CROSS, raising=False)
    else:
        monkeypatch.setenv(REQUIRE_CROSS, value)
    with pytest.raises(pytest.skip.Exception) as exc:
        require_tool("arm-none-eabi-gcc", "arm-none-eabi-nm")
    msg = str(exc.value)
    assert "arm-none-eabi-gcc, arm-none-eabi-nm not found" in msg
    assert "gcc-arm-none-eabi libnewlib-arm-none-eabi" in msg and "tools/setup.sh" in msg


def test_present_tools_neither_skip_nor_fail(monkeypatch):
    monkeypatch.setenv(REQUIRE_CROSS, "1")
    monkeypatch.setattr(shutil, "which", lambda name: f"/usr/bin/{name}")
    require_tool("arm-none-eabi-gcc", "qemu-system-arm")


class _Item:
    """The part of a pytest item that the setup hook reads."""

    def __init__(self, *marks):
        self.marks = marks

    def iter_markers(self, name):
        return (m.mark for m in self.marks if m.mark.name == name)


def test_requires_tools_marker_goes_through_the_helper(no_tools, monkeypatch):
    item = _Item(pytest.mark.slow, pytest.mark.requires_tools("arm-none-eabi-objdump"))
    monkeypatch.delenv(REQUIRE_CROSS, raising=False)
    with pytest.raises(pytest.skip.Exception, match="arm-none-eabi-objdump"):
        pytest_runtest_setup(item)
    monkeypatch.setenv(REQUIRE_CROSS, "1")
    with pytest.raises(pytest.fail.Exception, match="arm-none-eabi-objdump"):
        pytest_runtest_setup(item)
    pytest_runtest_setup(_Item(pytest.mark.slow))  # no requirement: nothing happens
