"""Real-time pacing and the per-step timing report (HIL-style execution).

Contract with the master (``cosim.algorithm`` and ``cosim.run_cli``); keep these names:

- ``add_arguments(parser)``: adds ``--real-time[=RTF]``, ``--overrun {catchup,skip}``,
  ``--rt-strict N``, ``--spin-us``, ``--timing``, ``--timing-steps`` (and ``--rt-priority``,
  ``--cpu``, ``--keep-gc``) to ``uvcosim run``.
- ``hooks_from_args(args, step_ns) -> list``: the algorithm hooks (pacer, timing monitor) that
  the options ask for; an empty list when none are asked for.
- ``finish(args, hooks, output_dir) -> None``: after the run (also a failed one): writes
  ``timing.json`` (and the per-step CSV) beside the results and prints a short summary.

A hook is an object with any of ``on_start(algorithm)``, ``before_step(k)``,
``after_step(k, slave_ns)``, ``on_stop()``; ``wants_slave_timing = True`` makes the algorithm
measure per-slave execution time (``slave_ns``: int64 array, one entry per slave in stepping
order) at every step.

Schedule and accounting (all integers, nanoseconds of ``time.monotonic_ns``; the definitions
the report and the README use):

- ticks ``T_j = t0 + floor(j * h_ns / RTF)``, j = 0, 1, ...; t0 is the clock when the first
  ``before_step`` is entered. Step i is released at its tick ``T_{j_i}``: ``j_i = i`` plus the
  cycles skipped so far (skip mode only). Absolute ticks, so waiting never drifts.
- start ``s_i``: the clock when ``before_step`` returns; **lateness** ``s_i - T_{j_i}``.
- ready ``c_i``: the clock when the loop comes back for the next step (entry of the next
  ``before_step``; for the last step, its ``after_step``, so that terminating the slaves is not
  counted; ``on_stop`` if the last step failed): everything the loop does for one step (slaves,
  exchange, recording, other hooks) lies in ``[s_i, c_i]``; **exec total** ``c_i - s_i``.
- step i **misses its deadline** when ``c_i > T_{j_i + 1}``.
- a **missed cycle** is a tick that passes while the loop is busy with an earlier step: tick
  ``T_j`` with ``j > j_i`` and ``T_j < c_i``, each tick counted once over the run.
- ``--overrun catchup`` (default): the next step keeps its own tick (``j_{i+1} = j_i + 1``), so
  late steps run back to back until the loop is on time again.
  ``--overrun skip``: the next step is released at the first tick that has not passed yet;
  the ticks jumped over are the **skipped cycles** (simulated time then lags the wall clock).
"""
from __future__ import annotations

import argparse
import csv
import gc
import json
import math
import os
import sys
import time
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable

import numpy as np

#: Default spin before each deadline [us]: covers the sleep overshoot of a virtual machine's
#: timer (measured 50-220 us p99 on the development machine, see the README, section "Real-time").
DEFAULT_SPIN_US = 200.0
#: SCHED_FIFO priority asked for by default (1..99); 0 means do not ask.
DEFAULT_RT_PRIORITY = 50
#: nice value tried when SCHED_FIFO is refused.
FALLBACK_NICE = -10
#: A step whose start lateness exceeds this many periods is a stall (issue 6: "over 5 h").
STALL_PERIODS = 5
#: Rolling real-time factor window [s of wall clock at the nominal pace].
ROLLING_WINDOW_S = 1.0
#: How many stalls timing.json lists individually (the count is always complete).
MAX_LISTED_STALLS = 20
#: How many of the slowest steps timing.json lists with their split.
MAX_LISTED_WORST = 10
TIMING_JSON = "timing.json"
TIMING_STEPS_CSV = "timing_steps.csv"
SCHEMA = "uvcosim.timing/1"

PR_SET_TIMERSLACK = 29  # linux/prctl.h
PR_GET_TIMERSLACK = 30


class RealTimeOptionError(ValueError):
    """A real-time or timing option has a bad value (the message names the option and value)."""


class DeadlineMissError(RuntimeError):
    """``--rt-strict N``: the paced run reached N missed deadlines and was aborted."""


# ---------------------------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------------------------
def _real_time_factor(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a real-time factor (a number > 0); write --real-time=RTF, or put a "
            f"bare --real-time after SYSTEM.toml") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"real-time factor {text!r} must be a finite number > 0")
    return value


def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number >= 0")
    return value


