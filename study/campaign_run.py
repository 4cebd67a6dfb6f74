"""``uvcosim campaign``: run a campaign's cases on a local process pool or a Dask cluster.

    uvcosim campaign CAMPAIGN.toml [--executor local[:N] | dask[:N|ADDRESS]] [--out DIR] [--resume]
                     [--limit N] [--stop-time T] [--step H] [--keep-records]

Each case runs the real master (:func:`uvcosim.cosim.cli.run.run_system_file`) on a worker, records in
NPY into a temporary directory (kept under ``DIR/records/<key>/`` with ``--keep-records``),
computes its metrics there (:func:`uvcosim.study.metrics.case_metrics`) and sends back only the metrics
and its status (a few kB). A case that fails, raises or takes its worker down is retried once;
after a second failure it is recorded with its error, and the campaign goes on.

What ``DIR`` holds:

    results.jsonl   one line per finished case, appended as cases finish (the resume store)
    cases.csv       one row per case in case order: index, key, system, condition, the matrix
                    entries, status, attempts, error, the scalar metrics (floats as repr: exact)
    cases.jsonl     the same cases with the full metrics (lists and diagnostics included)
    log.jsonl       per attempt: wall time, worker host and process, executor (not in the tables,
                    so that the tables do not depend on where or how fast a case ran)
    campaign.json   the campaign as expanded: file, seed, systems, cases, versions, executor
    summary.md, *.png   statistics and plots per group (uvcosim.study.campaign_summary)

The tables hold only what the case's settings decide, so the same campaign gives byte-identical
``cases.csv`` and ``cases.jsonl`` on any executor and after ``--resume``. A case is keyed by the
hash of its system file, parameter values, stop time, step, the FMUs' sha256 and the project's
version (:func:`uvcosim.study.campaign.case_key`); ``--resume`` skips every case whose key is finished in
``results.jsonl`` (ok, or failed twice).

Exit codes: 0 every case ok; 1 some case failed (the campaign still completed); 2 usage; 64 a
bad campaign file or a parameter the system does not have (nothing run); 130 interrupted.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
import time
from collections import deque
from pathlib import Path
from typing import Any

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_CONFIG, EXIT_INTERRUPTED = 0, 1, 2, 64, 130
ATTEMPTS = 2  # a failing case is retried once
RESULTS, CASES_CSV, CASES_JSONL, LOG, CAMPAIGN_JSON = "results.jsonl", "cases.csv", "cases.jsonl", "log.jsonl", "campaign.json"
RECORD_FORMAT = "npy"
BLAS_THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


# ----------------------------------------------------------------------------- the worker side

_ALLOCATOR_SET: list = []  # once per process


def keep_freed_memory() -> None:
    """Let glibc's allocator keep the memory a case frees for the next case (once per process).

    A case's metrics read records of 200,001 rows and work on arrays of a few MB each; with glibc's
    defaults each such array freed at the top of the heap is given back to the system and taken
    again, page by page, by the next one: 26,000-31,000 page faults and 0.6-0.7 s of system time per
    200 s case, a third of the case (measured, ``benchmarks/case_phases.py``). Arrays below 256 MB
    are therefore taken from the heap and the heap is cut back only above 512 MB free, as a
    worker that runs one case after another wants; the values computed do not change. Nothing is
    done where the user set ``MALLOC_TRIM_THRESHOLD_`` or ``MALLOC_MMAP_THRESHOLD_``, or off glibc."""
    if _ALLOCATOR_SET:
        return
    _ALLOCATOR_SET.append(True)
    import platform
    if sys.platform != "linux" or platform.libc_ver()[0] != "glibc" or \
            {"MALLOC_TRIM_THRESHOLD_", "MALLOC_MMAP_THRESHOLD_"} & set(os.environ):
        return
    import ctypes
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    m_trim_threshold, m_mmap_threshold = -1, -3  # <malloc.h>
    mallopt(m_mmap_threshold, 256 << 20)
    mallopt(m_trim_threshold, 512 << 20)


def run_case(task: dict) -> dict:
    """Run one case with the master and return ``{"status", "error", "metrics", "wall_s", "cpu_s", "host", "pid"}``.

    ``task``: ``system`` (file path), ``overrides`` ({slave.parameter: value}), ``stop_time``,
    ``step`` (None: the file's), ``records_dir`` (keep the records there; None: a temporary
    directory, removed). Never raises for a failing case: the failure is the result.
    """
    import socket
    keep_freed_memory()
    t0, c0 = time.monotonic(), time.process_time()
    keep = task.get("records_dir")
    out = Path(keep) if keep else Path(tempfile.mkdtemp(prefix="uvcosim-case-"))
    reply: dict[str, Any] = {"status": "failed", "error": None, "metrics": None,
                             "host": socket.gethostname(), "pid": os.getpid()}
    try:
        from uvcosim.cosim.cli.run import run_system_file
        from uvcosim.study.metrics import case_metrics
        if keep and out.exists():  # a retry or a resumed case: never measure stale files
            shutil.rmtree(out)
        result = run_system_file(task["system"], out, overrides=task["overrides"], stop_time=task.get("stop_time"),
                                 step=task.get("step"), record_format=RECORD_FORMAT)
        if not result.ok:
            reply["error"] = f"run {result.status}: {result.message}"
        else:
            reply["metrics"] = case_metrics(out)
            reply["status"] = "ok"
    except Exception as exc:  # noqa: BLE001 -- any failure of one case is that case's result
        lines = getattr(exc, "lines", None)
        text = "; ".join(lines()) if callable(lines) else str(exc)
        reply["error"] = f"{type(exc).__name__}: {text}"
    finally:
        if not keep:
            shutil.rmtree(out, ignore_errors=True)
    reply["wall_s"] = time.monotonic() - t0
    reply["cpu_s"] = time.process_time() - c0  # the worker process's CPU (all its threads) over the case
    return reply


# ----------------------------------------------------------------------------- executors

class LocalExecutor:
    """A pool of worker processes on this machine (``local[:N]``, N default: the cores)."""

    def __init__(self, workers: int):
        self.workers = workers
        self.name = f"local:{workers}"
        self._start()

    def _start(self):
        from concurrent.futures import ProcessPoolExecutor

        from uvcosim.study.campaign_store import die_with_parent  # no orphan worker when the campaign is killed
        self.pool = ProcessPoolExecutor(max_workers=self.workers, initializer=die_with_parent, initargs=(os.getpid(),))

    @property
    def capacity(self) -> int:
        return self.workers

    def submit(self, fn, task):
        from concurrent.futures.process import BrokenProcessPool
        try:
            return self.pool.submit(fn, task)
        except BrokenProcessPool:  # a worker died since the last wait: a new pool for what follows
            self._restart()
            return self.pool.submit(fn, task)

    def wait(self, futures):
        from concurrent.futures import FIRST_COMPLETED, wait
        done, _ = wait(list(futures), timeout=1.0, return_when=FIRST_COMPLETED)
        return done

    def failure(self, exc: BaseException) -> bool:
        """A future raised ``exc``. True if a worker died (segfault, OOM kill, os._exit): then
        every running future fails with it, and a new pool is started."""
        from concurrent.futures.process import BrokenProcessPool
        if isinstance(exc, BrokenProcessPool):
            self._restart()
            return True
        return False

    def _restart(self):
        if getattr(self.pool, "_broken", True):  # once per broken pool, not once per failed future
            self.pool.shutdown(wait=False, cancel_futures=True)
            self._start()

    def close(self):
        self.pool.shutdown(wait=True, cancel_futures=True)


#: What a LocalCluster's workers run with (issue 29.3: the Dask executor's per-case overhead at most 2 %).
#: Dask's profiler samples the thread that runs the task every 10 ms by default, walking its Python stack
#: with the GIL held (measured: a case ran 30-80 % slower on such a worker than on the local pool's);
#: the event loop's tick (20 ms) and memory monitor (100 ms) wake a second thread that needs the GIL
#: as often. A campaign's worker runs one long task at a time: none of them is needed at that rate.
#: And the nanny starts its workers with MALLOC_TRIM_THRESHOLD_=65536, which fixes glibc's mmap
#: threshold at 128 kB: every array of the case above that size is mapped and unmapped again, each
#: time with its page faults (measured: 11 times the local pool worker's minor faults and 4 times its
#: system time per case); unset, the worker's allocator behaves as the local pool's.
#: A Dask worker runs the case in a thread of its own, whose allocations glibc serves from a thread
#: arena of at most 64 MB heaps that :func:`keep_freed_memory` does not reach (measured: 9,000 page
#: faults and 0.44 s of system time per 200 s case against the local pool's 500 and 0.05 s):
#: MALLOC_ARENA_MAX=1 gives every thread the main heap, as the local pool's worker has.
#: A running scheduler's workers (``dask:tcp://...``) keep their own configuration.
DASK_WORKER_CONFIG = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s",
                      "distributed.worker.memory.monitor-interval": "1s",
                      "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                      "distributed.nanny.pre-spawn-environ.MALLOC_ARENA_MAX": 1}


class DaskExecutor:
    """Dask: ``dask`` / ``dask:N`` start a LocalCluster of N single-threaded worker processes;
    ``dask:tcp://HOST:PORT`` connects to a running scheduler (its workers need this project
    installed, and the shared file system if ``--keep-records``)."""

    def __init__(self, address: str | None, workers: int):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise SystemExit('uvcosim campaign: --executor dask needs the dask extra: pip install ".[dask]"') from None
        self.cluster = None
        if address is None:
            import dask
            with dask.config.set(DASK_WORKER_CONFIG):  # the workers' processes take the config of their start
                self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                            dashboard_address=None)
            self.client = Client(self.cluster)
            self.name = f"dask:LocalCluster({workers})"
        else:
            try:
                self.client = Client(address, timeout="30s")
            except (OSError, TimeoutError) as exc:
                raise SystemExit(f"uvcosim campaign: cannot connect to the Dask scheduler at {address!r}: {exc}") from None
            self.name = f"dask:{address}"

        from distributed import as_completed
        self._completed = as_completed()  # told of each future when it finishes: no polling
        self._threads, self._threads_at = 1, -math.inf

    @property
    def capacity(self) -> int:
        now = time.monotonic()
        if now - self._threads_at > 5.0:  # a scheduler round trip: asked every few seconds only
            self._threads = max(1, sum(self.client.nthreads().values()))
            self._threads_at = now
        return self._threads

    def submit(self, fn, task):
        future = self.client.submit(fn, task, pure=False)
        self._completed.add(future)
        return future

    def wait(self, futures):
        if not futures:
            return set()
        return {f for f in self._completed.next_batch(block=True) if f in futures}

    def failure(self, exc: BaseException) -> bool:
        return False  # the scheduler replaces lost workers and reruns their tasks itself

    def close(self):
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def parse_executor(text: str):
    """``local``, ``local:N``, ``dask``, ``dask:N`` or ``dask:ADDRESS`` -> (kind, workers, address)."""
    kind, _, arg = text.partition(":")
    cores = os.cpu_count() or 1
    if kind not in ("local", "dask"):
        raise ValueError(f"--executor {text!r}: expected local[:N] or dask[:N|tcp://HOST:PORT]")
    if not arg:
        return kind, cores, None
    if arg.isdigit():
        if int(arg) < 1:
            raise ValueError(f"--executor {text!r}: N must be at least 1")
        return kind, int(arg), None
    if kind == "local":
        raise ValueError(f"--executor {text!r}: local takes a number of workers, local:N")
    return kind, cores, arg


def make_executor(text: str):
    kind, workers, address = parse_executor(text)
    for var in BLAS_THREADS:  # one thread per case: the cases already use every core
        os.environ.setdefault(var, "1")
    if kind == "dask":  # the worker's sampling profiler interrupts the case's thread every 10 ms
        os.environ.setdefault("DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED", "False")
    return LocalExecutor(workers) if kind == "local" else DaskExecutor(address, workers)


# ----------------------------------------------------------------------------- tables

def _append_jsonl(path: Path, record: dict) -> None:
    with open(path, "a", encoding="utf-8") as f:
        f.write(json.dumps(record, sort_keys=False, allow_nan=False) + "\n")
        f.flush()
        os.fsync(f.fileno())


def _finished(record: dict) -> bool:
    return record.get("status") == "ok" or record.get("attempts", 0) >= ATTEMPTS


def scalar_metrics(metrics: dict | None) -> dict[str, Any]:
    """The scalar metrics of a case (lists left out), diagnostics as ``diagnostics.NAME``."""
    out: dict[str, Any] = {}
    for k, v in (metrics or {}).items():
        if k == "diagnostics" and isinstance(v, dict):
            out.update({f"diagnostics.{d}": dv for d, dv in v.items()})
        elif not isinstance(v, (list, dict)):
            out[k] = v
    return out


def _csv_cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)  # shortest round-trip text: exact
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return str(value)


def write_tables(out: Path, rows: list[dict], matrix_names: list[str]) -> None:
    """``cases.csv`` and ``cases.jsonl`` from the finished records, in case order."""
    import csv
    rows = sorted(rows, key=lambda r: r["index"])
    metric_names: list[str] = []
    for r in rows:
        for k in scalar_metrics(r.get("metrics")):
            if k not in metric_names:
                metric_names.append(k)
    header = (["index", "key", "system", "condition"] + matrix_names + ["status", "attempts", "error"]
              + metric_names)
    tmp = out / (CASES_CSV + ".tmp")
    with open(tmp, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        for r in rows:
            m = scalar_metrics(r.get("metrics"))
            w.writerow([_csv_cell(v) for v in
                        [r["index"], r["key"], r["system"], r["condition"]]
                        + [r["settings"].get(n) for n in matrix_names]
                        + [r["status"], r["attempts"], r.get("error")] + [m.get(n) for n in metric_names]])
    os.replace(tmp, out / CASES_CSV)
    tmp = out / (CASES_JSONL + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        for r in rows:
            f.write(json.dumps({k: r.get(k) for k in TABLE_KEYS}, allow_nan=False) + "\n")
    os.replace(tmp, out / CASES_JSONL)


TABLE_KEYS = ("index", "key", "system", "condition", "settings", "status", "attempts", "error", "metrics")


# ----------------------------------------------------------------------------- progress

class Progress:
    """``[#####.....] 12/300 done, 1 failed, 2 running, ETA 4 min`` on a TTY; a line per case otherwise."""

    def __init__(self, total: int, already: int, stream=None):
        self.total, self.already = total, already
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.t0 = time.monotonic()
        self.done = self.failed = 0

    def case(self, case, record: dict, running: int) -> None:
        self.done += 1
        self.failed += record["status"] != "ok"
        if self.tty:
            self.draw(running)
        else:
            status = "ok" if record["status"] == "ok" else f"FAILED: {record.get('error')}"
            self.stream.write(f"[{self.already + self.done}/{self.total}] {case.describe()}: {status}\n")
            self.stream.flush()

    def draw(self, running: int) -> None:
        if not self.tty:
            return
        finished = self.already + self.done
        left = self.total - finished
        elapsed = time.monotonic() - self.t0
        eta = _duration(elapsed / self.done * left) if self.done else "?"
        width = 24
        bar = "#" * int(width * finished / max(1, self.total))
        self.stream.write(f"\r\033[K[{bar:<{width}}] {finished}/{self.total} done, {self.failed} failed, "
                          f"{running} running, ETA {eta}")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


# ----------------------------------------------------------------------------- the driver

def prepare(campaign, stop_time: float | None, step: float | None, limit: int | None, records: Path | None):
    """Keys, scaled overrides and tasks of the cases to run; checks every system with the first
    case's overrides (a parameter the system does not have stops here, before anything runs)."""
    from uvcosim.cosim import __version__
    from uvcosim.cosim.recording.recorder import versions_and_fmus
    from uvcosim.cosim.formats.system_file import SystemFileError, load_system
    from uvcosim.study.campaign import (
        CampaignError,
        case_key,
        file_sha256,
        nominal_values,
        scaled_overrides,
    )

    stop_time = stop_time if stop_time is not None else campaign.stop_time
    step = step if step is not None else campaign.step
    cases = campaign.cases[:limit] if limit is not None else list(campaign.cases)
    info = {}
    for label, system in campaign.systems.items():
        targets = sorted({t for ts in campaign.scales.values() for t in ts})
        nominal = nominal_values(system, targets) if targets else {}
        first = next((c for c in cases if c.system == label), None)
        fmus = {}
        if first is not None:
            overrides = scaled_overrides(first, campaign.scales, nominal.__getitem__)
            try:
                loaded = load_system(system, overrides=overrides, stop_time=stop_time, step=step)
            except SystemFileError as exc:
                raise CampaignError(f"{campaign.path}: system {label!r} with case {first.index}'s settings: "
                                    + "; ".join(exc.lines())) from None
            try:
                fmus = {name: m.get("sha256") for name, m in versions_and_fmus(loaded.system)["fmus"].items()}
            finally:
                loaded.system.terminate_slaves()
        info[label] = {"sha256": file_sha256(system), "nominal": nominal, "fmus": fmus}
    tasks = {}
    for case in cases:
        sys_info = info[case.system]
        overrides = scaled_overrides(case, campaign.scales, sys_info["nominal"].__getitem__)
        case.key = case_key(sys_info["sha256"], overrides, stop_time, step, sys_info["fmus"], __version__)
        tasks[case.key] = {"system": campaign.systems[case.system], "overrides": overrides,
                           "stop_time": stop_time, "step": step,
                           "records_dir": str(records / case.key) if records else None}
    keys = [c.key for c in cases]
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        same = [c.index for c in cases if c.key == dup]
        raise CampaignError(f"{campaign.path}: cases {same} have the same settings (key {dup}): "
                            "the matrix repeats a point")
    return cases, tasks, {"stop_time": stop_time, "step": step, "systems": info, "uvcosim": __version__}


def run_campaign(campaign, out: Path, executor_spec: str = "local", resume: bool = False, limit: int | None = None,
                 stop_time: float | None = None, step: float | None = None, keep_records: bool = False,
                 stream=None, summary: bool = True) -> dict:
    """Run (or resume) a campaign into ``out``; returns ``{"cases", "ok", "failed", "skipped", "wall_s"}``.

    Raises CampaignError for a bad campaign, FileExistsError if ``out`` holds results and
    ``resume`` is false, CampaignBusy if another campaign runs into ``out``, CampaignStoreError if
    ``results.jsonl`` holds a line that is no record (:mod:`uvcosim.study.campaign_store`).
    """
    from uvcosim.study.campaign_store import campaign_lock
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with campaign_lock(out):
        return _run_campaign(campaign, out, executor_spec, resume, limit, stop_time, step, keep_records, stream,
                             summary)


def _run_campaign(campaign, out: Path, executor_spec, resume, limit, stop_time, step, keep_records, stream,
                  summary) -> dict:
    from uvcosim.study.campaign_store import read_results
    store = out / RESULTS
    if store.exists() and not resume:
        raise FileExistsError(f"{out} already holds a campaign's results ({RESULTS}); "
                              "use --resume to continue it, or another --out")
    cases, tasks, resolved = prepare(campaign, stop_time, step, limit, out / "records" if keep_records else None)
    previous = {}
    for record in read_results(store):  # a torn last line cut off, a wrong one named with its line
        previous[record["key"]] = record
    by_key = {c.key: c for c in cases}
    done = {k: r for k, r in previous.items() if k in by_key and _finished(r)}
    todo = deque((c, 1) for c in cases if c.key not in done)

    executor = make_executor(executor_spec)
    (out / CAMPAIGN_JSON).write_text(json.dumps({
        "file": str(campaign.path), "name": campaign.name, "description": campaign.description,
        "seed": campaign.seed, "systems": campaign.systems, "conditions": campaign.conditions,
        "set": campaign.fixed, "matrix": campaign.entries, "combine": campaign.combine, "samples": campaign.samples,
        "cases": len(cases), "limit": limit, "resolved": resolved, "executor": executor.name,
        "keep_records": keep_records}, indent=1, default=str) + "\n")
    progress = Progress(len(cases), len(done), stream)
    t0 = time.monotonic()
    inflight: dict[Any, tuple] = {}
    # cases that were running when a worker process died: the crash cannot be pinned on one of
    # them, so each runs again alone, where a crash is its own (and then counts as an attempt)
    suspects: deque = deque()
    try:
        while todo or suspects or inflight:
            if suspects:
                if not inflight:
                    case, attempt = suspects.popleft()
                    inflight[executor.submit(run_case, tasks[case.key])] = (case, attempt, time.monotonic(), True)
            else:
                capacity = 2 * executor.capacity  # one queued behind each running case keeps workers busy
                while todo and len(inflight) < capacity:
                    case, attempt = todo.popleft()
                    inflight[executor.submit(run_case, tasks[case.key])] = (case, attempt, time.monotonic(), False)
            for future in executor.wait(inflight):
                case, attempt, submitted, alone = inflight.pop(future)
                crashed = False
                try:
                    reply = future.result()
                except Exception as exc:  # noqa: BLE001 -- a worker that died, a lost task
                    crashed = executor.failure(exc)
                    reply = {"status": "failed", "error": f"executor: {type(exc).__name__}: {exc}", "metrics": None}
                _append_jsonl(out / LOG, {"key": case.key, "index": case.index, "attempt": attempt,
                                          "status": reply["status"], "wall_s": reply.get("wall_s"),
                                          "cpu_s": reply.get("cpu_s"),
                                          "turnaround_s": time.monotonic() - submitted, "host": reply.get("host"),
                                          "pid": reply.get("pid"), "executor": executor.name, "alone": alone,
                                          "t_s": time.monotonic() - t0,  # since the campaign started
                                          "error": reply.get("error")})
                if crashed and not alone:
                    suspects.append((case, attempt))  # not counted: it may have been a neighbour's crash
                    continue
                if reply["status"] != "ok" and attempt < ATTEMPTS:
                    (suspects if crashed else todo).appendleft((case, attempt + 1))
                    continue
                record = {"index": case.index, "key": case.key, "system": case.system, "condition": case.condition,
                          "settings": case.settings, "status": reply["status"], "attempts": attempt,
                          "error": reply.get("error"), "metrics": reply.get("metrics")}
                _append_jsonl(store, record)
                done[case.key] = record
                progress.case(case, record, len(inflight))
            progress.draw(len(inflight))
    finally:
        for future in list(inflight):
            future.cancel()
        executor.close()
        progress.close()
        write_tables(out, list(done.values()), campaign.matrix_names())
    wall = time.monotonic() - t0
    failed = sum(r["status"] != "ok" for r in done.values())
    if summary:
        from uvcosim.study.campaign_summary import write_summary
        write_summary(out)
    return {"cases": len(cases), "ok": len(done) - failed, "failed": failed,
            "skipped": progress.already,
            "wall_s": wall}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="uvcosim campaign",
        description="Run a campaign: many co-simulations of system files over a case matrix (seeds, gains, plant "
                    "parameters, model mismatch), on a local process pool or a Dask cluster, into one table "
                    "(cases.csv, cases.jsonl) with statistics (summary.md, plots).",
        epilog="exit codes: 0 every case ok, 1 some case failed (the others are in the table), 2 usage (or DIR in use by another campaign), "
               "64 bad campaign file or a results.jsonl line that is no record (nothing run), 130 interrupted (resume with --resume)")
    p.add_argument("campaign", metavar="CAMPAIGN.toml", help="the campaign file, or builtin:NAME (builtin:table2)")
    p.add_argument("--executor", default="local", metavar="local[:N] | dask[:N|ADDRESS]",
                   help="local process pool of N workers (default: the cores); dask: a LocalCluster of N workers; "
                        "dask:tcp://HOST:8786: a running scheduler (pip install \".[dask]\")")
    from uvcosim.cosim.cli.options import add_output_dir
    add_output_dir(p, "output directory (default results/campaigns/<campaign name>)", dest="out")
    p.add_argument("--resume", action="store_true", help="continue a campaign in DIR: finished cases are skipped")
    p.add_argument("--limit", type=_positive_int, metavar="N", help="run the first N cases only")
    p.add_argument("--stop-time", type=_positive_float, metavar="T", help="stop time of every case [s]")
    p.add_argument("--step", type=_positive_float, metavar="H", help="communication step of every case [s]")
    p.add_argument("--set", action="append", default=[], metavar="SLAVE.VAR=VALUE", dest="overrides",
                   help="set a parameter in every case, as uvcosim run --set; it wins over the campaign file's [set] "
                        "and conditions, and may not name a parameter the matrix varies (repeatable)")
    p.add_argument("--keep-records", action="store_true",
                   help="keep every case's record files (NPY) under DIR/records/<key>/ (default: metrics only)")
    return p


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected at least 1")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number of seconds")
    return value


