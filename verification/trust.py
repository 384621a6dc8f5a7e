"""What ``verify`` checks before it trusts a generated directory, and what it checks of the objects it builds.

``manifest.json`` is what the drivers size their buffers by (``nx``, ``nz``, ``real``) and
what names the files, so nothing in it is believed on its own:

* :func:`check_files`: every file of the manifest's ``files`` has the sha256 recorded
  there (an edited ``.c``, ``.h`` or ``Makefile`` is refused, naming the file);
* :func:`find_design_copy`: the design copy codegen wrote has the manifest's
  ``design.sha256`` (an edited copy is refused, naming it);
* :func:`check_header`: the generated header agrees with the manifest: ``<NAME>_NX``,
  ``<NAME>_NZ``, ``typedef ... <name>_real;``, ``<NAME>_SUBSTEPS``, ``<NAME>_DT``,
  ``<NAME>_U_MAX``, the ``<NAME>_STATUS_*`` bits, the state struct's member
  ``<name>_real x[<NAME>_NX]`` and the prototypes of ``<name>_init``, ``<name>_engage`` and ``<name>_step``
  that the drivers call.  The manifest itself carries the hashes and so cannot be hashed;
  this is what keeps an edited ``"real"`` or ``"nx"`` from sizing a ctypes buffer wrongly
  (a segmentation fault or a bus error before this check).

Each is a :class:`~cpgdesign.design.errors.SpecError` (exit 2) with one line naming the
file and the key.  After the build, :func:`object_failures` reads the compiled object of
each target with its ``nm`` (:func:`~cpgdesign.verification.build.symbol_tool`): a
symbol in ``.data``, ``.bss`` or common (a mutable global), or an undefined reference to
the heap, stdio or process control (:data:`FORBIDDEN_SYMBOLS`) is a failed check of the
run (``verify.json`` ``failed``, exit 3).
"""

from __future__ import annotations

import hashlib
import math
import re
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from cpgdesign.design.errors import SpecError

from .build import TIMEOUT, BuildError, Manifest

__all__ = ["check_files", "find_design_copy", "HeaderInfo", "parse_header", "check_header", "check_generated",
           "object_symbols", "object_failures", "FORBIDDEN_SYMBOLS", "MUTABLE_TYPES", "sha256_of"]

#: ``nm`` symbol types of writable data: ``.data`` (D d), ``.bss`` (B b), common (C), small data / bss (G g S s).
MUTABLE_TYPES = frozenset("DdBbCGgSs")

#: Undefined symbols the generated C must not reference: heap, stdio, process control (and their
#: fortified ``__*_chk`` forms, matched by :func:`_forbidden`).
FORBIDDEN_SYMBOLS = frozenset({
    "malloc", "calloc", "realloc", "free", "aligned_alloc", "posix_memalign", "memalign", "valloc", "sbrk", "_sbrk",
    "printf", "fprintf", "sprintf", "snprintf", "vprintf", "vfprintf", "vsprintf", "vsnprintf", "dprintf",
    "puts", "fputs", "putchar", "fputc", "putc", "_IO_putc", "fwrite", "fread", "fopen", "fdopen", "freopen",
    "fclose", "fflush", "fseek", "ftell", "getchar", "getc", "fgetc", "fgets", "gets", "scanf", "fscanf", "sscanf",
    "perror", "stdout", "stderr", "stdin", "_impure_ptr", "write", "_write", "read", "_read", "open", "_open",
    "exit", "_exit", "_Exit", "abort", "atexit", "system", "getenv", "signal", "raise",
})

#: The relative tolerance of a header's real-valued defines (``DT``, ``U_MAX``) against the manifest, per ``real``.
_LITERAL_RTOL = {"double": 1e-15, "float": 1e-6}


