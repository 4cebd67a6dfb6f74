"""Recording observers (watchers of the run, :class:`uvcosim.cosim.algorithm.observer.Observer`): CSV or MAT files of chosen variables.

CSV layout: a header line ``time,instance.port,instance.vec[1],...``, then one row per recorded
communication point. Values are written with ``'%.17g'`` (17 significant digits: reads back to
the same float64, round-trip exact); the time column is t0 + k*h from the integer k, written as
Python's shortest round-trip ``repr`` (``0.003``, not ``0.0030000000000000001``).

Two ways of buffering the rows (``Recorder(..., buffering=...)``); the files they write are
byte-identical, because both format the same float64 rows with the same format:

- ``"stream"`` (default; ``uvcosim run`` without ``--real-time``): rows are collected in a
  preallocated block of ``CHUNK_VALUES // columns`` rows, formatted, written and flushed to disk
  whenever the block is full, at the end and after a failure, so that a failed run keeps every
  row up to the failure and a killed process keeps all but the last block.
- ``"memory"`` (``uvcosim run --real-time``; issue 6: no I/O, logging or avoidable allocation
  inside the paced loop): ``start()`` allocates one float64 block for every row the run will
  record (``n_steps // decimation + 1``) and writes into each of its pages once, so that the
  loop takes no page faults; ``observe()`` only copies values into that block; nothing is
  formatted or written until ``stop()``, which the algorithm calls also after a failing slave
  or hook and after Ctrl-C (a Ctrl-C that arrives while ``stop()`` writes is held until every
  row is on disk). Memory cost: 8 bytes x (1 + recorded columns) x rows, e.g. 43 MB for the 27
  columns of ``fast.csv`` of ``proposed.toml`` at 200 s and h = 1 ms; a run that would need
  more than ``memory_limit_bytes`` (default ``DEFAULT_MEMORY_LIMIT_BYTES``) is refused before
  it starts. A process killed by SIGKILL (or by the OOM killer, or a power cut) loses every row
  of an in-memory run: the CSV then holds only its header and the ``.meta.json`` says
  ``"completed": false``.

Beside every result file, ``<file>.meta.json`` holds the columns with units and descriptions, the
step, decimation, start and stop, the buffering, the system file's sha256, the versions of the
project, fmpy and every FMU, for a system file the parameter values it and ``--set`` gave
(``"parameters"``: slave -> {parameter: value}) and the ``--set`` texts (``"overrides"``), and
``"completed"`` with the failure message if any. It is written when the run starts
(``"completed": false``) and rewritten when it ends.

A row k is recorded when k % decimation == 0 (k = 0 .. N), so the last point t_N is recorded
only when N is a multiple of the decimation.

NPY files (``format = "npy"``, :mod:`uvcosim.cosim.recording.npy`) hold the same float64 rows as one
``(rows, 1 + columns)`` array, streamed block by block like CSV, its names and units in the meta.

A write that fails (a full disk: ENOSPC, an I/O error) stops the recording of that file: the
CSV is cut back to the last whole row (``os.ftruncate`` to the byte after it), no later row is
written (so that there is never a gap), and the metadata says ``"completed": false``, how many
rows reached the disk (``"rows"``) and up to which time (``"last_time_recorded"``). The
metadata file is written to ``<file>.meta.json.tmp`` and renamed; if that fails for want of
space it is rewritten in place, into the room reserved when the run started (the first
metadata file ends in ``META_RESERVE_BYTES`` spaces, which JSON ignores), and no ``.tmp`` file is
left. A MAT file is written to ``<file>.tmp`` and renamed, so it is either whole and loadable
or absent (the metadata's ``"message"`` then says why).

One run per output directory: ``uvcosim run`` and :func:`uvcosim.cosim.cli.run.run_system_file` take
the directory's lock (:class:`OutputLock`, ``.uvcosim.lock`` with the owner's pid and host)
before the first file is opened and refuse a directory whose lock a live run holds; a lock left
by a run that died is stale (the kernel released its ``flock``) and is taken over with a note.
The record files of one system may not overwrite each other (:func:`name_collisions`): no file
may be another's file, metadata, temporary file, PNG or directory, nor a reserved name.

MAT files (``format = "mat"``, MATLAB 5 format via scipy) hold ``time`` (column vector),
``data`` (rows x columns, without time), ``names`` and ``units`` (cell arrays of the column
names and units); they are written at the end of the run (also after a failure), in either
buffering.
"""
from __future__ import annotations

