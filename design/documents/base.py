"""Typed JSON documents: one dataclass per document, its JSON Schema derived from the class.

A document class is a frozen dataclass whose fields are the document's keys, in the order
they are written.  Each field's annotation gives the JSON type and its ``metadata`` the
schema details (``doc``: a description; ``schema``: extra JSON Schema keywords such as
``minimum`` or ``enum``; ``optional``: the key may be absent, and is left out when the
value is ``None``).  A field whose type is itself a :class:`Record` is a nested object
with its own properties.

:meth:`Record.schema` builds the JSON Schema (draft 2020-12) from the fields, so the class
and its schema cannot drift apart; the tests check that every file the toolkit writes
validates against it and reads back to an equal object.  :meth:`Document.read` is the one
place a document is parsed: JSON, then the schema, then the class's own consistency checks
(:meth:`Record.check`), each failure one line naming the file and the key.

Hand-written note: the dataclass -> schema mapping is small and specific to these
documents (no pydantic in the dependency set); validation itself is the ``jsonschema``
library's.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import types
import typing
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from cpgdesign.design.documents.precision import FIGURE, Precision, record_differences, state
from cpgdesign.design.errors import SpecError

__all__ = ["Record", "Document", "key", "json_safe", "write_json", "cpgdesign_version", "DRAFT", "MAX_DEPTH",
           "json_loads", "DuplicateKeyError"]

#: The JSON Schema dialect of every document schema.
DRAFT = "https://json-schema.org/draft/2020-12/schema"


def cpgdesign_version() -> str:
    """Installed cpgdesign version (``"unknown"`` outside an install)."""
    try:
        from importlib.metadata import version

        return version("cpgdesign")
    except Exception:  # pragma: no cover - not installed
        return "unknown"


def json_safe(obj):
    """Plain-JSON form of nested dicts/lists with numpy scalars: non-finite floats become ``null``.

    JSON has no NaN or infinity; ``json.dumps`` would write invalid ``NaN`` tokens.
    """
    if isinstance(obj, Record):
        return obj.to_dict()
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def write_json(path, obj) -> Path:
    """Write ``json_safe(obj)`` as indented JSON (strict: no NaN) with a final newline."""
    path = Path(path)
    path.write_text(json.dumps(json_safe(obj), indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return path


def key(doc: str = "", *, optional: bool = False, write_null: bool = False, default: Any = dataclasses.MISSING,
        precision: Precision | None = None, **schema) -> Any:
    """A document field: its description, extra JSON Schema keywords, and whether it may be absent.

    Parameters
    ----------
    doc : str
        Description (becomes the schema's ``description`` and the reference docs).
    optional : bool
        The key may be absent; the field defaults to ``None`` and is not written when ``None``
        (unless ``write_null``).
    write_null : bool
        With ``optional``: write ``null`` for ``None`` instead of leaving the key out.
    default : optional
        Default of a required key (written always).
    precision : Precision, optional
        How :meth:`Document.text` writes the key's floats (:mod:`cpgdesign.design.documents.precision`;
        default: the record's :attr:`Record.PRECISION`; a nested record's keys have their own).
    **schema
        Extra JSON Schema keywords (``minimum``, ``enum``, ``const``, ``items``, ...).
    """
    meta = {"doc": doc, "schema": schema, "optional": optional, "write_null": write_null, "precision": precision}
    if optional:
        return dataclasses.field(default=None, metadata=meta)
    if default is not dataclasses.MISSING:
        return dataclasses.field(default=default, metadata=meta)
    return dataclasses.field(metadata=meta)


_NUMBER = {"type": "number"}


def _type_schema(tp) -> dict:
    """JSON Schema of a field annotation (resolved type)."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        subs = [_type_schema(a) for a in args if a is not type(None)]
        nullable = type(None) in args
        if len(subs) == 1 and "type" in subs[0] and isinstance(subs[0]["type"], str) and nullable \
                and set(subs[0]) == {"type"}:
            return {"type": [subs[0]["type"], "null"]}
        alts = subs + ([{"type": "null"}] if nullable else [])
        return {"anyOf": alts}
    if origin is list:
        return {"type": "array", "items": _type_schema(args[0])} if args else {"type": "array"}
    if origin is dict:
        return {"type": "object", "additionalProperties": _type_schema(args[1])} if args else {"type": "object"}
    if isinstance(tp, type) and issubclass(tp, Record):
        return tp.schema(top=False)
    if tp is bool:
        return {"type": "boolean"}
    if tp is int:
        return {"type": "integer"}
    if tp is float:
        return dict(_NUMBER)
    if tp is str:
        return {"type": "string"}
    if tp is dict:
        return {"type": "object"}
    if tp is list:
        return {"type": "array"}
    if tp is Any:
        return {}
    raise TypeError(f"no JSON Schema for annotation {tp!r}")


