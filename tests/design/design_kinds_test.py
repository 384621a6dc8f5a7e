"""The registry of controller kinds (design/kinds.py): one place declares each kind, and every layer asks it.

* every kind declares every field, its callables resolve, its document class's ``CONTROLLER`` is its key;
* the other tables keyed by kind (design.json's classes, the manifest's enum, the verification scenarios)
  are read off the registry;
* ``controller_of``, ``recertify`` and ``sampled_world`` work through the registry on the bundled designs
  (``generated/<example>/design.json``) and give the numbers the per-kind dispatch gave before the registry
  (:data:`BEFORE`, measured with that code: the certificate agrees with the document, the same
  multipliers, the same controller and the same sampled-data world);
* no module outside design/kinds.py compares a value with a kind's name, or keeps a table keyed by kind names
  (an AST walk, and the grep of issue 21).
"""

from __future__ import annotations

import ast
import dataclasses
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cpgdesign.design.certify import recertify
from cpgdesign.design.documents import load_design
from cpgdesign.design.documents.design import DESIGN_CLASSES
from cpgdesign.design.documents.manifest import ManifestDocument
from cpgdesign.design.errors import SpecError
from cpgdesign.design.kinds import KINDS, ControllerKind, Lazy, kind_for_spec, kind_of
from cpgdesign.design.models.controller import controller_of
from cpgdesign.design.spec.parse import load_spec

ROOT = Path(__file__).resolve().parents[2]
GENERATED = ROOT / "generated"
EXAMPLES = ROOT / "design" / "spec" / "examples"
BUNDLED = sorted(p.parent.name for p in GENERATED.glob("*/design.json"))

#: Fields a kind may leave None.
OPTIONAL = {"robust_design", "format_report"}

#: What the per-kind dispatch (codegen/certify.py ``_KINDS``, codegen/sampled.py ``sampled_world``'s if-chain,
#: ``controller_of``'s if-chain) gave on the bundled designs before the registry: the certificate's verdict, its
#: numbers of conditions and checks and the recomputed largest multiplier (the full loop's for the modal RIO);
#: ``|f|``, ``|h|`` of the controller at the point of :func:`_point`; the sampled-data world's period, settling
#: periods, ``|xs0|``, ``|A|``, ``|B|`` and ``sum |reference|``.
BEFORE = {
    "physical_load": dict(ok=True, conditions=4, checks=14, floquet=0.06949484442790314, f=16.31484631701338,
                          h=114.29937308899962, period=4.0, settle=3, xs0=0.6171096028618578, A=21.903663352422313,
                          B=0.8474576271186441, reference=15.421256876702122),
    "thesis_fig33": dict(ok=True, conditions=6, checks=18, floquet=0.1598976552255272, f=2.1323056275750445,
                         h=0.019966555555555557, period=3.141592653589793, settle=4, xs0=3.605551275463989,
                         A=4.58257569495584, B=1.0, reference=None),
    "thesis_fig34": dict(ok=True, conditions=6, checks=18, floquet=0.9831343698099924, f=3.0921743870905214,
                         h=0.03525997749318851, period=2.0943951023931953, settle=4, xs0=5.0, A=24.0,
                         B=1.7320508075688772, reference=None),
    "thesis_sec26": dict(ok=True, conditions=4, checks=14, floquet=0.521458455946343, f=2.713622418665714,
                         h=8.037164942212486, period=3.141592653589793, settle=11, xs0=2.028601177488683,
                         A=10.099504938362077, B=1.0, reference=20.0),
    "two_dof_rayleigh": dict(ok=True, conditions=12, checks=33, floquet=0.8143010688678938, f=9.513604457504378,
                             h=0.4432880772274447, period=2.5132741228718345, settle=3, xs0=0.8742034901075122,
                             A=6.049118674211464, B=1.3401187885209798, reference=2.5719303011408847),
}
#: The numbers above are the same arithmetic; the tolerance allows for last-bit differences of BLAS or the CPU.
RTOL = 1e-9
#: The largest multiplier each kind's certificate names.
FLOQUET_CHECK = {"rio": "floquet_max", "rio_modal": "closed_loop_floquet_max", "aho": "floquet_max"}


class _Fake:
    """A document of a kind the registry does not know."""

    def __init__(self, controller):
        self.controller = controller
        self.params = None
        self.source_path = None


@pytest.fixture(scope="module", params=BUNDLED)
def bundled(request):
    return request.param, load_design(GENERATED / request.param / "design.json")


# ----------------------------------------------------------------------------- the declarations
def test_the_registry_declares_the_three_kinds_in_order():
    assert list(KINDS) == ["rio", "rio_modal", "aho"]
    assert all(isinstance(k, ControllerKind) and k.name == name for name, k in KINDS.items())