import contextlib
import json
import os
import signal
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from uvcosim.cosim.algorithm.observer import RunStart
from uvcosim.cosim.recording.columns import Column as Column  # re-exported
from uvcosim.cosim.recording.columns import element_units as element_units  # re-exported
from uvcosim.cosim.recording.columns import resolve_variables
from uvcosim.cosim.recording.output_dir import LOCK_NAME as LOCK_NAME  # re-exported
from uvcosim.cosim.recording.output_dir import RESERVED_NAMES as RESERVED_NAMES  # re-exported
from uvcosim.cosim.recording.output_dir import OutputDirectoryInUse as OutputDirectoryInUse  # re-exported
from uvcosim.cosim.recording.output_dir import OutputLock as OutputLock  # re-exported
from uvcosim.cosim.recording.output_dir import name_collisions as name_collisions  # re-exported
from uvcosim.cosim.recording.output_dir import written_names as written_names  # re-exported
from uvcosim.cosim.recording.run_info import json_default, versions_and_fmus
from uvcosim.cosim.system.slave import output_store
from uvcosim.cosim.system.structure import ConfigurationError, System

__all__ = ["BUFFERINGS", "CHUNK_VALUES", "Column", "DEFAULT_MEMORY_LIMIT_BYTES", "FORMATS", "LOCK_NAME", "META_RESERVE_BYTES",
           "OutputDirectoryInUse", "OutputLock", "RESERVED_NAMES", "Recorder", "element_units", "name_collisions", "written_names"]

FORMATS = ("csv", "mat", "npy")  # npy: uvcosim.cosim.recording.npy
BUFFERINGS = ("stream", "memory")
CHUNK_VALUES = 1 << 16  # values per write: a few hundred kB of text, flushed each time
#: Largest row block [bytes] an in-memory recorder allocates (8 x columns x rows); larger runs are refused.
DEFAULT_MEMORY_LIMIT_BYTES = 2 << 30
#: Spaces at the end of the first metadata file: room to rewrite it in place on a full disk [bytes].
META_RESERVE_BYTES = 8192


@dataclass(frozen=True)
class _Reader:
    slave: Any
    port: str
    first: int
    last: int
    element: slice | None


