"""Output staging (cli/staging.py): all-or-nothing moves, cross-device fallback, --out checks, stale stages, the lock.

Sources: docs/commands.md "Output directory"; the EXDEV case is made by a fake ``os.replace`` that
refuses every rename out of a stage directory (what a target on another filesystem does); the
SIGTERM, SIGKILL and lock cases use child processes running a few lines that call ``staged_output``.
"""

from __future__ import annotations

import errno
import io
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from cpgdesign.cli import staging
from cpgdesign.cli.staging import OWNER_FILE, TERMINATED_STATUS, staged_output
from cpgdesign.design.errors import SpecError
from conftest import EXAMPLES

#: A child that stages ``argv[1]``, writes a file, prints the stage path and sleeps ``argv[2]`` seconds.
CHILD = textwrap.dedent("""
    import sys, time
    from cpgdesign.cli.staging import staged_output
    with staged_output(sys.argv[1]) as stage:
        (stage / "a.txt").write_text("child")
        print(stage, flush=True)
        time.sleep(float(sys.argv[2]))
""")


def _child(out: Path, seconds: float) -> tuple[subprocess.Popen, Path]:
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(out), str(seconds)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline().strip()
    assert line, proc.stderr.read()
    return proc, Path(line)


def _leftovers(parent: Path) -> list:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


