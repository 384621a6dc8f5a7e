"""Bad input is exit 2 with one line naming the field, never a traceback or a raw exception.

The measured defects, each through ``cpgdesign.cli.main.main``: spec numbers the numerics
cannot take (docs/spec.md, Numeric ranges), huge integers and deep nesting in TOML and JSON,
unbounded grid sizes, one-entry arrays stretched over the DOF, a byte-order mark in a CSV,
numpy reprs in messages and CasADi's printing; and a hypothesis property test that mutates
the bundled specs and runs the fast commands (``region``, ``rio conditions``) on them.
"""

from __future__ import annotations

import copy
import io
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import tomllib
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cpgdesign.cli.main import main
from cpgdesign.design import SpecError, load_spec
from conftest import EXAMPLES, assert_bad_input

ROOT = EXAMPLES.parent.parent.parent


# --------------------------------------------------------------------------- a TOML writer for the tests


class Literal(str):
    """A value written into the TOML text as it is (a 5000-digit integer, which Python cannot print)."""


def _key(k) -> str:
    return json.dumps(str(k))


def _value(v) -> str:
    if isinstance(v, Literal):
        return str(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(data: dict) -> str:
    """TOML text of ``data``: top-level values, then tables, then arrays of tables."""
    lines = [f"{_key(k)} = {_value(v)}" for k, v in data.items()
             if not isinstance(v, dict) and not _table_array(v)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"[{_key(k)}]")
            lines += [f"{_key(kk)} = {_value(vv)}" for kk, vv in v.items()]
        elif _table_array(v):
            for entry in v:
                lines.append(f"[[{_key(k)}]]")
                lines += [f"{_key(kk)} = {_value(vv)}" for kk, vv in entry.items()]
    return "\n".join(lines) + "\n"


def _table_array(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(e, dict) for e in v)


def test_to_toml_round_trips_the_bundled_examples():
    for path in sorted(EXAMPLES.glob("*.toml")):
        data = tomllib.loads(path.read_text())
        assert tomllib.loads(to_toml(data)) == data, path.name


# --------------------------------------------------------------------------- helpers


def run(*args) -> tuple[int, str, str]:
    """``cpgdesign ARGS`` in-process, as the run_cli fixture does (for the hypothesis tests, which cannot
    take a function-scoped fixture): status, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        status = main([str(a) for a in args])
    return status, out.getvalue(), err.getvalue()


def example(name: str) -> dict:
    return tomllib.loads((EXAMPLES / f"{name}.toml").read_text())


def with_value(data: dict, key: str, value) -> dict:
    """A copy of ``data`` with ``[table].key`` (``"table.key"``) set to ``value``."""
    out = json.loads(json.dumps(data))
    table, name = key.split(".")
    out[table][name] = value
    return out


# --------------------------------------------------------------------------- spec numbers the numerics cannot take

#: (example, key, value, command, field named): the measured raw exceptions and CasADi floods.
EDGES = [
    ("physical_load", "plant.d", 1e308, ("rio", "design"), "[plant].d"),
    ("physical_load", "rio.delta", 1e308, ("rio", "design"), "[rio].delta"),
    ("physical_load", "target.amplitude", 1e308, ("rio", "design"), "[target].amplitude"),
    ("physical_load", "human.alpha", 1e308, ("rio", "design"), "[human].alpha"),
    ("physical_load", "plant.m", 1e-300, ("rio", "design"), "[plant].m"),
    ("physical_load", "rio.varpi", 1e308, ("rio", "design"), "[rio].varpi"),
    ("physical_load", "target.omega", 1e-300, ("rio", "design"), "[target].omega"),
    ("physical_load", "rio.mu", 1e308, ("rio", "design"), "[rio].mu"),
    ("physical_load", "rio.h", 1e-300, ("rio", "design"), "[rio].h"),
    ("physical_load", "rio.h", 1e-12, ("rio", "design"), "[rio].h"),  # g = 3e13 > 1e11 delta a omega_d
    ("physical_load", "plant.m", 0.0118, ("rio", "design"), "[plant].d"),  # d/(m omega) = 1390
    ("physical_load", "target.omega", 1e300, ("region",), "[target].omega"),
    ("physical_load", "plant.k", 1e8, ("region",), "[plant].k"),
    ("physical_load", "human.beta", -1e300, ("rio", "conditions"), "[human].beta"),
    ("thesis_sec26", "rio.varpi", 1e-7, ("region",), "[rio].varpi"),
    ("thesis_fig33", "aho.amplitude", 1e4, ("aho", "design"), "[aho].mu"),  # mu A^2/omega0 = 1e8
    ("thesis_fig33", "plant.k", 4e-12, ("aho", "design"), "[plant].d"),  # omega0 = 2e-6: d/(m omega0) = 1e6
    ("thesis_fig33", "aho.kappa", 1e4, ("aho", "simulate"), "[aho].kappa"),
    ("thesis_fig31", "aho.mu", 1e300, ("aho", "simulate"), "[aho].mu"),
    ("thesis_fig31", "input.omega", 3e-11, ("aho", "design"), "[aho]"),
    ("thesis_fig31", "simulation.t_end", 1e9, ("aho", "simulate"), "[simulation].t_end"),
]


@pytest.mark.parametrize("name, key, value, command, field", EDGES,
                         ids=[f"{e[0]}-{e[1]}={e[2]:g}-{'_'.join(e[3])}" for e in EDGES])
def test_spec_number_beyond_the_numerics_is_refused_by_name(run_cli, tmp_path, name, key, value, command, field):
    spec = tmp_path / f"{name}.toml"
    spec.write_text(to_toml(with_value(example(name), key, value)))
    out_dir = tmp_path / "out"
    args = [*command, spec] + ([] if command == ("rio", "conditions") else ["--out", out_dir])
    line = assert_bad_input(run_cli(*args), field, out_dir)
    assert str(spec) in line


@pytest.mark.parametrize("key, value, field", [
    ("plant.d", 258.0, "[plant].d"),  # the fastest rate 139 omega_d > 81.5 omega_d
    ("rio.varpi", 120.0, "[rio].varpi"),
])
def test_rio_design_too_fast_for_rk4_is_refused_by_name(run_cli, tmp_path, key, value, field):
    """Within the spec ranges, but faster than 256 RK4 steps per period resolve (docs/spec.md)."""
    base = "physical_load" if key == "plant.d" else "thesis_sec26"
    spec = tmp_path / "fast.toml"
    spec.write_text(to_toml(with_value(example(base), key, value)))
    line = assert_bad_input(run_cli("rio", "design", spec, "--out", tmp_path / "out"), field, tmp_path / "out")
    assert "fastest rate" in line and "RK4" in line
    line = assert_bad_input(run_cli("rio", "sweep", spec, "--h", "0.05:0.2:3", "--out", tmp_path / "s"), field,
                            tmp_path / "s")


def test_rio_design_kappa_unresolved_is_refused_by_name(run_cli, tmp_path):
    """h a = 100 at the target: psi saturates so deeply that kappa (and g of (11a)) is not resolved."""
    spec = tmp_path / "sat.toml"
    spec.write_text(to_toml(with_value(example("thesis_sec26"), "target.amplitude", 1e3)))
    line = assert_bad_input(run_cli("rio", "design", spec, "--out", tmp_path / "out"), "[rio].h", tmp_path / "out")
    assert "kappa" in line


def test_rio_grid_skips_points_too_fast_for_rk4():
    """A grid point beyond the RK4 rate is grey (not computed), not a crash."""
    import numpy as np

    from cpgdesign.design.rio.grid import floquet_region
    from cpgdesign.design.spec.parse import parse_spec

    spec = parse_spec(with_value(example("thesis_sec26"), "plant.k", 400.0))  # varpi axis up to 10 omega_n = 200
    grid = floquet_region(spec, [0.1], n_varpi=5, n_r=5)
    assert 0 < grid.too_fast < grid.floquet_max.size and grid.failures >= grid.too_fast
    assert int(np.isnan(grid.floquet_max).sum()) >= grid.too_fast


def test_every_bundled_example_and_test_spec_is_inside_the_ranges():
    for path in sorted(EXAMPLES.glob("*.toml")):
        load_spec(path)
    for path in sorted((ROOT / "tests").rglob("*.py")):  # every spec text of the tests that is a full spec
        for text in re.findall(r'"""(\s*name = "[^"]*".*?)"""', path.read_text(), flags=re.S):
            if "{" in text:
                continue  # a template
            try:
                data = tomllib.loads(text)
            except tomllib.TOMLDecodeError:
                continue
            try:
                load_spec_text(data)
            except SpecError as exc:
                assert "Numeric ranges" not in str(exc) and "in magnitude" not in str(exc), (path.name, str(exc))


def load_spec_text(data: dict):
    from cpgdesign.design.spec.parse import parse_spec

    return parse_spec(data)


# --------------------------------------------------------------------------- integers and nesting


def _physical_load_text() -> str:
    return (EXAMPLES / "physical_load.toml").read_text()


@pytest.mark.parametrize("replacement, what", [
    ("9" * 400, "an integer of 400 digits"),
    ("9" * 5000, "thousands of digits"),
    ("[" * 5000 + "]" * 5000, "nested more than 16 deep"),
    ("[" * 20 + "]" * 20, "nested more than 16 deep"),
])
def test_toml_huge_integer_or_deep_nesting_is_exit_2_naming_file_and_key(run_cli, tmp_path, replacement, what):
    spec = tmp_path / "spec.toml"
    spec.write_text(_physical_load_text().replace("d = 25.8", f"d = {replacement}"))
    line = assert_bad_input(run_cli("region", spec, "--out", tmp_path / "out"), "[plant].d", tmp_path / "out")
    assert str(spec) in line and what in line


def _design_text() -> str:
    return (ROOT / "generated" / "physical_load" / "design.json").read_text()


@pytest.mark.parametrize("replacement, what, key", [
    ("9" * 400, "an integer of 400 digits", "params.g"),
    ("9" * 5000, "thousands of digits", "key g"),
    ("[" * 5000 + "]" * 5000, "nested more than 32 deep", "params.g"),
])
def test_json_huge_integer_or_deep_nesting_is_exit_2_naming_file_and_key(run_cli, tmp_path, replacement, what, key):
    text = re.sub(r'"g": [^,\n]*', '"g": ' + replacement, _design_text(), count=1)
    design = tmp_path / "design.json"
    design.write_text(text)
    line = assert_bad_input(run_cli("codegen", design, "--out", tmp_path / "out"), key, tmp_path / "out")
    assert str(design) in line and what in line


def test_manifest_deep_nesting_is_exit_2_naming_the_file(run_cli, tmp_path):
    gendir = tmp_path / "gen"
    gendir.mkdir()
    (gendir / "manifest.json").write_text('{"name": ' + "[" * 5000 + "]" * 5000 + "}")
    line = assert_bad_input(run_cli("verify", gendir, "--out", tmp_path / "out"), "manifest.json", tmp_path / "out")
    assert "nested more than" in line and "name" in line


# --------------------------------------------------------------------------- duplicate keys in JSON


@pytest.mark.parametrize("doc, opening, where, argv", [
    ("generated/physical_load/design.json", "{", "name", ("codegen", "FILE", "--out", "OUT")),
    ("generated/physical_load/design.json", '"params": {', "params.g", ("codegen", "FILE", "--out", "OUT")),
    ("generated/physical_load/design.json", "{", "name", ("rio", "robust", "FILE", "--out", "OUT")),
    ("generated/physical_load/double/manifest.json", "{", "name", ("verify", "GENDIR", "--out", "OUT")),
], ids=["design-name-codegen", "design-params.g-codegen", "design-name-robust", "manifest-name-verify"])
def test_a_duplicate_json_key_is_exit_2_naming_file_and_key(run_cli, tmp_path, doc, opening, where, argv):
    """Two "name" keys (or two "g" in params): the last one won silently; now refused (tests/cli/fuzz_documents_test.py
    writes any key of any object twice)."""
    import shutil

    src = ROOT / doc
    gendir = tmp_path / "gen"
    shutil.copytree(src.parent, gendir)
    path = gendir / src.name
    text = src.read_text()
    assert opening in text
    key = where.split(".")[-1]
    path.write_text(text.replace(opening, f'{opening}"{key}": "a value that must not win", ', 1))
    out = tmp_path / "out"
    args = [path if a == "FILE" else gendir if a == "GENDIR" else out if a == "OUT" else a for a in argv]
    line = assert_bad_input(run_cli(*args), f"{where}: the key appears twice", out)
    assert str(path) in line


# --------------------------------------------------------------------------- grid sizes


@pytest.mark.parametrize("args, field", [
    (("region", "SPEC", "--n", "100000000"), "--n"),
    (("region", "SPEC", "--n", "302"), "--n"),
    (("rio", "grid", "SPEC", "--n", "101"), "--n"),
    (("rio", "grid", "SPEC", "--h", ",".join(["0.1"] * 11)), "--h"),
    (("rio", "sweep", "SPEC", "--h", "0.01:1:10001"), "--h"),
    (("rio", "sweep", "SPEC", "--h", "0.01:1:" + "9" * 5000), "--h"),
])
def test_grid_sizes_have_documented_maxima(run_cli, tmp_path, args, field):
    import time

    t0 = time.monotonic()
    argv = [EXAMPLES / "physical_load.toml" if a == "SPEC" else a for a in args]
    assert_bad_input(run_cli(*argv, "--out", tmp_path / "out"), field, tmp_path / "out")
    assert time.monotonic() - t0 < 5, "refused at once"


def test_grid_maxima_are_in_the_help():
    from cpgdesign.cli.main import GRID_N_MAX, REGION_N_MAX, SWEEP_N_MAX

    for argv, needle in ((["region", "--help"], f"50..{REGION_N_MAX}"), (["rio", "grid", "--help"], f"5..{GRID_N_MAX}"),
                         (["rio", "sweep", "--help"], f"N <= {SWEEP_N_MAX}")):
        out = io.StringIO()
        with redirect_stdout(out), pytest.raises(SystemExit):
            main(argv)
        assert needle in out.getvalue(), argv


# --------------------------------------------------------------------------- arrays over the DOF


def _two_dof(amplitude, phase=None) -> dict:
    data = example("two_dof_rayleigh")
    data["target"]["amplitude"] = amplitude
    if phase is None:
        data["target"].pop("phase")
    else:
        data["target"]["phase"] = phase
    return data


@pytest.mark.parametrize("amplitude, phase, field", [
    ([0.3], None, "[target].amplitude"),
    ([0.3, 0.2, 0.1], None, "[target].amplitude"),
    ([0.3, 0.2], [0.5], "[target].phase"),
])
def test_one_entry_array_is_not_stretched_over_the_dof(run_cli, tmp_path, amplitude, phase, field):
    spec = tmp_path / "two.toml"
    spec.write_text(to_toml(_two_dof(amplitude, phase)))
    line = assert_bad_input(run_cli("rio", "design", spec, "--out", tmp_path / "out"), field, tmp_path / "out")
    assert "entries" in line


def test_number_applied_to_every_dof_is_a_note(tmp_path):
    path = tmp_path / "two.toml"
    path.write_text(to_toml(_two_dof(0.3, 0.5)))
    spec = load_spec(path)
    assert list(spec.target.amplitude) == [0.3, 0.3] and list(spec.target.phase) == [0.5, 0.5]
    notes = "\n".join(spec.notes)
    for key in ("[target].amplitude", "[target].phase", "[rio].delta", "[rio].varpi"):
        assert f"{path}: {key}: the number" in notes, notes
    assert load_spec(EXAMPLES / "physical_load.toml").notes == ()


def test_notes_are_printed_after_success_and_not_on_bad_input(run_cli, monkeypatch):
    import dataclasses

    import cpgdesign.cli.commands.region as region
    from cpgdesign.design.spec import parse

    real = parse.load_spec
    monkeypatch.setattr(parse, "load_spec", lambda p: dataclasses.replace(real(p), notes=("x.toml: [k]: a note",)))
    monkeypatch.setattr(region, "run_conditions", lambda spec, latex=False, log=None: 0)
    res = run_cli("rio", "conditions", EXAMPLES / "physical_load.toml")
    assert res.status == 0 and res.err.strip() == "cpgdesign: note: x.toml: [k]: a note"

    def bad(spec, latex=False, log=None):
        raise SpecError("x.toml: [rio].delta: bad")

    monkeypatch.setattr(region, "run_conditions", bad)
    assert_bad_input(run_cli("rio", "conditions", EXAMPLES / "physical_load.toml"), "x.toml: [rio].delta: bad")


# --------------------------------------------------------------------------- what the libraries print


def test_casadi_and_c_level_output_is_captured(run_cli, monkeypatch, capfd):
    """CasADi prints through sys.stderr from its own wrapper, C code straight to the descriptors:
    neither reaches the terminal, and a failure is one line."""
    import casadi as ca

    import cpgdesign.cli.commands.region as region

    x = ca.SX.sym("x")
    solver = ca.rootfinder("noisy", "newton", ca.Function("g", [x], [ca.sqrt(x) - 2]),
                           {"error_on_fail": False})

    def noisy(spec, latex=False, log=None):
        for _ in range(3):
            solver(-1.0)  # NaN Jacobian: CasADi warns
        os.write(2, b"native line on fd 2\n")
        os.write(1, b"native line on fd 1\n")
        raise SpecError(f"{spec.source}: [rio].delta: refused")

    monkeypatch.setattr(region, "run_conditions", noisy)
    res = run_cli("rio", "conditions", EXAMPLES / "physical_load.toml")
    captured = capfd.readouterr()
    assert_bad_input(res, "[rio].delta: refused")
    assert "CasADi" not in res.err + res.out and "native line" not in captured.out + captured.err


def test_internal_error_message_is_one_line(run_cli, monkeypatch):
    import cpgdesign.cli.commands.region as region

    def boom(spec, latex=False, log=None):
        raise RuntimeError("Error in Function::call for 'x'\n.../casadi/core/x.cpp:1: first\n.../y.cpp:2: second")

    monkeypatch.setattr(region, "run_conditions", boom)
    res = run_cli("rio", "conditions", EXAMPLES / "physical_load.toml")
    assert res.status == 1 and len(res.err.strip().splitlines()) == 1 and "second" in res.err


# --------------------------------------------------------------------------- identify CSVs


def test_csv_byte_order_mark_is_not_part_of_the_first_column(tmp_path):
    from cpgdesign.design.identify.signals import read_csv

    path = tmp_path / "bom.csv"
    rows = "\n".join(f"{0.01 * i},{i},{i},{i}" for i in range(30))
    path.write_bytes("\ufefft,z,z_d,v\n".encode("utf-8") + rows.encode())
    cols = read_csv(path, ("t", "z", "z_d", "v"))
    assert cols["t"][1] == 0.01 and cols["v"][29] == 29.0


def test_csv_messages_print_plain_numbers(run_cli, tmp_path):
    path = tmp_path / "back.csv"
    rows = [f"{0.5 * i if i != 10 else 50.0},0,0,0" for i in range(30)]
    rows[11] = "50.0,0,0,0"
    path.write_text("t,z,z_d,v\n" + "\n".join(rows) + "\n")
    line = assert_bad_input(run_cli("identify", "human", path, "--out", tmp_path / "out"), "column 't'",
                            tmp_path / "out")
    assert "t = 50.0 after 50.0" in line


def test_identify_outputs_take_no_name():
    """human.toml and plant.toml are tables to paste into a spec: no name enters them (the spec's
    name rule, name_problem, applies where the spec is written)."""
    import inspect

    from cpgdesign.design.identify import human, plant

    for fn in (human.human_toml, plant.plant_toml):
        assert "name =" not in inspect.getsource(fn)


# --------------------------------------------------------------------------- the property test

SPECS = {p.name: tomllib.loads(p.read_text()) for p in sorted(EXAMPLES.glob("*.toml"))}

_FLOATS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e308, -1e308, 5e-324, 1e-12, 1e12, 1e13, 1.0, -1.0]),
    st.floats(min_value=-1e6, max_value=1e6),
)
_OTHER = st.one_of(
    st.text(max_size=8), st.booleans(), st.integers(min_value=-10**30, max_value=10**30),
    st.just(10**400), st.just(Literal("9" * 5000)), st.just([]), st.just({}), st.just([[1.0, 2.0], [3.0]]),
    st.just({"m": 1.0}), st.just([1.0, float("nan")]), st.just(Literal("[" * 3000 + "]" * 3000)),
)
_KEYS = st.one_of(st.sampled_from(["extra", "M", "mu", "h", "x0", "name", "plant", "t", "amplitude"]),
                  st.from_regex(r"[a-z_]{1,6}", fullmatch=True))


