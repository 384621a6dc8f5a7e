"""Property-based fuzzing of what users hand the toolkit: design.json, manifest.json, identify CSVs, spec TOML.

The property (docs/commands.md, exit codes): whatever the edit, a command exits 0, 2 or 3; exit 2 is
exactly one line on stderr; never a traceback; nothing is written into ``--out`` on exit 2.  The
library readers under the commands (``load_design``, ``read_manifest`` + the trust checks,
``load_spec``, the CSV readers) raise nothing but a one-line :class:`SpecError` on bad input.

Budget: about 2000 cases in all in CI (with tests/cli/bad_input_test.py's spec cases); the expensive full
command runs (codegen re-certifies, verify co-simulates) take the smaller shares.
"""

from __future__ import annotations

import copy
import json
import math
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cpgdesign.design.documents import load_design
from cpgdesign.design.errors import SpecError

ROOT = Path(__file__).resolve().parents[2]
GENERATED = ROOT / "generated"
EXAMPLES = ROOT / "design" / "spec" / "examples"

_NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30),
                     st.sampled_from([0, -1, 1e-300, 1e300, 2**63, -0.0]))
_VALUES = st.recursive(st.none() | st.booleans() | _NUMBERS | st.text(max_size=6),
                       lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=4), c, max_size=3),
                       max_leaves=5)
_FAST = settings(deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow,
                                                                        HealthCheck.function_scoped_fixture])


def _paths(v, where=()):
    """Every path into a JSON value (containers too: replacing a whole object is an edit)."""
    yield where
    if isinstance(v, dict):
        for k, x in v.items():
            yield from _paths(x, (*where, k))
    elif isinstance(v, list):
        for i, x in enumerate(v):
            yield from _paths(x, (*where, i))


@st.composite
def _edited(draw, doc):
    """``doc`` with one to three edits: a value replaced, a key dropped, or a key added."""
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(doc) if p]
        if not paths:
            break
        where = draw(st.sampled_from(paths))
        parent = doc
        for k in where[:-1]:
            parent = parent[k]
        action = draw(st.sampled_from(["replace", "replace", "drop", "add", "scale"]))
        if action == "drop" and isinstance(parent, dict):
            del parent[where[-1]]
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=6))] = draw(_VALUES)
        elif action == "scale" and isinstance(parent[where[-1]], (int, float)) \
                and not isinstance(parent[where[-1]], bool):
            parent[where[-1]] = parent[where[-1]] * draw(st.sampled_from([-1, 0, 1e-9, 1.0000001, 2, 1e9]))
        else:
            parent[where[-1]] = draw(_VALUES)
    return doc


def _dump(doc) -> str:
    """JSON text; Python writes non-finite floats as NaN/Infinity tokens, which are part of the fuzz."""
    return json.dumps(doc, allow_nan=True)


def _one_line_or_ok(res, out: Path) -> None:
    assert res.status in (0, 2, 3), (res.status, res.err)
    assert "Traceback" not in res.err and "Traceback" not in res.out
    if res.status == 2:
        assert len(res.err.strip().splitlines()) == 1, res.err
        assert not out.exists() or not any(out.iterdir()), "files written on exit 2"


# ----------------------------------------------------------------------------- design.json
_DESIGNS = {ex: json.loads((GENERATED / ex / "design.json").read_text())
            for ex in ("thesis_fig33", "thesis_fig34", "two_dof_rayleigh", "physical_load")}


@pytest.mark.parametrize("example", list(_DESIGNS))
@settings(_FAST, max_examples=250)
@given(data=st.data())
def test_edited_design_json_reads_or_is_one_line(tmp_path, example, data):
    """load_design on any edit: the document, or one line naming the file."""
    p = tmp_path / "design.json"
    p.write_text(_dump(data.draw(_edited(_DESIGNS[example]))))
    try:
        load_design(p)
    except SpecError as exc:
        assert str(exc).startswith(f"{p}: ") and "\n" not in str(exc)


