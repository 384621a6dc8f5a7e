"""Drive the FMI 3.0 co-simulation FMU of ``codegen --fmu`` with FMPy (``verify --target fmu``).

:class:`FmuController` loads GENDIR's ``<name>.fmu`` (after checking its sha256 against
``manifest.json`` ``fmu`` and validating it with :func:`fmpy.validation.validate_fmu`) and
steps it the way :class:`~cpgdesign.verification.drivers.HostController` steps the C:
:meth:`~FmuController.step` sets the inputs ``z[i]``, calls ``doStep(t_k, dt)`` and reads the
outputs ``u[i]`` and ``status``, which are the controller's ``u_k = h(x_k, z_k)`` and the
step's status bits (docs/fmu.md); :meth:`~FmuController.state` reads the locals ``x[j]``.
:meth:`~FmuController.init` is ``fmi3Reset`` and a new initialization at the current time
(``<name>_init`` in the wrapper).  :meth:`~FmuController.run` feeds a whole sequence like the
other drivers (``run(z) -> (u, status)``, :attr:`~FmuController.states`).

Every value goes through the FMU's own ``fmi3Set/GetFloat64`` (double build) or
``Float32`` (float build): the driver converts ``z`` to the FMU's type the way C converts a
double (round to nearest), so the FMU sees what the host library sees.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from cpgdesign.design.errors import SpecError

from .build import Manifest

__all__ = ["FmuController", "check_fmu_switch_on", "fmu_path", "validate"]


def check_fmu_switch_on(manifest: Manifest, what: str) -> None:
    """Refuse a switch-on through an FMU that has no ``engage`` input (written before it existed).

    The FMU's Boolean input ``engage`` calls ``<name>_engage`` on its rising edge; without it
    the only re-initialization, ``fmi3Reset``, is ``<name>_init``, which equals the switch-on
    only for ``envelope.engage = init``.

    Raises
    ------
    SpecError
        ``envelope.engage`` is ``keep_state`` and the FMU has no ``engage`` (``what`` names the
        run in the message).
    """
    if not manifest.engage_keeps_state:
        return
    from fmpy import read_model_description

    path = fmu_path(manifest)
    if "engage" not in {v.name for v in read_model_description(str(path)).modelVariables}:
        raise SpecError(f"--target fmu: {what} switches the controller on with {manifest.name}_engage, which keeps "
                        f"its state, and {path.name} has no input engage that calls it (written by an older "
                        "cpgdesign): regenerate it with codegen --fmu")


def fmu_path(manifest: Manifest) -> Path:
    """GENDIR's ``<name>.fmu``, checked against ``manifest.json`` ``fmu`` (sha256).

    Raises
    ------
    SpecError
        FMPy is not installed, the manifest has no ``fmu`` (GENDIR was generated without
        ``codegen --fmu``), the file is missing or its sha256 differs.
    """
    import importlib.util

    if importlib.util.find_spec("fmpy") is None:
        raise SpecError("--target fmu: FMPy is not installed (pip install fmpy)")
    ref = manifest.document.fmu
    if ref is None:
        raise SpecError(f"--target fmu: {manifest.gendir}/manifest.json has no fmu (generate it with codegen --fmu)")
    path = manifest.gendir / ref.file
    if not path.is_file():
        raise SpecError(f"--target fmu: {path} not found (generate it with codegen --fmu)")
    if hashlib.sha256(path.read_bytes()).hexdigest() != ref.sha256:
        raise SpecError(f"--target fmu: {path}: sha256 differs from manifest.json fmu.sha256 (edited after codegen)")
    return path


def validate(path) -> list[str]:
    """FMPy's validation of an FMU (:func:`fmpy.validation.validate_fmu`): the problems found (none: valid)."""
    from fmpy.validation import validate_fmu

    return list(validate_fmu(str(path)))