def _paths(data, prefix=()):
    """Every (path, value) in a spec document: tables and leaves, list entries included."""
    out = []
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for k, v in items:
        out.append(((*prefix, k), v))
        if isinstance(v, (dict, list)) and not isinstance(v, Literal):
            out += _paths(v, (*prefix, k))
    return out


def _set(data, path, value):
    node = data
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value


def _drop(data, path):
    node = data
    for k in path[:-1]:
        node = node[k]
    if isinstance(node, dict):
        del node[path[-1]]
    else:
        node.pop(path[-1])


@st.composite
def mutated_specs(draw, scale_only: bool = False):
    """A bundled spec with 1 or 2 mutations; ``scale_only``: numbers of a 1-DOF RIO example times +-10^k."""
    # The 1-DOF RIO examples run both commands to the end; the others exercise the parser.
    rio = ["physical_load.toml", "thesis_sec26.toml"]
    name = draw(st.sampled_from(rio if scale_only else rio * 3 + sorted(SPECS)))
    data = json.loads(json.dumps(SPECS[name]))
    for _ in range(draw(st.integers(min_value=1, max_value=2))):
        paths = _paths(data)
        kinds = ["scale"] if scale_only else ["scale", "scale", "scale", "number", "number", "type", "drop", "add"]
        kind = draw(st.sampled_from(kinds))
        numbers = [p for p, v in paths if isinstance(v, (int, float)) and not isinstance(v, bool)]
        if kind == "scale" and numbers:  # the same number times 10^k, any sign: mostly still a spec
            path = draw(st.sampled_from(numbers))
            node = data
            for k in path:
                node = node[k]
            exponent = draw(st.one_of(st.integers(min_value=-4, max_value=4), st.integers(min_value=-16, max_value=16)))
            factor = draw(st.sampled_from([1.0, 1.0, -1.0])) * 10.0 ** exponent
            try:
                value = float(node) if node != 0 else 1.0
            except OverflowError:  # an integer of hundreds of digits put there by the first mutation
                value = 1e308
            _set(data, path, value * factor)
        elif kind == "number" and numbers:
            _set(data, draw(st.sampled_from(numbers)), draw(_FLOATS))
        elif kind == "type" and paths:
            _set(data, draw(st.sampled_from([p for p, _ in paths])), copy.deepcopy(draw(_OTHER)))
        elif kind == "drop" and paths:
            _drop(data, draw(st.sampled_from([p for p, _ in paths])))
        elif kind == "add":
            tables = [()] + [p for p, v in paths if isinstance(v, dict)]
            path = draw(st.sampled_from(tables))
            node = data
            for k in path:
                node = node[k]
            node[draw(_KEYS)] = copy.deepcopy(draw(st.one_of(_FLOATS, _OTHER)))
    return name, data


