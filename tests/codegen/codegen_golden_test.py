"""Golden test: ``generated/`` is what codegen writes today, byte for byte.

Regenerates the whole tree (from the checked-in ``design.json`` files) into a scratch
directory and fails on any difference.  To update on purpose::

    CPGDESIGN_UPDATE_GOLDEN=1 pytest tests/codegen/codegen_golden_test.py
    # or: python -m cpgdesign.codegen.regenerate --update   (--designs to re-run the designs)
"""

from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pytest

from cpgdesign.codegen.regenerate import EXAMPLES, GENERATED, compare_trees, regenerate, run_design

UPDATE = os.environ.get("CPGDESIGN_UPDATE_GOLDEN") == "1"


def test_generated_tree_is_up_to_date(tmp_path):
    regenerate(tmp_path)
    diffs = compare_trees(GENERATED, tmp_path)
    if UPDATE and diffs:
        for example in EXAMPLES:
            shutil.rmtree(GENERATED / example / "double", ignore_errors=True)
            shutil.rmtree(GENERATED / example / "float", ignore_errors=True)
            shutil.copytree(tmp_path / example / "double", GENERATED / example / "double")
            shutil.copytree(tmp_path / example / "float", GENERATED / example / "float")
        pytest.skip(f"updated generated/ ({len(diffs)} files changed)")
    assert diffs == [], "generated/ is stale; rerun with CPGDESIGN_UPDATE_GOLDEN=1:\n" + "\n".join(diffs)


def test_generation_is_reproducible_and_has_no_paths(tmp_path):
    regenerate(tmp_path / "a")
    regenerate(tmp_path / "b")
    assert compare_trees(tmp_path / "a", tmp_path / "b") == []
    for p in (tmp_path / "a").rglob("*"):
        if p.is_file() and p.name != "design.json":
            text = p.read_text()
            assert str(tmp_path) not in text and str(GENERATED) not in text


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


@pytest.mark.slow
@pytest.mark.parametrize("example", list(EXAMPLES))
def test_checked_in_design_matches_the_design_layer(example):
    """The design.json files the C is generated from are what the design layer gives for the spec."""
    fresh = run_design(example).to_dict()
    stored = json.loads((GENERATED / example / "design.json").read_text())
    assert fresh["verified"] == stored["verified"] is True
    for key, value in stored["params"].items():
        if value is not None:
            np.testing.assert_allclose(fresh["params"][key], value, rtol=1e-9, err_msg=f"params.{key}")
    if "modal" in stored:
        for key in ("t_in", "t_out", "omega", "d", "delta"):
            np.testing.assert_allclose(fresh["modal"][key], stored["modal"][key], rtol=1e-9, atol=1e-12)
