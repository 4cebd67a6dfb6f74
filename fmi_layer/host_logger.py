"""The one FMI 2.0 logger of a Python process that hosts FMUs through fmpy.

An FMI 2.0 logger is variadic (``logger(env, instance, status, category, format, ...)``) and
ctypes cannot read variadic arguments, so fmpy routes every FMI 2.0 logger through a C proxy
(``fmpy.logging.addLoggerProxy``) that formats the message and calls ONE Python callback kept in
a static variable of the proxy, for the whole process: the callback of whoever called
``addLoggerProxy`` last. A host that gives each instance a callback of its own therefore
receives every FMU's messages in the newest instance's callback, and once that callback is
freed the next message of any FMU calls freed memory and crashes the process (seen as a
segmentation fault inside ``fmi2GetReal`` of an FMU logging an error).

So every uvcosim host hands fmpy the same callback, :data:`LOGGER`, created once and never
freed, and tells instances apart by ``componentEnvironment``: :func:`callbacks` registers a
receiver under a fresh number and returns the callback structure to instantiate with.
Receivers are held weakly (a bound method of a slave does not keep the slave alive); a message
for a number nobody holds, or with no number (fmpy's default callbacks), is printed as fmpy's
own default logger prints it.

Left to the user: code outside uvcosim in the same process that calls ``addLoggerProxy`` with a
short-lived callback of its own (``fmpy.simulate_fmu(..., logger=f)``) still replaces the
proxy's callback until the next uvcosim instance is created (:func:`callbacks` installs
:data:`LOGGER` again every time).
"""
from __future__ import annotations

import ctypes
import itertools
import threading
import weakref
from typing import Callable

#: status labels of FMI 2.0, as fmpy prints them
STATUS_LABELS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")

Receiver = Callable[[int, bytes, bytes], None]  # (status, category, message)

_receivers: dict[int, weakref.ref] = {}
_numbers = itertools.count(1)
_lock = threading.Lock()


def _dispatch(env, instance_name, status, category, message) -> None:
    receiver = None
    if env:
        with _lock:
            ref = _receivers.get(int(env))
        receiver = ref() if ref is not None else None
    try:
        if receiver is not None:
            receiver(int(status), category or b"", message or b"")
        else:  # fmpy's default callbacks, or an instance whose host is gone
            label = STATUS_LABELS[status] if 0 <= status < len(STATUS_LABELS) else str(status)
            print(f"[{label}] {(message or b'').decode('utf-8', 'replace')}")
    except Exception:  # an exception must not cross the C frames of the FMU
        pass


def _make_logger():
    from fmpy.fmi2 import fmi2CallbackLoggerTYPE
    return fmi2CallbackLoggerTYPE(_dispatch)


LOGGER = None  # the process's one logger callback, made on first use and never freed


def _weak(receiver: Receiver) -> weakref.ref:
    return weakref.WeakMethod(receiver) if hasattr(receiver, "__self__") else weakref.ref(receiver)


def callbacks(receiver: Receiver):
    """``(callbacks, number)``: an ``fmi2CallbackFunctions`` for ``FMU2Slave.instantiate`` whose
    messages reach ``receiver(status, category, message)`` (bytes, as the FMU sent them,
    formatted), and the number to :func:`release` when the instance is freed. The caller keeps
    ``callbacks`` alive as long as the instance (fmpy passes a pointer to it)."""
    global LOGGER
    from fmpy import calloc, free
    from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions
    with _lock:
        if LOGGER is None:
            LOGGER = _make_logger()
        number = next(_numbers)
        _receivers[number] = _weak(receiver)
    cb = fmi2CallbackFunctions()
    cb.logger = LOGGER
    cb.componentEnvironment = ctypes.c_void_p(number)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    try:  # fmpy's C proxy formats printf-style arguments, then calls LOGGER
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(ctypes.byref(cb))
    except (ImportError, OSError, AttributeError):  # no proxy for this platform: messages unformatted
        pass
    return cb, number


def release(number: int | None) -> None:
    """Forget the receiver registered under ``number`` (its instance was freed)."""
    if number is not None:
        with _lock:
            _receivers.pop(number, None)
