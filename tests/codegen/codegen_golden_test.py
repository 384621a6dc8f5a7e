"""Golden test: ``generated/`` is what codegen writes today, and the design.json files what the design layer
writes, on this machine and with another BLAS kernel.

Regenerates the whole tree (from the checked-in ``design.json`` files) into a scratch
directory and fails on any difference (the documents' floats to their stated precision, everything
else byte for byte).  To update on purpose::

    CPGDESIGN_UPDATE_GOLDEN=1 pytest tests/codegen/codegen_golden_test.py
    # or: python -m cpgdesign.codegen.regenerate --update   (--designs to re-run the designs)
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from cpgdesign.codegen.regenerate import EXAMPLES, GENERATED, compare_trees, regenerate

UPDATE = os.environ.get("CPGDESIGN_UPDATE_GOLDEN") == "1"


@pytest.fixture(scope="module")
def fresh_tree(tmp_path_factory):
    """generated/ regenerated from the checked-in design.json files, once for the module."""
    root = tmp_path_factory.mktemp("generated")
    regenerate(root)
    return root


def test_generated_tree_is_up_to_date(fresh_tree):
    diffs = compare_trees(GENERATED, fresh_tree)
    if UPDATE and diffs:
        for example in EXAMPLES:
            shutil.rmtree(GENERATED / example / "double", ignore_errors=True)
            shutil.rmtree(GENERATED / example / "float", ignore_errors=True)
            shutil.copytree(fresh_tree / example / "double", GENERATED / example / "double")
            shutil.copytree(fresh_tree / example / "float", GENERATED / example / "float")
        pytest.skip(f"updated generated/ ({len(diffs)} files changed)")
    assert diffs == [], "generated/ is stale; rerun with CPGDESIGN_UPDATE_GOLDEN=1:\n" + "\n".join(diffs)


def test_generated_files_have_no_paths(fresh_tree):
    for p in fresh_tree.rglob("*"):
        if p.is_file() and p.name != "design.json":
            text = p.read_text()
            assert str(fresh_tree) not in text and str(GENERATED) not in text


def test_every_generated_file_says_where_it_came_from():
    from cpgdesign.codegen.generate import cmake_file_names

    templates = ("controller.c.j2", "controller.h.j2", "Makefile.j2", "CMakeLists.txt.j2", "cmake_config.cmake.in.j2",
                 "cmake_toolchain_m4.cmake.j2", "cmake_example.c.j2", "cmake_example_startup.c.j2",
                 "cmake_example.ld.j2")
    seen = 0
    for gendir in {p.parent for p in GENERATED.rglob("manifest.json")}:
        name = json.loads((gendir / "manifest.json").read_text())["name"]
        made = (f"{name}.c", f"{name}.h", "Makefile", *cmake_file_names(name))
        for fname, tmpl in zip(made, templates):
            first = (gendir / fname).read_text().splitlines()[0]
            assert first.startswith(("/* generated from ", "# generated from ")) and f" {tmpl} " in first, fname
            assert "do not edit" in first
            seen += 1
    assert seen == 9 * 10


#: An OpenBLAS kernel other than the one this CPU picks (numpy's OpenBLAS is built with DYNAMIC_ARCH and takes
#: OPENBLAS_CORETYPE): eigenvalues and matrix products then differ in their last bits, as on another machine.
#: The generic SSE3 kernel runs the same code on every x86-64 CPU, so what it gives is what another machine gives.
OTHER_KERNEL = "Prescott"


@pytest.mark.slow
def test_another_machine_regenerates_the_designs_and_the_tree(tmp_path):
    """The design layer on each bundled spec, then codegen from the checked-in design.json files, with another
    OpenBLAS kernel (in a subprocess): every design.json and every generated file agrees with the checked-in
    ones, the documents to their keys' stated precision (docs/documents.md), the rest byte for byte.  The
    design.json files are also compared byte for byte: a stated figure falls on the other side of a rounding
    boundary with a chance of about its noise over its quantum (1e-5 here), so a difference is reported by
    name rather than hidden."""
    import subprocess
    import sys

    from cpgdesign.codegen.regenerate import document_differences

    script = ("import sys, pathlib; from cpgdesign.codegen.regenerate import run_design, regenerate, EXAMPLES\n"
              "out = pathlib.Path(sys.argv[1])\n"
              "for ex in EXAMPLES:\n"
              "    (out / 'designs').mkdir(parents=True, exist_ok=True)\n"
              "    run_design(ex).write(out / 'designs' / f'{ex}.json')\n"
              "regenerate(out / 'tree')\n")
    env = dict(os.environ, OPENBLAS_CORETYPE=OTHER_KERNEL, OPENBLAS_NUM_THREADS="1")
    subprocess.run([sys.executable, "-c", script, str(tmp_path)], env=env, check=True, timeout=900)
    same_bytes = []
    for example in EXAMPLES:
        stored, fresh = GENERATED / example / "design.json", tmp_path / "designs" / f"{example}.json"
        assert document_differences(Path("design.json"), stored, fresh) == [], example
        same_bytes.append(stored.read_bytes() == fresh.read_bytes())
        assert json.loads(fresh.read_text())["verified"] is True
    assert compare_trees(GENERATED, tmp_path / "tree") == []
    assert all(same_bytes), [e for e, same in zip(EXAMPLES, same_bytes) if not same]