def apply_set(campaign, texts) -> None:
    """``uvcosim campaign --set SLAVE.VAR=VALUE``: the value in every case (over [set] and the
    conditions); CampaignError naming the text for a bad one or one the matrix varies."""
    from uvcosim.cosim.formats.system_file import parse_override
    from uvcosim.study.campaign import CampaignError
    varied = set(campaign.entries) | {t for targets in campaign.scales.values() for t in targets}
    for text in texts:
        try:
            slave, var, value = parse_override(text)
        except ValueError as exc:
            raise CampaignError(f"--set {text}: {exc}") from None
        name = f"{slave}.{var}"
        if name in varied:
            raise CampaignError(f"--set {text}: the campaign's matrix varies {name!r}; set it there, or not at all")
        campaign.fixed[name] = value
        for case in campaign.cases:
            case.overrides[name] = value


def main(argv: list[str] | None = None) -> int:
    from uvcosim.study.campaign import CampaignError, load_campaign
    from uvcosim.study.campaign_store import CampaignBusy, CampaignStoreError
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        parse_executor(args.executor)
    except ValueError as exc:
        parser.error(str(exc))
    try:
        campaign = load_campaign(args.campaign)
    except CampaignError as exc:
        print(f"uvcosim campaign: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    try:
        apply_set(campaign, args.overrides)
    except CampaignError as exc:
        print(f"uvcosim campaign: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    out = Path(args.out) if args.out else Path("results") / "campaigns" / campaign.name
    n = len(campaign.cases) if args.limit is None else min(args.limit, len(campaign.cases))
    print(f"uvcosim campaign: {campaign.name}: {n} case(s) of {len(campaign.cases)}, executor {args.executor}, "
          f"into {out}", file=sys.stderr)
    try:
        summary = run_campaign(campaign, out, args.executor, args.resume, args.limit, args.stop_time, args.step,
                               args.keep_records)
    except CampaignError as exc:
        print(f"uvcosim campaign: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    except (FileExistsError, CampaignBusy) as exc:
        print(f"uvcosim campaign: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except CampaignStoreError as exc:
        print(f"uvcosim campaign: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    except KeyboardInterrupt:
        print(f"uvcosim campaign: interrupted; finished cases are in {out / RESULTS} "
              "(continue with --resume)", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"cases:    {summary['cases']} ({summary['ok']} ok, {summary['failed']} failed, "
          f"{summary['skipped']} already done) in {summary['wall_s']:.0f} s")
    print(f"table:    {out / CASES_CSV} (and {CASES_JSONL})")
    print(f"summary:  {out / 'summary.md'}")
    return EXIT_FAILED if summary["failed"] else EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
