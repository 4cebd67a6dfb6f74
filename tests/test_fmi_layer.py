"""The FMI layer's generic builder (uvcosim.fmi_layer): one model description writer for every FMU,
``uvcosim build-fmu`` over every FMU the kit registers, and where FMUs are built.

The FMUs' own model descriptions are checked in test_plant_build.py, test_plant_hardening.py and
test_controller_fmus.py; here the writer runs on a small synthetic table that has every kind of
variable, and is read back with fmpy."""
from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import fmpy
import pytest

from uvcosim.fmi_layer import cache
from uvcosim.fmi_layer.errors import BuildError
from uvcosim.fmi_layer.model_description import FmuDescription, model_description
from uvcosim.fmi_layer.variables import Variable

UNITS = {"m": {"base": {"m": 1}, "quantity": "Length"}, "s": {"base": {"s": 1}, "quantity": "Time"},
         "rad": {"base": {"rad": 1}, "quantity": "Angle", "display": "deg"}}
FMU = FmuDescription(model_name="Toy", description="a toy", generator="tests/test_fmi_layer.py",
                     identifiers={2: "Toy", 3: "Toy_fmi3"}, sources={2: ["toy.c", "fmi2.c"], 3: ["toy.c", "fmi3.c"]},
                     units=UNITS, units_table="the test's UNITS", display_units={"deg": 57.29577951308232})
TABLE = [Variable("x_in", 1, "Real", "input", "continuous", "an input", "m", 0.5),
         Variable("k", 10, "Real", "parameter", "fixed", "a gain", "rad", 1.0, 0.0, 2.0),
         Variable("n", 11, "Integer", "parameter", "fixed", "a count", "", 3, -5, 5),
         Variable("on", 12, "Boolean", "parameter", "fixed", "a switch", "", True),
         Variable("mode", 13, "String", "parameter", "fixed", "a choice", "", "fast"),
         Variable("y", 20, "Real", "output", "continuous", "an output", "m")]
STRUCTURE = {"y": (["x_in"], ["on", "k", "x_in"])}  # any order: written in ModelVariables order


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_the_writer_gives_a_model_description_fmpy_reads_back(tmp_path, fmi_version):
    text = model_description(FMU, TABLE, "{token}", fmi_version, STRUCTURE)
    path = tmp_path / "modelDescription.xml"
    path.write_text(text)
    md = fmpy.read_model_description(str(path), validate=False)
    names = [v.name for v in md.modelVariables]
    assert names == (["time"] if fmi_version == 3 else []) + [v.name for v in TABLE]
    got = {v.name: v for v in md.modelVariables}
    assert got["k"].unit == "rad" and got["k"].min == "0.0" and got["k"].max == "2.0" and got["k"].displayUnit == "deg"
    assert got["n"].min == "-5" and got["n"].start == "3" and got["mode"].start == "fast" and got["x_in"].start == "0.5"
    assert md.coSimulation.modelIdentifier == FMU.identifiers[fmi_version]
    root = ET.fromstring(text)
    if fmi_version == 2:
        outputs = root.find("ModelStructure/Outputs/Unknown").attrib
        initial = root.find("ModelStructure/InitialUnknowns/Unknown").attrib
        assert outputs == {"index": "6", "dependencies": "1"} and initial == {"index": "6", "dependencies": "1 2 4"}
    else:
        assert root.find("ModelStructure/Output").attrib == {"valueReference": "20", "dependencies": "1"}
        assert root.find("ModelStructure/InitialUnknown").attrib == {"valueReference": "20", "dependencies": "1 10 12"}
        assert root.find("ModelVariables/Float64").attrib["quantity"] == "Time"  # time, with the unit's quantity


def test_the_writer_names_what_is_missing():
    with pytest.raises(BuildError, match="unit 'kg' has no entry in the test's UNITS"):
        model_description(FMU, [*TABLE, Variable("w", 30, "Real", "parameter", "fixed", "a mass", "kg", 1.0)],
                          "{t}", 2, STRUCTURE)
    with pytest.raises(BuildError, match="outputs without a ModelStructure entry: y"):
        model_description(FMU, TABLE, "{t}", 3, {})
    with pytest.raises(BuildError, match="fmi_version = 4"):
        model_description(FMU, TABLE, "{t}", 4, STRUCTURE)