@pytest.mark.parametrize("example", ["thesis_fig33", "thesis_fig34"])
@settings(_FAST, max_examples=120)
@given(data=st.data())
def test_codegen_on_an_edited_design_exits_0_2_or_3(run_cli, tmp_path_factory, example, data):
    """`cpgdesign codegen` (which re-certifies the design) on any edit of an AHO design.json (cheap to
    re-certify); the RIO designs' edits are covered by the reader test above and by tests/verification/trust_chain_test.py."""
    work = tmp_path_factory.mktemp("cg")
    p = work / "design.json"
    p.write_text(_dump(data.draw(_edited(_DESIGNS[example]))))
    out = work / "out"
    _one_line_or_ok(run_cli("codegen", p, "--out", out), out)


# ----------------------------------------------------------------------------- a key written twice
def _dump_duplicating(v, target: tuple, key: str, extra, where: tuple = ()) -> str:
    """JSON text of ``v`` in which the object at path ``target`` has ``key`` twice: first ``extra``, then its own."""
    if isinstance(v, dict):
        items = [f"{json.dumps(k)}: {_dump_duplicating(x, target, key, extra, (*where, k))}" for k, x in v.items()]
        if where == target:
            items.insert(0, f"{json.dumps(key)}: {json.dumps(extra)}")
        return "{" + ", ".join(items) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(_dump_duplicating(x, target, key, extra, (*where, i)) for i, x in enumerate(v)) + "]"
    return json.dumps(v)


def _at(v, where: tuple):
    for k in where:
        v = v[k]
    return v


_TWICE = {"design": GENERATED / "physical_load" / "design.json",
          "modal design": GENERATED / "two_dof_rayleigh" / "design.json",
          "manifest": GENERATED / "thesis_fig33" / "float" / "manifest.json"}


@st.composite
def _key_twice(draw):
    """A design.json or manifest.json with one key of one of its objects written twice (even with its own value)."""
    kind = draw(st.sampled_from(sorted(_TWICE)))
    doc = json.loads(_TWICE[kind].read_text())
    target = draw(st.sampled_from([p for p in _paths(doc) if isinstance(_at(doc, p), dict) and _at(doc, p)]))
    key = draw(st.sampled_from(sorted(_at(doc, target))))
    extra = draw(st.one_of(st.just(_at(doc, target)[key]), st.none(), st.integers(), st.text(max_size=5)))
    return kind, target, key, _dump_duplicating(doc, target, key, extra)


@settings(_FAST, max_examples=150)
@given(_key_twice())
def test_any_key_written_twice_is_refused_naming_its_path(case):
    """Any object of the document, any of its keys twice: one line naming the file and the key's path (Python's
    json kept the last one silently)."""
    import tempfile

    from cpgdesign.design.documents import ManifestDocument
    from cpgdesign.design.documents.base import _path

    kind, target, key, text = case
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / _TWICE[kind].name
        path.write_text(text)
        with pytest.raises(SpecError) as err:
            (ManifestDocument.read if kind == "manifest" else load_design)(path)
    assert str(err.value) == (f"{path}: {_path([*target, key])}: the key appears twice in one object; remove one "
                              "(JSON readers differ on which counts)"), str(err.value)


# ----------------------------------------------------------------------------- manifest.json
_GENDIR = GENERATED / "thesis_sec26" / "double"
_MANIFEST = json.loads((_GENDIR / "manifest.json").read_text())


@settings(_FAST, max_examples=500)
@given(data=st.data())
def test_edited_manifest_is_read_and_checked_or_one_line(tmp_path_factory, data):
    """What verify does before building: read the manifest, check every sha256 and the header against it."""
    from cpgdesign.verification.build import read_manifest
    from cpgdesign.verification.trust import check_generated

    work = tmp_path_factory.mktemp("m")
    gd = work / "gen"
    shutil.copytree(_GENDIR, gd)
    (gd / "manifest.json").write_text(_dump(data.draw(_edited(_MANIFEST))))
    try:
        check_generated(read_manifest(gd))
    except SpecError as exc:
        assert "\n" not in str(exc), str(exc)


_ENVELOPE_LEAVES = [p for p in _paths(_MANIFEST["envelope"]) if p and p[0] != "given"
                    and isinstance(_MANIFEST["envelope"][p[0]] if len(p) == 1 else _MANIFEST["envelope"][p[0]][p[1]],
                                   (int, float))]


