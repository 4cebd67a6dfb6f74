"""One FMI 2.0 logger callback for the whole process, routing each message to its instance.

fmpy formats an FMU's printf-style log message in C (``fmpy.logging.addLoggerProxy``): the proxy
replaces the ``logger`` of the callback structure it is given by a C function and keeps the
Python function it replaced in ONE process-wide pointer, which every FMI 2.0 instance's messages
then go through, whoever instantiated it (fmpy's own default callbacks included). A callback made
per instance and handed to the proxy therefore (a) receives the messages of every other FMU
instantiated before or after it, and (b) is called after it has been garbage collected, when any
FMU logs later in the process: a segfault in the FMU's function (seen in fmi2GetReal's error
path, after an earlier test's FmuSlave had been freed).

So the callback here is created once and never freed, and each instance's callbacks carry a
``componentEnvironment`` number under which its sink is registered. The registry is
:data:`REGISTRY` on the module ``fmpy.logging`` itself, the process-wide place that matches the
proxy's one pointer: another permanent callback of the kit that routes by the same registry (the
plant's test driver, ``uvcosim.fmu_plant.testing``, which may not import the master) delivers the
same messages to the same sinks, whichever of them the proxy holds. A message of an unregistered
environment (fmpy's default callbacks have none) is printed as fmpy's default logger prints it.
"""
from __future__ import annotations

import ctypes
import weakref
from typing import Callable

#: the attribute of ``fmpy.logging`` holding {componentEnvironment number: weak reference to a
#: sink(status, category, message)}; the number is id() of the sink's owner while it is registered
REGISTRY = "uvcosim_fmi2_sinks"
_CALLBACK = None  # the one fmi2CallbackLoggerTYPE of this module: kept for the life of the process


def sinks() -> dict:
    """The process-wide registry (created on first use)."""
    import fmpy.logging
    return fmpy.logging.__dict__.setdefault(REGISTRY, {})


def dispatch(env, instance_name, status, category, message) -> None:
    """The logger callback: the message to the sink of ``env``, else printed as fmpy does."""
    ref = sinks().get(int(env or 0))
    target = ref() if ref is not None else None
    if target is not None:
        target(int(status), category, message)
    else:
        from fmpy.fmi1 import printLogMessage
        printLogMessage(env, instance_name, status, category, message)


def callbacks(sink: Callable[[int, bytes | None, bytes | None], None]):
    """fmi2CallbackFunctions (fmpy's calloc and free) whose log messages, printf arguments
    formatted, go to the bound method ``sink(status, category, message)`` (held weakly) until
    :func:`release`. Returns (callbacks, number); keep the callbacks alive as long as the
    instance (an FMU may keep the pointer)."""
    global _CALLBACK
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE)
    if _CALLBACK is None:
        _CALLBACK = fmi2CallbackLoggerTYPE(dispatch)
    number = id(sink.__self__)
    sinks()[number] = weakref.WeakMethod(sink)
    cb = fmi2CallbackFunctions()
    cb.logger = _CALLBACK
    cb.componentEnvironment = ctypes.c_void_p(number)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    try:  # fmpy's C shim formats the message; its one Python pointer is _CALLBACK from now on
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(ctypes.byref(cb))
    except Exception:  # pragma: no cover - the proxy ships with fmpy
        pass
    return cb, number


def release(number: int) -> None:
    """Messages of ``number`` no longer go to its sink (after the instance is freed)."""
    if number:
        sinks().pop(number, None)
