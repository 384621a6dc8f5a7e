"""``docs/documents.md`` from the document classes' JSON Schemas (never written by hand).

``python -m cpgdesign.design.documents.reference --update`` rewrites the file; the test
``tests/design/documents_test.py`` fails when it is out of date.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cpgdesign.design.documents.design import DESIGN_CLASSES
from cpgdesign.design.documents.manifest import ManifestDocument
from cpgdesign.design.documents.precision import BOUND_DIGITS, FIGURE, SPECTRUM_QUANTUM
from cpgdesign.design.documents.robust import RobustDocument
from cpgdesign.design.documents.verify import VerifyDocument

__all__ = ["markdown", "DOCS_FILE", "update_or_check"]

#: The generated reference, relative to the repository root.
DOCS_FILE = Path("docs") / "documents.md"


def _type(s: dict) -> str:
    if "const" in s:
        return f"`{s['const']!r}`".replace("'", '"')
    if "enum" in s:
        return " \\| ".join(f'`"{v}"`' if isinstance(v, str) else f"`{v}`" for v in s["enum"])
    if "anyOf" in s:
        return " or ".join(_type(a) for a in s["anyOf"])
    t = s.get("type", "any")
    if isinstance(t, list):
        return " or ".join(t)
    if t == "array":
        items = s.get("items")
        return f"array of {_type(items)}" if isinstance(items, dict) and items else "array"
    if t == "object" and "properties" in s:
        return "object (below)"
    return t


def _limits(s: dict) -> str:
    out = []
    for k, op in (("minimum", ">="), ("exclusiveMinimum", ">"), ("maximum", "<="), ("exclusiveMaximum", "<")):
        if k in s:
            out.append(f"{op} {s[k]}")
    if "pattern" in s:
        out.append(f"matches `{s['pattern']}`")
    if "minItems" in s and s.get("minItems") == s.get("maxItems"):
        out.append(f"{s['minItems']} entries")
    return "; ".join(out)


def _table(s: dict, prefix: str = "") -> list[str]:
    required = set(s.get("required", []))
    rows = ["| key | type | required | description |", "|---|---|---|---|"]
    nested = []
    for k, sub in s.get("properties", {}).items():
        name = f"{prefix}{k}"
        lim = _limits(sub)
        desc = (sub.get("description", "") + (f" ({lim})" if lim else "")).replace("|", "\\|")
        rows.append(f"| `{name}` | {_type(sub)} | {'yes' if k in required else 'no'} | {desc} |")
        if "properties" in sub:
            nested.append((name, sub))
        elif isinstance(sub.get("anyOf"), list):
            for alt in sub["anyOf"]:
                if "properties" in alt:
                    nested.append((name, alt))
        elif isinstance(sub.get("items"), dict) and "properties" in sub["items"]:
            nested.append((f"{name}[]", sub["items"]))
    out = rows + [""]
    for name, sub in nested:
        out += [f"`{name}`: {sub.get('description', '')}", ""] + _table(sub, f"{name}.")
    return out


def markdown() -> str:
    """The reference of design.json, manifest.json and verify.json."""
    lines = ["# Documents: design.json, manifest.json, verify.json", "",
             "Generated from the document classes of `cpgdesign.design.documents` by",
             "`python -m cpgdesign.design.documents.reference --update`; do not edit. The JSON Schemas themselves",
             "are printed by `cpgdesign schema design|manifest|verify`. Every reader of these files goes through",
             "the classes: a bad file is refused with one line naming the file and the key (exit 2).", "",
             "Data flows one way: `rio design` / `aho design` write design.json; `codegen` reads it, writes the C,",
             "a byte-for-byte copy of design.json and manifest.json (with the copy's sha256); `verify GENDIR`",
             "reads manifest.json and the copy (refusing a copy whose sha256 differs) and writes verify.json.",
             "Non-finite numbers are written as `null`.", "",
             "**Stated precision.** A computed number is written at its key's stated precision, so that the",
             "last-bit differences of BLAS kernels and CPUs cannot change a file (`design/documents/precision.py`):",
             f"{FIGURE.name} unless the key says otherwise in brackets: error bounds and ratios of differences to",
             f"{BOUND_DIGITS} significant digits, lists of multipliers to {SPECTRUM_QUANTUM:g} of max(1, the largest",
             "modulus), defects of a computation to an absolute quantum, and the numbers the generated C is built",
             "from (gains, plant, target, modal basis) exactly. `python -m cpgdesign.codegen.regenerate` compares",
             "two files to one quantum of each key's precision and everything else exactly.", "",
             "## design.json", "",
             "The key `controller` selects the kind: " + ", ".join(f"`{k}`" for k in DESIGN_CLASSES) + ". "
             "`schema_version` is 1; a file without it (written before version 1) is upgraded on reading "
             "(an n-DOF RIO then said `controller = \"rio\"`).", ""]
    for kind, cls in DESIGN_CLASSES.items():
        s = cls.schema(top=False)
        lines += [f"### controller = \"{kind}\"", "", s.get("description", ""), ""] + _table(s)
    for cls in (ManifestDocument, VerifyDocument, RobustDocument):
        s = cls.schema(top=False)
        lines += [f"## {cls.FILE}", "", s.get("description", ""), ""] + _table(s)
    return "\n".join(lines).rstrip() + "\n"


def update_or_check(path: Path, text: str, update: bool) -> int:
    """The ``--update`` of a maintainer tool that generates a doc: write ``text`` to ``path``, or check it is there.

    Parameters
    ----------
    path : Path
        The generated file.
    text : str
        What it should hold.
    update : bool
        Write it (and say so on stdout); else compare.

    Returns
    -------
    int
        0 written or up to date; 1 out of date (one line on stderr).
    """
    if update:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path}")
        return 0
    current = path.read_text(encoding="utf-8") if path.is_file() else ""
    if current != text:
        print(f"{path} is out of date (run with --update)", file=sys.stderr)
        return 1
    return 0


def main(argv=None) -> int:
    """``python -m cpgdesign.design.documents.reference [--update] [--root DIR]``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--update", action="store_true", help="rewrite docs/documents.md")
    ap.add_argument("--root", default=".", help="repository root (default .)")
    args = ap.parse_args(argv)
    return update_or_check(Path(args.root) / DOCS_FILE, markdown(), args.update)


if __name__ == "__main__":
    sys.exit(main())