#: The header define of each envelope record (``{i}``: the entry's index).
_ENVELOPE_DEFINES = {"z_max": "Z_MAX_{i}", "dz_max": "DZ_MAX_{i}", "dz_noise": "DZ_NOISE_{i}", "x_max": "X_MAX_{i}",
                     "u_max": "U_MAX", "du_max": "DU_MAX", "reject_limit": "REJECT_LIMIT", "stuck_limit": "STUCK_LIMIT",
                     "stuck_force": "STUCK_FORCE", "offset_max": "OFFSET_MAX_{i}", "offset_rate": "OFFSET_RATE",
                     "fault_ramp_samples": "FAULT_RAMP", "soft_start_samples": "SOFT_START"}


@settings(_FAST, max_examples=150)
@given(where=st.sampled_from(_ENVELOPE_LEAVES), factor=st.sampled_from([-1.0, 0.0, 0.5, 0.999, 1.001, 2.0, 1e9]),
       with_define=st.booleans())
def test_an_edited_envelope_number_never_passes_the_trust_checks(tmp_path_factory, where, factor, with_define):
    """Every number of manifest.json ``envelope`` (offset_max, offset_time, offset_rate and the stuck test's
    included), scaled alone or with its header define (the header's sha256 updated), is refused in one line by
    verify's checks before a build: the define against the record, the record against codegen's derivation."""
    import hashlib
    import re

    from cpgdesign.design.documents import load_design
    from cpgdesign.verification.build import read_manifest
    from cpgdesign.verification.trust import check_generated
    from cpgdesign.verification.trust_envelope import check_envelope_derivation, check_records

    doc = copy.deepcopy(_MANIFEST)
    parent = doc["envelope"] if len(where) == 1 else doc["envelope"][where[0]]
    old = parent[where[-1]]
    new = old * factor
    if isinstance(old, int) and not isinstance(old, bool):
        new = int(round(new))
    if new == old:
        return
    parent[where[-1]] = new
    gd = tmp_path_factory.mktemp("e") / "gen"
    shutil.copytree(_GENDIR, gd)
    define = _ENVELOPE_DEFINES.get(where[0])
    if with_define and define is not None:
        h = gd / "thesis_sec26.h"
        key = "THESIS_SEC26_" + define.format(i=where[-1])
        text, n = re.subn(rf"#define {key} \S+", f"#define {key} {new!r}", h.read_text(), count=1)
        assert n == 1, key
        h.write_text(text)
        doc["files"]["thesis_sec26.h"] = hashlib.sha256(h.read_bytes()).hexdigest()
    (gd / "manifest.json").write_text(_dump(doc))
    with pytest.raises(SpecError) as err:
        m = read_manifest(gd)
        check_records(m, check_generated(m))
        check_envelope_derivation(m, load_design(gd / "design.json"), "design.json")
    assert "\n" not in str(err.value), str(err.value)


@settings(_FAST, max_examples=12)
@given(data=st.data())
def test_verify_on_an_edited_manifest_exits_0_2_or_3(run_cli, tmp_path_factory, data):
    """The whole `cpgdesign verify` on a few edits (each consistent edit runs the co-simulation)."""
    work = tmp_path_factory.mktemp("v")
    gd = work / "gen"
    shutil.copytree(_GENDIR, gd)
    (gd / "manifest.json").write_text(_dump(data.draw(_edited(_MANIFEST))))
    out = work / "out"
    _one_line_or_ok(run_cli("verify", gd, "--out", out), out)


# ----------------------------------------------------------------------------- identify CSVs
def _plant_csv(n: int = 400) -> list[list[str]]:
    """A chirp through m z'' + d z' = u (m = 1.18, d = 25.8: model (23)), sampled at 1 kHz, exact ZOH."""
    m, d, dt = 1.18, 25.8, 1e-3
    a = math.exp(-d / m * dt)
    rows, zdot = [["t", "u_total", "zdot"]], 0.0
    for k in range(n):
        t = k * dt
        u = math.sin(2 * math.pi * (1 + 20 * t) * t)
        rows.append([repr(t), repr(u), repr(zdot)])
        zdot = a * zdot + (1 - a) * u / d
    return rows


