"""An FMU as a slave: FMI 2.0 and 3.0 co-simulation over fmpy's low-level API.

This module holds the slave's description, parameters and life cycle; the ports come from
:mod:`uvcosim.cosim.slaves.fmu_ports`, the file from :mod:`uvcosim.cosim.slaves.fmu_file`, the
hot path (exchange and step) from :mod:`uvcosim.cosim.slaves.fmu_exchange`.

Scalar variables ``x[1]`` .. ``x[n]`` of the same causality and type form one port ``x`` of size
n (``M[i,j]`` for i = 1..r, j = 1..c form a port of size r*c, row-major); an FMI 3 array
variable is one port (its size from fixed dimensions, or from the structural parameters it names,
their start values or the values the system gives); units and descriptions come from the model
description. Inputs and outputs of every numeric type become ports (FMI 2 Real, Integer,
Enumeration, Boolean; FMI 3 Float32, Float64, every integer width, Enumeration, Boolean), each
read and written with its own get/set function into a buffer of its own C type; String outputs
become ports that can be recorded, not connected. A variable that cannot be a port (a Binary or
Clock variable, a String input) is listed in ``unportable`` with the reason.

The instance is created once per run, in ``setup``, which also sets the parameters (FMI 3
structural parameters first, in Configuration Mode) and goes through initialization mode (enter
and exit: the FMU checks its parameters there), so that a bad value fails in the master's
checking phase, before any output file exists; a value the FMU refuses is noted and the FMU
instantiated again without it, so that every refused value is reported (:class:`ParameterErrors`).
Inputs are then set in step mode before the first ``doStep``; the outputs are read with ONE
get call per output type per ``update_outputs`` (one getReal/getFloat64 for the plant) into
preallocated buffers (``get_output`` returns a view of them),
and inputs are set by value reference through preallocated ctypes arrays: no lookup by name
during a run. Each of these calls is bound once with all its arguments (:mod:`uvcosim.cosim.slaves.fastcall`,
else ctypes without fmpy's argtypes), and a connection's source array is handed to the FMU in
place (docs/component_set.md, "Speed side by side"). Direct feedthrough comes from ModelStructure: an output listed with a
``dependencies`` attribute depends on the inputs among them; an output without that attribute
depends on every input (FMI 2.0 section 2.2.8, FMI 3.0 section 2.4.8).

An FMI status of error or fatal (discard too, in doStep) raises :class:`SlaveError` naming the
function, the status and the FMU's last log message (captured by the logger callback). An FMU that
asks to end the simulation (FMI 2: doStep returns fmi2Discard and ``fmi2GetBooleanStatus
(fmi2Terminated)`` is true; FMI 3: ``terminateSimulation``) raises
:class:`uvcosim.cosim.system.slave.SimulationEnded` instead, which ends the run cleanly.
"""
from __future__ import annotations

import hashlib
import shutil
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np

from uvcosim.cosim.slaves.fmu_exchange import FmuExchange
from uvcosim.cosim.slaves.fmu_file import FEEDTHROUGH_TAG as FEEDTHROUGH_TAG  # re-exported
from uvcosim.cosim.slaves.fmu_file import declares_feedthrough_without_step
from uvcosim.cosim.slaves.fmu_file import resolve_fmu as resolve_fmu  # re-exported
from uvcosim.cosim.slaves.fmu_ports import FMU_OWN_START as FMU_OWN_START  # re-exported
from uvcosim.cosim.slaves.fmu_ports import INTEGER_RANGES as INTEGER_RANGES  # re-exported
from uvcosim.cosim.slaves.fmu_ports import UNPORTABLE as UNPORTABLE  # re-exported
from uvcosim.cosim.slaves.fmu_ports import FmuPort as FmuPort  # re-exported
from uvcosim.cosim.slaves.fmu_ports import describe_ports as describe_ports  # re-exported
from uvcosim.cosim.slaves.fmu_ports import integer_range as integer_range  # re-exported
from uvcosim.cosim.slaves.fmu_ports import integer_value_error, structural_values, variable_kind, variable_size
from uvcosim.cosim.system.names import suggest
from uvcosim.cosim.system.slave import Slave, SlaveError

__all__ = ["FmuSlave", "ParameterErrors", "declares_feedthrough_without_step", "integer_value_error", "structural_values"]

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


class ParameterErrors(SlaveError):
    """Every parameter value an FMU refused in ``setup`` (``problems``: one message each)."""

    def __init__(self, problems: list[str]):
        super().__init__("; ".join(problems))
        self.problems = list(problems)