def sha256_of(path: Path) -> str:
    """The sha256 of a file's bytes (hex)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _short(sha: str | None) -> str:
    return (sha or "?")[:12] + "..."


# ----------------------------------------------------------------------------- hashes
def check_files(m: Manifest) -> None:
    """Every file of ``manifest.json`` ``files`` exists and has its recorded sha256.

    Raises
    ------
    SpecError
        A file is missing or differs (names the file, both hashes).
    """
    mp = m.gendir / "manifest.json"
    for fname, sha in m.document.files.items():
        if Path(fname).name != fname:
            raise SpecError(f"{mp}: files: {fname!r} is not a file name in {m.gendir}")
        p = m.gendir / fname
        if not p.is_file():
            raise SpecError(f"{p}: missing (named by {mp} files)")
        got = sha256_of(p)
        if got != sha:
            raise SpecError(f"{p}: sha256 {_short(got)} differs from {mp} files[{fname!r}] {_short(sha)} "
                            "(edited after codegen? generate it again)")
    for p in (m.source, m.header):
        if p.name not in m.document.files:
            raise SpecError(f"{mp}: files: {p.name} missing (every generated file has its sha256 there)")


def find_design_copy(m: Manifest) -> Path:
    """The design the directory was generated from, with the manifest's ``design.sha256``.

    ``GENDIR/<design.file>`` (the copy codegen writes); for directories written before the
    copy existed, ``GENDIR/../<design.file>``.  The first that exists must have the sha256.

    Raises
    ------
    SpecError
        Neither exists, or the one found differs (names the file, both hashes).
    """
    fname = m.design_file or "design.json"
    cands = [m.gendir / fname, m.gendir.parent / fname]
    for p in cands:
        if p.is_file():
            got = sha256_of(p)
            if m.design_sha256 and got != m.design_sha256:
                raise SpecError(f"{p}: sha256 {_short(got)} differs from {m.gendir / 'manifest.json'} design.sha256 "
                                f"{_short(m.design_sha256)} (edited after codegen? generate it again)")
            return p
    where = " or ".join(str(p) for p in cands)
    raise SpecError(f"{m.gendir}: the design it was generated from was not found ({where} with sha256 "
                    f"{_short(m.design_sha256)})")


# ----------------------------------------------------------------------------- header
@dataclass(frozen=True)
class HeaderInfo:
    """What the generated header declares.

    Attributes
    ----------
    defines : dict of str to str
        ``<NAME>_<KEY>`` -> its text (comment stripped), for every ``#define <NAME>_...``.
    real : str or None
        The type of ``typedef <type> <name>_real;``.
    state_members : list of str
        Members of the ``<name>_state`` struct, whitespace normalised (``"<name>_real x[<NAME>_NX]"``).
    prototypes : dict of str to str
        ``<name>_...`` function -> its prototype, whitespace normalised, parameter names dropped.
    """

    defines: dict = field(default_factory=dict)
    real: str | None = None
    state_members: list = field(default_factory=list)
    prototypes: dict = field(default_factory=dict)


def _strip_comments(text: str) -> str:
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    return re.sub(r"//[^\n]*", " ", text)


def _norm(text: str) -> str:
    text = re.sub(r"\s+", " ", text).strip()
    return re.sub(r"\s*([*,()\[\]])\s*", r"\1", text)


def _param_type(param: str) -> str:
    """``const x_real *z`` -> ``const x_real*``: the parameter's name dropped (``void`` kept)."""
    p = _norm(param)
    mm = re.fullmatch(r"(.*[\s*])([A-Za-z_]\w*)", p)
    return mm.group(1).strip() if mm and mm.group(1).strip() not in ("const", "struct", "") else p


def parse_header(text: str, name: str) -> HeaderInfo:
    """Parse the declarations of a generated ``<name>.h`` (see :class:`HeaderInfo`).

    Parameters
    ----------
    text : str
        The header's text.
    name : str
        The controller's name (``<name>_...``; the defines are ``<NAME>_...``).
    """
    NAME = name.upper()
    defines = {}
    for mm in re.finditer(rf"^[ \t]*#[ \t]*define[ \t]+{NAME}_(\w+)[ \t]+([^\n]*)$", text, flags=re.M):
        defines[mm.group(1)] = _strip_comments(mm.group(2)).strip()
    body = _strip_comments(text)
    body = re.sub(r"^[ \t]*#[^\n]*$", " ", body, flags=re.M)  # preprocessor lines
    real = None
    mm = re.search(rf"\btypedef\s+([A-Za-z_][\w\s]*?)\s+{name}_real\s*;", body)
    if mm:
        real = _norm(mm.group(1))
    members = []
    mm = re.search(rf"\btypedef\s+struct\s*\w*\s*\{{(.*?)\}}\s*{name}_state\s*;", body, flags=re.S)
    if mm:
        members = [_norm(s) for s in mm.group(1).split(";") if s.strip()]
    protos = {}
    for mm in re.finditer(rf"([A-Za-z_][\w\s\*]*?)\b({name}_\w+)\s*\(([^()]*)\)\s*;", body):
        ret, fn, params = _norm(mm.group(1)), mm.group(2), mm.group(3)
        if ret.startswith("typedef") or not ret:
            continue
        ret = ret.split(";")[-1].strip()
        types = [_param_type(p) for p in params.split(",")] if params.strip() else []
        protos[fn] = f"{ret} {fn}({','.join(types)})"
    return HeaderInfo(defines=defines, real=real, state_members=members, prototypes=protos)


def _int_define(info: HeaderInfo, key: str):
    text = info.defines.get(key)
    if text is None:
        return None
    mm = re.fullmatch(r"\(?\s*([0-9]+)[uUlL]*\s*\)?", text)
    return int(mm.group(1)) if mm else text


def _real_define(info: HeaderInfo, key: str):
    text = info.defines.get(key)
    if text is None:
        return None
    t = text.strip("() ")
    t = re.sub(r"^\(\s*\w+\s*\)\s*", "", t)  # a cast
    try:
        return float(re.sub(r"[fFlL]$", "", t))
    except ValueError:
        return text