def test_each_fmu_has_a_build_folder_of_its_own_digest(monkeypatch, tmp_path):
    from uvcosim.fmu_controllers import build as controllers
    from uvcosim.fmu_plant import build as plant
    monkeypatch.delenv("UVCOSIM_FMU_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    folders = {plant.default_output_dir(), *(controllers.default_output_dir(n) for n in controllers.MODELS)}
    assert len(folders) == 1 + len(controllers.MODELS)
    if sys.platform.startswith("linux"):
        assert {f.parent for f in folders} == {cache.user_cache_dir() / "fmu"} == {tmp_path / "uvcosim" / "fmu"}
    monkeypatch.setenv("UVCOSIM_FMU_DIR", str(tmp_path / "shared"))
    assert controllers.default_output_dir("NussbaumObserver") == plant.default_output_dir() == tmp_path / "shared"


def test_build_fmu_lists_every_registered_fmu_and_takes_a_relative_out(tmp_path):
    from uvcosim.fmu_controllers.build import MODELS
    cmd = [sys.executable, "-m", "uvcosim.cosim.cli.main", "build-fmu"]
    help_ = subprocess.run(cmd + ["--help"], capture_output=True, text=True, check=False)
    assert help_.returncode == 0, help_.stderr
    assert "RexROV (default)" in help_.stdout and all(name in help_.stdout for name in MODELS)
    # a relative --out (the compiler runs in the sources' folder: the path is made absolute first)
    proc = subprocess.run(cmd + ["ReferenceTrajectory", "--out", "rel"], capture_output=True, text=True, cwd=tmp_path,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("built ") and (tmp_path / "rel" / "ReferenceTrajectory.fmu").is_file()
    # printed absolute: it names the file from anywhere
    assert Path(proc.stdout.strip().splitlines()[-1]) == tmp_path / "rel" / "ReferenceTrajectory.fmu"


def _instance(fmu_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(fmu_path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu_path)), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="runs")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return md, fmu


@pytest.mark.parametrize("name", ["RexROV", "RegionTrackingController"])
def test_a_run_of_value_references_reads_and_writes_as_one_by_one(name):
    """fmu_layer.c copies runs of consecutive value references at once (get/set_real_block of the
    core): the same values as one call per variable, in any order, and the same errors."""
    from fmpy.fmi1 import FMICallException  # fmpy raises it for an FMI error status of every version
    from uvcosim.fmu_controllers.build import ensure_fmu as ensure_controller
    from uvcosim.fmu_plant.build import ensure_fmu as ensure_plant
    md, fmu = _instance(ensure_plant(2) if name == "RexROV" else ensure_controller(name, 2))
    try:
        reals = [v for v in md.modelVariables if v.type == "Real"]
        inputs = [v.valueReference for v in reals if v.causality == "input"]
        fmu.setReal(inputs, [0.25 * (k + 1) for k in range(len(inputs))])
        fmu.doStep(0.0, 1e-3)
        vrs = sorted(v.valueReference for v in reals)
        one_by_one = [fmu.getReal([vr])[0] for vr in vrs]
        assert fmu.getReal(vrs) == one_by_one
        assert fmu.getReal(vrs[::-1]) == one_by_one[::-1]
        # a run through a gap of the value references: an error, as the single read of the gap is
        gap = next(vr + 1 for vr in vrs if vr + 1 not in vrs)  # the first value reference that is none
        with pytest.raises(FMICallException):
            fmu.getReal([gap - 1, gap])
        # a refused value in a run: the values before it are stored, it and those after are not
        before = fmu.getReal(inputs)
        values = [1.5 * (k + 1) for k in range(len(inputs))]
        values[3] = float("nan")
        with pytest.raises(FMICallException):
            fmu.setReal(inputs, values)
        assert fmu.getReal(inputs) == values[:3] + before[3:]
    finally:
        fmu.terminate()
        fmu.freeInstance()


def test_the_same_value_reference_array_with_other_contents_reads_the_new_ones():
    """fmu_layer.c keeps the split of the last get's value references into runs: it follows the
    array's contents, not its address (a host may refill one buffer), also after a failed get."""
    import ctypes
    from uvcosim.fmu_plant.build import ensure_fmu as ensure_plant
    md, fmu = _instance(ensure_plant(2))
    try:
        reals = sorted(v.valueReference for v in md.modelVariables if v.type == "Real")
        fmu.doStep(0.0, 1e-3)
        one = {vr: fmu.getReal([vr])[0] for vr in reals}
        get = fmu.dll.fmi2GetReal
        get.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t, ctypes.POINTER(ctypes.c_double)]
        get.restype = ctypes.c_int
        n = 12
        vrs, values = (ctypes.c_uint * n)(), (ctypes.c_double * n)()
        gap = next(vr + 1 for vr in reals if vr + 1 not in reals)
        for contents in (reals[:n], reals[-n:], reals[:n][::-1], reals[5:5 + n], [gap] * n, reals[:n]):
            vrs[:] = contents
            status = get(fmu.component, vrs, n, values)
            if gap in contents:
                assert status == 3  # fmi2Error, as one read of the gap
            else:
                assert status == 0 and list(values) == [one[vr] for vr in contents], contents
    finally:
        fmu.terminate()
        fmu.freeInstance()