def _short(v) -> str:
    text = json.dumps(v) if not isinstance(v, str) else repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _key(k) -> str:
    """A key as it appears in a message: bare when it is a plain name, else quoted (one line)."""
    k = str(k)
    return k if k.replace("_", "a").isalnum() and k.isascii() else json.dumps(k)


def _path(parts) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{_key(p)}" if out else _key(p))
    return out


#: ``Record._fields`` of each record class.
_FIELDS: dict = {}


class Record:
    """Base of a typed JSON object (a frozen dataclass in a subclass).

    Subclasses set :attr:`TITLE` and may override :meth:`check` for consistency
    conditions a schema cannot state (shapes that depend on ``n``, invertibility).
    """

    TITLE: ClassVar[str] = ""
    DESCRIPTION: ClassVar[str] = ""
    #: Allow keys the class does not name (for free-form sub-objects only).
    OPEN: ClassVar[bool] = False
    #: JSON key of a field whose Python name differs (a keyword such as ``pass``).
    JSON_NAMES: ClassVar[dict] = {}
    #: Stated precision of the fields that give none (:mod:`cpgdesign.design.documents.precision`).
    PRECISION: ClassVar[Precision] = FIGURE

    # ------------------------------------------------------------------ schema
    @classmethod
    def _fields(cls):
        """``(field, type)`` of every field (the type hints resolved once per class: a class does not change)."""
        out = _FIELDS.get(cls)
        if out is None:
            hints = typing.get_type_hints(cls)
            out = _FIELDS[cls] = tuple((f, hints[f.name]) for f in dataclasses.fields(cls))
        return out

    @classmethod
    def schema(cls, top: bool = True) -> dict:
        """The JSON Schema of this record (draft 2020-12)."""
        props, required = {}, []
        for f, tp in cls._fields():
            s = _type_schema(tp)
            s.update(f.metadata.get("schema", {}))
            if f.metadata.get("doc"):
                s["description"] = f.metadata["doc"]
            p = f.metadata.get("precision") or cls.PRECISION
            if p is not FIGURE and '"number"' in json.dumps(s):
                s["description"] = f"{s.get('description', '')} [written: {p.name}]".lstrip()
            name = cls.JSON_NAMES.get(f.name, f.name)
            props[name] = s
            if not f.metadata.get("optional") and f.default is dataclasses.MISSING:
                required.append(name)
        out = {"type": "object", "properties": props, "required": required,
               "additionalProperties": bool(cls.OPEN)}
        if cls.TITLE:
            out = {"title": cls.TITLE, **out}
        if cls.DESCRIPTION:
            out["description"] = cls.DESCRIPTION
        if top:
            out = {"$schema": DRAFT, **out}
        return out

    # ------------------------------------------------------------------ conversion
    @classmethod
    def from_dict(cls, doc: dict, label: str = "document"):
        """Build the record from a JSON object already valid against :meth:`schema`."""
        kw = {}
        for f, tp in cls._fields():
            name = cls.JSON_NAMES.get(f.name, f.name)
            if name not in doc:
                continue
            kw[f.name] = _convert(tp, doc[name])
        obj = cls(**kw)
        return obj

    def to_dict(self) -> dict:
        """The JSON object (keys in field order; optional ``None`` fields left out)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is None and f.metadata.get("optional") and not f.metadata.get("write_null"):
                continue
            out[self.JSON_NAMES.get(f.name, f.name)] = json_safe(v)
        return out

    def stated_dict(self) -> dict:
        """:meth:`to_dict` with every float at its key's stated precision (what :meth:`Document.text` writes)."""
        out = self.to_dict()
        for f, tp in self._fields():
            name = self.JSON_NAMES.get(f.name, f.name)
            if name not in out:
                continue
            v = getattr(self, f.name)
            if isinstance(v, Record):
                out[name] = v.stated_dict()
            elif isinstance(v, (list, tuple)) and v and all(isinstance(x, Record) for x in v):
                out[name] = [x.stated_dict() for x in v]
            else:
                out[name] = state(out[name], f.metadata.get("precision") or self.PRECISION)
        return out

    @classmethod
    def stated_differences(cls, a: dict, b: dict, where: str = "") -> list[str]:
        """Where two written objects of this record differ: floats by more than one quantum of their
        key's stated precision, anything else at all (``[]`` when they agree;
        :func:`~cpgdesign.design.documents.precision.record_differences`)."""
        return record_differences(cls, a, b, where)

    def check(self, fail) -> None:
        """Consistency checks beyond the schema; call ``fail(key, message)`` (raises) on a violation."""


