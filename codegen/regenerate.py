"""Regenerate the checked-in ``generated/`` tree: ``python -m cpgdesign.codegen.regenerate``.

Layout, per bundled example spec ``design/spec/examples/<example>.toml`` of :data:`EXAMPLES`::

    generated/<example>/design.json        # the design layer's output for the spec
    generated/<example>/double/{<name>.h, <name>.c, Makefile, manifest.json}
    generated/<example>/float/{...}

The C is generated from the checked-in ``design.json`` (so it is reproducible byte for
byte on any machine; the documents' computed figures are written at their keys' stated
precision, :mod:`cpgdesign.design.documents.precision`, and compared to one quantum of it);
``--designs`` first re-runs the design layer on the specs (what
``rio design`` / ``aho design`` write) to refresh those ``design.json`` files.

Usage::

    python -m cpgdesign.codegen.regenerate            # check: exit 1 and list the files that differ
    python -m cpgdesign.codegen.regenerate --update   # rewrite generated/ from the design.json files
    python -m cpgdesign.codegen.regenerate --designs --update   # also re-run the designs

The golden test (``tests/codegen/codegen_golden_test.py``) runs the check and, with
``CPGDESIGN_UPDATE_GOLDEN=1``, the update.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

from .generate import generate
from .settings import REALS, CodegenSettings

__all__ = ["EXAMPLES", "GENERATED", "SPECS", "regenerate", "compare_trees", "document_differences", "run_design", "main"]

#: Bundled example specs with checked-in generated C (each designed for the kind its spec asks for:
#: :func:`cpgdesign.design.kinds.kind_for_spec`).
EXAMPLES = ("physical_load", "thesis_sec26", "thesis_fig33", "thesis_fig34", "two_dof_rayleigh")

_ROOT = Path(__file__).resolve().parent.parent
#: The checked-in tree (source checkout / editable install only).
GENERATED = _ROOT / "generated"
#: The bundled example specs.
SPECS = _ROOT / "design" / "spec" / "examples"

#: manifest.json entries that record the environment, not the output (compared by keys only).
ENVIRONMENT_KEYS = ("tools",)


def run_design(example: str):
    """The design layer's design.json document for a bundled example (as ``rio/aho design`` write it): the design
    procedure of the spec's controller kind (:attr:`cpgdesign.design.kinds.ControllerKind.design`)."""
    from cpgdesign.design.kinds import kind_for_spec
    from cpgdesign.design.spec.parse import load_spec

    spec = load_spec(SPECS / f"{example}.toml")
    return kind_for_spec(spec).design(spec).document()


def regenerate(root: Path, designs: bool = False, source: Path | None = None) -> list[Path]:
    """Write the whole tree into ``root``.

    Parameters
    ----------
    root : Path
        Target (``generated/`` itself, or a scratch directory).
    designs : bool
        Re-run the design layer; otherwise copy ``design.json`` from ``source``.
    source : Path, optional
        Tree whose ``design.json`` files are used (default :data:`GENERATED`).

    Returns
    -------
    list of Path
        Files written.
    """
    source = GENERATED if source is None else Path(source)
    written = []
    for example in EXAMPLES:
        d = Path(root) / example
        d.mkdir(parents=True, exist_ok=True)
        dj = d / "design.json"
        if designs:
            run_design(example).write(dj)
        elif (source / example / "design.json").resolve() != dj.resolve():
            shutil.copyfile(source / example / "design.json", dj)
        written.append(dj)
        for real in REALS:
            written += generate(dj, d / real, CodegenSettings(real=real))
    return written


def _manifest_view(path: Path) -> dict:
    doc = json.loads(path.read_text(encoding="utf-8"))
    for key in ENVIRONMENT_KEYS:
        if key in doc:
            doc[key] = sorted(doc[key])
    return doc


def _document_class(rel: Path, doc):
    """The document class whose stated precisions compare ``rel`` (None: compare the bytes)."""
    from cpgdesign.design.documents.design import DESIGN_CLASSES
    from cpgdesign.design.documents.manifest import ManifestDocument

    if rel.name == "manifest.json":
        return ManifestDocument
    if rel.name == "design.json" and isinstance(doc, dict):
        return DESIGN_CLASSES.get(doc.get("controller"))
    return None


def document_differences(rel: Path, a: Path, b: Path) -> list[str]:
    """Where two written documents differ: floats by more than one quantum of their key's stated precision
    (:mod:`cpgdesign.design.documents.precision`), anything else at all, environment entries
    (:data:`ENVIRONMENT_KEYS`) by keys only; a file that is not a document, byte for byte."""
    if a.read_bytes() == b.read_bytes():
        return []
    try:
        da, db = _manifest_view(a), _manifest_view(b)
    except (UnicodeDecodeError, json.JSONDecodeError):
        return [f"differs: {rel}"]
    cls = _document_class(rel, da)
    if cls is None:
        return [f"differs: {rel}"]
    found = cls.stated_differences(da, db)
    return [f"differs: {rel} ({'; '.join(found[:3])})"] if found else []


def compare_trees(expected: Path, actual: Path) -> list[str]:
    """Differences between two generated trees (empty when equal).

    Every file is compared byte for byte, except the documents (``manifest.json``, ``design.json``):
    their floats to one quantum of each key's stated precision (a stated figure can fall on either
    side of a rounding boundary on two machines), their environment entries by keys, the rest
    exactly (:func:`document_differences`).
    """
    expected, actual = Path(expected), Path(actual)
    files_e = {p.relative_to(expected) for p in expected.rglob("*") if p.is_file() and p.name != "README.md"}
    files_a = {p.relative_to(actual) for p in actual.rglob("*") if p.is_file()}
    diffs = [f"missing from the checked-in tree: {p}" for p in sorted(files_a - files_e)]
    diffs += [f"not generated any more: {p}" for p in sorted(files_e - files_a)]
    for rel in sorted(files_e & files_a):
        diffs += document_differences(rel, expected / rel, actual / rel)
    return diffs


def main(argv=None) -> int:
    """Command line (see the module notes)."""
    p = argparse.ArgumentParser(prog="python -m cpgdesign.codegen.regenerate", description=__doc__.split("\n")[0])
    p.add_argument("--update", action="store_true", help="rewrite generated/ (default: only check)")
    p.add_argument("--designs", action="store_true", help="re-run the design layer on the example specs first")
    args = p.parse_args(argv)
    if not GENERATED.is_dir():
        print(f"regenerate: {GENERATED} not found (needs a source checkout)", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        written = regenerate(Path(tmp), designs=args.designs)
        diffs = compare_trees(GENERATED, Path(tmp))
        if args.update:
            for example in EXAMPLES:
                shutil.rmtree(GENERATED / example, ignore_errors=True)
                shutil.copytree(Path(tmp) / example, GENERATED / example)
            print(f"regenerate: wrote {len(written)} files under {GENERATED.name}/ ({len(diffs)} changed)")
            return 0
    for line in diffs:
        print(line)
    print(f"regenerate: {len(diffs)} difference(s)" + (" (run with --update)" if diffs else ""))
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