class FmuController:
    """GENDIR's FMU instantiated with FMPy as a co-simulation slave.

    Parameters
    ----------
    manifest : Manifest
    build_dir : path
        Where the FMU is extracted (``build_dir/fmu``).

    Attributes
    ----------
    path : Path
        The ``.fmu``.
    problems : list of str
        FMPy's validation problems (empty: valid).
    states : ndarray or None
        After :meth:`run`: the locals ``x`` after init and after each step, ``(N + 1, nx)``.
    warnings : str
        Always empty (the binary was built, warning-free, by codegen).
    """

    def __init__(self, manifest: Manifest, build_dir):
        from fmpy import extract, read_model_description
        from fmpy.fmi3 import FMU3Slave

        from cpgdesign.codegen.fmu import value_references

        self.manifest = manifest
        self.path = fmu_path(manifest)
        self.problems = validate(self.path)
        self.warnings = ""
        self.states: np.ndarray | None = None
        md = read_model_description(str(self.path))
        self.model_description = md
        unzip = Path(build_dir) / "fmu"
        unzip.mkdir(parents=True, exist_ok=True)
        self._dir = extract(str(self.path), unzipdir=str(unzip / manifest.name))
        vr = value_references(manifest.nz, manifest.nx)
        names = {v.name: v.valueReference for v in md.modelVariables}
        self._vr_z = [names[f"z[{i}]"] for i in range(manifest.nz)]
        self._vr_u = [names[f"u[{i}]"] for i in range(manifest.nz)]
        self._vr_status = [names["status"]]
        self._vr_x = [names[f"x[{j}]"] for j in range(manifest.nx)]
        self._vr_engage = [names["engage"]] if "engage" in names else None
        if self._vr_z[0] != vr["z"] or self._vr_x[0] != vr["x"]:
            raise SpecError(f"--target fmu: {self.path}: value references differ from codegen's")
        self._float = manifest.real == "float"
        self._np = np.float32 if self._float else np.float64
        self._slave = FMU3Slave(guid=md.guid, unzipDirectory=self._dir,
                                modelIdentifier=md.coSimulation.modelIdentifier, instanceName=manifest.name)
        self._slave.instantiate()
        self._engaging = False
        self._k = 0
        self._start = 0.0
        self._slave.enterInitializationMode(startTime=0.0)
        self._slave.exitInitializationMode()

    def _get(self, vrs) -> np.ndarray:
        get = self._slave.getFloat32 if self._float else self._slave.getFloat64
        return np.array(get(vrs), dtype=self._np).astype(np.float64)

    @property
    def time(self) -> float:
        """The instance's time: start time + samples x dt."""
        return self._start + self._k * self.manifest.dt

    def init(self) -> None:
        """``fmi3Reset`` and a new initialization at the current time (``<name>_init`` in the wrapper)."""
        t = self.time
        self._slave.reset()
        self._start, self._k = t, 0
        self._slave.enterInitializationMode(startTime=t)
        self._slave.exitInitializationMode()

    def engage(self) -> None:
        """The switch-on: the input ``engage`` turned true (``<name>_engage`` at the next doStep).

        ``engage`` is set false again after that doStep (:meth:`step`), ready for the next
        switch-on.  An FMU without the input (an older one) is switched on by :meth:`init`
        when its ``engage`` is ``init``, and refused otherwise.

        Raises
        ------
        SpecError
            ``envelope.engage = keep_state`` and the FMU has no input ``engage``.
        """
        if self._vr_engage is None:
            check_fmu_switch_on(self.manifest, "the run")
            self.init()
            return
        self._slave.setBoolean(self._vr_engage, [True])
        self._engaging = True

    def state(self) -> np.ndarray:
        """The locals ``x[j]``: the controller state, as double."""
        return self._get(self._vr_x)

    def step(self, z) -> tuple[np.ndarray, int]:
        """One communication step of ``dt``: set ``z``, ``doStep``, read ``u`` and ``status``."""
        zz = np.asarray(np.ravel(z), dtype=np.float64).astype(self._np)
        values = [float(v) for v in zz]
        (self._slave.setFloat32 if self._float else self._slave.setFloat64)(self._vr_z, values)
        self._slave.doStep(currentCommunicationPoint=self.time, communicationStepSize=self.manifest.dt)
        self._k += 1
        if self._engaging:  # the edge was seen: lowered for the next switch-on
            self._slave.setBoolean(self._vr_engage, [False])
            self._engaging = False
        status = int(self._slave.getUInt32(self._vr_status)[0])
        return self._get(self._vr_u), status

    def run(self, z, reinit: int | None = None, engage: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Feed a whole sequence from the initial state; ``reinit``/``engage``: the sample before whose step
        init/:meth:`engage` is called."""
        z = np.asarray(z, dtype=float).reshape(-1, self.manifest.nz)
        self.init()
        u = np.empty_like(z)
        st = np.empty(len(z), dtype=int)
        states = [self.state()]
        for k, zk in enumerate(z):
            if k == engage:
                self.engage()
            if k == reinit:
                self.init()
            u[k], st[k] = self.step(zk)
            states.append(self.state())
        self.states = np.array(states)
        return u, st

    def close(self) -> None:
        """Terminate and free the instance (the FMU's heap)."""
        if self._slave is not None:
            self._slave.terminate()
            self._slave.freeInstance()
            self._slave = None
