"""Drive the plant FMU through fmpy's low-level API (tests, benchmarks, scripts).

    plant = open_plant(2, {"current_enabled": False})
    out = plant.run(t_end=20.0, h=0.01, thrust=lambda t: np.full(8, 100.0))
    out["eta"]  # (n+1, 6), at t = 0, h, 2h, ...
    plant.close()

Log messages of the FMU are collected in ``plant.messages`` (status, category, text).
"""
from __future__ import annotations

import ctypes
import weakref
from pathlib import Path
from typing import Callable

import numpy as np

from uvcosim.fmu_plant.build import ensure_fmu

OUTPUT_GROUPS = {"eta": 6, "eta_meas": 6, "nu": 6, "eta_dot": 6, "v_current": 3, "u_applied": 8, "eta_meas_time": 6}

# fmpy's C logger proxy keeps ONE Python callback for the whole process, whichever instance
# registered it last: the callback here is permanent and routes by componentEnvironment through the
# process-wide registry on fmpy.logging that the master's FmuSlave uses too
# (uvcosim.cosim.slaves.fmi2_log, which this package may not import), so that each message reaches
# its own instance whichever of the two callbacks the proxy holds.
_REGISTRY = "uvcosim_fmi2_sinks"


def _sinks() -> dict:
    import fmpy.logging
    return fmpy.logging.__dict__.setdefault(_REGISTRY, {})


def _dispatch_log2(env, name, status, category, message):
    ref = _sinks().get(int(env or 0))
    target = ref() if ref is not None else None
    if target is not None:
        target(int(status), category, message)


_LOGGER2 = None


