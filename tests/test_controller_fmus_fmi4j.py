"""Each controller-side FMU (FMI 2.0) in FMI4j, a JVM importer, against fmpy (issue 15 point 2).

For every model of ``uvcosim.fmu_controllers.build.MODELS``: FMI4j instantiates the FMU, sets parameters
in initialisation mode (a Real one off its default, and every Boolean one flipped, so that a
parameter that did not arrive shows), then at each of N + 1 points writes the inputs, reads every
output and steps (``tests/interop/fmi4j/ControllerRun.java``). fmpy makes the same calls on the
same FMU, in this process; the outputs must be the same bits at every point. FMI4j also takes the
FMU state at a middle point, sets it back and reruns the second half, then once more from a
serialised and deserialised copy: both reruns must equal the first run bit for bit.

FMI4j is resolved with Maven in offline mode, as ``tests/test_plant_fmi4j.py`` does (skipped,
with the reason, where java, Maven or FMI4j in the local repository is missing; fetch it once
with ``mvn -f tests/interop/fmi4j/pom.xml dependency:resolve``). One JVM runs all the models.
Marked ``slow`` like the plant's FMI4j test.
"""
from __future__ import annotations

import shutil
import struct
import subprocess

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmi4j_support import FMI4J_DIR as HERE
from fmi4j_support import fmi4j_classpath
from fmpy.fmi2 import FMU2Slave

from uvcosim.fmu_controllers.build import MODELS, ensure_fmu

H = 0.001
STEPS = 300
SNAPSHOT = 150


def hexbits(x: float) -> str:
    return f"{struct.unpack('<Q', struct.pack('<d', float(x)))[0]:x}"


def from_hex(text: str) -> float:
    return struct.unpack("<d", struct.pack("<Q", int(text, 16)))[0]


def case(model: str) -> dict:
    """The FMU, its variables, the parameters to set and the inputs of N + 1 points."""
    fmu = ensure_fmu(model, 2)
    md = read_model_description(str(fmu))
    variables = md.modelVariables
    inputs = [v for v in variables if v.causality == "input"]
    outputs = [v for v in variables if v.causality == "output"]
    reals, bools, strings = [], [], []
    for v in variables:
        if v.causality != "parameter":
            continue
        if v.type == "String" and v.name == "path":  # the sinusoid parameters act only with path = 'sines'
            strings.append((v.valueReference, "sines"))
        elif v.type == "Boolean":
            bools.append((v.valueReference, v.start not in ("true", "1", True)))
        elif v.name.endswith("substep"):  # two RK4 sub-steps per 1 ms step instead of one
            reals.append((v.valueReference, 0.0005))
        elif v.name.endswith("offset[3]"):  # the path 0.5 m deeper
            reals.append((v.valueReference, float(v.start) - 0.5))
        elif v.name == "fix_noise[1]":  # the navigation EKF: another x fix weight (its pose_std[1] from the start)
            reals.append((v.valueReference, 0.05))
        elif v.name in ("amplitude[1]", "omega[1]"):  # path = 'sines': x_d = 1 m sin(0.5 t) along x
            reals.append((v.valueReference, 1.0 if v.name.startswith("amplitude") else 0.5))
    assert reals, f"{model}: no parameter to set"
    rng = np.random.default_rng(11)
    t = np.arange(STEPS + 1) * H
    columns = []
    for j, v in enumerate(inputs):
        scale = 800.0 if v.unit == "N" else 0.4  # thrusts in N; poses, rates and estimates near 1
        offset = [1.0, 1.0, -1.0][j % 6] if v.name.startswith(("eta_meas", "x1_hat", "x_d[")) and j % 6 < 3 else 0.0
        columns.append(offset + scale * np.sin(0.7 * t + j) + rng.normal(0.0, scale * 0.01, t.size))
    rows = np.stack(columns, axis=1) if columns else np.zeros((t.size, 0))
    return {"fmu": fmu, "inputs": inputs, "outputs": outputs, "reals": reals, "bools": bools, "strings": strings,
            "rows": rows}


