"""Drive a built controller: on the host through ctypes, under sanitizers, or on a Cortex-M4F in QEMU.

All drivers share ``run(z) -> (u, status)``: feed an input sequence ``z`` (``(N, nz)``)
from the controller's initial state (``<name>_init``) and return the outputs ``u``
(``(N, nz)``, as double) and the step statuses (``(N,)`` int).  After a run,
:attr:`states` holds the C's own state sequence ``x_0 .. x_N`` (``(N + 1, nx)``, as
double, exact): ``x_0`` after ``<name>_init``, ``x_{k+1}`` after step ``k`` (ctypes reads
the caller-owned struct; the harnesses write it into their output stream, see
:mod:`cpgdesign.verification.build`).  Inputs are rounded to ``<name>_real`` the way C
converts a double (round to nearest).  Only :class:`HostController` can also step one
sample at a time (:meth:`HostController.step`, :meth:`HostController.state`), which the
closed loop of :mod:`cpgdesign.verification.cosim` needs, start a step from a chosen state
(:meth:`HostController.set_state`) and call the guard paths directly
(:meth:`HostController.step_with_null`, :meth:`HostController.init_with_null`).

``<name>_state`` holds the controller state ``x`` and the envelope's memory (the last
accepted ``z``, the last output, the rejection counters, the FAULT latch and its ramp, the
soft start's counter):
its ctypes mirror is built from :data:`cpgdesign.codegen.discrete.STATE_FIELDS`, the
table the header's struct is generated from.  :attr:`states` and :meth:`state` are the
member ``x``; :meth:`HostController.full_state` reads all of it as a
:class:`~cpgdesign.codegen.discrete.ControllerState` (what
:meth:`~cpgdesign.codegen.discrete.DiscreteController.step_state` takes), and
:attr:`HostController.full_states` holds those of a :meth:`HostController.run`.
"""

from __future__ import annotations

import ctypes
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cpgdesign.codegen.discrete import STATE_FIELDS, ControllerState, state_layout
from cpgdesign.codegen.targets import CORTEX_M4F

from .build import (TIMEOUT, BuildError, Manifest, build_host_library, build_m4_elf,
                    build_sanitizer_harness, run_tool, toolchain)

__all__ = ["HostController", "StateTrace", "SanitizedHarness", "SanitizerReport", "QemuController", "state_struct"]


def _real_ctype(real: str):
    return ctypes.c_double if real == "double" else ctypes.c_float


def state_struct(real: str, nx: int, nz: int) -> type:
    """The ctypes mirror of ``<name>_state`` (:data:`~cpgdesign.codegen.discrete.STATE_FIELDS`, in order).

    Parameters
    ----------
    real : {"double", "float"}
    nx, nz : int

    Returns
    -------
    type
        A :class:`ctypes.Structure` subclass with the C struct's members and layout.
    """
    fields = []
    for key, kind, n in state_layout(nx, nz):
        base = _real_ctype(real) if kind == "real" else ctypes.c_int
        fields.append((key, base if n is None else base * n))
    return type("ControllerStateStruct", (ctypes.Structure,), {"_fields_": fields})


def _as_real(z: np.ndarray, real: str) -> np.ndarray:
    """``z`` rounded to ``<name>_real`` (what the C reads), as double."""
    return np.asarray(z, dtype=np.float64 if real == "double" else np.float32).astype(np.float64)


