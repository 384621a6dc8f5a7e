"""``manifest.json``: what ``cpgdesign codegen`` generated, from which design, with which settings.

``verify`` reads a generated directory only through :class:`ManifestDocument`: the
design copy's and every generated file's sha256 are checked against it before anything
is built (nothing downstream trusts an edited file).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from cpgdesign.design.documents.base import Document, Record, key
from cpgdesign.design.documents.design import NAME_SCHEMA

__all__ = ["ManifestDocument", "DesignReference", "BuildFlags"]

_SHA = {"pattern": "^[0-9a-f]{64}$"}


@dataclass(frozen=True, kw_only=True)
class DesignReference(Record):
    """The design the code was generated from."""

    file: str = key("file name of the design's copy, next to manifest.json (older manifests: the parent's)")
    sha256: str = key("sha256 of that file's bytes", **_SHA)
    verified: bool = key("the design's verified flag when the code was generated")


@dataclass(frozen=True, kw_only=True)
class BuildFlags(Record):
    """Compiler flags the Makefile uses."""

    host: str = key("host compile flags")
    cortex_m4: str = key("Cortex-M4F compile flags")
    shared_library: str = key("host shared library the Makefile builds (for ctypes)")


@dataclass(frozen=True, kw_only=True)
class ManifestDocument(Document):
    """manifest.json of a generated controller directory."""

    FILE: ClassVar[str] = "manifest.json"
    TITLE: ClassVar[str] = "manifest.json"
    DESCRIPTION: ClassVar[str] = "Written by cpgdesign codegen next to the generated C; read by cpgdesign verify."

    name: str = key("controller name = C prefix", **NAME_SCHEMA)
    controller: str = key("the design's controller kind", enum=["rio", "rio_modal", "aho"])
    schema_version: int = key("manifest.json schema version", const=1)
    real: str = key("C real type", enum=["double", "float"])
    dt: float = key("sample time (s) the step was generated for", exclusiveMinimum=0)
    substeps: int = key("RK4 steps per sample", minimum=1)
    nx: int = key("controller states", minimum=1)
    nz: int = key("measured positions in = forces out", minimum=1)
    u_max: float = key("output saturation |u_i| <= u_max", exclusiveMinimum=0)
    fastest_rate: float = key("largest |eigenvalue| of the controller's Jacobian over its probes (1/s)")
    state_names: list[str] = key("controller state names, in state order")
    x0: list[float] = key("initial state set by <name>_init")
    status_bits: dict[str, int] = key("status bits <name>_step returns")
    design: DesignReference = key("the design")
    files: dict[str, str] = key("generated file -> sha256", additionalProperties={"type": "string", **_SHA})
    build: BuildFlags = key("build flags")
    tools: dict[str, str] = key("tool versions the files were generated with")

    def check(self, fail) -> None:
        if len(self.state_names) != self.nx:
            fail("state_names", f"must have nx = {self.nx} entries (got {len(self.state_names)})")
        if len(self.x0) != self.nx:
            fail("x0", f"must have nx = {self.nx} entries (got {len(self.x0)})")

    @classmethod
    def upgrade(cls, doc: dict) -> dict:
        if "schema_version" not in doc:
            from cpgdesign.design.documents.design import _insert_after

            doc = _insert_after(doc, "controller", "schema_version", 1)
            if doc.get("controller") == "rio" and doc.get("nz", 1) != 1:
                doc["controller"] = "rio_modal"
        return doc
