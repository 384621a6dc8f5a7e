"""The generated controller back in Python: :func:`load_generated` (``cpgdesign.codegen.load_generated(GENDIR)``).

A GENDIR written by ``cpgdesign codegen`` holds the C and, in ``manifest.json``, everything the
C was generated with (sample time, RK4 substeps, output limit, the whole envelope, the soft
start). :func:`load_generated` reads it with the design copy next to it (checked by its
sha256) and rebuilds the toolkit's step of that C
(:meth:`cpgdesign.codegen.discrete.DiscreteController.step_state`): the controller's math and
its safety layer, input screening, sensor tests, state bounds, FAULT and its ramp, saturation,
slew limit and soft start, with the C's floating-point operations in double. Where
``load_design(p).nlsys(dt)`` is the design's controller alone, this is the controller that
ships: :meth:`GeneratedController.nlsys` is a ``control.NonlinearIOSystem`` whose state is
all of ``<name>_state``, bit for bit the double build's and within single-precision rounding
the float build's (``tests/codegen/codegen_loaded_test.py``).

It does not run the C: ``cpgdesign verify GENDIR`` builds and checks the C itself (its
sha256, its header against this manifest, the closed loop).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cpgdesign.design.documents import ManifestDocument, load_design
from cpgdesign.design.errors import SpecError

from .discrete import ControllerState, DiscreteController, discrete_controller, state_layout
from .settings import CodegenSettings

__all__ = ["GeneratedController", "load_generated"]


@dataclass(frozen=True)
class GeneratedController:
    """A generated controller (:func:`load_generated`): the toolkit's step of its C and what it was made with.

    Attributes
    ----------
    gendir : Path
    manifest : ManifestDocument
    design : DesignDocument
        The design copy the C was generated from.
    discrete : DiscreteController
        The step, with the C's envelope and soft start (``CodegenSettings.from_manifest``).
    """

    gendir: Path
    manifest: ManifestDocument
    design: object
    discrete: DiscreteController

    @property
    def name(self) -> str:
        """The C prefix."""
        return self.manifest.name

    @property
    def dt(self) -> float:
        """Sample time (s)."""
        return float(self.manifest.dt)

    @property
    def nz(self) -> int:
        return self.discrete.nz

    @property
    def nx(self) -> int:
        return self.discrete.nx

    @property
    def state_names(self) -> list[str]:
        """The names of :meth:`state_vector`'s entries: each member of ``<name>_state``, indexed."""
        out = []
        for key, _, n in state_layout(self.nx, self.nz):
            out += [key] if n is None else [f"{key}[{i}]" for i in range(n)]
        return out

    def init_state(self) -> ControllerState:
        """The state ``<name>_init`` sets."""
        return self.discrete.init_state()

    def step(self, state: ControllerState, z) -> tuple[ControllerState, np.ndarray, int]:
        """One ``<name>_step``: ``(next state, u, status)`` (``state`` is not modified)."""
        return self.discrete.step_state(state, z)

    def engage(self, state: ControllerState) -> ControllerState:
        """The state after ``<name>_engage``."""
        return self.discrete.engage_state(state)

    def state_vector(self, state: ControllerState) -> np.ndarray:
        """``state`` as one float vector in :data:`~cpgdesign.codegen.discrete.STATE_FIELDS` order."""
        return np.concatenate([np.atleast_1d(np.asarray(getattr(state, key), dtype=float)).ravel()
                               for key, _, _ in state_layout(self.nx, self.nz)])

    def state_of(self, vector) -> ControllerState:
        """The inverse of :meth:`state_vector`."""
        v = np.asarray(vector, dtype=float).ravel()
        values, i = {}, 0
        for key, kind, n in state_layout(self.nx, self.nz):
            part = v[i:i + (1 if n is None else n)]
            i += part.size
            if kind == "int":
                part = np.rint(part).astype(int)
            values[key] = (part[0].item() if n is None else part.copy())
        return ControllerState(**values)

    def run(self, z, reinit: int | None = None, engage: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Feed a sequence from ``<name>_init``, as :meth:`cpgdesign.verification.drivers.HostController.run` does.

        Parameters
        ----------
        z : array_like (N, nz)
        reinit, engage : int, optional
            The sample before whose step ``<name>_init`` / ``<name>_engage`` is called.

        Returns
        -------
        u : ndarray (N, nz)
        status : ndarray (N,) of int
        """
        z = np.asarray(z, dtype=float).reshape(-1, self.nz)
        s = self.init_state()
        u, st = np.empty_like(z), np.empty(len(z), dtype=int)
        for k, zk in enumerate(z):
            if k == engage:
                s = self.engage(s)
            if k == reinit:
                s = self.init_state()
            s, u[k], st[k] = self.step(s, zk)
        return u, st

    def nlsys(self, name: str | None = None):
        """The generated controller as a discrete-time ``control.NonlinearIOSystem`` (python-control).

        Inputs ``z[0]..``, outputs ``u[0]..``, sample time :attr:`dt`; its state is all of
        ``<name>_state`` (:attr:`state_names`; the integer members as floats), and ``sys.x0`` is
        the state ``<name>_init`` sets.  ``u[k]`` and ``x[k+1]`` are one ``<name>_step`` on
        ``x[k]`` and ``z[k]``.  The status bits are not an output; :meth:`step` returns them.
        """
        import control

        def upd(t, x, u, params):
            return self.state_vector(self.step(self.state_of(x), u)[0])

        def out(t, x, u, params):
            return np.asarray(self.step(self.state_of(x), u)[1], dtype=float)

        sys = control.nlsys(upd, out, inputs=[f"z[{i}]" for i in range(self.nz)],
                            outputs=[f"u[{i}]" for i in range(self.nz)], states=self.state_names, dt=self.dt,
                            name=name or self.name)
        sys.x0 = self.state_vector(self.init_state())
        return sys


def load_generated(gendir) -> GeneratedController:
    """The controller a GENDIR of ``cpgdesign codegen`` holds, as the toolkit's step of its C (module notes).

    Parameters
    ----------
    gendir : str or Path

    Returns
    -------
    GeneratedController

    Raises
    ------
    SpecError
        No such directory, no or bad ``manifest.json``, its design copy missing, edited (sha256)
        or not a design (one line naming the file).
    """
    gd = Path(gendir)
    mp = gd / "manifest.json"
    if not mp.is_file():
        raise SpecError(f"{mp}: missing (is {gd} the output of 'cpgdesign codegen'?)")
    man = ManifestDocument.read(mp)
    dp = gd / Path(man.design.file).name
    if Path(man.design.file).name != man.design.file or not dp.is_file():
        raise SpecError(f"{mp}: design.file: {man.design.file!r} is not a file next to manifest.json")
    if hashlib.sha256(dp.read_bytes()).hexdigest() != man.design.sha256:
        raise SpecError(f"{dp}: its sha256 is not the one {mp} records (edited? generate it again)")
    design = load_design(dp)
    dc = discrete_controller(design, CodegenSettings.from_manifest(man), str(dp))
    return GeneratedController(gendir=gd, manifest=man, design=design, discrete=dc)