def _check_run(args, out_dir: Path | None):
    status, out, err = run(*args)
    text = out + err
    assert status in (0, 2, 3), (args, status, err[-3000:])
    assert "Traceback" not in text and "np.float" not in text, err[-3000:]
    if status == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("cpgdesign: error: "), err[-3000:]
        if out_dir is not None:
            assert not out_dir.exists(), "nothing may be written for bad input"


def _run_both(case) -> None:
    name, data = case
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / name
        spec.write_text(to_toml(data), encoding="utf-8", errors="surrogatepass")
        _check_run(["rio", "conditions", spec], None)
        out_dir = Path(tmp) / "out"
        _check_run(["region", spec, "--n", "50", "--out", out_dir], out_dir)


@settings(max_examples=120, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutated_specs())
def test_mutated_bundled_specs_never_give_a_traceback(case):
    """Any number replaced by any float, values of another type, keys dropped or added (~25 s)."""
    _run_both(case)


@settings(max_examples=25, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_specs(scale_only=True))
def test_rescaled_rio_specs_run_or_are_refused_by_name(case):
    """Numbers of the 1-DOF RIO examples times +-10^k: mostly specs that run both commands (~20 s)."""
    _run_both(case)


# --------------------------------------------------------------------------- codegen --soft-start