@pytest.mark.parametrize("name", list(KINDS))
def test_every_kind_declares_every_field(name):
    kind = KINDS[name]
    for f in dataclasses.fields(kind):
        value = getattr(kind, f.name)
        assert value is not None or f.name in OPTIONAL, f"{name}: {f.name} not declared"
        if isinstance(value, Lazy):
            assert callable(value.resolve()), f"{name}: {f.name}: {value.ref} is not a callable"
    for f in ("recognises", "design", "build_controller", "certify", "sampled_world", "write_figures",
              "force_output"):
        assert callable(getattr(kind, f)), f
    assert kind.label and isinstance(kind.label, str)
    assert kind.discrete_output in ("start", "end")
    for f in ("soft_start_periods", "offset_arm_periods"):
        assert math.isfinite(getattr(kind, f)) and getattr(kind, f) >= 0
    assert isinstance(kind.engage_keeps_state, bool) and isinstance(kind.has_human, bool)
    assert isinstance(kind.scenario_from_spec_name, bool)


@pytest.mark.parametrize("name", list(KINDS))
def test_the_kinds_document_class_is_its_key(name):
    cls = KINDS[name].document
    assert cls.CONTROLLER == name
    assert DESIGN_CLASSES[name] is cls


def test_the_tables_by_kind_are_read_off_the_registry():
    from cpgdesign.cli.example import KIND_STAGES
    from cpgdesign.codegen.discrete import SOFT_START_PERIODS
    from cpgdesign.design.rio.switch_on import SOFT_START_PERIODS as SWITCH_ON_SOFT_START
    from cpgdesign.verification import scenarios
    from cpgdesign.verification.references import _REFERENCE_LOOPS

    assert list(DESIGN_CLASSES) == list(KINDS)
    enum = ManifestDocument.schema()["properties"]["controller"]["enum"]
    assert enum == list(KINDS)
    assert list(scenarios.SCENARIOS) == list(KINDS) and scenarios.KINDS == tuple(KINDS)
    assert all(scenarios.SCENARIOS[k] for k in KINDS), "a kind without a verification scenario"
    for k in KINDS.values():
        assert set(k.example_stages) <= set(KIND_STAGES), k.name
        assert k.reference_loop in _REFERENCE_LOOPS, k.name
    assert KINDS["rio"].soft_start_periods == SOFT_START_PERIODS == SWITCH_ON_SOFT_START


def test_kind_of_a_name_a_document_and_an_unknown_kind(bundled):
    _, doc = bundled
    assert kind_of(doc) is KINDS[doc.controller] is kind_of(doc.controller)
    for bad in ("pid", None, 3):
        with pytest.raises(SpecError, match=r"^design: controller: unknown kind "):
            kind_of(bad)
    with pytest.raises(SpecError, match=r"design: controller: unknown kind 'pid'"):
        controller_of(_Fake("pid"))


@pytest.mark.parametrize("example, kind", [("physical_load", "rio"), ("thesis_sec26", "rio"),
                                           ("two_dof_rayleigh", "rio_modal"), ("thesis_fig31", "aho"),
                                           ("thesis_fig33", "aho"), ("thesis_fig34", "aho")])
def test_exactly_one_kind_recognises_each_bundled_spec(example, kind):
    spec = load_spec(EXAMPLES / f"{example}.toml")
    assert [k.name for k in KINDS.values() if k.recognises(spec)] == [kind]
    assert kind_for_spec(spec).name == kind