class _Refused(Exception):
    """One parameter the FMU refused (its variable names and the message)."""

    def __init__(self, names: tuple, message: str):
        super().__init__(message)
        self.names, self.message = names, message


class FmuSlave(FmuExchange, Slave):
    """A co-simulation FMU (FMI 2.0 or 3.0) as a slave of the master.

    ``FmuSlave("plant", "RexROV.fmu")`` reads the model description only; the FMU is extracted
    and instantiated in ``setup``.
    """

    def __init__(self, name: str, path: str | Path):
        from fmpy import read_model_description
        self.name = name
        self.path = Path(path)
        try:
            self.md = read_model_description(str(self.path), validate=False)
        except Exception as e:
            raise ValueError(f"cannot read the model description of {str(self.path)!r}: {e}") from None
        self.fmi_version = int(str(self.md.fmiVersion).split(".")[0])
        if self.fmi_version not in (2, 3):
            raise ValueError(f"{self.path.name}: FMI {self.md.fmiVersion} is not supported (2.0 and 3.0 are)")
        if self.md.coSimulation is None:
            raise ValueError(f"{self.path.name}: the FMU does not support co-simulation")
        #: structural parameters (FMI 3): value reference -> value (start, or as set)
        self._structural = structural_values(self.md)
        #: variable name -> why it is not a port (Binary, Clock, String input)
        self.unportable: dict[str, str] = {}
        self.ports, self._fmu_ports, self._scalars = describe_ports(self.md, self._structural, self.unportable)
        #: the structural parameters, set before the other parameters (``uvcosim.cosim.formats.system_file``)
        self.STRUCTURAL_PARAMETERS = tuple(v.name for v in self.md.modelVariables
                                           if v.causality == "structuralParameter")
        #: outputs read after set_input and before do_step follow those inputs (the FMU says so)
        self.feedthrough_without_step = declares_feedthrough_without_step(self.path)
        self._pending: dict[tuple[str, ...], tuple[str, list, list]] = {}
        self._fmu = None
        self._unzip_dir = None
        self.log = deque(maxlen=50)
        self._initialized = False
        self._terminated = False
        self._skip: dict = {}

    # -- description -------------------------------------------------------------------
    def feedthrough(self) -> dict[str, set[str]]:
        # by variable name: FMI 2 value references are unique per base type only (Real 1, Integer 1...)
        port_of = {}
        for name, fp in self._fmu_ports.items():
            for var in fp.variables:
                port_of[var.name] = name
        inputs = set(self.ports_of("input"))
        result: dict[str, set[str]] = {name: set() for name in self.ports_of("output")}
        listed: set[str] = set()
        for unknown in self.md.outputs:
            port = port_of.get(unknown.variable.name)
            if port not in result:
                continue
            listed.add(port)
            if unknown.dependencies is None:
                result[port] |= inputs
            else:
                result[port] |= {port_of[d.name] for d in unknown.dependencies if port_of.get(d.name) in inputs}
        for port in set(result) - listed:  # not in ModelStructure: assume the worst
            result[port] = set(inputs)
        return result

    def element_units(self, name: str) -> list[str]:
        """The unit of each element of a port (FMU variables carry one unit each)."""
        return list(self._fmu_ports[name].units)

    def metadata(self) -> dict:
        digest = hashlib.sha256(self.path.read_bytes()).hexdigest() if self.path.is_file() else None
        md = self.md
        return {"path": self.path.name, "sha256": digest, "fmiVersion": md.fmiVersion, "modelName": md.modelName,
                "guid": md.guid, "version": md.version, "generationTool": md.generationTool,
                "generationDateAndTime": md.generationDateAndTime}

    # -- parameters ----------------------------------------------------------------------
    def set_parameter(self, name: str, value: Any, where: str = "the system") -> None:
        """Set a parameter port (``eta0 = [..6 values..]``, a matrix from a nested list) or one
        scalar variable (``"eta0[3]" = 2.0``). Applied in ``setup`` before initialization."""
        if name in self.ports and self.ports[name].causality == "parameter":
            fp = self._fmu_ports[name]
            variables, shape, kind = fp.variables, fp.shape, fp.port.kind
            label = name
        elif name in self._scalars and self._scalars[name].causality in ("parameter", "structuralParameter"):
            var = self._scalars[name]
            variables, shape, kind, label = [var], (), variable_kind(var), name
        else:
            known = sorted(self.ports_of("parameter"))
            causality = self.ports[name].causality if name in self.ports else (
                self._scalars[name].causality if name in self._scalars else None)
            if causality is not None:
                raise KeyError(f"{self.name}: {name!r} is an {causality}, not a parameter")
            if name in self.unportable:
                raise KeyError(f"{self.name}: {name!r} cannot be set: {self.unportable[name]}")
            raise KeyError(f"{self.name}: no parameter {name!r}{suggest(name, known)}")
        if self._fmu is not None:
            raise SlaveError(f"{self.name}: parameter {name!r} set after setup; parameters are applied "
                             "before initialization")
        values = self._coerce(label, value, shape, kind,
                              len(variables) if len(variables) > 1 else variable_size(variables[0], self._structural),
                              where, variables[0].type, self.fmi_version)
        structural = variables[0].causality == "structuralParameter"
        if structural:  # the sizes of the arrays that name it change: describe the ports again
            if not 0 <= values[0] <= 10**6:
                raise ValueError(f"parameter {label!r} = {value!r} from {where}: a structural parameter "
                                 "(an array size) must be 0 .. 1000000")
            self._structural[variables[0].valueReference] = values[0]
            self.unportable = {}
            self.ports, self._fmu_ports, self._scalars = describe_ports(self.md, self._structural, self.unportable)
        self._pending[tuple(v.name for v in variables)] = (kind, [v.valueReference for v in variables], values,
                                                           variables[0].type, structural)

    @staticmethod
    def _coerce(name, value, shape, kind, size, where, fmi_type="Integer", fmi_version=2) -> list:
        if kind == "string":
            if not isinstance(value, str):
                raise ValueError(f"parameter {name!r} = {value!r} from {where}: expected a string")
            from uvcosim.cosim.system.text_values import check_text  # no NUL, valid UTF-8 (issue 25.5)
            return [check_text(name, value, where)]
        if kind == "boolean":
            flat = np.ravel(np.asarray(value, dtype=object))
            if flat.size != size or not all(isinstance(v, (bool, np.bool_)) or v in (0, 1) for v in flat):
                raise ValueError(f"parameter {name!r} = {value!r} from {where}: expected "
                                 f"{'true or false' if size == 1 else f'{size} booleans'}")
            return [bool(v) for v in flat]
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"parameter {name!r} = {value!r} from {where}: expected "
                             f"{'a number' if size == 1 else f'{size} numbers'}") from None
        if arr.ndim == 0 and size > 1:
            raise ValueError(f"parameter {name!r} from {where}: expected {size} values"
                             f"{' as a nested list of shape ' + str(list(shape)) if len(shape) == 2 else ''}, "
                             f"got one number")
        if len(shape) == 2 and arr.ndim == 2 and arr.shape != tuple(shape):
            raise ValueError(f"parameter {name!r} from {where}: expected shape {list(shape)}, got {list(arr.shape)}")
        if arr.size != size:
            raise ValueError(f"parameter {name!r} from {where}: expected {size} value(s), got {arr.size}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"parameter {name!r} = {value!r} from {where}: not a finite number")
        if kind == "integer":  # exact Python ints where given: 2**32 must not pass through float
            flat = np.ravel(np.asarray(value, dtype=object)) if not isinstance(value, bool) else [value]
            for element in flat:
                problem = integer_value_error(name, element, where, fmi_type, fmi_version)
                if problem:
                    if size > 1:
                        problem = problem.replace(f"{name!r} = {element!r}", f"{name!r} = {value!r} (element {element!r})")
                    raise ValueError(problem)
            return [int(v) if isinstance(v, (int, np.integer)) else int(float(v)) for v in flat]
        return [float(v) for v in arr.ravel()]

    # -- lifecycle -----------------------------------------------------------------------
    def _log(self, status: int, category: bytes | None, message: bytes | None) -> None:
        text = message.decode("utf-8", "replace") if message else ""
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        self.log.append(f"[{label}] {text}")

    def _fail(self, function: str, status: int) -> SlaveError:
        label = _STATUS[status] if 0 <= status < len(_STATUS) else f"illegal status {status}"
        last = f"; FMU log: {self.log[-1]}" if self.log else ""
        return SlaveError(f"{function} returned {label}{last}")

    def _call(self, function: str, *args):
        from fmpy.fmi1 import FMICallException
        try:
            return getattr(self._fmu, function)(*args)
        except FMICallException as e:
            raise self._fail(e.function, e.status) from None

    def setup(self, start_time: float) -> None:
        """Instantiate, set the parameters, initialize. A parameter the FMU refuses is noted and the
        FMU is instantiated again without it (after an error status FMI allows no further call on
        that instance), so that every refused parameter is found; then :class:`ParameterErrors`
        lists them all (the instance is set up without them, to be terminated)."""
        if self._fmu is not None:  # never a second instance without freeing the first
            raise SlaveError(f"{self.name}: setup called twice without terminate")
        refused: dict[tuple, str] = {}
        for _ in range(len(self._pending) + 1):
            try:
                self._setup_once(start_time, refused)
                break
            except _Refused as e:
                refused[e.names] = e.message
                self.terminate()
        else:  # every parameter refused and still failing: give up with what was found
            raise ParameterErrors(list(refused.values()))
        if refused:
            raise ParameterErrors(list(refused.values()))

    def _setup_once(self, start_time: float, refused: dict) -> None:
        import fmpy
        self._skip = refused
        self._initialized = self._terminated = False  # a terminated slave may be set up again
        self._unzip_dir = fmpy.extract(str(self.path))
        md = self.md
        if self.fmi_version == 2:
            from fmpy.fmi2 import FMU2Slave

            from uvcosim.fmi_layer import host_logger
            self._fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._unzip_dir,
                                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.name)
            # the process's one logger, this slave found by componentEnvironment (host_logger says why)
            host_logger.release(getattr(self, "_log_number", None))
            callbacks, self._log_number = host_logger.callbacks(self._log)
            self._callbacks = callbacks  # keep the callbacks alive as long as the instance
            try:
                self._fmu.instantiate(callbacks=callbacks, loggingOn=False)
            except Exception as e:
                raise SlaveError(f"fmi2Instantiate failed: {e}"
                                 + (f"; FMU log: {self.log[-1]}" if self.log else "")) from None
            self._call("setupExperiment", None, start_time)
            self._apply_parameters()
            self._call("enterInitializationMode")
            self._call("exitInitializationMode")  # the FMU checks its parameters here: fail in setup
        else:
            from fmpy.fmi3 import FMU3Slave
            self._fmu = FMU3Slave(guid=md.instantiationToken, unzipDirectory=self._unzip_dir,
                                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.name)
            self._fmu3_logger = lambda env, status, category, message: self._log(status, category, message)
            try:
                self._fmu.instantiate(loggingOn=False, logMessage=self._fmu3_logger)
            except Exception as e:
                raise SlaveError(f"fmi3InstantiateCoSimulation failed: {e}"
                                 + (f"; FMU log: {self.log[-1]}" if self.log else "")) from None
            if any(entry[4] for entry in self._pending.values()):  # structural parameters: Configuration Mode
                self._call("enterConfigurationMode")
                self._apply_parameters(structural=True)
                self._call("exitConfigurationMode")
            self._apply_parameters()
            self._call("enterInitializationMode", None, start_time)
            self._call("exitInitializationMode")  # FMI 3: co-simulation enters step mode here
        self._initialized = True
        self._prepare_exchange()

    def _apply_parameters(self, structural: bool = False) -> None:
        """Set the pending parameter values of one group: the structural parameters (FMI 3, set in
        Configuration Mode) or the others. Each with the setter of its own type."""
        v2 = self.fmi_version == 2
        for names, (kind, vrs, values, fmi_type, is_structural) in self._pending.items():
            if is_structural != structural or names in self._skip:
                continue
            try:
                self._set_values(v2, kind, fmi_type, vrs, values)
            except SlaveError as e:
                raise _Refused(names, str(e)) from None

    def _set_values(self, v2: bool, kind: str, fmi_type: str, vrs: list, values: list) -> None:
        """Set the values of one parameter with the setter of its type."""
        if kind == "real":
            self._call("setReal" if v2 else ("setFloat32" if fmi_type == "Float32" else "setFloat64"), vrs, values)
        elif kind == "integer":  # FMI 3 has one setter per integer width; enumerations are Int64
            self._call("setInteger" if v2 else ("setInt64" if fmi_type == "Enumeration" else f"set{fmi_type}"),
                       vrs, values)
        elif kind == "boolean":
            self._call("setBoolean", vrs, values)
        elif kind == "string":
            self._call("setString", vrs, values)


    def terminate(self) -> None:
        if self._terminated or self._fmu is None:
            return
        self._terminated = True
        fmu, self._fmu = self._fmu, None
        try:
            if self._initialized:
                try:
                    fmu.terminate()
                except Exception:
                    pass  # after an error the FMU may refuse terminate; freeing still applies
            if fmu.component is not None:
                fmu.freeInstance()
            else:  # instantiate failed: nothing to free but the library
                fmu.freeLibrary()
        finally:
            if self.fmi_version == 2:  # after freeInstance: its last messages still reach this slave
                from uvcosim.fmi_layer import host_logger
                host_logger.release(getattr(self, "_log_number", None))
                self._log_number = None
            if self._unzip_dir:
                shutil.rmtree(self._unzip_dir, ignore_errors=True)