class Recorder:
    """Observer that records columns every ``decimation`` communication points to ``path``.

    ``buffering``: ``"stream"`` writes the rows in chunks as the run goes; ``"memory"`` keeps
    them in a block preallocated in :meth:`start` and writes them in :meth:`stop` (for paced
    runs: no formatting or file I/O inside the loop; see the module docstring for the memory
    cost and what a SIGKILL loses). ``memory_limit_bytes``: the largest block ``"memory"`` may
    allocate [bytes].
    """

    def __init__(self, system: System, path: str | os.PathLike, variables: Sequence[str] | None = None,
                 decimation: int = 1, format: str = "csv", run_info: dict | None = None,
                 buffering: str = "stream", memory_limit_bytes: int = DEFAULT_MEMORY_LIMIT_BYTES):
        if isinstance(decimation, bool) or not isinstance(decimation, int) or decimation < 1:
            raise ConfigurationError(f"decimation = {decimation!r} must be an integer >= 1", ("decimation",))
        if format not in FORMATS:
            raise ConfigurationError(f"format = {format!r} is not one of {', '.join(FORMATS)}", ("format",))
        if buffering not in BUFFERINGS:
            raise ConfigurationError(f"buffering = {buffering!r} is not one of {', '.join(BUFFERINGS)}",
                                     ("buffering",))
        if isinstance(memory_limit_bytes, bool) or not isinstance(memory_limit_bytes, int) or memory_limit_bytes < 1:
            raise ConfigurationError(f"memory_limit_bytes = {memory_limit_bytes!r} must be an integer >= 1",
                                     ("memory_limit_bytes",))
        self.system = system
        self.path = Path(path)
        self.meta_path = self.path.with_name(self.path.name + ".meta.json")
        self.decimation = decimation
        self.format = format
        self.buffering = buffering
        self.memory_limit_bytes = memory_limit_bytes
        self.run_info = dict(run_info or {})
        self.columns, self._sources = resolve_variables(system, variables)
        self.rows_written = 0
        self.last_time_written: float | None = None  # time of the last row on disk
        self.write_error: OSError | None = None  # the first failed write: nothing is written after it
        self._file = None
        self._good_bytes = 0  # bytes of whole rows in the CSV file
        self._chunks: list[np.ndarray] = []  # MAT rows so far (stream); blocks filled beyond the announced rows (memory)
        self._run: RunStart | None = None
        self._meta_completed = False

    @property
    def width(self) -> int:
        """Values per row: time and the recorded columns."""
        return 1 + len(self.columns)

    def rows_for(self, n_steps: int) -> int:
        """Rows a run of ``n_steps`` steps records: k = 0 .. n_steps with k % decimation == 0."""
        return int(n_steps) // self.decimation + 1

    def memory_bytes(self, n_steps: int) -> int:
        """The block ``buffering="memory"`` allocates for a run of ``n_steps`` steps [bytes]."""
        return 8 * self.width * self.rows_for(n_steps)

    def check_memory(self, n_steps: int) -> None:
        """Raise ConfigurationError (naming rows, columns and bytes) if an in-memory run would
        need more than ``memory_limit_bytes``; nothing to check for ``buffering="stream"``."""
        if self.buffering != "memory":
            return
        need = self.memory_bytes(n_steps)
        if need > self.memory_limit_bytes:
            raise ConfigurationError(
                f"record file '{self.path.name}': keeping {self.rows_for(n_steps)} rows x {self.width} values "
                f"in memory (buffering 'memory', used for paced runs) needs {need / 1e6:.1f} MB, over the limit "
                f"of {self.memory_limit_bytes / 1e6:.1f} MB; record fewer variables, use a larger decimation or "
                f"a shorter run, or write as the run goes (buffering 'stream')", ("buffering",))

    # -- observer protocol (uvcosim.cosim.algorithm.observer.Observer) --------------------------------------
    def start(self, run: RunStart) -> None:
        """Allocate the rows (memory: all of the run's ``run.n_steps``), open the file, write the
        meta (``"completed": false``). ``run``: the run's :class:`uvcosim.cosim.algorithm.observer.RunStart`."""
        self._run = run
        width = self.width
        self._stream_rows = max(64, CHUNK_VALUES // width)  # rows per formatted write
        self._chunks = []
        self.rows_written = 0
        self.last_time_written = None
        self.write_error = None
        if self.buffering == "memory":
            self.check_memory(run.n_steps)
            self._chunk_rows = self.rows_for(run.n_steps)
            try:
                self._buffer = np.empty((self._chunk_rows, width))
                self._buffer.fill(np.nan)  # touch every page now, so that the loop takes no page faults
            except MemoryError:
                raise MemoryError(f"record file '{self.path.name}': cannot allocate {self._chunk_rows} rows x "
                                  f"{width} values ({self.memory_bytes(run.n_steps) / 1e6:.1f} MB) for "
                                  f"an in-memory run") from None
        else:
            self._chunk_rows = self._stream_rows
            self._buffer = np.empty((self._chunk_rows, width))
        self._n = 0
        # time: shortest round-trip repr (readable "0.003"); values: '%.17g', exact and faster
        self._row_text = ",".join(["%r"] + ["%.17g"] * (width - 1)) + "\n"
        self._readers = None  # bound at the first observe, when the slaves are set up (_bind_readers)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.format == "csv":  # opened now in both bufferings: a file that cannot be written stops the run before it starts
            # unbuffered binary: each write is one os.write, so that the bytes on disk are known exactly
            self._file = open(self.path, "wb", buffering=0)
            self._good_bytes = 0
            try:
                self._write_bytes((",".join(["time"] + [c.name for c in self.columns]) + "\n").encode("utf-8"))
            except OSError:  # not even the header: leave no empty file behind
                self._file.close()
                self._file = None
                with contextlib.suppress(OSError):
                    self.path.unlink()
                raise
        elif self.format == "npy":  # binary rows, header kept current (uvcosim.cosim.recording.npy)
            from uvcosim.cosim.recording.npy import NpyRowWriter
            self._file = NpyRowWriter(self.path, width)
        self._write_meta(completed=False, message="running" if self.buffering == "stream" else
                         "running (rows kept in memory until the run ends)", reserve=META_RESERVE_BYTES)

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
            readers.append(_Reader(self.system.slaves[slave], port, 1 + i, 1 + j, element))
            i = j
        return readers

    def _bind_readers(self) -> tuple:
        """The readers as the loop uses them: (get, port, columns, element) with ``get`` the slave's
        output mapping's own lookup where it offers one (``Slave.output_store``), else ``get_output``.
        Bound at the first observe: the slaves are set up by then (observers start before setup)."""
        bound = []
        for r in self._make_readers():
            store = output_store(r.slave)
            bound.append((store.__getitem__ if store is not None else r.slave.get_output, r.port,
                          slice(r.first, r.last), r.element))
        return tuple(bound)

    def observe(self, k: int, t: float) -> None:
        if k % self.decimation:
            return
        readers = self._readers
        if readers is None:
            readers = self._readers = self._bind_readers()
        row = self._buffer[self._n]
        row[0] = t
        for get, port, columns, element in readers:
            value = get(port)
            row[columns] = value if element is None else value[element]
        self._n += 1
        if self._n == self._chunk_rows:
            self.flush()

    # -- the master's native loop (uvcosim.cosim.algorithm.fixed_step, "The native loop") ------------
    def native_observer(self) -> dict:
        """This recorder's rows as the native loop appends them in C: into the same row block
        (``_buffer``), the same values in the same columns as :meth:`observe`; ``full`` is called
        when the block is full (it writes the rows as :meth:`observe` would), ``begin`` and ``end``
        around each stretch of C steps keep the row count in step with ``_n``. ``readers``: (slave,
        port, element slice or None, first column, values) of each copy."""
        self._cursor = np.zeros(3, dtype=np.int64)
        readers = [(r.slave.name, r.port, r.element, r.first, r.last - r.first) for r in self._make_readers()]
        return {"decimation": self.decimation, "width": self.width, "readers": readers,
                "cursor": self._cursor, "begin": self._native_begin, "end": self._native_end,
                "full": self._native_full}

    def _native_begin(self) -> None:
        if not (self._buffer.flags.c_contiguous and self._buffer.dtype == np.float64):
            raise AssertionError("the row block must be C-contiguous float64")
        self._cursor[:] = (self._buffer.ctypes.data, self._n, self._chunk_rows)

    def _native_end(self) -> None:
        self._n = int(self._cursor[1])

    def _native_full(self) -> None:
        self._n = int(self._cursor[1])
        self.flush()
        self._native_begin()

    def flush(self) -> None:
        """Stream: write the rows collected so far. Memory: set a full block aside (only when the
        run records more rows than announced in start) and start a new one."""
        n = self._n
        if not n:
            return
        block = self._buffer[:n]
        if self.buffering == "memory":
            self._chunks.append(block)  # rare: an allocation per chunk beyond the announced rows
            self._chunk_rows = self._stream_rows
            self._buffer = np.empty((self._chunk_rows, self.width))
        elif self.format == "csv":
            self._write_csv_rows(block)
        elif self.format == "npy":
            self._file.write(block)
            self.rows_written += n
            self.last_time_written = float(block[-1, 0])
        else:
            self._chunks.append(block.copy())
            self.rows_written += n
        self._n = 0

    def _write_csv_rows(self, block: np.ndarray) -> None:
        """Format and write rows, ``_stream_rows`` at a time; counts them in rows_written once on disk.

        After a failed write nothing more is written (a later row would leave a gap)."""
        step = self._stream_rows
        for i in range(0, len(block), step):
            if self.write_error is not None:
                return
            part = block[i:i + step]
            self._write_bytes(((self._row_text * len(part)) % tuple(part.ravel().tolist())).encode("ascii"))
            self.rows_written += len(part)
            self.last_time_written = float(part[-1, 0])

    def _write_bytes(self, data: bytes) -> None:
        """Write all of ``data`` to the CSV file, or raise OSError (naming the file and the rows on
        disk) after cutting the file back to its last whole row and refusing any later write."""
        if self.write_error is not None:
            raise self.write_error
        view, fd = memoryview(data), self._file.fileno()
        try:
            while view:
                written = os.write(fd, view)
                view = view[written:]
        except OSError as e:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, self._good_bytes)  # a cut row would read as a wrong number
            self.write_error = self._write_failure(e)
            raise self.write_error from None
        self._good_bytes += len(data)

    def _write_failure(self, e: OSError) -> OSError:
        upto = (f"{self.rows_written} rows up to t = {self.last_time_written:.9g} s kept"
                if self.last_time_written is not None else "no row kept")
        return OSError(e.errno, f"writing {self.path}: {e.strerror or e} ({upto})")

    def _write_held_rows(self) -> None:
        """Memory buffering: the rows of the whole run, written once the loop is over."""
        blocks = self._chunks + [self._buffer[:self._n]]
        self._n = 0
        if self.format == "csv":
            self._chunks = []
            for block in blocks:
                self._write_csv_rows(block)
        elif self.format == "npy":
            self._chunks = []
            for block in blocks:
                if len(block):
                    self._file.write(block)
                    self.rows_written += len(block)
                    self.last_time_written = float(block[-1, 0])
        else:
            self._chunks = [b for b in blocks if len(b)]
            self.rows_written = sum(len(b) for b in self._chunks)

    def stop(self, result) -> None:
        """Write what is held, close the file, write the final metadata; raise the first OSError
        of a write (after the metadata says how far the file got) unless ``observe`` raised it already."""
        raised_before = self.write_error
        with _sigint_held() as interrupted:  # a Ctrl-C now would cut the file short: let the rows reach the disk first
            try:
                if self.buffering == "memory":
                    self._write_held_rows()
                else:
                    self.flush()
            except OSError as e:
                self.write_error = self.write_error or self._write_failure(e)
            finally:
                if self._file is not None:
                    with contextlib.suppress(OSError):
                        self._file.close()
                    self._file = None
                if self.format == "mat":
                    self._write_mat()
                if self.buffering == "memory":  # the rows are on disk: give the block back
                    self._chunks = []
                    self._buffer = np.empty((0, self.width))
                message = result.message
                if self.write_error is not None and self.write_error.strerror not in (message or ""):
                    message = f"{message}; {self.write_error.strerror}" if message else self.write_error.strerror
                self._write_meta(completed=result.ok and self.write_error is None, message=message, result=result)
            if interrupted:  # the Ctrl-C came while the rows were written: the run did not end normally
                self._write_meta(completed=False, message=(
                    f"{message + '; ' if message else ''}interrupted by the user (Ctrl-C) while the results were "
                    f"written; {self.rows_written} rows on disk"), result=result)
        if self.write_error is not None and self.write_error is not raised_before:
            raise self.write_error  # not yet told to the algorithm (one raised in observe was)

    def settle(self, result) -> None:
        """After every observer stopped: if the run ended worse than this file's metadata says
        (another file's write failed after this one was closed), say ``completed: false`` too."""
        if self._run is None or result.ok or not self._meta_completed:
            return
        with contextlib.suppress(OSError):
            self._write_meta(completed=False, message=f"{result.message} (this file holds all of its "
                                                       f"{self.rows_written} rows)", result=result)

    # -- files -----------------------------------------------------------------------------
    def _write_mat(self) -> None:
        """The MAT file, whole or not at all: written to ``<file>.tmp`` and renamed; on an
        OSError the temporary file is removed, no MAT file is left and ``write_error`` says why."""
        import scipy.io
        width = 1 + len(self.columns)
        data = np.vstack(self._chunks) if self._chunks else np.empty((0, width))
        names = np.empty(len(self.columns), dtype=object)
        names[:] = [c.name for c in self.columns]
        units = np.empty(len(self.columns), dtype=object)
        units[:] = [c.unit for c in self.columns]
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            with open(tmp, "wb") as f:
                scipy.io.savemat(f, {"time": data[:, :1], "data": data[:, 1:], "names": names, "units": units},
                                 do_compression=True)
            os.replace(tmp, self.path)
        except OSError as e:
            with contextlib.suppress(OSError):
                tmp.unlink()
            with contextlib.suppress(OSError):
                self.path.unlink()  # an older file of that name would pass for this run's
            rows = len(data)
            self.rows_written, self.last_time_written = 0, None
            self.write_error = OSError(e.errno, f"writing {self.path}: {e.strerror or e} (MAT file not written; "
                                                f"{rows} rows lost)")
            return
        self.rows_written = len(data)
        self.last_time_written = float(data[-1, 0]) if len(data) else None

    def _write_meta(self, completed: bool, message: str, result=None, reserve: int = 0) -> None:
        run = self._run
        meta: dict[str, Any] = {
            "file": self.path.name,
            "format": self.format,
            "columns": [{"name": "time", "unit": "s", "description": "communication point t0 + k*h"}]
                       + [{"name": c.name, "unit": c.unit, "description": c.description} for c in self.columns],
            "step": run.step if run else None,
            "start": run.start if run else None,
            "stop": run.stop if run else None,
            "n_steps": run.n_steps if run else None,
            "decimation": self.decimation,
            "buffering": self.buffering,
            "evaluation_order": list(run.order_names) if run else None,
            "connections": [str(c) for c in self.system.connections],
            "rows": self.rows_written,
            "last_time_recorded": self.last_time_written,
            "completed": bool(completed),
            "message": message,
        }
        if result is not None:
            meta["status"] = result.status
            meta["last_time"] = result.last_time
            meta["steps_completed"] = result.steps_completed
            meta["wall_seconds"] = result.wall_seconds
            meta["loop"] = getattr(result, "loop", None)  # which loop ran the steps (fixed_step, "The native loop")
            if getattr(result, "ended_by", None) is not None:  # a slave asked to end the simulation
                meta["ended_by"], meta["ended_at"] = result.ended_by, result.ended_at
        meta.update(versions_and_fmus(self.system))
        meta.update(self.run_info)
        self._meta_completed = bool(completed)
        text = (json.dumps(meta, indent=1, default=json_default) + "\n").encode("utf-8") + b" " * reserve
        tmp = self.meta_path.with_name(self.meta_path.name + ".tmp")
        try:
            tmp.write_bytes(text)
            os.replace(tmp, self.meta_path)
        except OSError as e:
            with contextlib.suppress(OSError):
                tmp.unlink()
            self._rewrite_meta_in_place(text, e)

    def _rewrite_meta_in_place(self, text: bytes, error: OSError) -> None:
        """Overwrite the metadata file within its present size (no new blocks needed on a full
        disk), padded with spaces; raise ``error`` if it does not fit or cannot be written."""
        try:
            with open(self.meta_path, "r+b") as f:
                size = os.fstat(f.fileno()).st_size
                if len(text.rstrip(b" ")) > size:
                    raise error
                f.write(text.rstrip(b" ").ljust(size, b" "))
        except FileNotFoundError:
            raise error from None


@contextlib.contextmanager
def _sigint_held():
    """Hold a SIGINT (Ctrl-C) that arrives inside the block, then deliver it as the previous
    handler would (KeyboardInterrupt by default). Only the main thread can set handlers; elsewhere
    the block runs unprotected."""
    if threading.current_thread() is not threading.main_thread():
        yield []
        return
    received: list[int] = []
    try:
        previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    except (ValueError, OSError):  # e.g. an embedding interpreter that owns the signals
        yield []
        return
    try:
        yield received  # true once a Ctrl-C arrived inside the block
    finally:
        signal.signal(signal.SIGINT, previous)
    if received:
        if callable(previous):
            previous(signal.SIGINT, None)
        elif previous == signal.SIG_DFL:
            raise KeyboardInterrupt