def test_importing_the_registry_imports_none_of_what_it_names():
    named = sorted({ref.partition(":")[0] for k in KINDS.values() for ref in
                    [k.document_ref] + [v.ref for v in vars(k).values() if isinstance(v, Lazy)]})
    code = ("import sys, cpgdesign.design.kinds\n"
            f"print([m for m in {named!r} + ['cpgdesign.codegen', 'matplotlib'] if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    # the package cpgdesign.design (its __init__) loads the documents; the registry itself loads nothing more
    assert [m for m in ast.literal_eval(out) if m != "cpgdesign.design.documents.design"] == []


# ----------------------------------------------------------------------------- through the registry
def _point(ctrl) -> tuple[np.ndarray, np.ndarray]:
    """A state and an input near the controller's orbit (the AHO: next to its initial state)."""
    x = np.linspace(-0.3, 0.3, ctrl.nx) + 0.05
    if ctrl.controller == "aho":
        x = np.asarray(ctrl.x0, float) + 0.01 * np.linspace(-1, 1, ctrl.nx)
    return x, np.linspace(0.1, 0.2, ctrl.nz)


def test_controller_of_through_the_registry(bundled):
    example, doc = bundled
    ctrl = controller_of(doc)
    direct = kind_of(doc).build_controller(doc)
    x, z = _point(ctrl)
    assert ctrl.controller == doc.controller
    for a, b in ((ctrl.f(x, z), direct.f(x, z)), (ctrl.h(x, z), direct.h(x, z))):
        assert np.array_equal(np.asarray(a, float), np.asarray(b, float))
    assert np.linalg.norm(np.asarray(ctrl.f(x, z), float)) == pytest.approx(BEFORE[example]["f"], rel=RTOL)
    assert np.linalg.norm(np.asarray(ctrl.h(x, z), float)) == pytest.approx(BEFORE[example]["h"], rel=RTOL)


def test_recertify_through_the_registry(bundled):
    example, doc = bundled
    cert = recertify(doc, example)
    before = BEFORE[example]
    assert cert.ok is before["ok"], cert.problem()
    assert (len(cert.conditions), len(cert.checks)) == (before["conditions"], before["checks"])
    assert cert.controller == doc.controller
    floquet = next(c.computed for c in cert.checks if c.name == FLOQUET_CHECK[doc.controller])
    assert floquet == pytest.approx(before["floquet"], rel=RTOL)
    with pytest.raises(SpecError, match="cannot re-check the certificate of 'pid'"):
        recertify(_Fake("pid"), "x.json")


def test_sampled_world_through_the_registry(bundled):
    from cpgdesign.codegen.sampled import sampled_world

    example, doc = bundled
    world, direct = sampled_world(doc), kind_of(doc).sampled_world(doc)
    before = BEFORE[example]
    assert world.kind == doc.controller
    for key in ("A", "B", "xs0"):
        assert np.array_equal(getattr(world, key), getattr(direct, key))
        assert np.linalg.norm(getattr(world, key)) == pytest.approx(before[key], rel=RTOL)
    assert world.period == pytest.approx(before["period"], rel=RTOL)
    assert world.settle_periods == before["settle"]
    if before["reference"] is None:
        assert world.reference is None
    else:
        assert float(np.sum(np.abs(world.reference))) == pytest.approx(before["reference"], rel=RTOL)
    with pytest.raises(SpecError, match="no sampled-data certificate for 'pid'"):
        sampled_world(_Fake("pid"))


# ----------------------------------------------------------------------------- nobody else switches on the kind
#: Comparisons with a kind's name that are another notion: the Hebbian-against-AHO rows of ``aho compare``.
OTHER_NOTIONS = {("design/figures/aho.py", "row.kind"), ("design/aho/hebbian.py", "self.kind")}
LAYERS = ("design", "codegen", "verification", "cli", "flow")


def _modules() -> list[Path]:
    return sorted(p for layer in LAYERS for p in (ROOT / layer).rglob("*.py")
                  if "__pycache__" not in p.parts and p != ROOT / "design" / "kinds.py")


def _kind_names(node) -> set[str]:
    """The kind names ``node`` is, or holds as a literal tuple, list or set."""
    items = node.elts if isinstance(node, (ast.Tuple, ast.List, ast.Set)) else [node]
    return {n.value for n in items if isinstance(n, ast.Constant) and n.value in KINDS}


def _switches(path: Path) -> list[str]:
    rel = path.relative_to(ROOT).as_posix()
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Compare):
            operands = [node.left, *node.comparators]
            if any(_kind_names(o) for o in operands):
                others = {ast.unparse(o) for o in operands if not _kind_names(o)}
                if not all((rel, o) in OTHER_NOTIONS for o in others):
                    found.append(f"{rel}:{node.lineno}: {ast.unparse(node)}")
        elif isinstance(node, ast.Dict):
            keys = {k.value for k in node.keys if isinstance(k, ast.Constant)} & set(KINDS)
            if len(keys) >= 2:
                found.append(f"{rel}:{node.lineno}: a table keyed by the kinds {sorted(keys)}")
    return found


def test_no_module_but_the_registry_switches_on_a_kind_literal():
    modules = _modules()
    assert len(modules) > 50
    found = [hit for path in modules for hit in _switches(path)]
    assert not found, "ask cpgdesign.design.kinds (kind_of, KINDS) instead: " + "; ".join(found)


def test_the_issue_grep_finds_only_the_other_notion():
    pattern = re.compile(r'== ?"(rio|rio_modal|aho)"|in \("rio"')
    hits = [f"{p.relative_to(ROOT).as_posix()}:{i}" for p in _modules()
            for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1) if pattern.search(line)]
    assert {h.rsplit(":", 1)[0] for h in hits} <= {f for f, _ in OTHER_NOTIONS}, hits
