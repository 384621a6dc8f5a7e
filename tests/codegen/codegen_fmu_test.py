"""``codegen --fmu`` (:mod:`cpgdesign.codegen.fmu`) and ``verify --target fmu`` (:mod:`cpgdesign.verification.fmu`).

Each FMU is generated once per module by the command line (``cpgdesign codegen
generated/<x>/design.json --fmu --real R --out TMP``) for an RIO (``physical_load``), a modal
RIO (``two_dof_rayleigh``, 2 DOF) and an AHO (``thesis_fig33``), double and float.  FMPy
validates every one, and ``fmpy.simulate_fmu`` on an input signal gives the outputs, statuses
and states of the C library driven through ctypes on the same samples, bit for bit (float
builds compared as float32: both sides are the same float computation).  The reference is
the C of the same directory built independently by :mod:`cpgdesign.verification.build`.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cpgdesign.codegen.fmu import MAX_STEPS, PLATFORM, fmi_headers, value_references, write_fmu
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.codegen.targets import WARNING_FLAGS
from cpgdesign.verification.build import read_manifest
from cpgdesign.verification.drivers import HostController

fmpy = pytest.importorskip("fmpy")
from fmpy.validation import validate_fmu  # noqa: E402

DESIGNS = ("physical_load", "two_dof_rayleigh", "thesis_fig33")
REALS = ("double", "float")
CASES = [(d, r) for d in DESIGNS for r in REALS]
#: The case generated through ``cpgdesign codegen --fmu``; the others get ``write_fmu`` on a copy of generated/.
CLI_CASE = ("physical_load", "double")
#: Samples of the input signal (2 s at 1 ms), with one NaN sample the envelope rejects.
N = 2000
NAN_AT = 700


@pytest.fixture(scope="module")
def gendirs(tmp_path_factory, run_cli):
    """(design, real) -> a GENDIR written by ``codegen --fmu`` (each once per module)."""
    root = tmp_path_factory.mktemp("fmu")
    out = {}
    for design, real in CASES:
        d = root / f"{design}-{real}"
        if (design, real) == CLI_CASE:  # the command line, end to end
            res = run_cli("codegen", GENERATED / design / "design.json", "--fmu", "--real", real, "--out", d)
            assert res.status == 0, res.err
        else:  # the golden tree's GENDIR with the FMU written into it (the certificate is not recomputed)
            shutil.copytree(GENERATED / design / real, d)
            write_fmu(d)
        out[design, real] = d
    return out


@pytest.fixture(scope="module")
def host_build(tmp_path_factory):
    return tmp_path_factory.mktemp("fmu-host-build")


def _signal(nz: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(N) * dt
    z = np.stack([0.2 * np.sin(1.7 * t + 0.5 * i) + 0.01 * np.cos(9.0 * t) for i in range(nz)], axis=1)
    z[NAN_AT, 0] = np.nan
    return t, z


@pytest.mark.parametrize("design,real", CASES)
def test_fmpy_validates_the_fmu_and_its_build_description(gendirs, design, real):
    from lxml import etree

    d = gendirs[design, real]
    m = read_manifest(d)
    fmu = d / f"{m.name}.fmu"
    assert validate_fmu(str(fmu)) == []
    md = fmpy.read_model_description(str(fmu), validate=True)
    assert md.fmiVersion == "3.0" and md.modelExchange is None and md.coSimulation.modelIdentifier == m.name
    assert md.coSimulation.canHandleVariableCommunicationStepSize is False
    assert float(md.defaultExperiment.stepSize) == m.dt
    want = "Float64" if real == "double" else "Float32"
    by = {v.name: v for v in md.modelVariables}
    assert [by[f"z[{i}]"].causality for i in range(m.nz)] == ["input"] * m.nz
    assert [by[f"u[{i}]"].causality for i in range(m.nz)] == ["output"] * m.nz
    assert by["status"].type == "UInt32" and by["status"].causality == "output"
    assert {by[f"{g}[{i}]"].type for g, n in (("z", m.nz), ("u", m.nz), ("x", m.nx)) for i in range(n)} == {want}
    assert [by[f"x[{j}]"].description.split()[2] for j in range(m.nx)] == list(m.document.state_names)
    with zipfile.ZipFile(fmu) as zf:
        names = set(zf.namelist())
        assert {f"binaries/{PLATFORM}/{m.name}.so", "sources/buildDescription.xml", f"sources/{m.name}.c",
                f"sources/{m.name}.h", f"sources/{m.name}_fmi3.c"} <= names
        assert zf.read(f"sources/{m.name}.c") == m.source.read_bytes()  # the controller unchanged
        build = zf.read("sources/buildDescription.xml")
    schema = etree.XMLSchema(etree.parse(str(Path(fmpy.__file__).parent / "schema/fmi3/fmi3BuildDescription.xsd")))
    assert schema.validate(etree.fromstring(build)), schema.error_log
    ref = m.document.fmu
    assert ref.file == fmu.name and ref.sha256 == hashlib.sha256(fmu.read_bytes()).hexdigest()
    assert ref.instantiation_token == md.instantiationToken and ref.platforms == [PLATFORM]


def test_fmu_leaves_the_plain_codegen_output_as_generated(gendirs):
    """``--fmu`` adds the .fmu and manifest ``fmu``; every other generated file is the golden tree's."""
    design, real = CLI_CASE
    d = gendirs[design, real]
    golden = read_manifest(GENERATED / design / real).document
    got = read_manifest(d).document
    assert got.files == golden.files and golden.fmu is None and got.fmu is not None