class Plant:
    """One instance of the plant FMU, instantiated and (unless ``initialize=False``) initialised."""

    def __init__(self, fmi_version: int = 2, params: dict | None = None, fmu_path: Path | None = None,
                 instance_name: str = "plant", initialize: bool = True, start_time: float = 0.0,
                 logging_on: bool = False):
        import fmpy
        self.fmi_version = fmi_version
        self.path = Path(fmu_path) if fmu_path else ensure_fmu(fmi_version)
        self.md = fmpy.read_model_description(str(self.path))
        self.unzipdir = fmpy.extract(str(self.path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str, str]] = []
        ident = self.md.coSimulation.modelIdentifier
        if fmi_version == 2:
            from fmpy.fmi2 import (FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                                   fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE)
            from fmpy import calloc, free
            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir, modelIdentifier=ident,
                                 instanceName=instance_name)
            global _LOGGER2
            if _LOGGER2 is None:
                _LOGGER2 = fmi2CallbackLoggerTYPE(_dispatch_log2)
            self._env_id = id(self)
            _sinks()[self._env_id] = weakref.WeakMethod(self._log2)
            cb = fmi2CallbackFunctions()
            cb.logger = _LOGGER2
            cb.componentEnvironment = ctypes.c_void_p(self._env_id)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            try:
                from fmpy.logging import addLoggerProxy
                addLoggerProxy(ctypes.byref(cb))   # formats the printf-style message in C
            except Exception:  # pragma: no cover - the proxy ships with fmpy
                pass
            self._callbacks = cb
            self.fmu.instantiate(callbacks=cb, loggingOn=logging_on)
        else:
            from fmpy.fmi3 import FMU3Slave
            self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.unzipdir, modelIdentifier=ident,
                                 instanceName=instance_name)
            self.fmu.instantiate(loggingOn=logging_on, logMessage=self._log3)
        self.time = start_time
        self.start_time = start_time
        if params:
            self.set(params)
        if initialize:
            self.initialize()

    # -- logging -------------------------------------------------------------------------
    def _log2(self, status, category, message):
        self.messages.append((int(status), category.decode(), message.decode()))

    def _log3(self, env, status, category, message):
        self.messages.append((int(status), category.decode(), message.decode()))

    def errors(self) -> list[str]:
        return [m for s, _, m in self.messages if s >= 3]

    # -- values --------------------------------------------------------------------------
    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def set(self, params: dict) -> None:
        """Set variables by name (scalars, or a sequence for a vector/matrix base name)."""
        for name, value in params.items():
            if name not in self.vars and np.ndim(value) > 0:
                flat = np.asarray(value, dtype=float)
                if flat.ndim == 1:
                    items = {f"{name}[{i + 1}]": x for i, x in enumerate(flat)}
                else:
                    items = {f"{name}[{i + 1},{j + 1}]": flat[i, j]
                             for i in range(flat.shape[0]) for j in range(flat.shape[1])}
                self.set(items)
                continue
            var = self.vars[name]
            t = var.type
            if t in ("Real", "Float64"):
                (self.fmu.setReal if self.fmi_version == 2 else self.fmu.setFloat64)([var.valueReference], [float(value)])
            elif t in ("Integer", "Int32"):
                (self.fmu.setInteger if self.fmi_version == 2 else self.fmu.setInt32)([var.valueReference], [int(value)])
            elif t == "Boolean":
                self.fmu.setBoolean([var.valueReference], [bool(value)])
            else:
                raise TypeError(f"variable {name!r} has type {t}")

    def get_real(self, names: list[str]) -> np.ndarray:
        vrs = [self.vr(n) for n in names]
        return np.array(self.fmu.getReal(vrs) if self.fmi_version == 2 else self.fmu.getFloat64(vrs))

    def output_vrs(self, group: str) -> list[int]:
        return [self.vr(f"{group}[{i + 1}]") for i in range(OUTPUT_GROUPS[group])]

    # -- lifecycle -----------------------------------------------------------------------
    def initialize(self) -> None:
        if self.fmi_version == 2:
            self.fmu.setupExperiment(startTime=self.start_time)
            self.fmu.enterInitializationMode()
            self.fmu.exitInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=self.start_time)
            self.fmu.exitInitializationMode()

    def set_thrust(self, u) -> None:
        vrs = [self.vr(f"u[{i + 1}]") for i in range(8)]
        u = [float(x) for x in u]
        (self.fmu.setReal if self.fmi_version == 2 else self.fmu.setFloat64)(vrs, u)

    def step(self, h: float, t: float | None = None) -> None:
        self.fmu.doStep(currentCommunicationPoint=self.time if t is None else t, communicationStepSize=h)

    def outputs(self) -> dict[str, np.ndarray]:
        get = self.fmu.getReal if self.fmi_version == 2 else self.fmu.getFloat64
        return {g: np.array(get(self.output_vrs(g))) for g in OUTPUT_GROUPS}

    def run(self, t_end: float, h: float, thrust: Callable[[float], np.ndarray] | None = None,
            groups=tuple(OUTPUT_GROUPS)) -> dict[str, np.ndarray]:
        """Step from the current time to t_end with step h; thrust(t_k) held over each step.

        Communication points are t0 + k*h from an integer k. Returns arrays of the outputs at
        every communication point (the first row is the current time) and ``t``.
        """
        n = int(round((t_end - self.time) / h))
        get = self.fmu.getReal if self.fmi_version == 2 else self.fmu.getFloat64
        vrs = {g: self.output_vrs(g) for g in groups}
        t0 = self.time
        rec = {g: np.empty((n + 1, OUTPUT_GROUPS[g])) for g in groups}
        times = t0 + h * np.arange(n + 1)
        for k in range(n + 1):
            for g in groups:
                rec[g][k] = get(vrs[g])
            if k == n:
                break
            if thrust is not None:
                self.set_thrust(thrust(times[k]))
            self.fmu.doStep(currentCommunicationPoint=t0 + k * h, communicationStepSize=h)
        self.time = t0 + n * h
        rec["t"] = times
        return rec

    def close(self) -> None:
        try:
            self.fmu.terminate()
        except Exception:
            pass
        self.fmu.freeInstance()
        _sinks().pop(getattr(self, "_env_id", None), None)


def open_plant(fmi_version: int = 2, params: dict | None = None, **kwargs) -> Plant:
    return Plant(fmi_version, params, **kwargs)