def test_files_move_in_and_nothing_is_left(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("other")
    (out / "a.txt").write_text("old")
    with staged_output(out) as stage:
        (stage / "a.txt").write_text("new")
        (stage / "sub").mkdir()
        (stage / "sub" / "b.txt").write_text("b")
        assert (stage / OWNER_FILE).read_text().split()[0] == str(os.getpid())
    assert (out / "a.txt").read_text() == "new" and (out / "sub" / "b.txt").read_text() == "b"
    assert (out / "keep.txt").read_text() == "other" and not (out / OWNER_FILE).exists()
    assert _leftovers(tmp_path) == []  # no stage, no lock file


def test_failure_leaves_target_as_it_was(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(RuntimeError):
        with staged_output(out) as stage:
            (stage / "a.txt").write_text("x")
            raise RuntimeError("boom")
    assert not out.exists() and _leftovers(tmp_path) == []


def _cross_device(monkeypatch):
    """``os.replace`` raises EXDEV for every source inside a stage directory."""
    real = os.replace

    def fake(src, dst, *a, **k):
        if ".stage-" in str(src):
            raise OSError(errno.EXDEV, os.strerror(errno.EXDEV), str(src), None, str(dst))
        return real(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", fake)


def test_cross_device_move_copies_then_removes(tmp_path, monkeypatch):
    _cross_device(monkeypatch)
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").write_text("old")
    with staged_output(out) as stage:
        (stage / "a.txt").write_text("new")
        (stage / "sub").mkdir()
        (stage / "sub" / "b.txt").write_text("b")
    assert (out / "a.txt").read_text() == "new" and (out / "sub" / "b.txt").read_text() == "b"
    assert _leftovers(tmp_path) == [] and _leftovers(out) == [] and _leftovers(out / "sub") == []


def test_cross_device_copy_failure_leaves_target_as_it_was(tmp_path, monkeypatch):
    _cross_device(monkeypatch)
    real = staging.shutil.copy2
    calls = []

    def copy2(src, dst, **k):
        calls.append(src)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(src, dst, **k)

    monkeypatch.setattr(staging.shutil, "copy2", copy2)
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").write_text("old")
    with pytest.raises(OSError, match="No space"):
        with staged_output(out) as stage:
            (stage / "a.txt").write_text("new")
            (stage / "b.txt").write_text("b")
    assert sorted(p.name for p in out.iterdir()) == ["a.txt"] and (out / "a.txt").read_text() == "old"
    assert _leftovers(tmp_path) == []


def test_dangling_symlink_out_is_bad_input(tmp_path, run_cli):
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "missing")
    with pytest.raises(SpecError, match=r"^--out .*link: is a symbolic link to .*missing, which does not exist"):
        with staged_output(link):
            pytest.fail("the body must not run")
    res = run_cli("aho", "design", EXAMPLES / "thesis_fig33.toml", "--out", link)
    assert res.status == 2 and res.err.count("\n") == 1 and "--out" in res.err, res.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link"]


def test_symlink_to_directory_is_written_through(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real)
    with staged_output(link) as stage:
        (stage / "a.txt").write_text("x")
    assert (real / "a.txt").read_text() == "x" and link.is_symlink()


def test_sigterm_removes_the_stage_and_exits_143(tmp_path):
    out = tmp_path / "out"
    proc, stage = _child(out, 60)
    assert stage.is_dir() and (stage / "a.txt").exists()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == TERMINATED_STATUS
    assert not stage.exists() and not out.exists() and _leftovers(tmp_path) == []


def test_stage_of_a_killed_run_is_removed_by_the_next_run(tmp_path):
    out = tmp_path / "out"
    proc, stage = _child(out, 60)
    proc.kill()  # SIGKILL: no cleanup possible
    proc.wait(timeout=30)
    assert stage.is_dir()
    # a stage whose owner still runs is left alone (this process owns it)
    alive = tmp_path / ".out.stage-alive000"
    alive.mkdir()
    (alive / OWNER_FILE).write_text(f"{os.getpid()}\n")
    with staged_output(out) as new:
        (new / "b.txt").write_text("b")
    assert not stage.exists() and alive.is_dir()
    assert _leftovers(tmp_path) == [alive.name]  # the killed run's lock file is gone too
    assert sorted(p.name for p in out.iterdir()) == ["b.txt"]  # the killed run's a.txt never arrived


def test_second_run_waits_for_the_lock(tmp_path):
    out = tmp_path / "out"
    proc, _ = _child(out, 1.5)
    log = io.StringIO()
    t0 = time.monotonic()
    with staged_output(out, log=log) as stage:
        waited = time.monotonic() - t0
        (stage / "b.txt").write_text("b")
    assert proc.wait(timeout=30) == 0
    assert waited > 1.0
    assert "another run is writing there; waiting for its lock" in log.getvalue() and str(out) in log.getvalue()
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", "b.txt"]  # the child's files, then ours
    assert _leftovers(tmp_path) == []


def test_lock_timeout_is_bad_input_naming_out(tmp_path, run_cli, monkeypatch):
    out = tmp_path / "out"
    proc, _ = _child(out, 60)
    try:
        with pytest.raises(SpecError, match=r"^--out .*out: another run is writing there"):
            with staged_output(out, lock_timeout=0.2):
                pytest.fail("the body must not run")
        monkeypatch.setenv(staging.LOCK_TIMEOUT_ENV, "0.2")
        res = run_cli("aho", "design", EXAMPLES / "thesis_fig33.toml", "--out", out)
        assert res.status == 2 and "--out" in res.err and staging.LOCK_TIMEOUT_ENV in res.err, res.err
        monkeypatch.setenv(staging.LOCK_TIMEOUT_ENV, "soon")
        res = run_cli("aho", "design", EXAMPLES / "thesis_fig33.toml", "--out", out)
        assert res.status == 2 and f"{staging.LOCK_TIMEOUT_ENV}='soon'" in res.err, res.err
    finally:
        proc.kill()
        proc.wait(timeout=30)
    assert not out.exists()


def test_aho_compare_refuses_a_bad_out_before_simulating(run_cli, tmp_path, monkeypatch):
    """`aho compare` checks --out before its minute of simulation (compare is never called)."""
    import cpgdesign.design.aho.hebbian as hebbian

    def boom():
        raise AssertionError("compare() ran before --out was checked")

    monkeypatch.setattr(hebbian, "compare", boom)
    f = tmp_path / "a_file"
    f.write_text("x")
    r = run_cli("aho", "compare", "--out", f)
    assert r.status == 2 and "--out" in r.err and len(r.err.strip().splitlines()) == 1


def test_codegen_envelope_options_reach_the_manifest(run_cli, tmp_path):
    """--z-max / --fault-ramp override the derived envelope (manifest.json envelope lists them as given)."""
    import json

    gen = Path(__file__).resolve().parents[2] / "generated" / "thesis_sec26" / "design.json"
    out = tmp_path / "c"
    r = run_cli("codegen", gen, "--z-max", "2", "--fault-ramp", "0.5", "--out", out)
    assert r.status == 0, r.err
    env = json.loads((out / "manifest.json").read_text())["envelope"]
    assert env["z_max"] == [2.0] and env["fault_ramp_s"] == 0.5 and set(env["given"]) == {"z_max", "fault_ramp"}
    bad = run_cli("codegen", gen, "--z-max", "abc", "--out", tmp_path / "d")
    assert bad.status == 2 and "--z-max" in bad.err