def _human_csv(n: int = 400) -> list[list[str]]:
    """z_d = sin(t) with the paper's physical-load human (alpha = 0, beta = -1) on z = 1.05 z_d."""
    rows = [["t", "z", "z_d", "v"]]
    for k in range(n):
        t = k * 0.01
        zd = math.sin(t)
        z = 1.05 * zd
        rows.append([repr(t), repr(z), repr(zd), repr(-(z - zd) + 0.3 * math.cos(t))])
    return rows


@st.composite
def _edited_csv(draw, rows):
    rows = [list(r) for r in rows]
    for _ in range(draw(st.integers(1, 4))):
        action = draw(st.sampled_from(["cell", "cell", "header", "drop_row", "drop_col", "short_row", "bom"]))
        i = draw(st.integers(1, len(rows) - 1)) if len(rows) > 1 else 0
        if action == "cell" and len(rows) > 1 and rows[i]:
            j = draw(st.integers(0, len(rows[i]) - 1))
            rows[i][j] = draw(st.sampled_from(["nan", "inf", "-inf", "", "x", "1e400", "1e-400", "0", "-1e308",
                                               "١", "1,5", "0x10"]))
        elif action == "header" and rows and rows[0]:
            rows[0][draw(st.integers(0, len(rows[0]) - 1))] = draw(st.text(max_size=5))
        elif action == "drop_row" and len(rows) > 1:
            del rows[i:i + draw(st.integers(1, 400))]
        elif action == "drop_col" and rows and len(rows[0]) > 1:
            j = draw(st.integers(0, len(rows[0]) - 1))
            rows = [r[:j] + r[j + 1:] for r in rows]
        elif action == "short_row" and len(rows) > 1 and rows[i]:
            rows[i] = rows[i][:-1]
        elif action == "bom" and rows and rows[0]:
            rows[0][0] = "\ufeff" + rows[0][0]
    return "\n".join(",".join(r) for r in rows) + "\n"


@pytest.mark.parametrize("kind", ["plant", "human"])
@settings(_FAST, max_examples=150)
@given(data=st.data())
def test_identify_on_an_edited_csv_exits_0_2_or_3(run_cli, tmp_path_factory, kind, data):
    work = tmp_path_factory.mktemp("id")
    p = work / f"{kind}.csv"
    p.write_text(data.draw(_edited_csv(_plant_csv() if kind == "plant" else _human_csv())), encoding="utf-8")
    out = work / "out"
    _one_line_or_ok(run_cli("identify", kind, p, "--out", out), out)


# ----------------------------------------------------------------------------- spec TOML (reader)
_SPEC_TEXTS = {p.stem: p.read_text() for p in sorted(EXAMPLES.glob("*.toml"))}


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and math.isnan(v):
            return "nan"
        if isinstance(v, float) and math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if v is None:
        return '""'
    return json.dumps(str(v))


@pytest.mark.parametrize("example", list(_SPEC_TEXTS))
@settings(_FAST, max_examples=60)
@given(data=st.data())
def test_edited_spec_loads_or_is_one_line(tmp_path, example, data):
    """load_spec on a spec with one line's value replaced (any TOML value, incl. nan/inf/huge)."""
    from cpgdesign.design.spec.parse import load_spec

    lines = _SPEC_TEXTS[example].splitlines()
    assigns = [i for i, ln in enumerate(lines) if "=" in ln and not ln.lstrip().startswith("#")]
    i = data.draw(st.sampled_from(assigns))
    key = lines[i].split("=", 1)[0]
    value = data.draw(st.one_of(_NUMBERS, st.text(max_size=4), st.booleans(),
                                st.lists(_NUMBERS, max_size=3)))
    lines[i] = f"{key}= {_toml_value(value)}"
    p = tmp_path / "spec.toml"
    p.write_text("\n".join(lines) + "\n")
    try:
        load_spec(p)
    except SpecError as exc:
        assert "\n" not in str(exc), str(exc)