@pytest.mark.parametrize("design,real", CASES)
def test_simulate_fmu_equals_the_c_library(gendirs, host_build, design, real):
    d = gendirs[design, real]
    m = read_manifest(d)
    t, z = _signal(m.nz, m.dt)
    host = HostController(m, host_build)
    u_c, st_c = host.run(z)
    signal = np.zeros(N, dtype=[("time", np.float64)] + [(f"z[{i}]", np.float64) for i in range(m.nz)])
    signal["time"] = t
    for i in range(m.nz):
        signal[f"z[{i}]"] = z[:, i]
    out = [f"u[{i}]" for i in range(m.nz)] + ["status"] + [f"x[{j}]" for j in range(m.nx)]
    res = fmpy.simulate_fmu(str(d / f"{m.name}.fmu"), stop_time=N * m.dt, output_interval=m.dt, input=signal,
                            output=out)
    assert len(res) == N + 1  # t_0 and after each of the N steps
    typ = np.float64 if real == "double" else np.float32
    u_f = np.stack([res[f"u[{i}]"] for i in range(m.nz)], axis=1)[1:]
    x_f = np.stack([res[f"x[{j}]"] for j in range(m.nx)], axis=1)
    assert np.array_equal(u_f.astype(typ), u_c.astype(typ)), np.max(np.abs(u_f - u_c))
    assert np.array_equal(x_f.astype(typ), host.states.astype(typ)), np.max(np.abs(x_f - host.states))
    assert np.array_equal(res["status"][1:], st_c)
    assert st_c[NAN_AT] & m.status_bits["INPUT_REJECTED"]  # the NaN sample went through both
    assert np.abs(u_c).max() > 0 and np.all(res["u[0]"][0] == 0.0)


def _slave(d: Path, m):
    from fmpy.fmi3 import FMU3Slave

    md = fmpy.read_model_description(str(d / f"{m.name}.fmu"))
    unzip = fmpy.extract(str(d / f"{m.name}.fmu"))
    s = FMU3Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=m.name, instanceName="t")
    s.instantiate()
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    return s


def test_a_do_step_of_several_samples_and_an_off_grid_one(gendirs, host_build):
    """doStep(t, 3 dt) is three controller steps with z held; a step off the sample grid is fmi3Error."""
    from fmpy.fmi1 import FMICallException

    d = gendirs["physical_load", "double"]
    m = read_manifest(d)
    host = HostController(m, host_build)
    zs = [0.1, 0.1, 0.1, 0.12]
    u_c, st_c = host.run(np.array(zs)[:, None])
    s = _slave(d, m)
    try:
        s.setFloat64([1], [0.1])
        s.doStep(currentCommunicationPoint=0.0, communicationStepSize=3 * m.dt)
        assert s.getFloat64([2]) == [u_c[2, 0]]
        for t, h in ((3 * m.dt, 1.5 * m.dt), (2 * m.dt, m.dt), (3 * m.dt, -m.dt)):
            with pytest.raises(FMICallException):
                s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        assert s.getFloat64([2]) == [u_c[2, 0]]  # the refused calls changed nothing
        s.setFloat64([1], [0.12])
        s.doStep(currentCommunicationPoint=3 * m.dt, communicationStepSize=m.dt)
        assert s.getFloat64([2]) == [u_c[3, 0]] and s.getUInt32([3]) == [st_c[3]]
        with pytest.raises(FMICallException):
            s.setFloat64([2], [1.0])  # an output is not settable
    finally:
        s.terminate()
        s.freeInstance()


