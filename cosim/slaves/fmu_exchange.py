"""The hot path of an FMU slave: the preallocated exchange of inputs and outputs and the step.

:class:`FmuExchange` is the part of :class:`uvcosim.cosim.slaves.fmu.FmuSlave` that runs at every
communication point, once the instance is initialized: outputs are read with ONE get call per
output type per ``update_outputs`` (one getReal/getFloat64 for the plant) into preallocated buffers
(``get_output`` returns a view of them), inputs are set by value reference through preallocated
ctypes arrays: no lookup by name during a run. Each of these calls is bound once with all its
arguments (:mod:`uvcosim.cosim.slaves.fastcall`, else ctypes without fmpy's argtypes), and a
connection's source array is handed to the FMU in place (docs/component_set.md, "Speed side by
side"). An FMU that asks to end the simulation raises
:class:`uvcosim.cosim.system.slave.SimulationEnded`.
"""
from __future__ import annotations

import ctypes
import functools
from typing import Any

import numpy as np

from uvcosim.cosim.errors import SimulationEnded
from uvcosim.cosim.slaves.fmu_ports import FmuPort

__all__ = ["FmuExchange"]


class _RawFunction(ctypes._CFuncPtr):
    """A C function returning int, called without ctypes argtypes: each argument must already be a
    ctypes object of the C parameter's type (or a Python float for a double)."""
    _flags_ = ctypes._FUNCFLAG_CDECL
    _restype_ = ctypes.c_int


def _raw_function(function) -> _RawFunction:
    """The C function behind one of fmpy's (the same address), without fmpy's argtypes: the hot
    calls pass prebuilt ctypes arguments, so ctypes has nothing to convert or check."""
    return _RawFunction(ctypes.cast(function, ctypes.c_void_p).value)


#: The per-step methods whose work :meth:`FmuExchange.native_exchange` describes as C calls.
_HOT_METHODS = ("set_input", "update_outputs", "get_output", "do_step")