def _convert(tp, value):
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if value is None:
        return None
    if origin in (typing.Union, types.UnionType):
        for a in args:
            if a is type(None):
                continue
            if _matches(a, value):
                return _convert(a, value)
        return value
    if origin is list and args:
        return [_convert(args[0], v) for v in value]
    if isinstance(tp, type) and issubclass(tp, Record):
        return tp.from_dict(value)
    if tp is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def _matches(tp, value) -> bool:
    origin = typing.get_origin(tp)
    if origin is list or tp is list:
        return isinstance(value, list)
    if origin is dict or tp is dict or (isinstance(tp, type) and issubclass(tp, Record)):
        return isinstance(value, dict)
    if tp is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(tp, type):
        return isinstance(value, tp)
    return True


#: The JSON Schema validator of each document class (:meth:`Document.validate`).
_VALIDATORS: dict = {}


class Document(Record):
    """A top-level JSON document with one :meth:`read` and one :meth:`write`.

    ``read`` keeps the sha256 of the bytes it parsed in :attr:`source_sha256` (not a key).
    """

    #: File name the toolkit writes (``design.json``, ...).
    FILE: ClassVar[str] = ""
    #: Current integer ``schema_version`` written by this toolkit.
    SCHEMA_VERSION: ClassVar[int] = 1

    @classmethod
    def validate(cls, doc, label: str) -> None:
        """Check a parsed JSON value against :meth:`schema`; one-line :class:`SpecError` naming the key."""
        import jsonschema

        if not isinstance(doc, dict):
            raise SpecError(f"{label}: must be a JSON object (got {type(doc).__name__})")
        validator = _VALIDATORS.get(cls)
        if validator is None:  # the schema of a class does not change: its validator is built once
            validator = _VALIDATORS[cls] = jsonschema.Draft202012Validator(cls.schema())
        errors = sorted(validator.iter_errors(doc), key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
        if errors:
            raise SpecError(_message(errors[0], label))

    @classmethod
    def upgrade(cls, doc: dict) -> dict:
        """Bring an older document (earlier ``schema_version``, or none) to the current form."""
        return doc

    @classmethod
    def parse(cls, doc, label: str | None = None):
        """Upgrade, validate against the schema, build the object, run :meth:`check`."""
        label = label or cls.FILE or cls.__name__
        if isinstance(doc, dict):
            doc = cls.upgrade(dict(doc))
        cls.validate(doc, label)
        obj = cls.from_dict(doc, label)

        def fail(k, msg):
            raise SpecError(f"{label}: {k}: {msg}")

        obj.check(fail)
        return obj

    @classmethod
    def read(cls, path):
        """Read and check a document file; :class:`SpecError` (one line naming file and key) if bad."""
        path = Path(path)
        label = str(path)
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            raise SpecError(f"{label}: no such file") from None
        except IsADirectoryError:
            raise SpecError(f"{label}: is a directory, not a {cls.FILE or 'JSON document'}") from None
        except OSError as exc:
            raise SpecError(f"{label}: cannot read ({exc.strerror})") from None
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            raise SpecError(f"{label}: not UTF-8 text (expected a {cls.FILE or 'JSON document'})") from None
        deep = _json_too_deep(text, MAX_DEPTH)
        if deep is not None:
            raise SpecError(f"{label}: {deep}: arrays or objects nested more than {MAX_DEPTH} deep "
                            f"(not a {cls.FILE or 'JSON document'})")
        try:
            raw = json_loads(text)
        except json.JSONDecodeError as exc:
            raise SpecError(f"{label}: not JSON ({exc.msg} at line {exc.lineno} column {exc.colno})") from None
        except DuplicateKeyError as exc:
            raise SpecError(f"{label}: {exc.where}: the key appears twice in one object; remove one (JSON readers "
                            "differ on which counts)") from None
        except RecursionError:  # pragma: no cover - _json_too_deep refuses the nesting first
            raise SpecError(f"{label}: arrays or objects nested too deep (not a {cls.FILE or 'JSON document'})") from None
        except ValueError as exc:  # an integer beyond Python's digit limit (sys.get_int_max_str_digits)
            raise SpecError(f"{label}: {_json_long_integer(text)}: must be finite (an integer of thousands of "
                            f"digits; {str(exc).split(':')[0]})") from None
        bad = _nonfinite(raw)
        if bad is not None:
            where, value = bad
            what = (f"an integer of {_digits(value)} digits" if isinstance(value, int)
                    else "NaN and Infinity are not JSON; the toolkit writes null")
            raise SpecError(f"{label}: {_path(where) or '(top level)'}: must be finite ({what})")
        obj = cls.parse(raw, label)
        object.__setattr__(obj, "_source_sha256", hashlib.sha256(data).hexdigest())
        object.__setattr__(obj, "_source_path", path)
        return obj

    @property
    def source_sha256(self) -> str | None:
        """sha256 of the file :meth:`read` parsed (None for an object built in memory)."""
        return getattr(self, "_source_sha256", None)

    @property
    def source_path(self) -> Path | None:
        """The file :meth:`read` parsed (None for an object built in memory)."""
        return getattr(self, "_source_path", None)

    def text(self) -> str:
        """The document as written: indented JSON, strict (no NaN), final newline, every float at its key's
        stated precision (:meth:`Record.stated_dict`: the same bytes on every machine)."""
        return json.dumps(self.stated_dict(), indent=2, allow_nan=False) + "\n"

    def sha256(self) -> str:
        """sha256 of :meth:`text` (what :meth:`write` puts on disk)."""
        return hashlib.sha256(self.text().encode("utf-8")).hexdigest()

    def write(self, path) -> Path:
        """Check the document against its own schema and write it (see :meth:`text`)."""
        doc = self.to_dict()
        type(self).validate(doc, type(self).__name__)
        path = Path(path)
        path.write_text(self.text(), encoding="utf-8", newline="\n")
        return path


#: Deepest nesting of arrays and objects in a document the toolkit reads (its own are at most 5 deep).
MAX_DEPTH = 32


class DuplicateKeyError(ValueError):
    """A JSON object with a key twice (:func:`json_loads`); ``where`` is the key's path (``params.g``)."""

    def __init__(self, where: str):
        super().__init__(f"duplicate key {where}")
        self.where = where


class _DuplicateKeys(dict):
    """An object :func:`json_loads` parsed that had the key ``duplicate`` more than once."""

    duplicate = None


def _unique_keys(pairs: list) -> dict:
    """``object_pairs_hook`` of :func:`json_loads`: the object, marked if a key came twice."""
    obj = dict(pairs)
    if len(obj) == len(pairs):
        return obj
    seen = set()
    marked = _DuplicateKeys(obj)
    marked.duplicate = next(k for k, _ in pairs if k in seen or seen.add(k))
    return marked


def json_loads(text: str):
    """``json.loads`` that refuses an object with a duplicate key (Python's keeps the last one silently).

    Raises
    ------
    DuplicateKeyError
        An object has a key twice (the first such object in document order).
    json.JSONDecodeError
        Not JSON.
    """
    raw = json.loads(text, object_pairs_hook=_unique_keys)
    stack = [(raw, [])]  # iterative: the nesting is bounded by MAX_DEPTH where documents are read
    while stack:
        x, path = stack.pop()
        if isinstance(x, _DuplicateKeys):
            raise DuplicateKeyError(_path([*path, x.duplicate]))
        items = list(x.items()) if isinstance(x, dict) else list(enumerate(x)) if isinstance(x, list) else ()
        stack.extend((val, [*path, k]) for k, val in reversed(items))
    return raw


def _nonfinite(v, where=()):
    """``(path, value)`` of the first NaN/Infinity (Python's json accepts those tokens) or integer too large
    for a double in a parsed JSON value, or None.  Iterative: the nesting is bounded by :data:`MAX_DEPTH`."""
    stack = [(v, list(where))]
    while stack:
        x, path = stack.pop()
        if isinstance(x, float) and not math.isfinite(x):
            return path, x
        if isinstance(x, int) and not isinstance(x, bool) and abs(x) > 2**1023:
            try:
                float(x)
            except OverflowError:
                return path, x
        items = list(x.items()) if isinstance(x, dict) else list(enumerate(x)) if isinstance(x, list) else ()
        stack.extend((val, [*path, k]) for k, val in reversed(items))
    return None


def _digits(value: int) -> int:
    """Decimal digits of a (huge) integer without converting it to a string."""
    n = max(1, int(abs(value).bit_length() * math.log10(2)) + 1)
    return n - 1 if n > 1 and abs(value) < 10 ** (n - 1) else n


def _json_too_deep(text: str, limit: int) -> str | None:
    """Where JSON text nests arrays/objects more than ``limit`` deep (``key.key[...]`` and line), or None.

    A scan of the text (strings skipped), so that nothing recursive ever sees the nesting.
    """
    depth, keys, line = 0, [], 1
    last_string, in_string, escape, start = None, False, False, 0
    for i, ch in enumerate(text):
        if in_string:
            if escape:
                escape = False
            elif ch == "\\":
                escape = True
            elif ch == '"':
                in_string = False
                last_string = text[start:i]
            continue
        if ch == '"':
            in_string, start = True, i + 1
        elif ch == "\n":
            line += 1
        elif ch == ":":
            if keys and keys[-1][0] == "{":
                keys[-1] = ("{", last_string)
        elif ch in "[{":
            depth += 1
            keys.append((ch, None))
            if depth > limit:
                names = [k for kind, k in keys if kind == "{" and k is not None]
                where = ".".join(names[:4]) + ("..." if len(names) > 4 else "")
                return f"{where or '(top level)'} (line {line})"
        elif ch in "]}":
            depth = max(0, depth - 1)
            if keys:
                keys.pop()
            if keys and keys[-1][0] == "{":
                keys[-1] = ("{", None)
    return None


def _json_long_integer(text: str) -> str:
    """``line N`` of the first run of 1000 digits in JSON text (for the message of a huge integer)."""
    import re

    m = re.search(r"[0-9]{1000}", text)
    if not m:
        return "(top level)"
    keys = re.findall(r'"([^"\\]{1,64})"\s*:', text[max(0, m.start() - 2000):m.start()])
    return f"line {text.count(chr(10), 0, m.start()) + 1}" + (f", key {keys[-1]}" if keys else "")


def _message(err, label: str) -> str:
    if err.validator == "anyOf" and err.context:
        # Optional[X] is anyOf(X, null): report why X does not hold
        subs = [e for e in err.context if e.schema.get("type") != "null"]
        if subs:
            return _message(min(subs, key=lambda e: (-len(e.absolute_path), e.validator == "type")), label)
    path = _path(err.absolute_path)
    if err.validator == "required":
        missing = err.message.split("'")[1] if "'" in err.message else err.message
        where = f"{path}.{_key(missing)}" if path else _key(missing)
        return f"{label}: {where}: missing"
    if err.validator == "additionalProperties":
        extra = sorted(set(err.instance) - set(err.schema.get("properties", {})))
        where = f"{path}.{_key(extra[0])}" if path else (_key(extra[0]) if extra else "(top level)")
        return f"{label}: {where}: unknown key"
    where = path or "(top level)"
    v = err.instance
    if err.validator == "type" or err.validator == "anyOf":
        want = err.schema.get("type") or "of the documented form"
        text = _want(want)
        if want == "array" and _numeric_items(err.schema):
            text = "a numeric array"
        return f"{label}: {where}: must be {text} (got {_short(v)})"
    if err.validator == "pattern":
        pat = err.validator_value.strip("^$")
        return f"{label}: {where}: must match {pat} (got {_short(v)})"
    if err.validator in ("const", "enum"):
        allowed = err.schema.get("enum", [err.schema.get("const")])
        return f"{label}: {where}: must be one of {', '.join(json.dumps(a) for a in allowed)} (got {_short(v)})"
    if err.validator in ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"):
        op = {"minimum": ">=", "exclusiveMinimum": ">", "maximum": "<=", "exclusiveMaximum": "<"}[err.validator]
        return f"{label}: {where}: must be {op} {err.validator_value} (got {_short(v)})"
    if err.validator in ("minItems", "maxItems"):
        return f"{label}: {where}: has {len(v)} entries ({err.validator} {err.validator_value})"
    return f"{label}: {where}: {err.message}"


def _numeric_items(schema: dict) -> bool:
    items = schema.get("items", {})
    while isinstance(items, dict) and items.get("type") == "array":
        items = items.get("items", {})
    return isinstance(items, dict) and items.get("type") in ("number", "integer")


def _want(t) -> str:
    names = {"number": "a number", "integer": "an integer", "boolean": "true or false", "string": "a string",
             "array": "an array", "object": "an object", "null": "null"}
    if isinstance(t, list):
        return " or ".join(names.get(x, x) for x in t)
    return names.get(t, str(t))
