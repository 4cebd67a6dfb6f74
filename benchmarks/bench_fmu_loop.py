"""Benchmark (issue 15, point 6): the all-FMU proposed loop in our master and in libcosim.

The same FMUs (``builtin:proposed-fmu``: the RexROV plant and the controller-side FMUs), the same
communication step (1 ms), no recording, as fast as possible, measured in one run on this
machine, interleaved over several rounds:

- ``ours``: ``uvcosim.cosim.algorithm.fixed_step.FixedStepAlgorithm`` on the system file (Gauss-Seidel, what
  ``uvcosim run`` does without its recorders): the native loop (its steps in C, issue 29.2), per
  step from a run of 2N steps minus one of N (the once-per-run costs out, as the C floor and
  libcosim are timed); ``ours, run() all in``: one run of N steps, ``run()`` timed whole;
- ``ours, Python loop``: the same with the native loop switched off (``native=False``): the generic
  Python loop over the same FMUs;
- ``Python-slave loop``: ``builtin:proposed``, the same loop with the Python slaves and their C kernels
  (what the campaigns ran before issue 29);
- ``libcosim``: the system exported with ``uvcosim export --format osp``, loaded by libcosimpy
  (``CosimExecution.from_osp_config_file``) in a subprocess, timed around ``execution.step(N)``
  only (loading and initialisation excluded), no observer;
- the same two with ``builtin:proposed-digital-fmu`` (trajectory, observer and controller as one
  FMU: two FMUs, two connections), and with the plant FMU alone (the reference of the issue);
- ``ours + timing``: our master with the timing monitor, to split a step into the FMUs' calls and
  the master's own share (the monitor itself adds about 3 us per step);
- ``FMU calls only``: the same FmuSlave calls in straight-line Python (set inputs, get outputs,
  doStep, in the master's order), the floor of any Python master over our FmuSlave;
- ``C floor``: the same FMI calls in a straight C loop (``benchmarks/fmu_loop_floor.py``), what
  the FMUs themselves cost: the least ANY master can take; ours and libcosim's time above it is
  each master's own overhead.

Prints wall and CPU time per communication step (median over rounds, fastest..slowest), each
figure's ratio to the C floor and to libcosim measured in the same run, and the load average;
asserts nothing about speed. Usage::

    python benchmarks/bench_fmu_loop.py [--steps 5000] [--rounds 5]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from uvcosim.cosim.algorithm.fixed_step import FixedStepAlgorithm  # noqa: E402
from uvcosim.cosim.formats.export import write_osp  # noqa: E402
from uvcosim.cosim.realtime.pacer import RealTimePacer  # noqa: E402
from uvcosim.cosim.system.registry import system_path  # noqa: E402
from uvcosim.cosim.formats.system_file import load_system  # noqa: E402
from uvcosim.cosim.realtime.timing_report import TimingMonitor  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmu_loop_floor  # noqa: E402

TARGET_RATIO = 0.2     # issue 29 point 2: our master at most 0.2 of libcosim's time per step (issue 15: 0.5)
TARGET_FLOOR = 1.3     # ... and at most 1.3 times the C floor (wall and CPU)
TARGET_LOOP_US = 15.0  # issue 15 point 6: the whole proposed loop at most 15 us per 1 ms step

LIBCOSIM = r"""
import json, sys, time
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
log_output_level(CosimLogLevel.ERROR)
ex = CosimExecution.from_osp_config_file(osp_path=sys.argv[1])
steps = int(sys.argv[2])
assert ex.step(1)  # initialisation and the first step are not timed
t0, c0 = time.perf_counter_ns(), time.process_time_ns()
assert ex.step(steps)
print(json.dumps([(time.perf_counter_ns() - t0) / steps, (time.process_time_ns() - c0) / steps]))
"""

PLANT_ONLY = """connections = []
[simulation]
step = 0.001
start = 0.0
stop = 200.0
[slaves.plant]
fmu = "builtin:RexROV"
[slaves.plant.parameters]
current_enabled = true
"""


def ours(path: Path, steps: int, native: bool | None = None, expect: str | None = "native") -> float:
    loaded = load_system(path, stop_time=steps * 0.001).prepare()  # FMUs extracted and instantiated: not timed
    s = loaded.settings
    algorithm = FixedStepAlgorithm(loaded.system, s.step, s.start, n_steps=s.n_steps, native=native)
    t0, c0 = time.perf_counter_ns(), time.process_time_ns()
    result = algorithm.run()
    elapsed, cpu = time.perf_counter_ns() - t0, time.process_time_ns() - c0
    if not result.ok:
        raise SystemExit(f"bench_fmu_loop: our run failed: {result.message}")
    if expect is not None and result.loop != expect:
        raise SystemExit(f"bench_fmu_loop: {path.name} ran the loop {result.loop!r}, expected {expect!r}")
    return elapsed / s.n_steps, cpu / s.n_steps  # the steps, the final point and terminating the FMUs


def ours_marginal(path: Path, steps: int) -> tuple[float, float]:
    """Our master's time per step without its once-per-run costs (the point t_0, terminating the
    FMUs, removing their folders): a run of 2N steps minus a run of N, over N; what the C floor
    (its loop only) and libcosim (``execution.step(N)`` only) are timed on."""
    one, two = ours(path, steps), ours(path, 2 * steps)
    return tuple((2 * steps * b - steps * a) / steps for a, b in zip(one, two))


def ours_split(path: Path, steps: int) -> dict:
    loaded = load_system(path, stop_time=steps * 0.001).prepare()
    s = loaded.settings
    pacer = RealTimePacer(round(s.step * 1e9), real_time_factor=None)
    monitor = TimingMonitor(pacer)
    FixedStepAlgorithm(loaded.system, s.step, s.start, n_steps=s.n_steps, hooks=[pacer, monitor]).run()
    report = monitor.report()
    split = {name: v["p50"] / 1e3 for name, v in report["exec_ns"]["slaves"].items()}
    split["master"] = report["exec_ns"]["master"]["p50"] / 1e3
    split["total"] = report["exec_ns"]["total"]["p50"] / 1e3
    return split


def fmu_calls_only(path: Path, steps: int) -> float:
    """The master's order (evaluation order, transfers, then every doStep) in straight-line code."""
    loaded = load_system(path, stop_time=steps * 0.001)
    system, h = loaded.system, loaded.settings.step
    assert not system.setup_slaves(0.0)
    slaves = system.slaves
    order = [slaves[n] for n in loaded.order]
    incoming = {n: [] for n in loaded.order}
    for c in system.connections:
        incoming[c.target.slave].append((slaves[c.source.slave].get_output, c.source.port,
                                         slaves[c.target.slave].set_input, c.target.port))
    plan = [(s, incoming[n]) for n, s in zip(loaded.order, order)]
    steppers = [s.do_step for s in order]
    t0, c0 = time.perf_counter_ns(), time.process_time_ns()
    for k in range(steps):
        t = k * h
        for slave, links in plan:
            for get, src, put, dst in links:
                put(dst, get(src))
            slave.update_outputs(t)
        for step in steppers:
            step(t, h)
    elapsed, cpu = time.perf_counter_ns() - t0, time.process_time_ns() - c0
    system.terminate_slaves()
    return elapsed / steps, cpu / steps


