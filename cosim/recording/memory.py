"""An observer that keeps the recorded rows in memory and writes no file: the records of
:func:`uvcosim.run` without ``output_dir``.

The columns are those of :class:`uvcosim.cosim.recording.recorder.Recorder` for the same
variable list (``resolve_variables``: ``slave.port``, ``slave.port[i]`` with i counted from 1,
``slave.*``; ``None`` is every output of every slave), so a result held here and a CSV file of
the same run have the same column names and the same values (both read the outputs at each
communication point, after the exchange and before the slaves step).

Memory: 8 bytes x (1 + columns) x rows; the block is allocated in :meth:`MemoryRecorder.start`
for the announced ``n_steps`` (so that nothing is allocated inside the loop) and checked against
``memory_limit_bytes`` first.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from uvcosim.cosim.algorithm.observer import RunStart
from uvcosim.cosim.recording.recorder import DEFAULT_MEMORY_LIMIT_BYTES, Column, resolve_variables
from uvcosim.cosim.system.slave import output_store
from uvcosim.cosim.system.structure import ConfigurationError, System


class MemoryRecorder:
    """Observer (:class:`uvcosim.cosim.algorithm.observer.Observer`) that records ``variables`` every
    ``decimation`` communication points into a numpy block; :attr:`rows` is the recorded part
    (time first, then one column per :attr:`columns` entry)."""

    def __init__(self, system: System, variables: Sequence[str] | None = None, decimation: int = 1,
                 memory_limit_bytes: int = DEFAULT_MEMORY_LIMIT_BYTES):
        if isinstance(decimation, bool) or not isinstance(decimation, int) or decimation < 1:
            raise ConfigurationError(f"decimation = {decimation!r} must be an integer >= 1", ("decimation",))
        self.system = system
        self.decimation = decimation
        self.memory_limit_bytes = memory_limit_bytes
        self.columns: list[Column]
        self.columns, self._sources = resolve_variables(system, variables)
        self._buffer = np.empty((0, 1 + len(self.columns)))
        self._n = 0
        self._readers = None
        self.run: RunStart | None = None

    @property
    def names(self) -> list[str]:
        """The column names after ``time``."""
        return [c.name for c in self.columns]

    @property
    def rows(self) -> np.ndarray:
        """The rows recorded so far: shape (rows, 1 + columns), time [s] first."""
        return self._buffer[:self._n]

    def rows_for(self, n_steps: int) -> int:
        return int(n_steps) // self.decimation + 1

    def memory_bytes(self, n_steps: int) -> int:
        """The block a run of ``n_steps`` steps needs [bytes]."""
        return 8 * (1 + len(self.columns)) * self.rows_for(n_steps)

    def check_memory(self, n_steps: int) -> None:
        """ConfigurationError naming rows, columns and bytes if a run needs more than the limit."""
        need = self.memory_bytes(n_steps)
        if need > self.memory_limit_bytes:
            raise ConfigurationError(
                f"keeping {self.rows_for(n_steps)} rows x {1 + len(self.columns)} values in memory needs "
                f"{need / 1e6:.1f} MB, over the limit of {self.memory_limit_bytes / 1e6:.1f} MB; record fewer "
                f"variables (record=[...]), a shorter run, or write files (output_dir=...)", ("record",))

    # -- observer protocol ---------------------------------------------------------------------
    def start(self, run: RunStart) -> None:
        self.check_memory(run.n_steps)
        self.run = run
        # one row more than announced: the native loop asks for a new block only when one is full
        self._buffer = np.full((self.rows_for(run.n_steps) + 1, 1 + len(self.columns)), np.nan)
        self._n = 0
        self._readers = None

    def _bind(self) -> tuple:
        bound = []
        for i, (slave_name, port, index) in enumerate(self._sources):
            slave = self.system.slaves[slave_name]
            store = output_store(slave)
            bound.append((store.__getitem__ if store is not None else slave.get_output, port, slice(1 + i, 2 + i), index))
        return tuple(bound)

    def observe(self, k: int, t: float) -> None:
        if k % self.decimation:
            return
        readers = self._readers
        if readers is None:
            readers = self._readers = self._bind()
        if self._n == len(self._buffer):  # more rows than announced (not expected): grow
            self._buffer = np.vstack([self._buffer, np.full_like(self._buffer, np.nan)])
        row = self._buffer[self._n]
        row[0] = t
        for get, port, column, index in readers:
            value = get(port)
            row[column] = value if index is None else value[index]  # a slice: a size-1 array or a float
        self._n += 1

    def native_observer(self) -> dict:
        """The rows as the master's native loop appends them in C (as
        :meth:`uvcosim.cosim.recording.recorder.Recorder.native_observer`): the same values in the same
        columns as :meth:`observe`; ``full`` grows the block as :meth:`observe` does."""
        self._cursor = np.zeros(3, dtype=np.int64)
        readers = [(slave, port, None if index is None else slice(index, index + 1), 1 + i, 1)
                   for i, (slave, port, index) in enumerate(self._sources)]
        return {"decimation": self.decimation, "width": 1 + len(self.columns), "readers": readers,
                "cursor": self._cursor, "begin": self._native_begin, "end": self._native_end,
                "full": self._native_full}

    def _native_begin(self) -> None:
        self._cursor[:] = (self._buffer.ctypes.data, self._n, len(self._buffer))

    def _native_end(self) -> None:
        self._n = int(self._cursor[1])

    def _native_full(self) -> None:
        self._n = int(self._cursor[1])
        self._buffer = np.vstack([self._buffer, np.full_like(self._buffer, np.nan)])
        self._native_begin()

    def stop(self, result) -> None:
        """Nothing to write; the rows stay in :attr:`rows`."""