def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


#: What --soft-start refuses: not a number, not finite, or outside 0..1000 design periods (codegen/settings.py).
_BAD_SOFT_START = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).filter(lambda v: not 0 <= v <= 1000),
    st.sampled_from([-1e-300, 1000.0000001, 1e308, -0.5]),
    st.text(min_size=1, max_size=8).filter(lambda s: not _is_float(s)),
)


@settings(max_examples=40, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(_BAD_SOFT_START)
def test_bad_soft_start_is_exit_2_one_line_naming_the_option(value):
    from cpgdesign.codegen.regenerate import GENERATED

    out = Path(tempfile.mkdtemp()) / "out"
    status, _, err = run("codegen", GENERATED / "physical_load" / "design.json", f"--soft-start={value}", "--out", out)
    lines = err.strip().splitlines()
    assert status == 2 and len(lines) == 1 and "--soft-start" in lines[0], err[-2000:]
    assert "Traceback" not in err and not out.exists()


# --------------------------------------------------------------------------- codegen: the sensor options (issue 20)
#: What each option refuses (codegen/settings.py, codegen/discrete.py): --sensor-noise not a number, not finite
#: or negative; --stuck-limit not an integer or outside 0..2**30; --fault-ramp not > 0 or beyond 2**30 samples;
#: --offset-max like --sensor-noise; --offset-time not > 0 or beyond 2**30 samples.
_BAD_SENSOR_OPTIONS = st.one_of(
    st.tuples(st.just("--sensor-noise"), st.one_of(
        st.floats(allow_nan=True, allow_infinity=True).filter(lambda v: not (math.isfinite(v) and v >= 0)).map(repr),
        st.text(min_size=1, max_size=8).filter(lambda s: not _is_float(s) and "," not in s))),
    st.tuples(st.just("--stuck-limit"), st.one_of(
        st.integers().filter(lambda n: not 0 <= n <= 2**30).map(str),
        st.floats(allow_nan=False, allow_infinity=False).filter(lambda v: v != int(v)).map(repr))),
    st.tuples(st.sampled_from(["--fault-ramp", "--offset-time"]), st.one_of(
        st.floats(min_value=1.1e6, max_value=1e300).map(repr),
        st.floats(max_value=0.0).map(repr))),
    st.tuples(st.just("--offset-max"), st.one_of(
        st.floats(allow_nan=True, allow_infinity=True).filter(lambda v: not (math.isfinite(v) and v >= 0)).map(repr),
        st.text(min_size=1, max_size=8).filter(lambda s: not _is_float(s) and "," not in s))),
)


@settings(max_examples=40, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(_BAD_SENSOR_OPTIONS)
def test_bad_sensor_options_are_exit_2_one_line_naming_the_option(option_value):
    from cpgdesign.codegen.regenerate import GENERATED

    option, value = option_value
    out = Path(tempfile.mkdtemp()) / "out"
    status, _, err = run("codegen", GENERATED / "physical_load" / "design.json", f"{option}={value}", "--out", out)
    lines = err.strip().splitlines()
    assert status == 2 and len(lines) == 1 and option in lines[0], (option, value, err[-2000:])
    assert "Traceback" not in err and not out.exists()


# --------------------------------------------------------------------------- --out

#: The commands run on a bad --out (each refuses it before any work, the atlas store included).
_OUT_COMMANDS = [("region", EXAMPLES / "physical_load.toml", "--n", "50"),
                 ("rio", "atlas", EXAMPLES / "physical_load.toml", "--varpi=1:10:3", "--r=0.5:2:3", "--h=0.1:0.2:2",
                  "--mu=1.001:1.01:2", "--workers", "1"),
                 ("codegen", ROOT / "generated" / "physical_load" / "design.json")]


def _listing(d: Path) -> list:
    return sorted(str(p.relative_to(d)) for p in d.rglob("*"))


@pytest.mark.parametrize("command", _OUT_COMMANDS, ids=["region", "rio-atlas", "codegen"])
@pytest.mark.parametrize("out, what", [("", "is empty"), ("x" * 256, "longer than the file-name limit of 255"),
                                       ("x" * 240, "at most 239"), ("a/" + "é" * 128 + "/b", "256 bytes")],
                         ids=["empty", "256-chars", "240-chars", "256-bytes-inside"])
def test_a_bad_out_is_exit_2_naming_it_and_writes_nothing(run_cli, tmp_path, monkeypatch, command, out, what):
    monkeypatch.chdir(tmp_path)  # "" was the default directory out/<name> of the working directory
    line = assert_bad_input(run_cli(*command, "--out", out), "--out")
    assert what in line and os.listdir(tmp_path) == []


@pytest.mark.parametrize("command", _OUT_COMMANDS, ids=["region", "rio-atlas", "codegen"])
@pytest.mark.parametrize("inside", ["", "new"])
def test_an_out_inside_the_toolkits_package_is_exit_2_and_writes_nothing(run_cli, command, inside):
    from cpgdesign.cli.staging import PACKAGES, _package_dirs

    assert len(_package_dirs()) == len(PACKAGES)
    before = _listing(EXAMPLES.parent)
    line = assert_bad_input(run_cli(*command, "--out", EXAMPLES / inside), "--out")
    assert "inside the toolkit's own package directory" in line and _listing(EXAMPLES.parent) == before


def test_the_default_out_inside_the_package_is_refused(run_cli, monkeypatch):
    """Run from inside the package, out/<name> would be in it: refused as an --out is."""
    monkeypatch.chdir(EXAMPLES)
    before = _listing(EXAMPLES.parent)
    assert_bad_input(run_cli("region", "physical_load.toml", "--n", "50"), "--out")
    assert _listing(EXAMPLES.parent) == before


@settings(max_examples=150, deadline=None, database=None)
@given(st.lists(st.text(alphabet=st.sampled_from("aé\u4e2d-"), min_size=1, max_size=300), min_size=1, max_size=3))
def test_check_target_refuses_names_beyond_the_limits_by_name(parts):
    """Any path under a temporary directory: refused (one line naming --out) exactly when a component is over
    255 bytes or the last one over 239 (its stage directory adds 16)."""
    from cpgdesign.cli.staging import NAME_MAX, STAGE_EXTRA, check_target

    sizes = [len(p.encode()) for p in parts]
    too_long = max(sizes) > NAME_MAX or sizes[-1] > NAME_MAX - STAGE_EXTRA
    out = Path(tempfile.gettempdir()) / "cpgdesign-no-such-dir" / Path(*parts)
    try:
        check_target(out)
    except SpecError as exc:
        assert too_long and str(exc).startswith("--out ") and "\n" not in str(exc), str(exc)
    else:
        assert not too_long, sizes


def test_an_out_of_239_bytes_is_written(run_cli, tmp_path):
    """The longest name check_target takes: its stage directory is 255 bytes and works."""
    out = tmp_path / ("x" * 239)
    res = run_cli("region", EXAMPLES / "physical_load.toml", "--n", "50", "--out", out)
    assert res.status == 0, res.err
    assert (out / "region.csv").is_file() and [p.name for p in tmp_path.iterdir()] == [out.name]


# --------------------------------------------------------------------------- a stdout that cannot be written


def _cli_process(args, **kw):
    """``python -m cpgdesign.cli.main ARGS`` (the console script's entry) as a child process."""
    return subprocess.run([sys.executable, "-m", "cpgdesign.cli.main", *map(str, args)], stderr=subprocess.PIPE,
                          text=True, timeout=300, **kw)


def _closed_pipe():
    r, w = os.pipe()
    os.close(r)  # every write to w is EPIPE
    return w


@pytest.mark.parametrize("args", [("rio", "conditions", EXAMPLES / "physical_load.toml"), ("schema", "design"),
                                  ("--help",)], ids=["rio-conditions", "schema", "help"])
@pytest.mark.parametrize("stdout, problem", [("/dev/full", "No space left on device"), ("closed", "it is closed"),
                                             ("broken-pipe", "Broken pipe")])
def test_a_full_or_closed_stdout_is_exit_2_in_one_line(args, stdout, problem):
    """Was exit 120 (Python's failed flush at exit) or 1 (internal error) with two lines."""
    if stdout == "/dev/full":
        with open("/dev/full", "w") as full:
            proc = _cli_process(args, stdout=full)
    elif stdout == "closed":
        proc = _cli_process(args, stdout=subprocess.DEVNULL, preexec_fn=lambda: os.close(1))
    else:
        w = _closed_pipe()
        try:
            proc = _cli_process(args, stdout=w)
        finally:
            os.close(w)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert proc.stderr.splitlines() == [f"cpgdesign: error: cannot write to stdout: {problem}"], proc.stderr


@pytest.mark.parametrize("stdout, problem", [("/dev/full", "No space left on device"), ("closed", "it is closed")])
def test_a_command_that_writes_files_and_then_cannot_print_writes_nothing(tmp_path, stdout, problem):
    out = tmp_path / "out"
    args = ["region", EXAMPLES / "physical_load.toml", "--n", "50", "--out", out]
    if stdout == "closed":
        proc = _cli_process(args, stdout=subprocess.DEVNULL, preexec_fn=lambda: os.close(1))
    else:
        with open("/dev/full", "w") as full:
            proc = _cli_process(args, stdout=full)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines() == [f"cpgdesign: error: cannot write to stdout: {problem}"]
    assert not out.exists()


class _FailingStdout(io.StringIO):
    """A stdout whose ``fail_at``-th write (0-based) and every later one fails with ``error``."""

    def __init__(self, fail_at: int, error: BaseException):
        super().__init__()
        self.fail_at, self.error, self.writes, self.failed = fail_at, error, 0, False

    def write(self, text):
        if self.writes >= self.fail_at:
            self.failed = True
            raise self.error
        self.writes += 1
        return super().write(text)


_STDOUT_COMMANDS = [("rio", "conditions", EXAMPLES / "physical_load.toml"),
                    ("rio", "conditions", EXAMPLES / "thesis_sec26.toml", "--latex"),
                    ("schema", "design"), ("schema", "manifest"), ("schema", "verify"), ("schema", "robust"),
                    ("--version",), ("rio", "--help"), ("codegen", "--help")]
_STDOUT_ERRORS = st.sampled_from([OSError(28, "No space left on device"), BrokenPipeError(32, "Broken pipe"),
                                  OSError(5, "Input/output error"), ValueError("I/O operation on closed file.")])


@settings(max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(_STDOUT_COMMANDS), st.integers(min_value=0, max_value=40), _STDOUT_ERRORS)
def test_whichever_write_to_stdout_fails_the_command_is_exit_2_in_one_line(args, fail_at, error):
    """Any command that prints, any of its writes failing, any error: exit 2 and one line on stderr."""
    stdout, err = _FailingStdout(fail_at, error), io.StringIO()
    with redirect_stdout(stdout), redirect_stderr(err):
        try:
            status = main([str(a) for a in args])
        except SystemExit as exc:  # --help, --version printed in full
            status = exc.code
    if stdout.failed:
        problem = error.strerror if isinstance(error, OSError) else str(error)
        assert status == 2 and err.getvalue().splitlines() == [f"cpgdesign: error: cannot write to stdout: {problem}"]
    else:
        assert status == 0 and err.getvalue() == "", err.getvalue()


def test_an_entrainment_aho_without_its_amplitude_is_exit_2_naming_it(run_cli, tmp_path):
    """Found by the fuzz of edited design.json files: ``params.amplitude: null`` in an entrainment design
    (alpha of (3.21), optional only in oscillator mode) was an internal error (TypeError) in codegen's early
    sample-time check; every command that reads the design refuses it by name."""
    doc = json.loads((ROOT / "generated" / "thesis_fig33" / "design.json").read_text())
    doc["params"]["amplitude"] = None
    path = tmp_path / "design.json"
    path.write_text(json.dumps(doc))
    assert_bad_input(run_cli("codegen", path, "--out", tmp_path / "c"), "params.amplitude", tmp_path / "c")
