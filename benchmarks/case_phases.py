"""Where a campaign case's time goes (issue 29, item 3): start-up, stepping, recording, metrics.

    python benchmarks/case_phases.py [--systems proposed,proposed-fmu] [--cases 3] [--stop-time 20]
                                     [--json FILE]

Each case is what ``uvcosim campaign`` runs on a worker (:func:`uvcosim.study.campaign_run.run_case`:
the master, NPY records in a temporary directory, the metrics), taken apart into its phases and
timed one by one, in CPU seconds of this process (``time.process_time``: what a shared machine
does not inflate much) and wall seconds:

  load      load_system: the system file read and checked, the slaves made (FMUs unpacked, their
            model descriptions read)
  prepare   the recorders made, the slaves set up (LoadedSystem.prepare), the algorithm built
  run       the loop with the recorders (stepping and recording)
  settle    the recorders' metadata written
  metrics   uvcosim.study.metrics.case_metrics on the records
  bare      the same case's loop again, without recorders: ``run - bare`` is the recording's share

The first case of each system is a warm-up (imports, FMU builds, native kernels) and is not
counted, as a campaign's worker pays it once. The last lines extrapolate ``uvcosim campaign
builtin:table2`` (300 cases of 200 s, 100 per controller) on two quiet cores from the CPU per case:
per-case phases once, per-step phases scaled to 200 s. It prints what it measured, once; run it
``nice``d beside other work and read the CPU columns.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

PHASES = ("load", "prepare", "run", "settle", "metrics", "bare")
PER_STEP = ("run", "settle", "metrics", "bare")  # grow with the number of steps (settle: barely)


class Clock:
    def __init__(self):
        self.cpu, self.wall = {}, {}
        self.loop = None  # which loop ran the case (RunResult.loop)

    def __call__(self, phase, fn, *args, **kwargs):
        c0, w0 = time.process_time(), time.perf_counter()
        value = fn(*args, **kwargs)
        self.cpu[phase] = time.process_time() - c0
        self.wall[phase] = time.perf_counter() - w0
        return value


def one_case(system: str, overrides: dict, stop_time: float) -> Clock:
    """The phases of run_system_file and run_case, in their order, each timed."""
    from uvcosim.cosim.algorithm.fixed_step import FixedStepAlgorithm
    from uvcosim.cosim.cli.run import make_recorders
    from uvcosim.cosim.formats.system_file import load_system
    from uvcosim.study.metrics import case_metrics

    clock = Clock()
    out = Path(tempfile.mkdtemp(prefix="case-phases-"))
    try:
        loaded = clock("load", load_system, system, overrides=overrides, stop_time=stop_time)

        def prepare():
            recorders = make_recorders(loaded, out, "stream", "npy")
            loaded.prepare()
            s = loaded.settings
            return recorders, FixedStepAlgorithm(loaded.system, s.step, s.start, n_steps=s.n_steps,
                                                 observers=recorders, exchange=s.exchange)
        recorders, algorithm = clock("prepare", prepare)
        result = clock("run", algorithm.run)
        if not result.ok:
            raise RuntimeError(f"{system}: {result.status}: {result.message}")
        clock.loop = result.loop

        def settle():
            for r in recorders:
                r.settle(result)
        clock("settle", settle)
        clock("metrics", case_metrics, out)

        bare = load_system(system, overrides=overrides, stop_time=stop_time)
        bare.prepare()
        s = bare.settings
        algorithm = FixedStepAlgorithm(bare.system, s.step, s.start, n_steps=s.n_steps, exchange=s.exchange)
        clock("bare", algorithm.run)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return clock


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--systems", default="proposed,proposed-fmu",
                   help="comma list of shipped system names, study/systems/NAME.toml (default proposed,proposed-fmu)")
    p.add_argument("--cases", type=int, default=3, help="measured cases per system (after one warm-up)")
    p.add_argument("--stop-time", type=float, default=20.0)
    p.add_argument("--json", help="also write the measurements to this file")
    args = p.parse_args()
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    import warnings
    warnings.simplefilter("ignore", RuntimeWarning)  # the monitor's first-of-a-kind warnings
    from uvcosim.study.campaign_run import keep_freed_memory
    keep_freed_memory()  # as run_case does on a campaign's worker
    from uvcosim.cosim.system import registry

    steps = round(args.stop_time / 1e-3)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; {args.cases} case(s) per system "
          f"after a warm-up, {args.stop_time:g} s at 1 ms (noise on, seeds varied)")
    print(f"{'system':22s} " + " ".join(f"{ph:>8s}" for ph in PHASES) + "   CPU s per case; run, bare in us/step")
    report = {"load_average": os.getloadavg()[0], "stop_time": args.stop_time, "systems": {}}
    for name in args.systems.split(","):
        shipped = Path(registry.__file__).resolve().parents[2] / "study" / "systems" / f"{name}.toml"
        system = str(shipped) if shipped.is_file() else registry.system_path(f"builtin:{name}")
        clocks = []
        for i in range(args.cases + 1):
            ov = {"plant.noise_enabled": True, "plant.seed_noise": 2 + i, "plant.seed_current": 1 + i}
            clock = one_case(system, ov, args.stop_time)
            if i:
                clocks.append(clock)
        cpu = {ph: sum(c.cpu[ph] for c in clocks) / len(clocks) for ph in PHASES}
        wall = {ph: sum(c.wall[ph] for c in clocks) / len(clocks) for ph in PHASES}
        report["systems"][name] = {"cpu_s": cpu, "wall_s": wall}
        print(f"{name:22s} " + " ".join(f"{cpu[ph]:8.3f}" for ph in PHASES)
              + f"   run {cpu['run'] / steps * 1e6:.1f}, bare {cpu['bare'] / steps * 1e6:.1f}, "
                f"recording {(cpu['run'] - cpu['bare']) / steps * 1e6:.1f}, metrics "
                f"{cpu['metrics'] / steps * 1e6:.1f} us/step")
        report["systems"][name]["wall_per_step_us"] = wall["run"] / steps * 1e6
        report["systems"][name]["loop"] = clocks[-1].loop
        print(f"{'':22s} loop: {clocks[-1].loop}")
    scale = 200.0 / args.stop_time
    first = next(iter(report["systems"]))
    print(f"builtin:table2 extrapolated (300 cases of 200 s on 2 quiet cores, CPU per case / 2; ratio: CPU per "
          f"case / {first}'s, measured in this run):")
    for name, m in report["systems"].items():
        cpu = m["cpu_s"]
        per_case = cpu["load"] + cpu["prepare"] + scale * (cpu["run"] + cpu["settle"] + cpu["metrics"])
        m["per_case_cpu_s"] = per_case
        start = cpu["load"] + cpu["prepare"]
        print(f"  {name:20s} {per_case:6.2f} s CPU per case (start-up {start:.2f}, stepping "
              f"{scale * cpu['bare']:.2f}, recording {scale * (cpu['run'] - cpu['bare'] + cpu['settle']):.2f}, "
              f"metrics {scale * cpu['metrics']:.2f}) -> {300 * per_case / 2 / 60:.1f} min; ratio "
              f"{per_case / report['systems'][first]['per_case_cpu_s']:.2f}")
        m["table2_minutes"] = 300 * per_case / 2 / 60
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