class HostController:
    """A generated controller loaded from its host shared library with ctypes.

    Parameters
    ----------
    manifest : Manifest
    build_dir : path
        Cache of :func:`cpgdesign.verification.build.build_host_library`.
    """

    def __init__(self, manifest: Manifest, build_dir):
        self.manifest = manifest
        built = build_host_library(manifest, build_dir)
        self.library = built.path
        self.warnings = built.warnings
        self._lib = ctypes.CDLL(str(built.path))
        R = _real_ctype(manifest.real)
        self._state = state_struct(manifest.real, manifest.nx, manifest.nz)()
        self._z = (R * manifest.nz)()
        self._u = (R * manifest.nz)()
        self._init = self._lib[f"{manifest.name}_init"]
        self._init.restype = None
        self._init.argtypes = [ctypes.c_void_p]
        try:  # older generated C has no <name>_engage: the switch-on is <name>_init there
            self._engage = self._lib[f"{manifest.name}_engage"]
            self._engage.restype = None
            self._engage.argtypes = [ctypes.c_void_p]
        except AttributeError:
            self._engage = None
        self._step = self._lib[f"{manifest.name}_step"]
        self._step.restype = ctypes.c_int
        self._step.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        self.states: np.ndarray | None = None
        self.full_states: list | None = None
        self.init()

    @property
    def nz(self) -> int:
        """Number of measured positions (and forces)."""
        return self.manifest.nz

    def init(self) -> None:
        """``<name>_init``: the design's initial state."""
        self._init(ctypes.byref(self._state))

    def engage(self) -> None:
        """``<name>_engage``: the switch-on (``<name>_init`` for C generated before it existed)."""
        if self._engage is None:
            self.init()
        else:
            self._engage(ctypes.byref(self._state))

    def state(self) -> np.ndarray:
        """The controller state (the struct's member ``x``) as double."""
        return np.array(self._state.x[:], dtype=float)

    def snapshot(self) -> bytes:
        """The bytes of ``<name>_state`` now (cheap: decode later with :meth:`decode`)."""
        return bytes(self._state)

    def decode(self, snapshot: bytes) -> ControllerState:
        """A :meth:`snapshot` as a :class:`~cpgdesign.codegen.discrete.ControllerState` (as :meth:`full_state`)."""
        return self.full_state(type(self._state).from_buffer_copy(snapshot))

    def full_state(self, st=None) -> ControllerState:
        """All of ``<name>_state``: the controller state and the envelope's memory, as double and int.

        ``st``: a ctypes struct of the same type to read instead of the controller's own.
        """
        st = self._state if st is None else st
        values = {}
        for key, kind, length, _ in STATE_FIELDS:  # every member, by the table the struct is built from
            v = getattr(st, key)
            values[key] = (np.array(v[:], dtype=float if kind == "real" else int) if length is not None
                           else (float(v) if kind == "real" else int(v)))
        return ControllerState(**values)

    def set_full_state(self, state: ControllerState) -> None:
        """Overwrite all of ``<name>_state`` (reals converted to ``<name>_real``, round to nearest).

        Parameters
        ----------
        state : ControllerState
            ``u_last`` must be known (not None).
        """
        st = self._state
        if state.u_last is None:
            raise ValueError("set_full_state: u_last is not known")
        for key, kind, length, _ in STATE_FIELDS:  # every member, by the table the struct is built from
            v = getattr(state, key)
            if length is None:
                setattr(st, key, float(v) if kind == "real" else int(v))
            else:
                member = getattr(st, key)
                for i, vi in enumerate(np.ravel(v)):
                    member[i] = float(vi) if kind == "real" else int(vi)

    def set_state(self, x) -> None:
        """Overwrite the controller state (the struct's ``x[<NAME>_NX]``).

        Parameters
        ----------
        x : array_like (nx,)
            The new state; each entry is converted to ``<name>_real`` the way C converts a
            double (round to nearest), so :meth:`state` afterwards returns
            ``as_real(x)``.

        Notes
        -----
        Lets a test or a one-step check start ``<name>_step`` from a chosen state, e.g.
        a reference trajectory's ``x_k``, instead of the one ``<name>_init`` sets.
        """
        xx = np.ravel(np.asarray(x, dtype=float))
        if xx.shape != (self.manifest.nx,):
            raise ValueError(f"set_state: expected nx = {self.manifest.nx} values, got {xx.size}")
        for i in range(self.manifest.nx):
            self._state.x[i] = float(xx[i])

    def as_real(self, v) -> np.ndarray:
        """Values rounded to ``<name>_real`` (round to nearest), returned as double.

        Parameters
        ----------
        v : array_like

        Returns
        -------
        ndarray
            Same shape as ``v``; exact for a double build, rounded to float for a float one
            (what the controller sees of the value).
        """
        return _as_real(v, self.manifest.real)

    def step_with_null(self, *, state: bool = False, z: bool = False, u: bool = False) -> int:
        """One ``<name>_step`` with the chosen pointer arguments passed as ``NULL``.

        Exercises the generated argument guard, which must refuse the call (status
        ``BAD_ARGUMENT``) without touching memory.

        Parameters
        ----------
        state, z, u : bool
            Pass ``NULL`` for that argument (the others point to this driver's buffers).

        Returns
        -------
        int
            The status the step returned.
        """
        return int(self._step(None if state else ctypes.byref(self._state), None if z else self._z,
                              None if u else self._u))

    def init_with_null(self) -> None:
        """``<name>_init(NULL)``: the generated guard must make it a no-op (not crash)."""
        self._init(None)

    def step(self, z) -> tuple[np.ndarray, int]:
        """One ``<name>_step``: returns ``(u, status)``."""
        zz = np.ravel(z)
        for i in range(self.manifest.nz):
            self._z[i] = float(zz[i])
        st = self._step(ctypes.byref(self._state), self._z, self._u)
        return np.array(self._u[:], dtype=float), int(st)

    def run(self, z, reinit: int | None = None, engage: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Feed a whole sequence from the initial state (see the module notes).

        ``reinit``: the sample before whose step ``<name>_init`` is called again; ``engage``: before
        whose step ``<name>_engage`` is (the switch-on); None: never.
        Fills :attr:`states` (the member ``x``, ``(N + 1, nx)``) and :attr:`full_states`
        (the whole struct after init and after each step, ``N + 1``
        :class:`~cpgdesign.codegen.discrete.ControllerState`).
        """
        from .loop import feed, library

        z = np.asarray(z, dtype=float).reshape(-1, self.manifest.nz)
        if library() is not None:  # the loop in C (verification/loop.py): the same calls, no Python call a step
            u, st, raw = feed(self, z, reinit, engage)
            self.full_states = StateTrace.from_buffer(self, raw, len(z) + 1)
            self.states = self.full_states.member("x")
            return u, st
        self.init()
        u = np.empty_like(z)
        st = np.empty(len(z), dtype=int)
        full = [self.full_state()]
        for k, zk in enumerate(z):
            if k == engage:
                self.engage()
            if k == reinit:
                self.init()
            u[k], st[k] = self.step(zk)
            full.append(self.full_state())
        self.full_states = full
        self.states = np.array([f.x for f in full])
        return u, st


class StateTrace:
    """The whole ``<name>_state`` of a run, sample by sample, kept as bytes and decoded when read.

    ``trace[k]`` is the :class:`~cpgdesign.codegen.discrete.ControllerState` recorded ``k``-th
    (:meth:`HostController.snapshot`, :meth:`HostController.decode`): a closed loop of 10^5
    samples keeps its structs without building 10^5 objects.

    Parameters
    ----------
    controller : HostController
        The controller whose struct layout the snapshots have.
    """

    def __init__(self, controller: "HostController"):
        self._controller = controller
        self._snapshots: list[bytes] = []

    @classmethod
    def from_buffer(cls, controller: "HostController", buffer: bytes, count: int) -> "StateTrace":
        """The trace of ``count`` structs recorded one after the other in ``buffer`` (the C loop's,
        :func:`cpgdesign.verification.loop.closed_loop`)."""
        trace = cls(controller)
        size = len(buffer) // count if count else 0
        trace._snapshots = [buffer[i * size:(i + 1) * size] for i in range(count)]
        return trace

    def record(self) -> None:
        """Append the controller's struct as it is now."""
        self._snapshots.append(self._controller.snapshot())

    def __len__(self) -> int:
        return len(self._snapshots)

    def __getitem__(self, k: int) -> ControllerState:
        return self._controller.decode(self._snapshots[k])

    def member(self, name: str) -> np.ndarray:
        """One member of every recorded struct, ``(len(self), length)`` (a scalar member: ``(len(self),)``)."""
        dtype = np.dtype(type(self._controller._state))
        return np.frombuffer(b"".join(self._snapshots), dtype=dtype)[name].astype(float)


@dataclass(frozen=True)
class SanitizerReport:
    """Outcome of a sanitizer harness run.

    Attributes
    ----------
    clean : bool
        Exit 0 and no sanitizer report on stderr.
    returncode : int
    stderr : str
    null_status, nan_status : int
        Statuses of ``step(NULL, z, u)`` and of a step with a NaN input.
    warnings : str
        Compiler warnings of the instrumented build.
    """

    clean: bool
    returncode: int
    stderr: str
    null_status: int
    nan_status: int
    warnings: str


class SanitizedHarness:
    """The controller in a standalone harness built with ASan and UBSan (batch only).

    Parameters
    ----------
    manifest : Manifest
    build_dir : path
    """

    def __init__(self, manifest: Manifest, build_dir):
        self.manifest = manifest
        self.build_dir = Path(build_dir)
        built = build_sanitizer_harness(manifest, build_dir)
        self.exe, self.warnings = built.path, built.warnings
        self.report: SanitizerReport | None = None
        self.states: np.ndarray | None = None

    def run(self, z, reinit: int | None = None, engage: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Feed a sequence; the run's :class:`SanitizerReport` is left in :attr:`report`.

        ``reinit``: the sample before whose step ``<name>_init`` is called again; ``engage``: before
        whose step ``<name>_engage`` is (the switch-on); None: never.
        """
        import subprocess

        m = self.manifest
        z = np.asarray(z, dtype=float).reshape(-1, m.nz)
        work = self.exe.parent / "run"
        work.mkdir(exist_ok=True)
        (work / "z.bin").write_bytes(np.ascontiguousarray(z, dtype="<f8").tobytes())
        out = work / "u.bin"
        out.unlink(missing_ok=True)
        env = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0:exitcode=99",
               "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1:exitcode=98", "PATH": "/usr/bin:/bin"}
        try:
            args = [str(self.exe), "z.bin", "u.bin"] + ([] if reinit is None and engage is None else [
                str(-1 if reinit is None else int(reinit)), str(-1 if engage is None else int(engage))])
            proc = subprocess.run(args, cwd=work, capture_output=True, text=True,
                                  timeout=TIMEOUT, env=env)
        except subprocess.TimeoutExpired:
            raise BuildError(f"sanitizer harness timed out after {TIMEOUT:g} s") from None
        data = out.read_bytes() if out.is_file() else b""
        rec = np.dtype([("u", "<f8", (m.nz,)), ("st", "<i4"), ("x", "<f8", (m.nx,))])
        n = len(z)
        head = 8 * m.nx
        x0 = (np.frombuffer(data[:head], dtype="<f8").astype(float) if len(data) >= head
              else np.full(m.nx, np.nan))
        data = data[head:]
        body, tail = data[: n * rec.itemsize], data[n * rec.itemsize:]
        dirty = any(s in proc.stderr for s in ("ERROR: AddressSanitizer", "runtime error:", "LeakSanitizer"))
        complete = len(body) == n * rec.itemsize and len(tail) == 8
        null_st, nan_st = struct.unpack("<ii", tail) if complete else (-1, -1)
        self.report = SanitizerReport(clean=proc.returncode == 0 and not dirty and complete,
                                      returncode=proc.returncode, stderr=proc.stderr, null_status=null_st,
                                      nan_status=nan_st, warnings=self.warnings)
        # an aborted run (a sanitizer stops at the first error) leaves NaN where nothing was written
        arr = np.zeros(n, dtype=rec)
        arr["u"] = np.nan
        arr["st"] = -1
        got = len(body) // rec.itemsize
        arr["x"] = np.nan
        arr[:got] = np.frombuffer(body[: got * rec.itemsize], dtype=rec)
        self.states = np.vstack([x0[None, :], np.array(arr["x"], dtype=float).reshape(n, m.nx)])
        return np.array(arr["u"], dtype=float).reshape(n, m.nz), np.array(arr["st"], dtype=int)


class QemuController:
    """The controller on an emulated Cortex-M4F (QEMU ``mps2-an386``), batch only.

    Each :meth:`run` compiles the sequence into the harness (:func:`build_m4_elf`, cached
    per sequence) and runs it under ``qemu-system-arm`` with semihosting.

    Parameters
    ----------
    manifest : Manifest
    build_dir : path
    timeout : float
        Seconds the emulator may run.
    """

    def __init__(self, manifest: Manifest, build_dir, timeout: float = TIMEOUT):
        self.manifest = manifest
        self.build_dir = Path(build_dir)
        self.timeout = timeout
        self.qemu = toolchain("qemu-cortex-m4")["qemu-system-arm"]
        self.warnings = ""
        self.exit_status: int | None = None
        self.states: np.ndarray | None = None

    def command(self, elf: Path) -> list[str]:
        """The emulator command line."""
        return CORTEX_M4F.emulator_command(self.qemu, str(elf))

    def run(self, z, reinit: int | None = None, engage: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Feed a sequence on the emulated target (see the module notes).

        ``reinit``: the sample before whose step ``<name>_init`` is called again; ``engage``: before
        whose step ``<name>_engage`` is (the switch-on); None: never.
        """
        m = self.manifest
        z = np.asarray(z, dtype=float).reshape(-1, m.nz)
        built = build_m4_elf(m, self.build_dir, z, reinit, engage)
        self.warnings = built.warnings
        work = built.path.parent
        out = work / "u.bin"
        out.unlink(missing_ok=True)
        run_tool(self.command(built.path), work, timeout=self.timeout, what="QEMU Cortex-M4F run")
        self.exit_status = 0
        real = "<f8" if m.real == "double" else "<f4"
        rec = np.dtype([("u", real, (m.nz,)), ("st", "<i4"), ("x", real, (m.nx,))])
        head = np.dtype(real).itemsize * m.nx
        data = out.read_bytes() if out.is_file() else b""
        if len(data) != head + len(z) * rec.itemsize:
            raise BuildError(f"QEMU harness wrote {len(data)} bytes, expected {head + len(z) * rec.itemsize}")
        x0 = np.frombuffer(data[:head], dtype=real).astype(float)
        arr = np.frombuffer(data[head:], dtype=rec)
        self.states = np.vstack([x0[None, :], np.array(arr["x"], dtype=float).reshape(len(z), m.nx)])
        return np.array(arr["u"], dtype=float).reshape(len(z), m.nz), np.array(arr["st"], dtype=int)
