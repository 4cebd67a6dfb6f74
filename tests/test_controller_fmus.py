"""The controller-side FMUs (fmu_controllers): built from C, validated by fmpy, the same outputs as
their Python slaves on the same inputs, range errors named, the all-FMU loops equal to the
Python-slave loops, and a run in libcosim (in a subprocess: libcosimpy takes its host down on an
FMU it cannot load)."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from uvcosim.cosim.slaves.fmu import FmuSlave
from uvcosim.cosim.system.slave import SlaveError
from uvcosim.fmu_controllers.build import MODELS, ensure_fmu, model_of, variable_table
from uvcosim.fmu_controllers.testing import H, open_pair, python_slave, recorded_inputs, run_open_loop

ALL = list(MODELS)
DIGITAL = "ProposedDigitalController"  # three slaves in one FMU: no Python slave of its own
NAMES = [n for n in ALL if n != DIGITAL]


def assert_relative(got: dict, expected: dict, rtol: float):
    for name, ref in expected.items():
        scale = max(float(np.abs(ref).max()), 1e-300)
        err = float(np.abs(got[name] - ref).max()) / scale
        assert err <= rtol, f"output {name}: max |FMU - Python| / max |Python| = {err:.3g} > {rtol}"


@pytest.mark.parametrize("fmi_version", [2, 3])
@pytest.mark.parametrize("name", ALL)
def test_each_fmu_passes_fmpy_validation(name, fmi_version):
    fmu = ensure_fmu(name, fmi_version)
    assert fmu.name == (name if fmi_version == 2 else name + "_fmi3") + ".fmu"
    assert validate_fmu(str(fmu)) == []
    with zipfile.ZipFile(fmu) as z:  # the sources are inside, the generated header with them
        assert {"sources/ctl_vars.h", "sources/fmu_layer.c", f"sources/{model_of(name).core}",
                f"sources/{model_of(name).kernel}"} <= set(z.namelist())


@pytest.mark.parametrize("name", NAMES)
def test_ports_parameters_units_and_feedthrough_are_the_python_slaves(name):
    fmu = FmuSlave("x", ensure_fmu(name, 2))
    py = python_slave(name)
    for causality in ("input", "output"):
        assert {n: p.size for n, p in fmu.ports_of(causality).items()} == \
               {n: p.size for n, p in py.ports_of(causality).items()}
    # every parameter, the string ones too (String parameters, tests/test_fmu_strings.py)
    assert {n: p.kind for n, p in fmu.ports_of("parameter").items()} == \
           {n: p.kind for n, p in py.ports_of("parameter").items()}
    # ModelStructure: the FMU's direct feedthrough is the Python slave's, port by port (the variant's
    # pose substitution adds x1_hat, x2_hat where the paper's law reads eta_meas: model.extra_feedthrough)
    extra = model_of(name).extra_feedthrough
    assert fmu.feedthrough() == {o: set(py.FEEDTHROUGH.get(o, [])) | set(extra.get(o, ())) for o in py.ports_of("output")}
    # every real input/output carries a unit that the model description defines
    md = ET.fromstring(zipfile.ZipFile(ensure_fmu(name, 2)).read("modelDescription.xml"))
    units = {u.get("name") for u in md.iter("Unit")}
    for sv in md.iter("ScalarVariable"):
        real = sv.find("Real")
        if real is not None and real.get("unit"):
            assert real.get("unit") in units


@pytest.mark.parametrize("fmi_version", [2, 3])
@pytest.mark.parametrize("name", NAMES)
def test_fed_the_same_inputs_the_fmu_gives_the_python_slaves_outputs(name, fmi_version):
    n = 300
    inputs = recorded_inputs(name, n)
    fmu, py = open_pair(name, fmi_version)  # the Python slave on its default backend
    got, expected = run_open_loop(fmu, py, inputs, 0.0, H, n)
    fmu.terminate()
    # the same C kernel with the same arithmetic: bit for bit
    for o in expected:
        np.testing.assert_array_equal(got[o], expected[o], err_msg=f"{name}.{o}")
    assert any(np.ptp(v) > 0 for v in expected.values())


@pytest.mark.parametrize("name", NAMES)
def test_the_fmu_agrees_with_the_python_reference_code_to_1e_12(name):
    """Against the readable Python kernel (backend 'python'): numpy's own sums and exp differ in
    the last bits only."""
    n = 300
    inputs = recorded_inputs(name, n, seed=5)
    fmu, py = open_pair(name, 2, backend="python")
    got, expected = run_open_loop(fmu, py, inputs, 0.0, H, n)
    fmu.terminate()
    # the navigation EKF's sequential updates amplify rounding: the numpy filter itself moves by 5e-11 of scale
    # when its inputs move by one ulp (tests/test_navigation_ekf.py); over these 300 steps 2.9e-10 (current_hat)
    assert_relative(got, expected, 1e-8 if name == "NavigationEKF" else 1e-12)


@pytest.mark.parametrize("name, parameter, value, text", [
    ("NussbaumObserver", "T1", [2.5, 2.5, -1.0, 2.5, 2.5, 2.5], "parameter 'T1[3] (DOF 3)' = -1 must be > 0"),
    ("NussbaumObserver", "alpha", 1.5, "parameter 'alpha' = 1.5 must be in (0, 1)"),
    ("NussbaumObserver", "L2", [-20.0] * 6, "L2 = -20"),
    ("RegionTrackingController", "rho_inf", [0.05] * 6, "need rho_0 > rho_inf > eps1 > 0"),
    ("RegionTrackingController", "l1", 0.0, "parameter 'l1' = 0 must be > 0"),
    ("BacksteppingController", "bs_gamma2", 1.0, "parameter 'bs_gamma2' = 1 must be in (0, 1)"),
    ("HighGainObserver", "L1", [-1.0] * 6, "not Hurwitz"),
    ("ConventionalRegionController", "theta_v", 0.0, "parameter 'theta_v' = 0 must be > 0"),
    ("ConventionalRegionController", "beta1", -0.5, "parameter 'beta1' = -0.5 must be >= 0"),
])
def test_a_parameter_out_of_range_is_an_fmi_error_naming_it(name, parameter, value, text):
    fmu = FmuSlave("x", ensure_fmu(name, 2))
    fmu.set_parameter(parameter, value)
    with pytest.raises(SlaveError) as info:
        fmu.setup(0.0)
    fmu.terminate()
    assert "fmi2ExitInitializationMode returned error" in str(info.value)
    assert text in str(info.value)
    # the Python slave refuses the same value
    py = python_slave(name, **{parameter: value})
    with pytest.raises(ValueError):
        py.setup(0.0)


def test_a_non_finite_input_is_refused_by_name():
    fmu = FmuSlave("x", ensure_fmu("NussbaumObserver", 2))
    fmu.setup(0.0)
    with pytest.raises(SlaveError) as info:
        fmu.set_input("u", np.array([0.0, 0.0, np.nan, 0, 0, 0, 0, 0]))
    fmu.terminate()
    assert "input u[3] = nan is not finite" in str(info.value)


def test_build_fmu_builds_a_named_controller_fmu_and_prints_its_path_last(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "uvcosim.cosim.cli.main", "build-fmu", "HighGainObserver", "--fmi-version", "3",
                           "--output-dir", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    path = Path(proc.stdout.strip().splitlines()[-1])
    assert path == tmp_path / "HighGainObserver_fmi3.fmu" and path.is_file()
    bad = subprocess.run([sys.executable, "-m", "uvcosim.cosim.cli.main", "build-fmu", "NoSuchModel"], capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode != 0 and "NoSuchModel" in bad.stderr and "NussbaumObserver" in bad.stderr


@pytest.mark.skipif(shutil.which("cmake") is None, reason="fmpy compile needs cmake")
def test_fmpy_compile_rebuilds_a_controller_fmu_from_its_own_sources(tmp_path):
    src = ensure_fmu("RegionTrackingController", 2)
    fmu = tmp_path / src.name
    shutil.copy(src, fmu)
    proc = subprocess.run([sys.executable, "-m", "fmpy.cli", "compile", str(fmu)], capture_output=True, text=True,
                          cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    n = 100
    inputs = recorded_inputs("RegionTrackingController", n)
    a, b = FmuSlave("a", src), FmuSlave("b", fmu)
    a.setup(0.0)
    b.setup(0.0)
    got_a, got_b = run_open_loop(a, b, inputs, 0.0, H, n)
    a.terminate()
    b.terminate()
    assert_relative(got_b, got_a, 1e-12)


# ---------------------------------------------------------------------------------------------
# the all-FMU loops
# ---------------------------------------------------------------------------------------------
def _run(system: str, out: Path, stop: float):
    proc = subprocess.run([sys.executable, "-m", "uvcosim.cosim.cli.main", "run", system, "--stop-time", str(stop), "--no-progress",
                           "-o", str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


def _columns(path: Path, rename=lambda name: name) -> dict[str, list[str]]:
    """Each column of a recorded CSV as its exact text (17 significant digits: equal text is equal bits)."""
    rows = [line.split(",") for line in path.read_text().splitlines()]
    return {rename(name): [r[i] for r in rows[1:]] for i, name in enumerate(rows[0])}


@pytest.mark.parametrize("controller", ["proposed", "backstepping", "conventional"])
def test_the_all_fmu_loop_equals_the_python_slave_loop(tmp_path, controller):
    """Gauss-Seidel in our master, 3 s: the controller-side FMUs run the kernels the Python slaves
    run by default, so every recorded column of the all-FMU run is the same text, bit for bit
    (stronger than the 1e-12 asked). The Python systems record a few more columns (the run
    monitor's and the thrust-selection slaves, Python-only study aids)."""
    py = _run(f"builtin:{controller}", tmp_path / "py", 3.0)
    fmu = _run(f"builtin:{controller}-fmu", tmp_path / "fmu", 3.0)
    for name in ("fast.csv", "slow.csv"):
        a, b = _columns(py / name), _columns(fmu / name)
        assert set(b) <= set(a), f"{controller}: {name} columns only in the FMU run: {set(b) - set(a)}"
        assert len(b) > 10, f"{controller}: {name} records almost nothing"
        for column, values in b.items():
            assert values == a[column], f"{controller}: {name} column {column} differs"
    data = np.genfromtxt(py / "fast.csv", delimiter=",", names=True)
    assert np.ptp(data["controlleru1"]) > 1.0  # a loop that does something


def test_the_digital_controller_as_one_fmu_equals_the_three_slave_loop(tmp_path):
    """Trajectory, observer and controller in one FMU, in their internal order: in our master the
    same numbers as builtin:proposed (its Python slaves), 3 s; only the column names differ."""
    py = _run("builtin:proposed", tmp_path / "py", 3.0)
    one = _run("builtin:proposed-digital-fmu", tmp_path / "one", 3.0)
    same_slave = lambda name: name.replace("observer.", "controller.").replace("trajectory.", "controller.")  # noqa: E731
    for name in ("fast.csv", "slow.csv"):
        a, b = _columns(py / name, same_slave), _columns(one / name)
        assert set(b) <= set(a) and len(b) > 10, f"{name}: columns {set(b) - set(a)}"
        for column, values in b.items():
            assert values == a[column], f"{name}: column {column} differs"


def test_the_digital_controllers_parameters_are_the_three_slaves_prefixed():
    fmu = FmuSlave("x", ensure_fmu(DIGITAL, 2))
    params = set(fmu.ports_of("parameter"))
    for prefix, model in (("trajectory", "ReferenceTrajectory"), ("observer", "NussbaumObserver"),
                          ("controller", "RegionTrackingController")):
        part = {f"{prefix}.{n}" for n in python_slave(model).ports_of("parameter")}
        assert part <= params
    assert set(fmu.ports_of("input")) == {"eta_meas"}
    assert fmu.feedthrough()["u"] == {"eta_meas"} and fmu.feedthrough()["x1_hat"] == set()
    fmu.set_parameter("observer.L1", [-1.0] * 6)
    with pytest.raises(SlaveError, match="observer.L1 = -1"):
        fmu.setup(0.0)
    fmu.terminate()


# ---------------------------------------------------------------------------------------------
# libcosim
# ---------------------------------------------------------------------------------------------
LIBCOSIM = r"""
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimSlave import CosimLocalSlave
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
log_output_level(CosimLogLevel.ERROR)
fmu, inputs, h_ns, steps, vrs = sys.argv[1], json.loads(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), json.loads(sys.argv[5])
ex = CosimExecution.from_step_size(step_size=h_ns)
idx = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name="ctl"))
for vr, value in inputs:
    ex.real_initial_value(idx, vr, value)
obs = CosimObserver.create_last_value()
ex.add_observer(obs)
assert ex.step(steps)
print(json.dumps(obs.last_real_values(idx, vrs)))
"""


@pytest.mark.parametrize("name", ALL)
def test_each_fmu_runs_in_libcosim_with_the_same_numbers(name):
    pytest.importorskip("libcosimpy", reason="libcosimpy (test extra) is not installed")
    path = ensure_fmu(name, 2)
    assert validate_fmu(str(path)) == []  # never hand libcosim an FMU it might fail to load
    steps = 50
    held = {k: v[7] for k, v in recorded_inputs(name, 10).items()}  # constant inputs
    table = variable_table(model_of(name))
    pairs = []
    for v in table:
        if v.causality == "input":
            index = int(v.name.split("[")[1][:-1]) - 1 if "[" in v.name else 0
            pairs.append((v.vr, float(held[v.port][index])))
    out_vars = [v for v in table if v.causality == "output"]
    fmu = FmuSlave("ref", path)
    fmu.setup(0.0)
    for k, value in held.items():
        fmu.set_input(k, value)
    for k in range(steps):
        fmu.update_outputs(k * H)
        fmu.do_step(k * H, H)
    fmu.update_outputs(steps * H)
    expected = np.array([fmu.get_output(v.port)[int(v.name.split("[")[1][:-1]) - 1 if "[" in v.name else 0]
                         for v in out_vars])  # in value-reference order, as libcosim is asked
    fmu.terminate()
    proc = subprocess.run([sys.executable, "-c", LIBCOSIM, str(path), json.dumps(pairs), str(int(H * 1e9)), str(steps),
                           json.dumps([v.vr for v in out_vars])], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, f"libcosim run failed (exit {proc.returncode}):\n{proc.stderr[-3000:]}"
    got = np.array(json.loads(proc.stdout.strip().splitlines()[-1]))
    np.testing.assert_array_equal(got, expected)
    assert np.ptp(expected) > 0


def _parameter_cases():
    from parameter_cases import CASES  # the Python slaves' range cases: the FMUs must refuse each
    cases = []
    for cls, name, bad, allowed, source in CASES:
        model = cls.__name__
        if model in MODELS:
            cases.append(pytest.param(model, name, bad, allowed, id=f"{model}-{name}={bad}"))
    return cases


@pytest.mark.parametrize("model, name, bad, allowed", _parameter_cases())
def test_every_range_the_python_slave_checks_the_fmu_checks(model, name, bad, allowed):
    fmu = FmuSlave("x", ensure_fmu(model, 2))
    size = fmu.ports[name].size  # an FMU takes every element (the Python slave also broadcasts a scalar)
    fmu.set_parameter(name, np.broadcast_to(np.asarray(bad, dtype=float), (size,)).tolist() if size > 1 else bad)
    with pytest.raises(SlaveError) as info:
        fmu.setup(0.0)
    fmu.terminate()
    message = str(info.value)
    value = bad[-1] if isinstance(bad, list) else bad
    assert f"parameter '{name}" in message and f"= {value:.17g}" in message and f"must be {allowed}" in message, message