def _instance_values(s, m) -> tuple:
    """time, u, status and x of the slave (what a refused doStep must leave as it was)."""
    vr = value_references(m.nz, m.nx)
    reals = s.getFloat64([vr["time"]] + [vr["u"] + i for i in range(m.nz)] + [vr["x"] + j for j in range(m.nx)])
    return tuple(reals), tuple(s.getUInt32([vr["status"]]))


#: Communication steps beyond the bound: 1e30 converted to unsigned long was undefined (0 steps, fmi3OK),
#: 1e6 s ran 10^9 controller steps in one call.
_HUGE_STEPS = (1e30, 1e6, 1.7e308)


@pytest.fixture(scope="module")
def stepped_slave(gendirs):
    """The physical_load double FMU after 3 samples of z = 0.1 (closed after the module)."""
    d = gendirs["physical_load", "double"]
    m = read_manifest(d)
    s = _slave(d, m)
    s.setFloat64([1], [0.1])
    s.doStep(currentCommunicationPoint=0.0, communicationStepSize=3 * m.dt)
    yield s, m
    s.terminate()
    s.freeInstance()


def _assert_refused(s, m, h: float) -> None:
    from fmpy.fmi1 import FMICallException

    before = _instance_values(s, m)
    with pytest.raises(FMICallException):
        s.doStep(currentCommunicationPoint=3 * m.dt, communicationStepSize=h)
    assert _instance_values(s, m) == before, h  # the refused call changed nothing


@pytest.mark.parametrize("h", _HUGE_STEPS)
def test_a_do_step_of_more_than_max_steps_samples_is_an_error(stepped_slave, h):
    s, m = stepped_slave
    _assert_refused(s, m, h)


@settings(max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.one_of(st.integers(min_value=MAX_STEPS + 1, max_value=10**18).map(float),
                 st.floats(min_value=MAX_STEPS + 1.0, max_value=1.7e308)))
def test_no_do_step_beyond_max_steps_is_accepted(stepped_slave, samples):
    """Any step of more than MAX_STEPS samples, on the grid or off it, is fmi3Error and leaves the instance."""
    s, m = stepped_slave
    _assert_refused(s, m, samples * m.dt)


def test_a_do_step_of_max_steps_samples_runs(gendirs):
    """The bound itself is accepted: MAX_STEPS controller steps in one call, and the time moves on by them."""
    d = gendirs["physical_load", "double"]
    m = read_manifest(d)
    s = _slave(d, m)
    try:
        s.setFloat64([1], [0.1])
        s.doStep(currentCommunicationPoint=0.0, communicationStepSize=MAX_STEPS * m.dt)
        assert s.getFloat64([0]) == [MAX_STEPS * m.dt]
    finally:
        s.terminate()
        s.freeInstance()


def test_fmu_driver_reinit_is_the_c_init(gendirs, host_build):
    """:class:`FmuController` with a re-init mid-run (fmi3Reset) gives the ctypes run with <name>_init there."""
    from cpgdesign.verification.fmu import FmuController

    d = gendirs["thesis_fig33", "float"]
    m = read_manifest(d)
    _, z = _signal(m.nz, m.dt)
    z = z[:600]
    host = HostController(m, host_build)
    u_c, st_c = host.run(z, reinit=250)
    f = FmuController(m, host_build)
    try:
        u_f, st_f = f.run(z, reinit=250)
    finally:
        f.close()
    assert f.problems == []
    assert np.array_equal(u_f, u_c) and np.array_equal(st_f, st_c) and np.array_equal(f.states, host.states)
    assert not np.array_equal(u_c, host.run(z)[0])  # the re-init changed the run


