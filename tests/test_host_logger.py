"""FMI 2.0 log messages reach the instance that sent them, and a freed host never crashes the process.

fmpy's C logger proxy keeps ONE Python callback per process (fmi_layer/host_logger.py says why).
When each slave registered a callback of its own, a plant's error landed in the controller's log,
and once that slave was freed the next message of any FMU called freed memory: a segmentation
fault inside fmi2GetReal (seen once in CI, in tests/test_fmi_layer.py). The scenario runs in a
child process so that a crash fails this test instead of killing the test worker.
"""
from __future__ import annotations

import subprocess
import sys
import textwrap

SCENARIO = textwrap.dedent("""
    import gc
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from uvcosim.cosim.errors import SlaveError
    from uvcosim.cosim.slaves.fmu import FmuSlave
    from uvcosim.fmu_plant.build import ensure_fmu
    from uvcosim.fmu_plant.testing import open_plant

    NONE = 999999  # a value reference the plant does not have: the FMU logs an error
    path = ensure_fmu(2)
    a, b = FmuSlave("a", path), FmuSlave("b", path)
    a.setup(0.0)
    b.setup(0.0)
    try:
        a._call("getReal", [NONE])
    except SlaveError as e:
        print("a's error:", e)
    print("a log", len(a.log), "b log", len(b.log))
    b.terminate()
    del b
    gc.collect()
    try:
        a._call("getReal", [NONE])
    except SlaveError:
        pass
    print("a log after b freed", len(a.log))
    plant = open_plant(2)
    del a
    gc.collect()
    try:
        plant.fmu.getReal([NONE])
    except Exception:
        pass
    print("plant errors", len(plant.errors()))
    plant.close()
    del plant
    gc.collect()
    md = read_model_description(str(path))  # fmpy's default callbacks, as a plain fmpy user has them
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="plain")
    fmu.instantiate()
    try:
        fmu.getReal([NONE])
    except Exception:
        pass
    fmu.freeInstance()
    print("done")
""")


def test_log_messages_reach_their_own_instance_and_outlive_freed_hosts(tmp_path):
    proc = subprocess.run([sys.executable, "-c", SCENARIO], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path)
    assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    out = proc.stdout
    assert "a's error: getReal returned" in out or "a's error: fmi2GetReal returned" in out, out
    assert "FMU log: [error] fmi2GetReal: value reference 999999 is not a Real variable" in out, out
    assert "a log 1 b log 0" in out, out                  # the plant's error in its own log, not b's
    assert "a log after b freed 2" in out, out            # b freed: a still logs, no crash
    assert "plant errors 1" in out, out                   # fmu_plant.testing shares the one logger
    # fmpy's default callbacks print as fmpy prints, after uvcosim's hosts came and went
    assert "[ERROR] fmi2GetReal: value reference 999999 is not a Real variable of this FMU" in out, out
    assert out.rstrip().endswith("done"), out


def test_a_terminated_slave_leaves_no_receiver_behind():
    """A campaign's process creates thousands of slaves: each one's entry goes with its instance."""
    from uvcosim.cosim.slaves.fmu import FmuSlave
    from uvcosim.fmi_layer import host_logger
    from uvcosim.fmu_plant.build import ensure_fmu
    slave = FmuSlave("plant", ensure_fmu(2))
    slave.setup(0.0)
    number = slave._log_number
    assert number in host_logger._receivers
    slave.terminate()
    assert number not in host_logger._receivers
