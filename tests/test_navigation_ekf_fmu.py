"""The navigation EKF's controller-side FMU (NavigationEKF, fmu_controllers/src/navigation_ekf_core.c) against its
Python slave on the same recorded inputs (the navigation suite's timing, so 1 s late acoustic fixes re-run 100
nodes), its FMU states, and its FMI errors for bad input. The generic tests (tests/test_controller_fmus.py,
test_fmucheck.py, test_fmu_strings.py) cover it with the other controller-side FMUs."""
from __future__ import annotations

import shutil

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from navigation_inputs import recorded_inputs

from uvcosim.cosim.slaves.fmu import FmuSlave
from uvcosim.cosim.system.slave import SlaveError
from uvcosim.fmu_controllers.build import ensure_fmu
from uvcosim.fmu_controllers.testing import open_pair, run_open_loop

H = 0.001


def _table(rows):
    return {"eta_meas": np.array([r[0] for r in rows]), "eta_meas_time": np.array([r[1] for r in rows]),
            "u": np.array([r[2] for r in rows])}


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_the_fmu_is_the_python_slave_bit_for_bit_with_late_fixes(fmi_version):
    rows = recorded_inputs(2.5)
    params = {"correction_time": 0.5, "noise_rms": [0.1, 0.1, 0.03, 0.001, 0.001, 0.002]}
    fmu, py = open_pair("NavigationEKF", fmi_version, params)
    got, expected = run_open_loop(fmu, py, _table(rows), 0.0, H, len(rows) - 1)
    fmu.terminate()
    for o in expected:
        np.testing.assert_array_equal(got[o], expected[o], err_msg=o)
    assert py.metadata()["fixes"] == 2 * 1 + 24 + 2 * 124 + 49  # x, y at 1 s (+1 s late); z, roll/pitch, yaw
    assert np.ptp(expected["x1_hat"][:, 0]) > 0.05


def test_an_fmu_state_restored_gives_the_same_run(tmp_path):
    fmu_path = ensure_fmu("NavigationEKF", 2)
    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ins = [vr[f"eta_meas[{i}]"] for i in range(1, 7)] + [vr[f"eta_meas_time[{i}]"] for i in range(1, 7)] + \
          [vr[f"u[{i}]"] for i in range(1, 9)]
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    rows = recorded_inputs(2.2)
    unzipped = extract(str(fmu_path), unzipdir=str(tmp_path / "x"))
    f = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="NavigationEKF", instanceName="ekf")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()

    def run(k0, k1):
        seen = []
        for k in range(k0, k1):
            y, yt, u = rows[k]
            f.setReal(ins, list(y) + list(yt) + list(u))
            seen.append(f.getReal(outs))
            f.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
        return np.array(seen)

    run(0, 1100)
    state = f.getFMUstate()
    blob = f.serializeFMUstate(state)
    first = run(1100, len(rows))
    f.setFMUstate(state)
    again = run(1100, len(rows))
    f.setFMUstate(f.deSerializeFMUstate(blob))
    third = run(1100, len(rows))
    f.freeFMUstate(state)
    f.terminate()
    f.freeInstance()
    shutil.rmtree(unzipped, ignore_errors=True)
    np.testing.assert_array_equal(again, first)
    np.testing.assert_array_equal(third, first)
    assert len(blob) > 5_000_000  # the ring of the last `history` seconds is in the state


def _started(parameters, h=0.01):
    fmu = FmuSlave("ekf", ensure_fmu("NavigationEKF", 2))
    for k, v in parameters.items():
        fmu.set_parameter(k, v)
    fmu.setup(0.0)
    for name, size in (("eta_meas", 6), ("eta_meas_time", 6), ("u", 8)):
        fmu.set_input(name, np.zeros(size))
    return fmu


@pytest.mark.parametrize("parameters, text", [
    ({"fix_noise": [0.0] * 6}, "parameter 'fix_noise[1] (DOF 1)' = 0 must be > 0"),
    ({"history": 5.0}, "history = 5 s, cov_period = 0.01 s: the C kernel keeps at most 254 covariance periods"),
    ({"history": 61.0}, "parameter 'history' = 61 must be in (0, 60]"),
    ({"noise_tau": -1.0}, "parameter 'noise_tau' = -1 must be > 0"),
])
def test_a_bad_parameter_is_an_fmi_error_naming_it(parameters, text):
    fmu = FmuSlave("ekf", ensure_fmu("NavigationEKF", 2))
    for k, v in parameters.items():
        fmu.set_parameter(k, v)
    with pytest.raises(SlaveError) as info:
        fmu.setup(0.0)
    fmu.terminate()
    assert "fmi2ExitInitializationMode returned error" in str(info.value) and text in str(info.value)


def test_a_step_the_grid_cannot_take_is_an_fmi_error_not_an_abort():
    fmu = _started({"cov_period": 0.015})
    fmu.update_outputs(0.0)
    with pytest.raises(SlaveError, match=r"cov_period = 0.015\d* s is not a multiple of the communication step 0.01"):
        fmu.do_step(0.0, 0.01)
    fmu.terminate()
    fmu = _started({})
    fmu.do_step(0.0, 0.01)
    with pytest.raises(SlaveError, match="differs from the first"):
        fmu.do_step(0.01, 0.005)
    fmu.terminate()
    fmu = _started({})
    with pytest.raises(SlaveError, match=r"input eta_meas_time\[2\] = inf is not finite"):
        fmu.set_input("eta_meas_time", np.array([0.0, np.inf, 0, 0, 0, 0]))
    fmu.terminate()


def test_the_all_fmu_loop_equals_the_python_slave_loop(tmp_path):
    """builtin:noise_aware_ekf-fmu (plant, path, EKF and controller FMUs) against builtin:noise_aware_ekf (Python
    slaves over the same C kernels), 3 s under the navigation suite with its observer settings: every recorded
    column the same text (17 digits: the same bits), and the same metrics."""
    import subprocess
    import sys

    from uvcosim.study.metrics import case_metrics
    from uvcosim.study.realistic import KEEP, sensing_overrides
    runs = {}
    for system in ("noise_aware_ekf", "noise_aware_ekf-fmu"):
        cmd = [sys.executable, "-m", "uvcosim.cosim.cli.main", "run", f"builtin:{system}", "--stop-time", "3",
               "--no-progress", "-o", str(tmp_path / system)]
        for k, v in sensing_overrides(system, "navigation").items():
            cmd += ["--set", f"{k}={v}"]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        runs[system] = tmp_path / system
    for name in ("fast.csv", "slow.csv"):
        a, b = [(runs[s] / name).read_text().splitlines() for s in runs]
        assert len(a) == len(b) == {"fast.csv": 3002, "slow.csv": 302}[name]
        assert a == b, name
    ma, mb = [case_metrics(runs[s]) for s in runs]
    assert {k: ma.get(k) for k in KEEP} == {k: mb.get(k) for k in KEEP}
    assert ma["monitor"]["counts"] == mb["monitor"]["counts"]