@pytest.mark.parametrize("real", REALS)
def test_fmu_engage_input_is_the_c_engage(gendirs, host_build, real):
    """The FMU's Boolean input ``engage`` (a rising edge) is ``<name>_engage`` of the C library, for a modal
    RIO whose switch-on keeps its state: the same outputs, statuses and states as the ctypes run, and not
    the run re-initialized there (``fmi3Reset``)."""
    from cpgdesign.verification.fmu import FmuController

    d = gendirs["two_dof_rayleigh", real]
    m = read_manifest(d)
    assert m.engage_keeps_state
    _, z = _signal(m.nz, m.dt)
    z = z[:900]
    host = HostController(m, host_build)
    u_c, st_c = host.run(z, engage=300)
    states_c = host.states.copy()
    f = FmuController(m, host_build)
    try:
        assert f._slave.getBoolean(f._vr_engage) == [False]
        u_f, st_f = f.run(z, engage=300)
        assert f._slave.getBoolean(f._vr_engage) == [False]  # lowered after the doStep that saw it
    finally:
        f.close()
    assert np.array_equal(u_f, u_c) and np.array_equal(st_f, st_c) and np.array_equal(f.states, states_c)
    assert not np.array_equal(u_c, host.run(z, reinit=300)[0])  # keeping the state is not init


@pytest.mark.parametrize("real", REALS)
def test_the_build_description_builds_warning_free_with_the_strict_flags(gendirs, tmp_path, real):
    """The sources and buildDescription.xml alone (as another platform has them) build the FMU's library."""
    from lxml import etree

    d = gendirs["two_dof_rayleigh", real]
    with zipfile.ZipFile(d / "two_dof_rayleigh.fmu") as zf:
        zf.extractall(tmp_path)
    src = tmp_path / "sources"
    config = etree.parse(str(src / "buildDescription.xml")).getroot().find("BuildConfiguration")
    files = [f.get("name") for f in config.iter("SourceFile")]
    includes = [a for i in config.iter("IncludeDirectory") for a in ("-I", i.get("name"))]
    libs = [f"-l{lib.get('name')}" for lib in config.iter("Library")]
    assert config.get("modelIdentifier") == "two_dof_rayleigh" and files == ["two_dof_rayleigh_fmi3.c",
                                                                             "two_dof_rayleigh.c"]
    proc = subprocess.run(["gcc", "-std=c99", "-O2", *WARNING_FLAGS.split(), "-Werror", "-fPIC", "-shared",
                           "-fvisibility=hidden", "-isystem", str(fmi_headers()), *includes, "-o", "rebuilt.so",
                           *files, *libs], cwd=src, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    header = (fmi_headers() / "fmi3Functions.h").read_text()
    api = {line.split()[-1].rstrip(";") for line in header.splitlines() if line.startswith("FMI3_Export")}
    for lib in (src / "rebuilt.so", tmp_path / "binaries" / PLATFORM / "two_dof_rayleigh.so"):
        nm = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True, check=True)
        exported = {line.split()[-1] for line in nm.stdout.splitlines() if line.strip()}
        assert exported == api, exported ^ api  # every FMI 3.0 function, nothing of the controller


def test_fmu_without_gcc_is_bad_input_and_writes_nothing(run_cli, tmp_path, monkeypatch):
    from cpgdesign.codegen import fmu as fmu_module

    monkeypatch.setattr(fmu_module.shutil, "which", lambda tool: None)
    res = run_cli("codegen", GENERATED / "thesis_fig33" / "design.json", "--fmu", "--out", tmp_path / "out")
    assert res.status == 2 and not (tmp_path / "out").exists()
    assert res.err.strip().splitlines() == ["cpgdesign: error: --fmu: gcc not found (install the Debian package gcc)"]


def test_verify_target_fmu_passes_the_nominal_scenario(gendirs, run_cli, tmp_path):
    import json

    d = gendirs["physical_load", "double"]
    res = run_cli("verify", d, "--target", "fmu", "--out", tmp_path / "v")
    doc = json.loads((tmp_path / "v" / "verify.json").read_text())
    assert res.status == 0 and doc["pass"] and doc["target"] == "fmu" and doc["scenario"] == "nominal", doc["failed"]
    assert doc["fmu"]["validation_problems"] == [] and doc["fmu"]["bit_identical_to_host"]
    assert doc["fmu"]["loop_consistency"] == 0.0 and doc["max_rel_error"] <= doc["thresholds"]["max_rel_error"]


def test_verify_target_fmu_without_an_fmu_is_bad_input(run_cli, tmp_path):
    gendir = tmp_path / "g"
    shutil.copytree(GENERATED / "physical_load" / "double", gendir)
    res = run_cli("verify", gendir, "--target", "fmu", "--out", tmp_path / "v")
    assert res.status == 2 and "--target fmu" in res.err and "codegen --fmu" in res.err
    assert not (tmp_path / "v").exists()