def libcosim(osp: Path, steps: int) -> float:
    proc = subprocess.run([sys.executable, "-c", LIBCOSIM, str(osp), str(steps)], capture_output=True, text=True,
                          timeout=600)
    if proc.returncode != 0:
        raise SystemExit(f"bench_fmu_loop: libcosim failed (exit {proc.returncode}):\n{proc.stderr[-2000:]}")
    wall, cpu = json.loads(proc.stdout.strip().splitlines()[-1])
    return wall, cpu


def summary(values_ns: list[float]) -> str:
    if any(math.isnan(v) for v in values_ns):
        return "n/a (CPU only)"
    us = sorted(v / 1e3 for v in values_ns)
    return f"{statistics.median(us):7.1f} us ({us[0]:.1f}..{us[-1]:.1f})"


def ratio_text(a: float, b: float) -> str:
    return "  n/a" if math.isnan(a) or math.isnan(b) else f"{a / b:5.2f}"


def median_of(pairs, which: int) -> float:
    return statistics.median(p[which] for p in pairs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        loop = Path(system_path("builtin:proposed-fmu"))
        digital = Path(system_path("builtin:proposed-digital-fmu"))
        python_slaves = Path(system_path("builtin:proposed"))
        plant = tmp / "plant.toml"
        plant.write_text(PLANT_ONLY)
        osp = {}
        for name, path in (("loop", loop), ("digital", digital), ("plant", plant)):
            loaded = load_system(path)
            osp[name] = write_osp(loaded, tmp / f"{name}_osp")
            loaded.system.terminate_slaves()
        times = {k: [] for k in ("loop ours", "loop ours, run() all in", "loop ours, Python loop", "loop libcosim", "loop FMU calls only",
                                 "loop Python-slave loop", "digital ours", "digital libcosim", "plant ours",
                                 "plant libcosim")}
        driver = fmu_loop_floor.compile_driver(tmp)
        plans = {}
        for name, path in (("loop", loop), ("digital", digital), ("plant", plant)):
            (tmp / f"{name}_plan").mkdir()
            plans[name] = fmu_loop_floor.write_plan(path, args.steps, tmp / f"{name}_plan")
        floor = {name: [] for name in plans}
        load0 = os.getloadavg()[0]
        for _ in range(args.rounds):
            for name, plan in plans.items():
                floor[name].append((math.nan, fmu_loop_floor.run_c(driver, plan)[0]))  # the driver times CPU only
            times["loop ours"].append(ours_marginal(loop, args.steps))
            times["loop ours, run() all in"].append(ours(loop, args.steps))
            times["loop ours, Python loop"].append(ours(loop, args.steps, native=False, expect=None))
            times["loop libcosim"].append(libcosim(osp["loop"], args.steps))
            times["loop FMU calls only"].append(fmu_calls_only(loop, args.steps))
            times["loop Python-slave loop"].append(ours(python_slaves, args.steps, expect=None))
            times["digital ours"].append(ours_marginal(digital, args.steps))
            times["digital libcosim"].append(libcosim(osp["digital"], args.steps))
            times["plant ours"].append(ours_marginal(plant, args.steps))
            times["plant libcosim"].append(libcosim(osp["plant"], args.steps))
        split = ours_split(loop, args.steps)
    load1 = os.getloadavg()[0]
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average {load0:.1f} "
          f"before, {load1:.1f} after; Python {platform.python_version()}, {args.rounds} rounds of {args.steps} steps "
          f"at h = 1 ms, no recording, interleaved, all figures from this one run")
    print("per communication step, median over rounds (fastest..slowest); CPU = the process's CPU time "
          "(all its threads), which a busy machine does not inflate; ratios: medians to the same system's C floor "
          "and to libcosim's:")
    print(f"  {'':<24} {'wall':>26} {'CPU':>26}   {'/ floor wall, CPU':>18}   {'/ libcosim wall, CPU':>20}")
    for name, values in floor.items():
        times[f"{name} C floor"] = values
    order = ["loop C floor", "loop ours", "loop ours, run() all in", "loop ours, Python loop", "loop FMU calls only", "loop Python-slave loop",
             "loop libcosim", "digital C floor", "digital ours", "digital libcosim", "plant C floor", "plant ours",
             "plant libcosim"]
    for k in order:
        v = times[k]
        what = k.split()[0]
        base = [median_of(times[f"{what} C floor"], i) for i in (0, 1)]
        lib = [median_of(times[f"{what} libcosim"], i) for i in (0, 1)]
        mine = [median_of(v, i) for i in (0, 1)]
        print(f"  {k:<24} {summary([p[0] for p in v]):>26} {summary([p[1] for p in v]):>26}   "
              f"   {ratio_text(mine[0], base[0])}, {ratio_text(mine[1], base[1])}     {ratio_text(mine[0], lib[0])}, "
              f"{ratio_text(mine[1], lib[1])}")
    for what in ("loop", "digital", "plant"):
        for which, label in ((0, "wall"), (1, "CPU")):
            mine = median_of(times[f"{what} ours"], which)
            ratio = mine / median_of(times[f"{what} libcosim"], which)
            to_floor = mine / median_of(times[f"{what} C floor"], which)
            floor_text = ("ours / C floor: n/a (the C driver times CPU only)" if math.isnan(to_floor) else
                          f"ours / C floor = {to_floor:.2f} (target <= {TARGET_FLOOR}: "
                          f"{'met' if to_floor <= TARGET_FLOOR else 'missed'})")
            print(f"  {what}, {label}: ours / libcosim = {ratio:.2f} (target <= {TARGET_RATIO}: "
                  f"{'met' if ratio <= TARGET_RATIO else 'missed'}); {floor_text}")
        base, lib = median_of(times[f"{what} C floor"], 1), median_of(times[f"{what} libcosim"], 1)
        print(f"  {what}: libcosim's time x {TARGET_RATIO} = {TARGET_RATIO * lib / 1e3:.1f} us CPU, "
              f"{'above' if TARGET_RATIO * lib >= base else 'BELOW'} the C floor of {base / 1e3:.1f} us (no master "
              f"can take less than the floor)")
    loop_us = median_of(times["loop ours"], 1) / 1e3
    print(f"  whole proposed loop in our master: {loop_us:.1f} us CPU per step (target <= {TARGET_LOOP_US} us: "
          f"{'met' if loop_us <= TARGET_LOOP_US else 'missed'})")
    print("our master with the timing monitor (the Python loop: a hook watches the steps), p50 per step (us): "
          + json.dumps({k: round(v, 2) for k, v in split.items()}))


if __name__ == "__main__":
    main()
