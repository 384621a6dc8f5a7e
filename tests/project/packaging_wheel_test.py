"""The package works from a built wheel, not only from the editable install (docs/architecture.md)."""

from __future__ import annotations

import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    dist = tmp_path_factory.mktemp("dist")
    # Build isolation: pip brings setuptools >= 64 (pyproject's build-system) whatever is installed here.
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(dist), str(ROOT)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    (whl,) = dist.glob("cpgdesign-*.whl")
    return whl


def test_wheel_contents(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for required in ("cpgdesign/design/__init__.py", "cpgdesign/design/spec/parse.py", "cpgdesign/cli/main.py",
                     "cpgdesign/codegen/__init__.py", "cpgdesign/templates/__init__.py",
                     "cpgdesign/verification/__init__.py", "cpgdesign/design/spec/examples/physical_load.toml"):
        assert required in names, required
    assert not any(n.startswith("cpgdesign/__init__") for n in names), "cpgdesign is a namespace package"
    assert not any(n.startswith(("tests/", "design/")) for n in names)
    entry = [n for n in names if n.endswith("entry_points.txt")]
    text = zipfile.ZipFile(wheel).read(entry[0]).decode()
    assert "cpgdesign = cpgdesign.cli.main:entry" in text


def test_wheel_installed_runs_region(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    # A clean environment: no system site-packages (a fresh machine's system Python has none of the
    # dependencies).  The dependencies come from the environment running this test, as plain sys.path
    # entries of a .pth file: the editable install there is a *.pth hook of its own, which Python runs
    # only for site directories, so the cpgdesign imported below can only be the wheel's.
    venv.EnvBuilder(system_site_packages=False, with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    # pip of the outer interpreter installs into the new environment's site-packages
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    deps = [p for p in sys.path if p.endswith("site-packages") and Path(p).is_dir()]
    Path(site, "_cpgdesign_test_deps.pth").write_text("\n".join(deps) + "\n")
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", site, str(wheel)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    work = tmp_path / "elsewhere"
    work.mkdir()
    code = ("import cpgdesign.design, sys; from cpgdesign.cli.example import default_spec_path; "
            f"assert cpgdesign.design.__file__.startswith({site!r}), cpgdesign.design.__file__; "
            "from cpgdesign.cli.main import main; sys.exit(main(['region', str(default_spec_path()), '--out', 'r']))")
    run = subprocess.run([str(py), "-I", "-c", code], cwd=work, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert (work / "r" / "region.csv").exists() and (work / "r" / "region.png").exists()
