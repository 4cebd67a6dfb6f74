"""The slaves wing: the kinds of slave besides a Python class.

Vocabulary:

- **FMU slave**: a co-simulation FMU (FMI 2.0 or 3.0) over fmpy's low-level API
  (:class:`FmuSlave`; its ports from the model description, :mod:`.fmu_ports`; its file,
  :mod:`.fmu_file`; its hot path, :mod:`.fmu_exchange`; fast FMI calls, :mod:`.fastcall`; the one
  FMI 2.0 logger callback of the process, routing each message to its instance, :mod:`.fmi2_log`);
  fmpy itself is imported only when an FMU is read;
- **process slave**: a slave run in a child process of its own (or shared by name), driven over
  a socket pair (:class:`ProcessSlave`, :class:`ChildProcess`; the messages
  :mod:`.process_protocol`, the child :mod:`.process_child`);
- **toy slaves**: small slaves with closed-form answers for tests and examples (:mod:`.toy`).
"""
from uvcosim.cosim.slaves.fmu import FmuSlave as FmuSlave
from uvcosim.cosim.slaves.fmu import ParameterErrors as ParameterErrors
from uvcosim.cosim.slaves.fmu import resolve_fmu as resolve_fmu
from uvcosim.cosim.slaves.process import ChildProcess as ChildProcess
from uvcosim.cosim.slaves.process import ProcessSlave as ProcessSlave

__all__ = ["ChildProcess", "FmuSlave", "ParameterErrors", "ProcessSlave", "resolve_fmu"]
