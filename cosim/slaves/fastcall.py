"""The hot FMI calls of :mod:`uvcosim.cosim.slaves.fmu` as a small CPython extension, built on first use.

Why: per communication step the master makes one fmi2SetReal per connection, one fmi2GetReal
and one fmi2DoStep per FMU (17 calls in ``builtin:proposed-fmu``). Through fmpy's ctypes
functions each call cost about 10,000 instructions (argtypes checks, argument packing, libffi),
more than most of these calls cost inside the FMUs; ``fmi_fastcall.c`` binds each call with its
fixed arguments into a builtin callable of a few hundred (docs/component_set.md, "Speed side
by side").

:func:`module` compiles ``fmi_fastcall.c`` with the system C compiler (``$CC``, else ``cc``,
else ``gcc``) against this Python's headers into ``$UVCOSIM_NATIVE_DIR`` (else the per-user
cache, else a fresh private folder: :mod:`uvcosim.native_build.private`), one file per source, compiler and Python version, and
imports it. If anything is missing (no compiler, no Python headers, a read-only directory) or
``UVCOSIM_FMI_FASTCALL=0`` is set, it returns None and FmuSlave calls the same C functions
through ctypes: the same calls, the same results, only slower.
"""
from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

__all__ = ["CFLAGS", "MODULE_NAME", "SOURCE", "module"]

SOURCE = Path(__file__).resolve().with_name("fmi_fastcall.c")
MODULE_NAME = "_uvcosim_fmi_fastcall"
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror"]

_loaded: list = []  # [module or None], once per process


def _build_dir() -> Path:
    # a folder only this user can write (uvcosim.native_build.private): never a shared temporary one
    from uvcosim.native_build.private import native_dir
    return native_dir()


def _compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


def _target(cc: str, include: str) -> Path:
    digest = hashlib.sha256(SOURCE.read_bytes())
    digest.update(" ".join([cc, *CFLAGS, include, sys.version]).encode())
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    return _build_dir() / f"{MODULE_NAME}-{digest.hexdigest()[:16]}{suffix}"


def _build(target: Path, cc: str, include: str) -> None:
    from uvcosim.native_build import build_lock
    with build_lock(target.parent):
        if os.path.lexists(target):  # another process built it while we waited
            return
        fd, tmp = tempfile.mkstemp(prefix=target.stem + ".", suffix=".tmp", dir=target.parent)
        os.close(fd)
        try:
            proc = subprocess.run([cc, *CFLAGS, f"-I{include}", "-o", tmp, str(SOURCE)], capture_output=True, text=True)
            if proc.returncode != 0 or proc.stderr.strip():
                raise OSError(f"compiling {SOURCE.name} failed: {proc.stderr.strip()[:500]}")
            os.replace(tmp, target)  # atomic: an importer never sees a half-written file
        finally:
            Path(tmp).unlink(missing_ok=True)


def _load():
    if os.environ.get("UVCOSIM_FMI_FASTCALL", "1") == "0" or sys.platform == "win32":
        return None
    cc = _compiler()
    include = sysconfig.get_paths().get("include") or ""
    if not cc or not (Path(include) / "Python.h").is_file():
        return None
    try:
        from uvcosim.native_build.private import fresh_private_dir, loadable
        target = _target(cc, include)
        if os.path.lexists(target) and not loadable(target):  # planted or loosened: build afresh, privately
            target = fresh_private_dir("native") / target.name
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            _build(target, cc, include)
        spec = importlib.util.spec_from_file_location(MODULE_NAME, target)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    except (OSError, ImportError, subprocess.SubprocessError):
        return None


def module():
    """The extension module (``values_call``, ``step_call``, and ``Loop``, the master's native loop:
    :mod:`uvcosim.cosim.algorithm.fixed_step`, "The native loop"; its operation, observer and step
    tuples are those ``FmuExchange.native_exchange`` and the algorithm build, documented in
    ``fmi_fastcall.c``), or None where it cannot be built."""
    if not _loaded:
        _loaded.append(_load())
    return _loaded[0]
