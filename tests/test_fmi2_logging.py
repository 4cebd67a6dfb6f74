"""FMI 2.0 log messages reach the instance that wrote them, and never a freed callback.

fmpy's C logger proxy (``fmpy.logging.addLoggerProxy``) keeps ONE Python callback for the whole
process; the kit's FmuSlave once gave it a callback per instance, so that every FMU's messages
went to the last slave set up, and after that slave was freed any FMU's log message called freed
memory: a segfault in fmi2GetReal's error path in one clean-clone CI run (an xdist worker that had
run an FmuSlave before tests/test_fmi_layer.py's reads through a gap of value references).
uvcosim.cosim.slaves.fmi2_log holds one callback for the process and routes by componentEnvironment."""
from __future__ import annotations

import subprocess
import sys

import pytest

from uvcosim.cosim.slaves.fmu import FmuSlave, SlaveError
from uvcosim.fmu_plant.build import ensure_fmu

NOT_A_VR = 999_999  # no variable of the plant

AFTER_A_FREED_SLAVE = f"""
import gc
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from uvcosim.cosim.slaves.fmu import FmuSlave
from uvcosim.fmu_plant.build import ensure_fmu

path = str(ensure_fmu(2))
slave = FmuSlave("first", path)
slave.setup(0.0)
slave.terminate()
del slave
gc.collect()
junk = [bytearray(64) for _ in range(100_000)]  # reuse what the freed callback held
md = read_model_description(path)
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="second")  # fmpy's default callbacks
fmu.instantiate()
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.exitInitializationMode()
try:
    fmu.getReal([{NOT_A_VR}])  # the FMU logs an error through the proxy
except FMICallException:
    print("refused")
fmu.terminate()
fmu.freeInstance()
"""


def test_an_fmu_logs_safely_after_an_fmu_slave_was_freed(tmp_path):
    ensure_fmu(2)
    proc = subprocess.run([sys.executable, "-c", AFTER_A_FREED_SLAVE], capture_output=True, text=True, cwd=tmp_path,
                          timeout=120, check=False)
    assert proc.returncode == 0, f"return code {proc.returncode}: {proc.stderr[-2000:]}"
    # fmpy's default logger prints the message (an unregistered componentEnvironment)
    assert f"[ERROR] fmi2GetReal: value reference {NOT_A_VR} is not a Real variable" in proc.stdout
    assert proc.stdout.rstrip().endswith("refused")


def test_each_fmu_slave_gets_its_own_log_messages():
    from fmpy.fmi1 import FMICallException
    from uvcosim.fmu_plant.testing import Plant
    path = ensure_fmu(2)
    first, second = FmuSlave("first", path), FmuSlave("second", path)
    first.setup(0.0)
    second.setup(0.0)  # set up last: the proxy's one callback was this slave's
    try:
        with pytest.raises(SlaveError, match=f"FMU log: .error. fmi2GetReal: value reference {NOT_A_VR} is not"):
            first._call("getReal", [NOT_A_VR])
        assert not any(str(NOT_A_VR) in line for line in second.log), second.log
        # the plant's test driver has a callback of its own, routed by the same registry
        plant = Plant(2, instance_name="driver")
        try:
            with pytest.raises(FMICallException):
                plant.fmu.getReal([NOT_A_VR + 1])
            with pytest.raises(SlaveError, match=f"value reference {NOT_A_VR + 2} is not"):
                second._call("getReal", [NOT_A_VR + 2])
            assert [m for _, _, m in plant.messages if "is not" in m] == [
                f"fmi2GetReal: value reference {NOT_A_VR + 1} is not a Real variable of this FMU"]
            assert not any(str(NOT_A_VR + 1) in line for line in first.log + second.log)
        finally:
            plant.close()
    finally:
        first.terminate()
        second.terminate()