def fmpy_run(c: dict, with_parameters: bool = True) -> np.ndarray:
    """The same calls as ControllerRun.java, through fmpy."""
    md = read_model_description(str(c["fmu"]))
    unzipped = extract(str(c["fmu"]))
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="ref")
    try:
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        if with_parameters:
            for vr, value in c["reals"]:
                s.setReal([vr], [value])
            for vr, value in c["bools"]:
                s.setBoolean([vr], [value])
            for vr, value in c["strings"]:
                s.setString([vr], [value])
        s.exitInitializationMode()
        in_vr = [v.valueReference for v in c["inputs"]]
        out_vr = [v.valueReference for v in c["outputs"]]
        out = np.empty((STEPS + 1, len(out_vr)))
        for k in range(STEPS + 1):
            if in_vr:
                s.setReal(in_vr, list(c["rows"][k]))
            out[k] = s.getReal(out_vr)
            if k < STEPS:
                s.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
        s.terminate()
    finally:
        s.freeInstance()
        shutil.rmtree(unzipped, ignore_errors=True)
    return out


@pytest.fixture(scope="module")
def fmi4j_runs(tmp_path_factory):
    """model -> (rows of FMI4j's run, its state line); one JVM for all models."""
    tmp = tmp_path_factory.mktemp("fmi4j")
    classpath = fmi4j_classpath(tmp)
    cases, args = {}, []
    for model in MODELS:
        c = cases[model] = case(model)
        spec = [f"h {hexbits(H)}", f"steps {STEPS}", f"snapshot {SNAPSHOT}"]
        spec += [f"real {vr} {hexbits(value)}" for vr, value in c["reals"]]
        spec += [f"bool {vr} {'true' if value else 'false'}" for vr, value in c["bools"]]
        spec += [f"string {vr} {value}" for vr, value in c["strings"]]
        spec += ["inputs " + " ".join(str(v.valueReference) for v in c["inputs"]),
                 "outputs " + " ".join(str(v.valueReference) for v in c["outputs"])]
        spec += ["row " + " ".join(hexbits(x) for x in row) for row in c["rows"]]
        (tmp / f"{model}.spec").write_text("\n".join(spec) + "\n")
        args += [str(c["fmu"]), str(tmp / f"{model}.spec"), str(tmp / f"{model}.out")]
    proc = subprocess.run(["java", "-cp", classpath, str(HERE / "ControllerRun.java"), *args], capture_output=True,
                          text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-4000:]
    runs = {}
    for model in MODELS:
        lines = (tmp / f"{model}.out").read_text().splitlines()
        rows = np.array([[from_hex(x) for x in line.split()[1:]] for line in lines if line.startswith("row")])
        runs[model] = (rows, lines[-1])
    return cases, runs


@pytest.mark.slow  # Maven, a JVM and seven FMUs: about 30 s on 2 busy cores
@pytest.mark.parametrize("model", list(MODELS))
def test_fmi4j_gives_fmpys_outputs_bit_for_bit(fmi4j_runs, model):
    cases, runs = fmi4j_runs
    got, _ = runs[model]
    expected = fmpy_run(cases[model])
    assert got.shape == expected.shape == (STEPS + 1, len(cases[model]["outputs"]))
    for i, v in enumerate(cases[model]["outputs"]):
        np.testing.assert_array_equal(got[:, i].view(np.int64), expected[:, i].view(np.int64),
                                      err_msg=f"{model}.{v.name}: FMI4j and fmpy differ")
    assert np.ptp(expected, axis=0).max() > 0, f"{model}: the outputs never change"
    # the parameters FMI4j set arrived: without them fmpy gives other numbers
    assert not np.array_equal(expected, fmpy_run(cases[model], with_parameters=False)), model


@pytest.mark.slow
@pytest.mark.parametrize("model", list(MODELS))
def test_fmi4j_state_round_trip_is_bit_identical(fmi4j_runs, model):
    _, runs = fmi4j_runs
    assert runs[model][1] == "state OK", f"{model}: {runs[model][1]}"