def _int_option(low: int, high: int | None, what: str, bounds: str):
    """An argparse type: an integer in [low, high] (high None: no upper bound), else a message."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(bounds.format(text=repr(text)))
        return value
    return parse


_positive_int = _int_option(1, None, "an integer", "{text} must be an integer >= 1")
_rt_priority = _int_option(0, 99, "an integer", "SCHED_FIFO priority {text} must be in 0..99 (0: do not ask)")
_cpu_index = _int_option(0, None, "a CPU number", "CPU number {text} must be >= 0")


def add_arguments(parser) -> None:
    """Add the real-time and timing options to the ``uvcosim run`` parser."""
    group = parser.add_argument_group(
        "real-time execution and timing report",
        "Pace the run to the wall clock (HIL style) and/or write timing.json beside the results. "
        "The simulation results are the same with and without these options.")
    group.add_argument("--real-time", nargs="?", const=1.0, default=None, type=_real_time_factor,
                       metavar="RTF", dest="real_time",
                       help="pace the loop to the wall clock: step k starts at t0 + k*h/RTF "
                            "(absolute deadlines, monotonic clock); RTF defaults to 1. "
                            "Write --real-time=RTF before SYSTEM.toml")
    group.add_argument("--overrun", choices=("catchup", "skip"), default=None,
                       help="after a step overran its deadline: 'catchup' (default) runs late steps "
                            "back to back until on time; 'skip' jumps to the next future tick and "
                            "counts the skipped cycles")
    group.add_argument("--rt-strict", type=_positive_int, default=None, metavar="N",
                       help="abort the run (exit code 1) at the N-th missed deadline")
    group.add_argument("--spin-us", type=_non_negative_float, default=None, metavar="US",
                       help=f"busy-wait the last US microseconds before each deadline instead of "
                            f"sleeping (default {DEFAULT_SPIN_US:g})")
    group.add_argument("--rt-priority", type=_rt_priority, default=None, metavar="P",
                       help=f"SCHED_FIFO priority to ask for while paced (default {DEFAULT_RT_PRIORITY}; "
                            f"0: do not ask). Falls back to nice {FALLBACK_NICE}, then to the normal "
                            f"scheduler; timing.json records which mode ran")
    group.add_argument("--cpu", type=_cpu_index, default=None, metavar="N",
                       help="pin the paced loop to CPU N for the run")
    group.add_argument("--keep-gc", action="store_true", default=False,
                       help="keep Python's cyclic garbage collector running during a paced run "
                            "(by default it is paused, after one collection, until the run ends)")
    group.add_argument("--timing", action="store_true", default=False,
                       help="write the timing report timing.json beside the results "
                            "(lateness, execution time per slave, deadline misses, jitter, RTF, ...)")
    group.add_argument("--timing-steps", action="store_true", default=False,
                       help=f"also write the per-step timing table {TIMING_STEPS_CSV} (implies --timing)")


def hooks_from_args(args, step_ns: int) -> list:
    """The hooks the options ask for: ``[]``, ``[pacer]`` or ``[pacer, monitor]``.

    ``step_ns`` is the communication step h [ns] (a positive integer). With ``--timing`` but no
    ``--real-time`` the pacer runs free (no waiting, no scheduler change) and only records the
    clock, so that the report has execution times and the real-time factor.
    """
    real_time = getattr(args, "real_time", None)
    timing = bool(getattr(args, "timing", False) or getattr(args, "timing_steps", False))
    if real_time is None:
        for option, dest in (("--overrun", "overrun"), ("--rt-strict", "rt_strict"),
                             ("--spin-us", "spin_us"), ("--rt-priority", "rt_priority"), ("--cpu", "cpu")):
            if getattr(args, dest, None) is not None:
                raise RealTimeOptionError(f"{option} {getattr(args, dest)} needs --real-time")
        if getattr(args, "keep_gc", False):
            raise RealTimeOptionError("--keep-gc needs --real-time")
        if not timing:
            return []
    pacer = RealTimePacer(
        step_ns,
        real_time_factor=real_time,
        overrun=getattr(args, "overrun", None) or "catchup",
        spin_us=DEFAULT_SPIN_US if getattr(args, "spin_us", None) is None else args.spin_us,
        rt_strict=getattr(args, "rt_strict", None),
        rt_priority=DEFAULT_RT_PRIORITY if getattr(args, "rt_priority", None) is None else args.rt_priority,
        cpu=getattr(args, "cpu", None),
        pause_gc=not getattr(args, "keep_gc", False),
        record_steps=timing,
    )
    if not timing:
        return [pacer]
    return [pacer, TimingMonitor(pacer)]


def finish(args, hooks, output_dir) -> None:
    """After the run (also a failed one): restore the scheduler, write the report, print a summary.

    Writes ``timing.json`` (``--timing``) and ``timing_steps.csv`` (``--timing-steps``) in
    ``output_dir``; with ``--real-time`` alone it only prints one summary line.
    """
    pacer = next((h for h in hooks or () if isinstance(h, RealTimePacer)), None)
    if pacer is None:
        return None
    monitor = next((h for h in hooks if isinstance(h, TimingMonitor)), None)
    pacer.on_stop()  # idempotent: restores the scheduler and the GC even if the loop never stopped us
    if monitor is None:
        print(pacer.summary_line())
        return None
    report = monitor.report()
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / TIMING_JSON).write_text(json.dumps(report, indent=2) + "\n")
    written = [out / TIMING_JSON]
    if getattr(args, "timing_steps", False):
        monitor.write_steps_csv(out / TIMING_STEPS_CSV)
        written.append(out / TIMING_STEPS_CSV)
    print(format_summary(report))
    print("timing: wrote " + ", ".join(str(p) for p in written))
    return None


# ---------------------------------------------------------------------------------------------
# scheduler
# ---------------------------------------------------------------------------------------------
def _libc():
    try:
        import ctypes
        return ctypes.CDLL(None, use_errno=True)
    except (OSError, ImportError):
        return None


class SchedulerSetting:
    """Ask for real-time scheduling where the process may have it; remember how to undo it.

    Tries, in order: SCHED_FIFO at ``priority`` (``os.sched_setscheduler``), nice
    ``FALLBACK_NICE``; otherwise the normal scheduler runs. Also lowers the timer slack to 1 ns
    (``prctl``) so that sleeps end closer to their deadline, and pins to ``cpu`` if asked.
    ``mode`` is ``"SCHED_FIFO"``, ``"nice"`` or ``"SCHED_OTHER"``.
    """

    def __init__(self, priority: int, cpu: int | None):
        if cpu is not None and hasattr(os, "sched_getaffinity"):
            allowed = sorted(os.sched_getaffinity(0))
            if cpu not in allowed:  # checked before the run, so that a typo never starts one
                raise RealTimeOptionError(f"--cpu {cpu}: this process may run only on CPUs {allowed}")
        self.requested_priority = priority
        self.requested_cpu = cpu
        self.mode = "SCHED_OTHER"
        self.priority = 0
        self.nice: int | None = None
        self.refused: list[str] = []
        self.affinity: list[int] | None = None
        self.timer_slack_ns: int | None = None
        self._saved: dict[str, Any] = {}
        self.applied = False

    def apply(self) -> None:
        if self.applied:
            return
        self.applied = True
        if self.requested_cpu is not None and hasattr(os, "sched_setaffinity"):
            allowed = sorted(os.sched_getaffinity(0))
            if self.requested_cpu not in allowed:
                raise RealTimeOptionError(f"--cpu {self.requested_cpu}: this process may run only on CPUs {allowed}")
            self._saved["affinity"] = set(allowed)
            os.sched_setaffinity(0, {self.requested_cpu})
        if hasattr(os, "sched_getaffinity"):
            self.affinity = sorted(os.sched_getaffinity(0))
        if self.requested_priority > 0 and hasattr(os, "sched_setscheduler"):
            try:
                self._saved["policy"] = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.requested_priority))
                self.mode, self.priority = "SCHED_FIFO", self.requested_priority
            except OSError as exc:  # PermissionError in an unprivileged container
                self._saved.pop("policy", None)
                self.refused.append(f"SCHED_FIFO {self.requested_priority}: {exc.strerror or exc}")
        elif self.requested_priority == 0:
            self.refused.append("SCHED_FIFO not asked for (--rt-priority 0)")
        if self.mode == "SCHED_OTHER" and self.requested_priority > 0:
            try:
                before = os.getpriority(os.PRIO_PROCESS, 0)
                os.setpriority(os.PRIO_PROCESS, 0, FALLBACK_NICE)
                self._saved["nice"] = before
                self.mode, self.nice = "nice", FALLBACK_NICE
            except OSError as exc:
                self.refused.append(f"nice {FALLBACK_NICE}: {exc.strerror or exc}")
        libc = _libc()
        if libc is not None and sys.platform.startswith("linux"):
            before = libc.prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)
            if before >= 0 and libc.prctl(PR_SET_TIMERSLACK, 1, 0, 0, 0) == 0:
                self._saved["slack"] = before
                self.timer_slack_ns = int(libc.prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0))

    def restore(self) -> None:
        """Undo what :meth:`apply` changed (each part on its own, so that one failure does not block the rest)."""
        saved, self._saved = self._saved, {}
        if "policy" in saved:
            policy, priority = saved["policy"]
            try:
                os.sched_setscheduler(0, policy, os.sched_param(priority))
            except OSError:
                pass
        if "nice" in saved:
            try:
                os.setpriority(os.PRIO_PROCESS, 0, saved["nice"])
            except OSError:
                pass  # raising nice back needs no privilege, lowering it would; nothing else to do
        if "slack" in saved:
            libc = _libc()
            if libc is not None:
                libc.prctl(PR_SET_TIMERSLACK, saved["slack"], 0, 0, 0)
        if "affinity" in saved:
            try:
                os.sched_setaffinity(0, saved["affinity"])
            except OSError:
                pass

    def describe(self) -> dict:
        return {"mode": self.mode, "fifo_priority": self.priority, "nice": self.nice,
                "refused": self.refused, "cpu_affinity": self.affinity,
                "timer_slack_ns": self.timer_slack_ns}


# ---------------------------------------------------------------------------------------------
# per-step log
# ---------------------------------------------------------------------------------------------
class StepLog:
    """Per-step clock readings, preallocated: int64 [ns] relative to t0, one row per step.

    ``release``: the step's tick; ``start``: when it started; ``ready``: when the loop came back;
    ``missed_cycles``: ticks that passed while this step ran (each tick counted once);
    ``skipped``: ticks jumped over after this step (skip mode); ``slave_ns``: execution time of
    each slave (filled by :class:`TimingMonitor`). Grows by doubling when the run is longer
    than announced (an allocation, but one per doubling, never per step).
    """

    def __init__(self, capacity: int, n_slaves: int = 0):
        self.capacity = max(int(capacity), 16)
        self.n_slaves = n_slaves
        self.step = np.zeros(self.capacity, dtype=np.int64)
        self.release = np.zeros(self.capacity, dtype=np.int64)
        self.start = np.zeros(self.capacity, dtype=np.int64)
        self.ready = np.zeros(self.capacity, dtype=np.int64)
        self.missed_cycles = np.zeros(self.capacity, dtype=np.int64)
        self.skipped = np.zeros(self.capacity, dtype=np.int64)
        self.slave_ns = np.zeros((self.capacity, n_slaves), dtype=np.int64)

    def grow(self) -> None:
        new = 2 * self.capacity
        for name in ("step", "release", "start", "ready", "missed_cycles", "skipped"):
            old = getattr(self, name)
            arr = np.zeros(new, dtype=np.int64)
            arr[: self.capacity] = old
            setattr(self, name, arr)
        slaves = np.zeros((new, self.n_slaves), dtype=np.int64)
        slaves[: self.capacity] = self.slave_ns
        self.slave_ns = slaves
        self.capacity = new


def _expected_steps(algorithm) -> int | None:
    """Number of steps the algorithm will run, if it says (for preallocation)."""
    for name in ("n_steps", "num_steps", "steps", "total_steps"):
        value = getattr(algorithm, name, None)
        if isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= 0:
            return int(value)
    return None


def _slave_names(algorithm) -> list[str] | None:
    """Slave names in stepping order, if the algorithm exposes them."""
    for name in ("order_names", "slave_names", "step_order", "order", "slaves"):
        value = getattr(algorithm, name, None)
        if callable(value):
            continue
        if isinstance(value, dict):
            value = list(value.values())
        if isinstance(value, (list, tuple)) and value:
            names = [v if isinstance(v, str) else getattr(v, "name", None) for v in value]
            if all(isinstance(n, str) for n in names):
                return names
    system = getattr(algorithm, "system", None)
    if system is not None and system is not algorithm:
        return _slave_names(system)
    return None


# ---------------------------------------------------------------------------------------------
# the pacer
# ---------------------------------------------------------------------------------------------
class RealTimePacer:
    """Hook that paces the stepping loop to the wall clock and counts deadline misses.

    Parameters: ``step_ns`` communication step h [ns]; ``real_time_factor`` simulated seconds
    per wall second (``None``: free-running, only the clock is read); ``overrun`` ``"catchup"``
    or ``"skip"``; ``spin_us`` busy-wait before each tick [us]; ``rt_strict`` abort at this many
    misses (``None``: never); ``rt_priority`` SCHED_FIFO priority to ask for (0: none); ``cpu``
    CPU to pin to; ``pause_gc`` pause the cyclic GC while paced; ``record_steps`` keep the
    per-step :class:`StepLog` (for the timing report). ``clock``/``sleep`` are injectable for
    tests (``clock() -> int`` ns, ``sleep(seconds)``).

    The loop body (``before_step``) reads the clock, does integer arithmetic, sleeps/spins and
    writes into preallocated arrays: no I/O, no logging, no array allocation.
    """

    def __init__(self, step_ns: int, real_time_factor: float | None = 1.0, overrun: str = "catchup",
                 spin_us: float = DEFAULT_SPIN_US, rt_strict: int | None = None,
                 rt_priority: int = DEFAULT_RT_PRIORITY, cpu: int | None = None, pause_gc: bool = True,
                 record_steps: bool = True, clock: Callable[[], int] = time.monotonic_ns,
                 sleep: Callable[[float], None] = time.sleep):
        if isinstance(step_ns, bool) or not isinstance(step_ns, (int, np.integer)) or step_ns <= 0:
            raise RealTimeOptionError(f"communication step {step_ns!r} ns: expected a positive integer number of ns")
        if real_time_factor is not None and (isinstance(real_time_factor, bool)
                                             or not isinstance(real_time_factor, (int, float, np.floating))
                                             or not (math.isfinite(real_time_factor) and real_time_factor > 0)):
            raise RealTimeOptionError(f"--real-time={real_time_factor!r}: the real-time factor must be a finite number > 0")
        if overrun not in ("catchup", "skip"):
            raise RealTimeOptionError(f"--overrun {overrun!r}: expected 'catchup' or 'skip'")
        if isinstance(spin_us, bool) or not isinstance(spin_us, (int, float, np.floating)) \
                or not (math.isfinite(spin_us) and spin_us >= 0):
            raise RealTimeOptionError(f"--spin-us {spin_us!r}: expected a finite number >= 0")
        if rt_strict is not None and (isinstance(rt_strict, bool) or not isinstance(rt_strict, (int, np.integer))
                                      or rt_strict < 1):
            raise RealTimeOptionError(f"--rt-strict {rt_strict!r}: expected an integer >= 1")
        self.step_ns = int(step_ns)
        self.paced = real_time_factor is not None
        self.real_time_factor = float(real_time_factor) if self.paced else None
        # period P = h / RTF as an exact fraction num/den [ns]: ticks T_j = floor(j * num / den)
        rtf = Fraction(str(self.real_time_factor)).limit_denominator(10**6) if self.paced else Fraction(1)
        period = Fraction(self.step_ns) / rtf
        self._period_num, self._period_den = period.numerator, period.denominator
        self.period_ns = float(period)
        self.overrun = overrun
        self._skip = overrun == "skip"
        self.spin_ns = int(round(spin_us * 1000.0))
        self.rt_strict = None if rt_strict is None else int(rt_strict)
        self.pause_gc = bool(pause_gc) and self.paced
        self.scheduler = SchedulerSetting(rt_priority if self.paced else 0, cpu if self.paced else None)
        self.record_steps = bool(record_steps)
        self._clock = clock
        self._sleep = sleep
        self.log: StepLog | None = None
        self._reset_counters()
        self._started = False
        self._stopped = False
        self._gc_was_enabled: bool | None = None
        self.gc_paused = False
        self.gc_was_paused = False
        self.slave_names: list[str] | None = None
        self.aborted: str | None = None

    def _reset_counters(self) -> None:
        self.steps = 0              # steps started
        self.deadline_misses = 0
        self.missed_cycles = 0
        self.skipped_cycles = 0
        self.max_lateness_ns = 0
        self._t0 = 0
        self._tick = 0              # tick index j of the current step
        self._frontier = 0          # ticks < frontier have been classified (missed or not)
        self._start_rel = 0
        self._first_start_rel = 0
        self._last_ready_rel = 0
        self._after_step_index = -1  # steps started at the last after_step, and its clock: the ready
        self._after_step_ns = 0      # time of the last step

    # -- tick arithmetic (exact integers) ---------------------------------------------------
    def tick_ns(self, j: int) -> int:
        """T_j - t0 = floor(j * h / RTF) [ns]."""
        return (j * self._period_num) // self._period_den

    def ticks_before(self, t_rel: int) -> int:
        """Number of ticks j >= 0 with T_j - t0 < t_rel (t_rel >= 0): ceil(t_rel * den / num)."""
        return -((-t_rel * self._period_den) // self._period_num)

    # -- hooks -----------------------------------------------------------------------------
    def on_start(self, algorithm=None) -> None:
        """Allocate the per-step log, switch scheduler and GC (paced runs); no clock yet."""
        if self._started and not self._stopped:
            return
        self._started, self._stopped = True, False
        self._reset_counters()
        self.aborted = None
        expected = _expected_steps(algorithm) if algorithm is not None else None
        names = _slave_names(algorithm) if algorithm is not None else None
        self.slave_names = names
        if self.record_steps:
            self.log = StepLog((expected or 4096) + 1, len(names) if names else 0)
        if self.paced:
            self.scheduler.apply()
            if self.pause_gc:
                self._gc_was_enabled = gc.isenabled()
                gc.collect()  # start with a clean heap so that the pause is long
                gc.disable()
                self.gc_paused = True
        self.gc_was_paused = self.gc_paused

    def before_step(self, k: int) -> None:
        """Close the previous step (deadline, missed cycles), then wait for this step's tick."""
        now = self._clock()
        if not self._started:
            self.on_start(None)
        i = self.steps
        if i == 0:
            self._t0 = now
            tick = 0
            self._frontier = 1
        else:
            tick = self._close_step(i - 1, now - self._t0)
        self._tick = tick
        release_rel = (tick * self._period_num) // self._period_den
        if self.paced:
            target = self._t0 + release_rel
            if now < target:  # ``now`` is a few hundred ns old: closing the step is integer arithmetic
                remaining = target - now - self.spin_ns
                if remaining > 0:
                    self._sleep(remaining * 1e-9)
                clock = self._clock
                while clock() < target:
                    pass
                start = self._clock()
            else:
                start = now
        else:
            start = now
        start_rel = start - self._t0
        self._start_rel = start_rel
        if i == 0:
            self._first_start_rel = start_rel
        lateness = start_rel - release_rel
        if lateness > self.max_lateness_ns:
            self.max_lateness_ns = lateness
        log = self.log
        if log is not None:
            if i >= log.capacity:
                log.grow()
            log.step[i] = k
            log.release[i] = release_rel
            log.start[i] = start_rel
        self.steps = i + 1

    def _close_step(self, i: int, ready_rel: int, strict: bool = True) -> int:
        """Account step i that became ready at ``ready_rel``; return the tick of step i + 1.

        With ``strict`` (all but the last step), reaching ``rt_strict`` misses raises
        :class:`DeadlineMissError`; the last step's miss is counted but there is nothing left to abort.
        """
        tick = self._tick
        self._last_ready_rel = ready_rel
        next_tick = tick + 1
        log = self.log
        if log is not None:
            log.ready[i] = ready_rel
        if self.paced:
            passed = -((-ready_rel * self._period_den) // self._period_num)  # ticks T_j < ready
            if passed > self._frontier:
                missed = passed - self._frontier
                self._frontier = passed
                self.missed_cycles += missed
                if log is not None:
                    log.missed_cycles[i] = missed  # the log starts zeroed: store only what is not 0
            if ready_rel > (next_tick * self._period_num) // self._period_den:
                self.deadline_misses += 1
                if self._skip and passed > next_tick:
                    skipped = passed - next_tick
                    next_tick = passed
                    self.skipped_cycles += skipped
                    if log is not None:
                        log.skipped[i] = skipped
                if strict and self.rt_strict is not None and self.deadline_misses >= self.rt_strict \
                        and self.aborted is None:
                    self.aborted = (f"--rt-strict {self.rt_strict}: stopped at deadline miss {self.deadline_misses}; "
                                    f"step {i} (k = {log.step[i] if log is not None else '?'}) finished "
                                    f"{(ready_rel - (tick + 1) * self._period_num // self._period_den) / 1e6:.3f} ms "
                                    f"after its deadline (period {self.period_ns / 1e6:g} ms)")
                    self._frontier = max(self._frontier, next_tick + 1)
                    raise DeadlineMissError(self.aborted)
        if next_tick + 1 > self._frontier:
            self._frontier = next_tick + 1  # ticks up to the next step's own tick are accounted
        return next_tick

    def after_step(self, k: int, slave_ns=None) -> None:
        """Remember when the step's work ended (only used for the last step of the run)."""
        self._after_step_index = self.steps
        self._after_step_ns = self._clock()

    def on_stop(self) -> None:
        """Close the last step, restore the scheduler and the GC. Safe to call twice."""
        if self._stopped or not self._started:
            return
        now = self._clock()
        if self._after_step_index == self.steps:
            now = self._after_step_ns  # the last step completed: its end, not the slaves' terminate
        self._stopped = True
        try:
            if self.steps > 0 and self.aborted is None:
                self._close_step(self.steps - 1, now - self._t0, strict=False)
        finally:
            self.scheduler.restore()
            if self.gc_paused:
                if self._gc_was_enabled:
                    gc.enable()
                self.gc_paused = False

    # -- summary -----------------------------------------------------------------------------
    def rtf_total(self) -> float | None:
        """Simulated time over wall time between the first and the last step start."""
        if self.steps < 2:
            return None
        wall = self._start_rel - self._first_start_rel
        return (self.steps - 1) * self.step_ns / wall if wall > 0 else None

    def summary_line(self) -> str:
        rtf = self.rtf_total()
        mode = self.scheduler.mode if self.paced else "free-running"
        target = f"RTF {self.real_time_factor:g}" if self.paced else "as fast as possible"
        text = (f"real-time: {self.steps} steps of {self.step_ns / 1e6:g} ms at {target} ({mode}): "
                f"{self.deadline_misses} deadline misses, {self.missed_cycles} missed cycles"
                f"{f', {self.skipped_cycles} skipped' if self._skip else ''}; "
                f"max lateness {self.max_lateness_ns / 1e3:.0f} us; "
                f"measured RTF {'n/a' if rtf is None else f'{rtf:.4f}'}")
        if self.aborted:
            text += f"; ABORTED: {self.aborted}"
        return text


# ---------------------------------------------------------------------------------------------
# the timing monitor and the report
# ---------------------------------------------------------------------------------------------
def _stats(values: np.ndarray, keys=("p50", "p99", "max")) -> dict | None:
    """Percentiles [same unit as values] by numpy's default (linear) interpolation."""
    if values.size == 0:
        return None
    quantiles = {"p50": 50.0, "p90": 90.0, "p99": 99.0, "p99_9": 99.9}
    out: dict[str, Any] = {}
    for key in keys:
        if key == "max":
            out[key] = int(values.max())
        elif key == "min":
            out[key] = int(values.min())
        elif key == "mean":
            out[key] = float(values.mean())
        else:
            out[key] = float(np.percentile(values, quantiles[key]))
    return out


class TimingMonitor:
    """Hook that stores each slave's execution time per step; builds the timing report.

    Works with a :class:`RealTimePacer` (paced or free-running), which owns the clock readings;
    this hook adds ``slave_ns`` from the algorithm (``wants_slave_timing``).
    """

    wants_slave_timing = True

    def __init__(self, pacer: RealTimePacer):
        if not pacer.record_steps:
            raise ValueError("TimingMonitor needs a RealTimePacer created with record_steps=True")
        self.pacer = pacer
        self._slave_names: list[str] | None = None

    def on_start(self, algorithm=None) -> None:
        self.pacer.on_start(algorithm)  # idempotent; makes the log exist whatever the hook order
        self._slave_names = self.pacer.slave_names

    def after_step(self, k: int, slave_ns) -> None:
        log = self.pacer.log
        i = self.pacer.steps - 1
        if log is None or i < 0 or slave_ns is None:  # None: the loop did not time its slaves
            return
        if log.n_slaves != len(slave_ns):
            self._resize_slaves(len(slave_ns))
            log = self.pacer.log
        log.slave_ns[i] = slave_ns

    def _resize_slaves(self, n: int) -> None:
        """First step: the algorithm did not announce its slaves (or announced another count)."""
        log = self.pacer.log
        log.slave_ns = np.zeros((log.capacity, n), dtype=np.int64)
        log.n_slaves = n
        if self._slave_names is None or len(self._slave_names) != n:
            self._slave_names = [f"slave{s}" for s in range(n)]

    def on_stop(self) -> None:
        self.pacer.on_stop()

    # -- report -----------------------------------------------------------------------------
    def slave_names(self) -> list[str]:
        n = self.pacer.log.n_slaves if self.pacer.log is not None else 0
        names = self._slave_names or []
        return names if len(names) == n else [f"slave{s}" for s in range(n)]

    def columns(self) -> dict[str, np.ndarray]:
        """The per-step table (also the CSV), over the steps that finished."""
        pacer, log = self.pacer, self.pacer.log
        if log is None:  # the run stopped before on_start (e.g. a slave's setup failed)
            log = StepLog(0, 0)
        n = pacer.steps if pacer._stopped else max(pacer.steps - 1, 0)
        n = min(n, log.capacity)
        cols = {
            "step": log.step[:n].copy(), "release_ns": log.release[:n].copy(),
            "start_ns": log.start[:n].copy(), "ready_ns": log.ready[:n].copy(),
        }
        cols["lateness_ns"] = cols["start_ns"] - cols["release_ns"]
        cols["exec_total_ns"] = cols["ready_ns"] - cols["start_ns"]
        slaves = log.slave_ns[:n]
        for s, name in enumerate(self.slave_names()):
            cols[f"exec_{name}_ns"] = slaves[:, s].copy()
        cols["exec_master_ns"] = cols["exec_total_ns"] - slaves.sum(axis=1)
        deadline = np.array([pacer.tick_ns(int(j) + 1) for j in self._ticks(n)], dtype=np.int64) \
            if pacer.paced else None
        cols["deadline_missed"] = (cols["ready_ns"] > deadline).astype(np.int64) if pacer.paced \
            else np.zeros(n, dtype=np.int64)
        cols["missed_cycles"] = log.missed_cycles[:n].copy()
        cols["skipped_cycles"] = log.skipped[:n].copy()
        return cols

    def _ticks(self, n: int) -> np.ndarray:
        """Tick index of each step: its index plus the cycles skipped before it."""
        if n == 0:
            return np.zeros(0, dtype=np.int64)
        skipped_before = np.concatenate([[0], np.cumsum(self.pacer.log.skipped[: n - 1])])
        return np.arange(n, dtype=np.int64) + skipped_before[:n]

    def report(self) -> dict:
        """The timing report (the content of timing.json); keys carry their units."""
        pacer = self.pacer
        cols = self.columns()
        n = cols["step"].size
        period = pacer.period_ns
        paced = pacer.paced
        lateness = cols["lateness_ns"]
        exec_total = cols["exec_total_ns"]
        report: dict[str, Any] = {
            "schema": SCHEMA,
            "paced": paced,
            "real_time_factor_target": pacer.real_time_factor,
            "step_ns": pacer.step_ns,
            "period_ns": period,
            "overrun_policy": pacer.overrun if paced else None,
            "spin_ns": pacer.spin_ns if paced else None,
            "rt_strict": pacer.rt_strict,
            "scheduler": (pacer.scheduler.mode if pacer.scheduler.applied else "not changed (no step ran)")
                         if paced else "not changed (free-running)",
            "scheduler_detail": pacer.scheduler.describe() if paced else None,
            "gc_paused": pacer.gc_was_paused,
            "clock": "time.monotonic_ns",
            "clock_resolution_ns": time.get_clock_info("monotonic").resolution * 1e9,
            "steps": n,
            "steps_started": pacer.steps,
            "aborted": pacer.aborted if (pacer.aborted or pacer.steps) else "the run stopped before its first step",
            "lateness_ns": _stats(lateness, ("p50", "p99", "p99_9", "max", "mean")) if paced else None,
            "exec_ns": {
                "total": _stats(exec_total, ("p50", "p99", "max", "mean")),
                "master": _stats(cols["exec_master_ns"], ("p50", "p99", "max", "mean")),
                "slaves": {name: _stats(cols[f"exec_{name}_ns"], ("p50", "p99", "max", "mean"))
                           for name in self.slave_names()},
            },
            "deadline_misses": int(cols["deadline_missed"].sum()),
            "deadline_miss_fraction": float(cols["deadline_missed"].mean()) if n else None,
            "missed_cycles": int(cols["missed_cycles"].sum()),
            "skipped_cycles": int(cols["skipped_cycles"].sum()),
        }
        if paced and n >= 2:
            interval = np.diff(cols["start_ns"]) - np.diff(cols["release_ns"])
            report["period_jitter_ns"] = {"std": float(interval.std()),
                                          "p99_abs": float(np.percentile(np.abs(interval), 99.0)),
                                          "max_abs": int(np.abs(interval).max())}
        else:
            report["period_jitter_ns"] = None
        if paced and n:
            stall = lateness > STALL_PERIODS * period
            idx = np.flatnonzero(stall)
            report["stalls"] = {"threshold_ns": STALL_PERIODS * period, "count": int(idx.size),
                                "first": [{"step": int(cols["step"][s]), "lateness_ns": int(lateness[s])}
                                          for s in idx[:MAX_LISTED_STALLS]]}
        else:
            report["stalls"] = None
        # the slowest steps with who took the time: finds a periodic flush or a slave's hiccup
        worst = np.argsort(exec_total, kind="stable")[::-1][:MAX_LISTED_WORST]
        report["worst_steps"] = [
            {"step": int(cols["step"][w]), "exec_total_ns": int(exec_total[w]),
             "master_ns": int(cols["exec_master_ns"][w]),
             "slaves_ns": {name: int(cols[f"exec_{name}_ns"][w]) for name in self.slave_names()}}
            for w in worst]
        starts = cols["start_ns"]
        if n >= 2 and starts[-1] > starts[0]:
            report["rtf_total"] = (n - 1) * pacer.step_ns / float(starts[-1] - starts[0])
            window = int(max(1, min(n - 1, round(ROLLING_WINDOW_S * 1e9 / period))))
            span = (starts[window:] - starts[:-window]).astype(float)
            rolling = window * pacer.step_ns / np.where(span > 0, span, np.nan)
            report["rtf_rolling"] = {"window_steps": window, "window_s": window * period / 1e9,
                                     "min": float(np.nanmin(rolling)), "p50": float(np.nanmedian(rolling)),
                                     "max": float(np.nanmax(rolling))}
            report["wall_ns"] = int(cols["ready_ns"][-1] - starts[0])
        else:
            report["rtf_total"] = None
            report["rtf_rolling"] = None
            report["wall_ns"] = int(cols["ready_ns"][-1] - starts[0]) if n else 0
        # drift: how far the last step started behind its nominal tick (skips included)
        report["drift_ns"] = int(starts[-1] - pacer.tick_ns(n - 1)) if (paced and n) else None
        report["utilisation"] = float(exec_total.sum() / (n * period)) if n else None
        report["busy_fraction"] = (float(exec_total.sum() / report["wall_ns"])
                                   if n and report["wall_ns"] > 0 else None)
        return report

    def write_steps_csv(self, path) -> None:
        cols = self.columns()
        names = list(cols)
        with open(path, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(names)
            for row in zip(*(cols[c].tolist() for c in names)):
                writer.writerow(row)


def _us(value) -> str:
    return "n/a" if value is None else f"{value / 1e3:.0f}"


def format_summary(report: dict) -> str:
    """A few lines for the terminal from a timing report."""
    lines = []
    if report["paced"]:
        lat = report["lateness_ns"] or {}
        lines.append(f"timing: {report['steps']} steps, h = {report['step_ns'] / 1e6:g} ms, paced at RTF "
                     f"{report['real_time_factor_target']:g} ({report['scheduler']}, overrun {report['overrun_policy']}"
                     f"{', gc paused' if report['gc_paused'] else ''})")
        lines.append(f"  start lateness p50/p99/p99.9/max = {_us(lat.get('p50'))}/{_us(lat.get('p99'))}/"
                     f"{_us(lat.get('p99_9'))}/{_us(lat.get('max'))} us; deadline misses {report['deadline_misses']}"
                     f" ({report['missed_cycles']} missed cycles, {report['skipped_cycles']} skipped); "
                     f"stalls {report['stalls']['count'] if report['stalls'] else 0}")
    else:
        lines.append(f"timing: {report['steps']} steps, h = {report['step_ns'] / 1e6:g} ms, as fast as possible")
    ex = report["exec_ns"]["total"] or {}
    rtf = report["rtf_total"]
    rolling = report["rtf_rolling"]
    lines.append(f"  exec per step p50/p99/max = {_us(ex.get('p50'))}/{_us(ex.get('p99'))}/{_us(ex.get('max'))} us; "
                 f"utilisation {100 * (report['utilisation'] or 0):.1f} %; RTF "
                 f"{'n/a' if rtf is None else f'{rtf:.4f}'}"
                 + (f" (rolling {rolling['min']:.4f}..{rolling['max']:.4f})" if rolling else "")
                 + (f"; drift {_us(report['drift_ns'])} us" if report["drift_ns"] is not None else ""))
    if report.get("worst_steps"):
        w = report["worst_steps"][0]
        parts = sorted([("master", w["master_ns"])] + list(w["slaves_ns"].items()), key=lambda p: -p[1])
        lines.append(f"  slowest step k = {w['step']}: {_us(w['exec_total_ns'])} us, of which "
                     + ", ".join(f"{name} {_us(ns)} us" for name, ns in parts[:3]))
    if report["aborted"]:
        lines.append(f"  ABORTED: {report['aborted']}")
    return "\n".join(lines)