class FmuExchange:
    """Exchange and stepping of an initialized FMU instance (mixed into ``FmuSlave``, which holds
    ``_fmu``, ``fmi_version``, ``_fmu_ports``, ``log`` and ``_fail``)."""

    def _accessor(self, port: "FmuPort") -> tuple[str, Any]:
        """(FMI type name in the get/set function names, ctypes type) of a port's variables."""
        import ctypes as c
        t = port.fmi_type
        if self.fmi_version == 2:
            return {"Real": ("Real", c.c_double), "Integer": ("Integer", c.c_int), "Enumeration": ("Integer", c.c_int),
                    "Boolean": ("Boolean", c.c_int), "String": ("String", c.c_char_p)}[t]
        ctypes_of = {"Float64": c.c_double, "Float32": c.c_float, "Int8": c.c_int8, "UInt8": c.c_uint8,
                     "Int16": c.c_int16, "UInt16": c.c_uint16, "Int32": c.c_int32, "UInt32": c.c_uint32,
                     "Int64": c.c_int64, "UInt64": c.c_uint64, "Enumeration": c.c_int64, "Boolean": c.c_bool,
                     "String": c.c_char_p}
        return ("Int64" if t == "Enumeration" else t), ctypes_of[t]

    def _prepare_exchange(self) -> None:
        """Preallocate the buffers and ctypes arrays of the hot path: one get call per output type
        into a buffer of that C type (the plant's Float64 outputs: one call), one set call per input.

        Each hot call is bound once with all its fixed arguments (instance, value references,
        counts, buffer) by :meth:`_values_call` and :meth:`_step_call`: through the small
        extension :mod:`uvcosim.cosim.slaves.fastcall` where it builds, else through ctypes on the same C
        entry points without fmpy's argtypes (:func:`_raw_function`). Either way no Python frame
        and no argument conversion per call; the status check stays ours."""
        from ctypes import c_uint
        from uvcosim.cosim.slaves import fastcall as fmi_fastcall
        functions = self._fmu._functions
        self._fast = fmi_fastcall.module()
        self._component = ctypes.c_void_p(self._fmu.component)
        self._keep: list = []  # what the bound calls point to: alive as long as this instance
        v = self.fmi_version
        outputs = [fp for fp in self._fmu_ports.values() if fp.port.causality == "output"]
        by_type: dict[str, list] = {}
        for fp in outputs:
            by_type.setdefault(self._accessor(fp)[0], []).append(fp)
        self._out_view: dict[str, Any] = {}
        self._strings: list[tuple] = []
        getters, getter_args = [], []
        names = []
        # what the native loop needs (native_exchange): output port -> (address, size, float64?), input
        # port -> (set function, value references, count, values, function name, float64?), the get calls
        native_out: dict[str, tuple] = {}
        native_in: dict[str, tuple] = {}
        native_get: list[tuple] = []
        for type_name, ports in by_type.items():
            vrs = [vr for fp in ports for vr in fp.vrs]
            n_values = sum(fp.port.size for fp in ports)
            vr_array = (c_uint * len(vrs))(*vrs)
            function = functions[f"fmi{v}Get{type_name}"]
            if type_name == "String":
                values = (self._accessor(ports[0])[1] * n_values)()
                self._strings.append((ports, function, vr_array, len(vrs), values, n_values))
                for fp in ports:
                    self._out_view[fp.port.name] = [""] * fp.port.size
                continue
            buffer = np.zeros(n_values, dtype=self._accessor(ports[0])[1])
            offset = 0
            for fp in ports:
                view = buffer[offset:offset + fp.port.size]
                view.flags.writeable = False  # get_output's callers must not modify it
                self._out_view[fp.port.name] = view
                native_out[fp.port.name] = (view.ctypes.data, fp.port.size, buffer.dtype == np.float64)
                offset += fp.port.size
            native_get.append((ctypes.cast(function, ctypes.c_void_p).value, ctypes.addressof(vr_array), len(vrs),
                               buffer.ctypes.data, n_values, f"fmi{v}Get{type_name}"))
            getter_args.append((function, vr_array, buffer))
            getters.append(self._values_call(*getter_args[-1]))
            names.append(f"fmi{v}Get{type_name}")
        self.get_output = self._out_view.__getitem__  # the hot path: no Python frame per read
        if len(getters) == 1:  # the common case (the plant): one call, no loop
            self._get_outputs = getters[0]
            self._get_names = names
            if not self._strings:  # the hot path binds this instance's own update_outputs(t)
                def failed(status, fail=self._fail, function=names[0]):
                    raise fail(function, status)
                self.update_outputs = self._values_call(*getter_args[0], keep=False, on_error=failed)
        else:
            self._get_outputs = None
            self._getters = list(zip(getters, names))
            self._get_names = names
        self._in: dict[str, list] = {}
        for fp in self._fmu_ports.values():
            if fp.port.causality != "input":
                continue
            type_name, ctype = self._accessor(fp)
            buf = np.zeros(fp.port.size, dtype=ctype)
            vr_array = (c_uint * len(fp.vrs))(*fp.vrs)
            function = functions[f"fmi{v}Set{type_name}"]
            # [buffer, its setter, function name, the source array passed in place, its setter,
            #  (function, value references) to bind another, the array of the last call]
            self._in[fp.port.name] = [buf, self._values_call(function, vr_array, buf), f"fmi{v}Set{type_name}",
                                      None, None, (function, vr_array), None]
            native_in[fp.port.name] = (ctypes.cast(function, ctypes.c_void_p).value, ctypes.addressof(vr_array),
                                       len(fp.vrs), fp.port.size, f"fmi{v}Set{type_name}", buf.dtype == np.float64)
        self._step_name = f"fmi{v}DoStep"
        if v == 3:
            from fmpy.fmi3 import fmi3Boolean, fmi3Float64
            self._fmu3_flags = [fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()]
        self._do_step = self._step_call(functions[self._step_name])
        flags = tuple(ctypes.addressof(f) for f in self._fmu3_flags) if v == 3 else (None,) * 4
        self._native = None if self._fast is None else {
            "module": self._fast, "outputs": native_out, "inputs": native_in, "get": native_get,
            "step": (v, ctypes.cast(functions[self._step_name], ctypes.c_void_p).value, self._component.value, *flags)}
        if v == 2:  # the hot path: this instance's own do_step(t, h), checking its status
            self.do_step = self._step_call(functions[self._step_name], on_error=self._step_failed)

    def _values_call(self, function, vr_array, values: np.ndarray, keep: bool = True, on_error=None):
        """A callable: ``function(instance, vr_array, n, values[, n_values])`` (an fmiNGetX or
        fmiNSetX of fmpy's). It returns the FMI status; with ``on_error`` it takes any arguments,
        returns None on ok or warning and ``on_error(status)`` else. ``keep``: hold ``vr_array``
        and ``values`` here (else the caller holds them as long as the callable)."""
        if keep:
            self._keep += [vr_array, values]
        address, n_vr, n_values = values.ctypes.data, len(vr_array), values.size
        if self._fast is not None:
            return self._fast.values_call(self.fmi_version, ctypes.cast(function, ctypes.c_void_p).value,
                                          self._component.value, ctypes.addressof(vr_array), n_vr, address, n_values,
                                          on_error)
        tail = () if self.fmi_version == 2 else (ctypes.c_size_t(n_values),)
        call = functools.partial(_raw_function(function), self._component, vr_array, ctypes.c_size_t(n_vr),
                                 ctypes.c_void_p(address), *tail)
        if on_error is None:
            return call

        def checked(*_, call=call):
            status = call()
            if status > 1:
                return on_error(status)
        return checked

    def _step_call(self, function, on_error=None):
        """A callable ``(t, h)``: fmi2DoStep(instance, t, h, true) or fmi3DoStep with this instance's
        flags. It returns the FMI status; with ``on_error``, None on ok or warning and
        ``on_error(status, t)`` else."""
        v3 = self.fmi_version == 3
        flags = self._fmu3_flags if v3 else []
        if self._fast is not None:
            return self._fast.step_call(self.fmi_version, ctypes.cast(function, ctypes.c_void_p).value,
                                        self._component.value, on_error, *(ctypes.addressof(f) for f in flags))
        # without argtypes ctypes converts no float: t and h go through two c_double (.value takes any real)
        t_arg, h_arg = ctypes.c_double(), ctypes.c_double()
        if v3:
            from fmpy.fmi3 import fmi3Boolean
            rest = (fmi3Boolean(True), *(ctypes.byref(f) for f in flags))
        else:
            rest = (ctypes.c_int(1),)
        step = functools.partial(_raw_function(function), self._component, t_arg, h_arg, *rest)

        def call(t, h):
            t_arg.value = t
            h_arg.value = h
            status = step()
            if on_error is None:
                return status
            if status > 1:
                return on_error(status, t)
        return call

    def native_exchange(self) -> dict | None:
        """The exchange of this instance as C calls, for the master's native loop
        (:mod:`uvcosim.cosim.algorithm.fixed_step`, "The native loop"), or None where there is none (no
        fastcall extension, not set up; String outputs are read back in Python, as here). The addresses stay valid until ``terminate``.

        ``module``: the extension (its ``Loop``); ``outputs``: port -> (address, size, float64?);
        ``inputs``: port -> ("set", FMI version, function, instance, value references, count, size,
        function name, float64?);
        ``evaluate``: the get calls of ``update_outputs`` as loop operations with their function names;
        ``step``: (FMI version, doStep, instance, the FMI 3 flags' and last time's addresses);
        ``fail(function, status)``: the exception the Python path raises for that status;
        ``step_outcome(status, t)``: raises what ``do_step`` raises after that status (or the FMI 3
        flag ``terminateSimulation``)."""
        native = getattr(self, "_native", None)
        if native is None or self._fmu is None:
            return None
        cls = type(self)
        if any(getattr(cls, name) is not getattr(FmuExchange, name) for name in _HOT_METHODS):
            return None  # a subclass does more per call than these C calls: it keeps the Python loop
        v = self.fmi_version
        evaluate = [((1, v, fn, self._component.value, vr, n_vr, values, n_values,
                      None, None, None, None, None, None, None), name)
                    for fn, vr, n_vr, values, n_values, name in native["get"]]
        if self._strings:  # the texts are copied in Python, as update_outputs does, after the numbers
            evaluate.append(((5, v, None, None, None, 0, None, 0, None, None, None, None, None, None,
                              self._read_strings), f"fmi{v}GetString"))
        return {"module": native["module"], "outputs": native["outputs"],
                "inputs": {port: ("set", v, entry[0], self._component.value, *entry[1:])
                           for port, entry in native["inputs"].items()},
                "evaluate": evaluate,
                "step": native["step"], "fail": self._fail, "step_outcome": self._step_outcome}

    def _step_outcome(self, status: int, t: float) -> None:
        """What :meth:`do_step` does after its doStep returned ``status`` (the native loop's report)."""
        if status > 1:
            self._step_failed(status, t)
        if self.fmi_version == 3 and self._fmu3_flags[1].value:
            reached = float(self._fmu3_flags[3].value)
            raise SimulationEnded(f"the FMU asked to end the simulation (fmi3DoStep terminateSimulation) at "
                                  f"t = {reached:.9g} s" + (f"; FMU log: {self.log[-1]}" if self.log else ""), reached)

    def set_input(self, name: str, value: np.ndarray) -> None:
        entry = self._in[name]
        if value is entry[3]:  # the same source array as before (a connection): the FMU reads it directly
            status = entry[4]()
        else:
            buf = entry[0]
            buf[:] = value
            status = entry[1]()
            if value is not entry[6]:
                entry[6] = value  # a candidate: passed by address if it comes again next time
            elif (type(value) is np.ndarray and value.dtype == buf.dtype and value.shape == buf.shape
                    and value.flags.c_contiguous and not value.flags.writeable):
                # the same read-only array twice in a row (an output view of a slave: memory of
                # fixed address that only its owner changes): from now on the FMU reads it in place
                entry[3] = value
                entry[4] = self._values_call(*entry[5], value, keep=False)  # the entry holds them
        if status > 1:
            raise self._fail(entry[2], status)

    def update_outputs(self, t: float) -> None:
        if self._get_outputs is not None:
            status = self._get_outputs()
            if status > 1:
                raise self._fail(self._get_names[0], status)
        else:
            for get, function in self._getters:
                status = get()
                if status > 1:
                    raise self._fail(function, status)
        if self._strings:
            self._read_strings()

    def _read_strings(self) -> None:
        """String outputs: the texts are copied at once (the FMU owns them only until its next call)."""
        for ports, function, vr_array, n_vr, values, n_values in self._strings:
            status = function(self._fmu.component, vr_array, n_vr, values) if self.fmi_version == 2 else \
                function(self._fmu.component, vr_array, n_vr, values, n_values)
            if status > 1:
                raise self._fail(f"fmi{self.fmi_version}GetString", status)
            offset = 0
            for fp in ports:
                self._out_view[fp.port.name] = [(b or b"").decode("utf-8", "replace")
                                                for b in values[offset:offset + fp.port.size]]
                offset += fp.port.size

    def get_output(self, name: str) -> np.ndarray:
        return self._out_view[name]

    def do_step(self, t: float, h: float) -> None:
        status = self._do_step(t, h)
        if status > 1 or (self.fmi_version == 3 and self._fmu3_flags[1].value):  # discard too: not done as asked
            self._step_outcome(status, t)

    def _step_failed(self, status: int, t: float) -> None:
        """doStep returned discard, error or fatal: the FMU's end of the simulation (FMI 2: discard
        with fmi2Terminated) or a :class:`SlaveError`."""
        if status == 2 and self.fmi_version == 2 and self._asks_to_terminate():
            reached = self._last_successful_time(t)
            raise SimulationEnded(f"the FMU asked to end the simulation (fmi2DoStep returned discard, "
                                  f"fmi2Terminated is true) at t = {reached:.9g} s"
                                  + (f"; FMU log: {self.log[-1]}" if self.log else ""), reached)
        raise self._fail(self._step_name, status)

    def _asks_to_terminate(self) -> bool:
        """FMI 2: ``fmi2GetBooleanStatus(fmi2Terminated)`` after a discarded doStep."""
        from fmpy.fmi2 import fmi2Boolean
        value = fmi2Boolean()
        try:
            status = self._fmu._functions["fmi2GetBooleanStatus"](self._fmu.component, 3, ctypes.byref(value))  # fmi2Terminated
        except Exception:
            return False
        return status == 0 and bool(value.value)

    def _last_successful_time(self, t: float) -> float:
        """FMI 2: ``fmi2GetRealStatus(fmi2LastSuccessfulTime)``, else t (the step was not done)."""
        value = ctypes.c_double()
        try:
            status = self._fmu._functions["fmi2GetRealStatus"](self._fmu.component, 2, ctypes.byref(value))  # fmi2LastSuccessfulTime
        except Exception:
            return t
        return float(value.value) if status == 0 else t

