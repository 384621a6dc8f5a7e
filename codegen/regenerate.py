"""Regenerate the checked-in ``generated/`` tree: ``python -m cpgdesign.codegen.regenerate``.

Layout, per bundled example spec ``design/spec/examples/<example>.toml`` of :data:`EXAMPLES`::

    generated/<example>/design.json        # the design layer's output for the spec
    generated/<example>/double/{<name>.h, <name>.c, Makefile, manifest.json}
    generated/<example>/float/{...}

The C is generated from the checked-in ``design.json`` (so it is reproducible byte for
byte on any machine); ``--designs`` first re-runs the design layer on the specs (what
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

__all__ = ["EXAMPLES", "GENERATED", "SPECS", "regenerate", "compare_trees", "run_design", "main"]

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


#: ``manifest.json``'s computed figures (the sampled-data certificate, the float rounding bound: eigenvalues
#: and sums that last-bit differences of BLAS or the CPU move) are compared to this relative precision;
#: everything else, and every other file (whose computed constants are emitted at
#: :data:`~cpgdesign.codegen.controllers.STATED_DIGITS` digits), exactly.
FIGURE_RTOL = 1e-9


def _figure_differences(a, b, where: str = "") -> list[str]:
    """Where two JSON values differ: floats beyond :data:`FIGURE_RTOL`, anything else at all."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return [f"{where or '/'}: keys {sorted(set(a) ^ set(b))}"]
        return [d for k in a for d in _figure_differences(a[k], b[k], f"{where}/{k}")]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: length {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _figure_differences(x, y, f"{where}[{i}]")]
    if isinstance(a, float) and isinstance(b, float) and not (isinstance(a, bool) or isinstance(b, bool)):
        same = a == b or abs(a - b) <= FIGURE_RTOL * max(abs(a), abs(b))
        return [] if same else [f"{where}: {a!r} != {b!r}"]
    return [] if a == b and type(a) is type(b) else [f"{where}: {a!r} != {b!r}"]


def compare_trees(expected: Path, actual: Path) -> list[str]:
    """Differences between two generated trees (empty when equal).

    Every file is compared byte for byte, except ``manifest.json``: its environment entries
    (:data:`ENVIRONMENT_KEYS`: tool versions) by keys, its floats to :data:`FIGURE_RTOL`
    (computed figures), the rest exactly.
    """
    expected, actual = Path(expected), Path(actual)
    files_e = {p.relative_to(expected) for p in expected.rglob("*") if p.is_file() and p.name != "README.md"}
    files_a = {p.relative_to(actual) for p in actual.rglob("*") if p.is_file()}
    diffs = [f"missing from the checked-in tree: {p}" for p in sorted(files_a - files_e)]
    diffs += [f"not generated any more: {p}" for p in sorted(files_e - files_a)]
    for rel in sorted(files_e & files_a):
        a, b = expected / rel, actual / rel
        if rel.name == "manifest.json":
            found = _figure_differences(_manifest_view(a), _manifest_view(b))
            if found:
                diffs.append(f"differs: {rel} ({'; '.join(found[:3])})")
        elif a.read_bytes() != b.read_bytes():
            diffs.append(f"differs: {rel}")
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
