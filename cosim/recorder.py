"""Recording observers: CSV (or MAT) files of chosen variables, written as the run goes.

CSV layout: a header line ``time,instance.port,instance.vec[1],...``, then one row per recorded
communication point. Values are written with ``'%.17g'`` (17 significant digits: reads back to
the same float64, round-trip exact); the time column is t0 + k*h from the integer k, written as
Python's shortest round-trip ``repr`` (``0.003``, not ``0.0030000000000000001``). Rows are buffered and written in chunks, flushed to disk after each chunk, at the end
and after a failure, so that a failed run keeps every row up to the failure.

Beside every result file, ``<file>.meta.json`` holds the columns with units and descriptions, the
step, decimation, start and stop, the system file's sha256, the versions of the project, fmpy and
every FMU, and ``"completed"`` with the failure message if any. It is written when the run starts
(``"completed": false``) and rewritten when it ends.

A row k is recorded when k % decimation == 0 (k = 0 .. N), so the last point t_N is recorded
only when N is a multiple of the decimation.

MAT files (``format = "mat"``, MATLAB 5 format via scipy) hold ``time`` (column vector),
``data`` (rows x columns, without time), ``names`` and ``units`` (cell arrays of the column
names and units); they are written at the end of the run (also after a failure).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from cosim.system import ConfigurationError, System

FORMATS = ("csv", "mat")
CHUNK_VALUES = 1 << 16  # values per write: a few hundred kB of text, flushed each time


@dataclass(frozen=True)
class Column:
    name: str
    slave: str
    port: str
    element: int | None  # 0-based element of a vector port, None for a size-1 port
    unit: str
    description: str


@dataclass(frozen=True)
class _Reader:
    get_output: Any
    port: str
    first: int
    last: int
    element: slice | None


def resolve_variables(system: System, variables: Sequence[str] | None) -> tuple[list[Column], list[tuple]]:
    """Columns for a list of ``instance.port``, ``instance.port[i]`` or ``instance.*`` names.

    ``None`` means every output of every slave. An input may be recorded if it is connected (its
    source's value is recorded under the input's name). Returns the columns and, per variable,
    the (source slave, source port, element or None) to read. Raises ConfigurationError with
    ``where = ("variable", i)`` for the i-th variable.
    """
    if variables is None:
        variables = [f"{name}.*" for name in system.slaves]
    columns: list[Column] = []
    sources: list[tuple] = []
    seen: dict[str, int] = {}
    for i, text in enumerate(variables):
        if not isinstance(text, str):
            raise ConfigurationError(f"variable {text!r} is not a string", ("variable", i))
        try:
            if text.endswith(".*"):
                slave = system.slave(text[:-2])
                names = [f"{slave.name}.{p}" for p in slave.ports_of("output")]
            else:
                names = [text]
            for name in names:
                endpoint, port = system.endpoint(name, "variable")
                connection = None
                if port.causality == "input":
                    connection = system.source_of(endpoint.slave, endpoint.port)
                    if connection is None:
                        raise ConfigurationError(f"variable {name!r} is an unconnected input; only outputs "
                                                 "and connected inputs can be recorded")
                elif port.causality != "output":
                    raise ConfigurationError(f"variable {name!r} is a parameter; only outputs and connected "
                                             "inputs can be recorded")
                if endpoint.index is None and port.size > 1:
                    elements: list[int | None] = list(range(port.size))
                    labels = [f"{endpoint.slave}.{endpoint.port}[{j + 1}]" for j in range(port.size)]
                else:
                    elements, labels = [endpoint.index], [str(endpoint)]
                units = element_units(system.slaves[endpoint.slave], port)
                for j, label in zip(elements, labels):
                    if label in seen:
                        raise ConfigurationError(f"variable {label!r} is recorded twice in this file")
                    seen[label] = len(columns)
                    columns.append(Column(label, endpoint.slave, endpoint.port, j,
                                          port.unit if j is None else units[j], port.description))
                    if connection is None:
                        sources.append((endpoint.slave, endpoint.port, j))
                    else:  # a connected input holds its source's value
                        src = connection.source
                        sources.append((src.slave, src.port, src.index if src.index is not None else j))
        except ConfigurationError as e:
            raise ConfigurationError(f"record variable {text!r}: {e.message}" if text not in e.message
                                     else e.message, ("variable", i)) from None
    return columns, sources


def element_units(slave, port) -> list[str]:
    """Unit of each element of a port: the slave's own list (FMUs), or a "m, rad" style unit of a
    size-6 port split evenly into m, m, m, rad, rad, rad; otherwise the port's unit everywhere."""
    own = getattr(slave, "element_units", None)
    if callable(own):
        try:
            units = own(port.name)
            if len(units) == port.size:
                return units
        except (KeyError, AttributeError):
            pass
    parts = [u.strip() for u in port.unit.split(",")] if port.unit else [""]
    if len(parts) > 1 and port.size % len(parts) == 0:
        run = port.size // len(parts)
        return [parts[j // run] for j in range(port.size)]
    return [port.unit] * port.size


class Recorder:
    """Observer that records columns every ``decimation`` communication points to ``path``."""

    def __init__(self, system: System, path: str | os.PathLike, variables: Sequence[str] | None = None,
                 decimation: int = 1, format: str = "csv", run_info: dict | None = None):
        if isinstance(decimation, bool) or not isinstance(decimation, int) or decimation < 1:
            raise ConfigurationError(f"decimation = {decimation!r} must be an integer >= 1", ("decimation",))
        if format not in FORMATS:
            raise ConfigurationError(f"format = {format!r} is not one of {', '.join(FORMATS)}", ("format",))
        self.system = system
        self.path = Path(path)
        self.meta_path = self.path.with_name(self.path.name + ".meta.json")
        self.decimation = decimation
        self.format = format
        self.run_info = dict(run_info or {})
        self.columns, self._sources = resolve_variables(system, variables)
        self.rows_written = 0
        self._file = None
        self._chunks: list[np.ndarray] = []
        self._algorithm = None

    # -- observer protocol ---------------------------------------------------------------
    def start(self, algorithm) -> None:
        self._algorithm = algorithm
        width = 1 + len(self.columns)
        self._chunk_rows = max(64, CHUNK_VALUES // width)
        self._buffer = np.empty((self._chunk_rows, width))
        self._n = 0
        # time: shortest round-trip repr (readable "0.003"); values: '%.17g', exact and faster
        self._row_text = ",".join(["%r"] + ["%.17g"] * (width - 1)) + "\n"
        self._readers = self._make_readers()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.format == "csv":
            self._file = open(self.path, "w", encoding="utf-8", newline="\n")
            self._file.write(",".join(["time"] + [c.name for c in self.columns]) + "\n")
            self._file.flush()
        self._write_meta(completed=False, message="running")

    def _make_readers(self) -> list[_Reader]:
        """Group consecutive columns of one source port into one slice copy per observe."""
        readers: list[_Reader] = []
        i = 0
        while i < len(self._sources):
            slave, port, index = self._sources[i]
            j = i + 1
            if index is not None:  # extend a run of consecutive elements of the same port
                while (j < len(self._sources) and self._sources[j][:2] == (slave, port)
                       and self._sources[j][2] == index + (j - i)):
                    j += 1
                element = slice(index, index + (j - i))
            else:
                element = None
            readers.append(_Reader(self.system.slaves[slave].get_output, port, 1 + i, 1 + j, element))
            i = j
        return readers

    def observe(self, k: int, t: float) -> None:
        if k % self.decimation:
            return
        row = self._buffer[self._n]
        row[0] = t
        for r in self._readers:
            value = r.get_output(r.port)
            row[r.first:r.last] = value if r.element is None else value[r.element]
        self._n += 1
        if self._n == self._chunk_rows:
            self.flush()

    def flush(self) -> None:
        n = self._n
        if not n:
            return
        block = self._buffer[:n]
        if self.format == "csv":
            self._file.write((self._row_text * n) % tuple(block.ravel().tolist()))
            self._file.flush()
        else:
            self._chunks.append(block.copy())
        self.rows_written += n
        self._n = 0

    def stop(self, result) -> None:
        try:
            self.flush()
        finally:
            if self._file is not None:
                self._file.close()
                self._file = None
            if self.format == "mat":
                self._write_mat()
            self._write_meta(completed=result.ok, message=result.message, result=result)

    # -- files -----------------------------------------------------------------------------
    def _write_mat(self) -> None:
        import scipy.io
        width = 1 + len(self.columns)
        data = np.vstack(self._chunks) if self._chunks else np.empty((0, width))
        names = np.empty(len(self.columns), dtype=object)
        names[:] = [c.name for c in self.columns]
        units = np.empty(len(self.columns), dtype=object)
        units[:] = [c.unit for c in self.columns]
        scipy.io.savemat(self.path, {"time": data[:, :1], "data": data[:, 1:], "names": names, "units": units},
                         do_compression=True)

    def _write_meta(self, completed: bool, message: str, result=None) -> None:
        algorithm = self._algorithm
        meta: dict[str, Any] = {
            "file": self.path.name,
            "format": self.format,
            "columns": [{"name": "time", "unit": "s", "description": "communication point t0 + k*h"}]
                       + [{"name": c.name, "unit": c.unit, "description": c.description} for c in self.columns],
            "step": algorithm.step if algorithm else None,
            "start": algorithm.start if algorithm else None,
            "stop": algorithm.stop if algorithm else None,
            "n_steps": algorithm.n_steps if algorithm else None,
            "decimation": self.decimation,
            "evaluation_order": algorithm.order_names if algorithm else None,
            "connections": [str(c) for c in self.system.connections],
            "rows": self.rows_written,
            "completed": bool(completed),
            "message": message,
        }
        if result is not None:
            meta["status"] = result.status
            meta["last_time"] = result.last_time
            meta["steps_completed"] = result.steps_completed
            meta["wall_seconds"] = result.wall_seconds
        meta.update(versions_and_fmus(self.system))
        meta.update(self.run_info)
        tmp = self.meta_path.with_name(self.meta_path.name + ".tmp")
        tmp.write_text(json.dumps(meta, indent=1, default=_json_default) + "\n", encoding="utf-8")
        os.replace(tmp, self.meta_path)


def versions_and_fmus(system: System) -> dict:
    import platform

    import fmpy

    from cosim import __version__
    fmus = {}
    for name, slave in system.slaves.items():
        describe = getattr(slave, "metadata", None)
        if callable(describe):
            fmus[name] = describe()
    return {"versions": {"uvcosim": __version__, "fmpy": fmpy.__version__, "numpy": np.__version__,
                         "python": platform.python_version()},
            "fmus": fmus,
            "slaves": {name: f"{type(s).__module__}:{type(s).__qualname__}" for name, s in system.slaves.items()}}


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return str(value)