def check_header(m: Manifest) -> HeaderInfo:
    """The generated header agrees with the manifest (see the module notes).

    Returns
    -------
    HeaderInfo

    Raises
    ------
    SpecError
        One line naming the header, the declaration and the manifest key that disagree.
    """
    h = m.header
    mp = m.gendir / "manifest.json"
    try:
        text = h.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(f"{h}: cannot be read ({exc})") from None
    info = parse_header(text, m.name)
    NAME = m.name.upper()

    def fail(what: str, found, key: str, expected) -> None:
        raise SpecError(f"{h}: {what} is {found} but {mp} {key} is {expected!r} (edited? generate it again)")

    if info.real is None:
        raise SpecError(f"{h}: no 'typedef ... {m.name}_real;' (is this the header codegen wrote for {m.name}?)")
    if info.real != m.real:
        fail(f"{m.name}_real", f"{info.real!r}", "real", m.real)
    for key, value in (("NX", m.nx), ("NZ", m.nz), ("SUBSTEPS", m.substeps)):
        got = _int_define(info, key)
        if got is None:
            raise SpecError(f"{h}: no '#define {NAME}_{key}' (manifest.json {key.lower()} = {value})")
        if got != value:
            fail(f"{NAME}_{key}", got, key.lower(), value)
    for key, value in (("DT", m.dt), ("U_MAX", m.u_max)):
        got = _real_define(info, key)
        if got is None:
            continue
        if not isinstance(got, float) or not math.isclose(got, value, rel_tol=_LITERAL_RTOL[m.real], abs_tol=0.0):
            fail(f"{NAME}_{key}", got, key.lower(), value)
    for bit, value in m.status_bits.items():
        got = _int_define(info, f"STATUS_{bit}")
        if got is not None and got != value:
            fail(f"{NAME}_STATUS_{bit}", got, f"status_bits.{bit}", value)
    member = f"{m.name}_real x[{NAME}_NX]"
    if member not in info.state_members:
        raise SpecError(f"{h}: {m.name}_state has no member '{member}' (the state the drivers read; "
                        f"members: {info.state_members})")
    engage = m.engage
    if engage is not None:  # C generated with <name>_engage: its policy as the manifest says
        got = _int_define(info, "ENGAGE_KEEPS_STATE")
        if got != (1 if engage == "keep_state" else 0):
            fail(f"{NAME}_ENGAGE_KEEPS_STATE", got, "envelope.engage", engage)
    expected = {f"{m.name}_init": f"void {m.name}_init({m.name}_state*)",
                f"{m.name}_step": f"int {m.name}_step({m.name}_state*,const {m.name}_real*,{m.name}_real*)",
                **({f"{m.name}_engage": f"void {m.name}_engage({m.name}_state*)"} if engage is not None else {})}
    for fn, proto in expected.items():
        got = info.prototypes.get(fn)
        if got is None:
            raise SpecError(f"{h}: no prototype of {fn} (the C API of docs/c_api.md: {proto})")
        if got != proto:
            raise SpecError(f"{h}: {fn} is declared '{got}', the C API is '{proto}'")
    return info


def check_generated(m: Manifest) -> HeaderInfo:
    """:func:`check_files` then :func:`check_header`: nothing of GENDIR is used before both pass."""
    check_files(m)
    return check_header(m)


# ----------------------------------------------------------------------------- objects
def object_symbols(obj: Path, nm: str) -> list[tuple[str, str]]:
    """``(type, name)`` of every symbol ``nm`` lists for ``obj``.

    Raises
    ------
    BuildError
        ``nm`` failed or timed out.
    """
    try:
        proc = subprocess.run([nm, str(obj)], capture_output=True, text=True, timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        raise BuildError(f"object check: {nm} timed out") from None
    if proc.returncode != 0:
        raise BuildError(f"object check: {nm} {obj.name} exited {proc.returncode}: {proc.stderr.strip()[:500]}")
    syms = []
    for ln in proc.stdout.splitlines():
        parts = ln.split()
        if len(parts) >= 2 and len(parts[-2]) == 1:
            syms.append((parts[-2], parts[-1]))
    return syms


def _forbidden(symbol: str) -> bool:
    s = symbol.split("@")[0]
    if s in FORBIDDEN_SYMBOLS:
        return True
    chk = re.fullmatch(r"__(\w+)_chk", s)  # fortified stdio, e.g. __printf_chk
    return bool(chk and chk.group(1) in FORBIDDEN_SYMBOLS)


def object_failures(obj: Path, nm: str, where: str) -> list[str]:
    """The failed checks of one compiled controller object (empty: clean).

    Parameters
    ----------
    obj : Path
        ``<name>.o`` of one target.
    nm : str
        Path of that target's ``nm``.
    where : str
        The target, for the messages (``"host"``, ``"qemu-cortex-m4"``).

    Returns
    -------
    list of str
        ``"object (<where>): mutable globals in .data/.bss: ..."`` and ``"object (<where>):
        heap / stdio / process calls: ..."`` when found.
    """
    syms = object_symbols(obj, nm)
    out = []
    mutable = sorted({f"{s} ({t})" for t, s in syms if t in MUTABLE_TYPES})
    if mutable:
        out.append(f"object ({where}): mutable globals in .data/.bss: {', '.join(mutable)}")
    calls = sorted({s for t, s in syms if t in "Uw" and _forbidden(s)})
    if calls:
        out.append(f"object ({where}): heap / stdio / process calls: {', '.join(calls)}")
    return out
