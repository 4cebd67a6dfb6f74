"""``uvcosim reproduce``: the paper's comparison end to end (Tables 1 and 2, Figs. 2-8).

Six co-simulations of the RexROV plant FMU with the Python observers, controllers and reference
path, through the master, on the paper's scenario (Tf = 200 s, communication step 1 ms, ocean
current on, fixed seeds): the proposed, backstepping and conventional controllers, without and
with sensor noise. Each case is the ordinary system file ``study/systems/<controller>.toml`` run
by ``uvcosim run`` in its own process (``--set plant.noise_enabled=true`` for the noisy case),
so a crash of one case loses only that case, and independent cases run in parallel on the
available cores.

Writes into ``--out DIR`` (default ``results``):

    DIR/<noise>/<controller>/   each case's record files (NPY by default, CSV with
                                --record-format csv), metadata and run.log
    DIR/metrics.json            {"settings": {...}, "cases": {noise: {controller: {...}}}}
    DIR/tables.md               Tables 1 and 2 beside the paper's, and the secondary metrics
    DIR/*.png                   Figs. 2-8 and the velocity estimates

A failed case is recorded as ``{"error": ..., "returncode": ...}`` in metrics.json and the
command exits 1 after writing everything else. Exit 2 for a usage error.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Sequence

SYSTEMS_DIR = Path(__file__).resolve().parent / "systems"
NOISE_CASES = ("without_noise", "with_noise")
CONTROLLERS = ("proposed", "backstepping", "conventional")

# The paper's scenario (Sec. 4; spec D14-D17).
DEFAULT_TF = 200.0
DEFAULT_STEP = 1e-3
DEFAULT_SEED_CURRENT = 1
DEFAULT_SEED_NOISE = 2
DEFAULT_OUT = "results"
# NPY: the same float64 rows as CSV (so the same metrics) at 8 bytes a value, written without
# formatting and read with one numpy.load (uvcosim.cosim.recording.npy); CSV stays a --record-format away.
DEFAULT_RECORD_FORMAT = "npy"
RECORD_FORMATS = ("npy", "csv")
# Cases that take longest are started first, so that two workers end together (the
# conventional controller and its high-gain observer have no C kernel: ~2.5x the others).
START_ORDER = {"conventional": 0, "backstepping": 1, "proposed": 2}

# Conditions beyond the paper's ideal loop (issue 14, docs/realistic_loop.md): plant overrides of each.
# "acoustic": an acoustic (USBL-class) positioning fix at 2 Hz delivered 0.3 s late; "saturated": the
# thrusters saturate at thrust_max with their first-order lag, and the observer integrates the
# delivered thrust (the shipped systems' switch thrust_to_observer.source).
# The sensing cases of uvcosim.study.sensing (docs/sensing.md) as conditions: their sensor timing and noise
# levels per channel; the noise switch stays the tables' own axis (without_noise / with_noise), so "paper" is
# the ideal condition's with_noise column and has no condition of its own.
def _sensing_condition(name: str) -> list[str]:
    from uvcosim.study.sensing import CASES
    sets = CASES[name].plant_overrides()
    sets.pop("plant.noise_enabled")
    if name == "acoustic":  # the paper's noise level: noise_std stays its default
        sets.pop("plant.noise_std")
    return [f"{k}={v}" for k, v in sets.items()]


CONDITIONS = {
    "ideal": [],
    "acoustic": _sensing_condition("acoustic"),
    "navigation": _sensing_condition("navigation"),
    "navigation-dropout": _sensing_condition("navigation-dropout"),
    "saturated": ["plant.thrust_saturation_enabled=true", "plant.thruster_lag_enabled=true",
                  'thrust_to_observer.source="applied"'],
}
SENSING_CHOICES = {"ideal": ("ideal",), "paper": ("ideal",), "acoustic": ("acoustic",), "both": ("ideal", "acoustic"),
                   "navigation": ("navigation",), "navigation-dropout": ("navigation-dropout",),
                   "all": ("ideal", "acoustic", "navigation", "navigation-dropout")}

RUN_OUTPUT_OPTION = "--output-dir"  # uvcosim run's option naming the output directory
POLL_SECONDS = 0.1  # s between looks at the running cases: a finished case frees its core within 0.1 s


@dataclass
class Case:
    """One co-simulation: a noise setting and a controller, with its output directory."""

    noise: str
    controller: str
    out_dir: Path
    condition: str = "ideal"
    fmu_loop: bool = False  # run the monitored FMU loop where it gives the same metrics (issue 29.4)
    process: subprocess.Popen | None = None
    log_file: object = None
    started: float = 0.0
    wall_time: float = 0.0
    returncode: int | None = None
    result: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return f"{self.noise}/{self.controller}" if self.condition == "ideal" else \
            f"{self.condition}/{self.noise}/{self.controller}"

    @property
    def system_file(self) -> Path:
        from uvcosim.study.fmu_twins import fmu_loop_for
        fast = fmu_loop_for(self.controller, CONDITIONS[self.condition]) if self.fmu_loop else None
        return fast or SYSTEMS_DIR / f"{self.controller}.toml"


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number of seconds")
    return value


def _seed(variable: str):
    """An argparse type for a seed of the plant FMU's Integer parameter ``variable``: exactly the
    values the FMU accepts (any int32, also written 1e3), refused with the FMU slave's wording."""
    from uvcosim.cosim.slaves.fmu import integer_value_error

    def parse(text: str) -> int:
        try:
            value: int | float = int(text)
        except ValueError:
            try:
                value = float(text)
            except ValueError:
                raise argparse.ArgumentTypeError(f"{text!r} is not an integer seed") from None
            if not (math.isfinite(value) and value.is_integer()):
                raise argparse.ArgumentTypeError(f"{text!r} is not an integer seed") from None
        # builtin:RexROV is FMI 2.0, where Integer is int32
        problem = integer_value_error(variable, value, None, "Integer", 2)
        if problem:
            raise argparse.ArgumentTypeError(problem)
        return int(value)

    return parse


def parse_cases(text: str) -> list[tuple[str, str]]:
    """``all``, or a comma-separated list of ``proposed`` (both noise cases), ``with_noise``
    (all controllers) or ``with_noise/proposed`` (one case). Returns (noise, controller) pairs
    in table order; ValueError naming the unknown item."""
    chosen: set[tuple[str, str]] = set()
    for item in (s.strip() for s in text.split(",")):
        if not item:
            continue
        if item == "all":
            chosen.update((n, c) for n in NOISE_CASES for c in CONTROLLERS)
        elif item in CONTROLLERS:
            chosen.update((n, item) for n in NOISE_CASES)
        elif item in NOISE_CASES:
            chosen.update((item, c) for c in CONTROLLERS)
        elif "/" in item and item.split("/", 1)[0] in NOISE_CASES and item.split("/", 1)[1] in CONTROLLERS:
            chosen.add(tuple(item.split("/", 1)))
        else:
            raise ValueError(f"--cases: unknown case {item!r} (use all, {', '.join(CONTROLLERS)}, "
                             f"{', '.join(NOISE_CASES)} or NOISE/CONTROLLER such as with_noise/proposed)")
    if not chosen:
        raise ValueError(f"--cases {text!r}: no case selected")
    return [(n, c) for n in NOISE_CASES for c in CONTROLLERS if (n, c) in chosen]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="uvcosim reproduce",
        description="Run the paper's six co-simulations (proposed, backstepping, conventional; without and with "
                    "sensor noise) and write metrics.json, tables.md and the figures.",
        epilog="exit codes: 0 every case ran and the metrics, tables and figures are written, 1 a case failed (see "
               "its run.log) or the output folder or the plant FMU could not be made, 2 usage")
    p.add_argument("--stop-time", "--tf", dest="tf", type=_positive_float, default=DEFAULT_TF, metavar="T",
                   help="final time Tf [s] (default 200; also spelt --tf)")
    p.add_argument("--step", type=_positive_float, default=DEFAULT_STEP,
                   help="communication step h [s] (default 0.001)")
    p.add_argument("--seed-current", type=_seed("seed_current"), default=DEFAULT_SEED_CURRENT,
                   help="seed of the ocean-current streams (default 1)")
    p.add_argument("--seed-noise", type=_seed("seed_noise"), default=DEFAULT_SEED_NOISE,
                   help="seed of the sensor-noise stream (default 2)")
    p.add_argument("--cases", default="all",
                   help="all (default), or a comma list of controllers (proposed, backstepping, conventional), "
                        "noise cases (without_noise, with_noise) or NOISE/CONTROLLER")
    from uvcosim.cosim.cli.options import add_output_dir
    add_output_dir(p, "output directory (default results)", dest="out", default=DEFAULT_OUT)
    p.add_argument("--jobs", type=int, default=None,
                   help="cases run at the same time (default: the number of cores)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--table3", action="store_true",
                   help="also Table 3 (issue 27): the three controllers and the variant on the EKF under every sensing "
                        "case, into OUT/table3/ (uvcosim.study.table3; not part of the default run)")
    p.add_argument("--table3-seeds", metavar="FILE", default=None,
                   help="with --table3: run each seed pair of FILE ('noise current' per line, as "
                        "study/seeds/evaluation_27.txt) and add the band-kept share with its Wilson interval")
    p.add_argument("--sensing", choices=tuple(SENSING_CHOICES), default="ideal",
                   help="a sensing case of docs/sensing.md: ideal (default: the paper's sensor; paper is the same, "
                        "its noise being the with_noise column), acoustic (2 Hz fixes, 0.3 s late), navigation (a "
                        "work-class ROV's suite, channel by channel), navigation-dropout (with a 10 s acoustic "
                        "dropout from 100 s); both = ideal and acoustic, all = every condition")
    p.add_argument("--saturated", action="store_true",
                   help="also the saturated plant (thrust_max with the thruster lag; observer fed the applied thrust)")
    p.add_argument("--set", action="append", default=[], metavar="SLAVE.VAR=VALUE", dest="overrides",
                   help="set a parameter in every case, as uvcosim run --set (after the case's own settings, so "
                        "it wins over them; repeatable); the results are then not the paper's scenario")
    p.add_argument("--exchange", choices=("gauss-seidel", "jacobi"), default=None,
                   help="the exchange order of every case (uvcosim run --exchange; default: the system files')")
    p.add_argument("--record-format", choices=RECORD_FORMATS, default=DEFAULT_RECORD_FORMAT,
                   help="format of the recorded files: npy (default; binary float64, uvcosim.cosim.recording.npy) or csv "
                        "(text); the metrics are the same")
    return p


def _run_options(args) -> list[str]:
    """The options every case's ``uvcosim run`` gets from ``reproduce --set`` and ``--exchange`` (after the case's own)."""
    return [a for text in args.overrides for a in ("--set", text)] + (["--exchange", args.exchange] if args.exchange else [])


def run_command(case: Case, tf: float, step: float, seed_current: int, seed_noise: int,
                record_format: str = DEFAULT_RECORD_FORMAT, extra: Sequence[str] = ()) -> list[str]:
    """The ``uvcosim run`` command line of one case."""
    noise = "true" if case.noise == "with_noise" else "false"
    return [sys.executable, "-m", "uvcosim.cosim.cli.main", "run", str(case.system_file), RUN_OUTPUT_OPTION, str(case.out_dir),
            "--stop-time", repr(tf), "--step", repr(step), "--record-format", record_format,
            "--set", f"plant.noise_enabled={noise}",
            "--set", f"plant.seed_current={seed_current}",
            "--set", f"plant.seed_noise={seed_noise}"] + \
        [arg for item in CONDITIONS[case.condition] for arg in ("--set", item)] + list(extra)


def _clean(case_dir: Path) -> None:
    """Remove what an earlier run of this case left, so that stale files are never measured."""
    case_dir.mkdir(parents=True, exist_ok=True)
    for pattern in ("*.csv", "*.npy", "*.meta.json", "run.log", "timing.json"):
        for f in case_dir.glob(pattern):
            f.unlink()


def _last_time(csv_path: Path) -> float | None:
    """The time of the last complete row of a CSV or NPY file being written (progress display only)."""
    if not csv_path.exists() and csv_path.with_suffix(".npy").exists():
        csv_path = csv_path.with_suffix(".npy")
    if csv_path.suffix == ".npy":
        return _last_npy_time(csv_path)
    try:
        with open(csv_path, "rb") as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(max(0, size - 4096))
            tail = f.read().decode("ascii", "replace")
    except OSError:
        return None
    lines = tail.splitlines()
    for line in reversed(lines[:-1] if not tail.endswith("\n") else lines):
        try:
            return float(line.split(",", 1)[0])
        except ValueError:
            continue
    return None


def _last_npy_time(path: Path) -> float | None:
    """The time column of the last row an NPY record's header counts (uvcosim.cosim.recording.npy)."""
    import ast
    import struct

    from uvcosim.cosim.recording.npy import HEADER_BYTES
    try:
        with open(path, "rb") as f:
            head = f.read(HEADER_BYTES)
            rows, width = ast.literal_eval(head[10:].decode("latin1").strip())["shape"]
            if rows < 1:
                return None
            f.seek(HEADER_BYTES + 8 * width * (rows - 1))
            return struct.unpack("<d", f.read(8))[0]
    except (OSError, ValueError, SyntaxError, KeyError, struct.error):
        return None


def _log_tail(path: Path, lines: int = 8) -> str:
    try:
        text = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        return ""
    return "\n".join(text[-lines:])


def _vehicle_name() -> str:
    try:
        from uvcosim.fmu_plant.build import load_vehicle
        return str(load_vehicle().get("name", "RexROV"))
    except Exception:  # the name is informative only; never fail a run for it
        return "RexROV"


def _plant_parameter(system_file: Path, name: str):
    """A plant parameter as the system file sets it (None if it does not), for the settings record."""
    import tomllib
    try:
        with open(system_file, "rb") as f:
            return tomllib.load(f).get("slaves", {}).get("plant", {}).get("parameters", {}).get(name)
    except (OSError, tomllib.TOMLDecodeError):
        return None


class Progress:
    """One status line on a TTY (rewritten in place); one line per event otherwise."""

    def __init__(self, cases: list[Case], tf: float, stream=None):
        self.cases = cases
        self.tf = tf
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.t0 = time.monotonic()

    def event(self, text: str) -> None:
        if self.tty:
            self.stream.write("\r\033[K")
        self.stream.write(text + "\n")
        self.stream.flush()

    def update(self) -> None:
        if not self.tty:
            return
        parts = []
        for case in self.cases:
            if case.process is not None and case.returncode is None:
                t = _last_time(case.out_dir / "fast.csv")
                pct = 0.0 if t is None else min(100.0, 100.0 * t / self.tf)
                parts.append(f"{case.name} {pct:4.0f}%")
        done = sum(c.returncode is not None for c in self.cases)
        elapsed = time.monotonic() - self.t0
        line = f"[{done}/{len(self.cases)} done, {elapsed:6.0f} s] " + " | ".join(parts)
        self.stream.write("\r\033[K" + line[:max(20, _columns() - 1)])
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\r\033[K")
            self.stream.flush()


def _columns() -> int:
    try:
        return os.get_terminal_size().columns
    except OSError:
        return 120


def run_cases(cases: list[Case], tf: float, step: float, seed_current: int, seed_noise: int, jobs: int,
              progress: Progress, record_format: str = DEFAULT_RECORD_FORMAT, extra: Sequence[str] = ()) -> None:
    """Run the cases as ``uvcosim run`` processes, at most ``jobs`` at a time, the slowest
    controllers first (:data:`START_ORDER`); sets returncode."""
    pending = sorted(cases, key=lambda c: START_ORDER.get(c.controller, len(START_ORDER)))
    running: list[Case] = []
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")
    # the child imports this same cosim, also from a source checkout that is not installed
    package_root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([package_root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    # one thread per process: the cases already use every core, BLAS threads would only contend
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")
    try:
        while pending or running:
            while pending and len(running) < jobs:
                case = pending.pop(0)
                _clean(case.out_dir)
                case.log_file = open(case.out_dir / "run.log", "w")
                cmd = run_command(case, tf, step, seed_current, seed_noise, record_format, extra)
                case.log_file.write("$ " + " ".join(cmd) + "\n")
                case.log_file.flush()
                case.started = time.monotonic()
                case.process = subprocess.Popen(cmd, stdout=case.log_file, stderr=subprocess.STDOUT,
                                                stdin=subprocess.DEVNULL, env=env)
                running.append(case)
                progress.event(f"started  {case.name}")
            time.sleep(POLL_SECONDS)
            for case in list(running):
                rc = case.process.poll()
                if rc is None:
                    continue
                case.returncode = rc
                case.wall_time = time.monotonic() - case.started
                case.log_file.close()
                running.remove(case)
                status = "ok" if rc == 0 else f"FAILED (exit {rc}, see {case.out_dir / 'run.log'})"
                progress.event(f"finished {case.name} in {case.wall_time:.0f} s: {status}")
            progress.update()
    finally:
        for case in running:  # interrupted: stop only the processes this command started
            if case.process is not None and case.process.poll() is None:
                case.process.terminate()
                try:
                    case.process.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    case.process.kill()
            if case.log_file is not None and not case.log_file.closed:
                case.log_file.close()
        progress.close()


def case_result(case: Case) -> dict:
    """The metrics of a finished case, or its failure."""
    from uvcosim.study.campaign_run import keep_freed_memory
    from uvcosim.study.metrics import MetricsError, case_metrics
    keep_freed_memory()  # the metrics' large temporaries reuse memory instead of faulting it in again

    if case.returncode != 0:
        tail = _log_tail(case.out_dir / "run.log")
        # the run's own "error: ..." lines first: the table shows the first line of this text
        errors = [line for line in tail.splitlines() if line.startswith("error:")]
        return {"error": "\n".join(errors + [tail]) if errors else (tail or f"uvcosim run exited with {case.returncode}"),
                "returncode": case.returncode, "wall_time_s": round(case.wall_time, 1)}
    try:
        result = case_metrics(case.out_dir)
    except (MetricsError, OSError, ValueError) as exc:
        return {"error": f"metrics: {exc}", "returncode": case.returncode, "wall_time_s": round(case.wall_time, 1)}
    result["wall_time_s"] = round(case.wall_time, 1)
    result["system_file"] = f"study/systems/{case.system_file.name}"
    return result


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        selected = parse_cases(args.cases)
    except ValueError as exc:
        parser.error(str(exc))
    if args.step >= args.tf:
        parser.error(f"--step {args.step!r} s must be smaller than --tf {args.tf!r} s")
    steps = args.tf / args.step
    if abs(steps - round(steps)) > 1e-6 * steps:
        parser.error(f"--tf {args.tf!r} s is not a whole number of --step {args.step!r} s ({steps:.6g} steps)")
    if args.table3_seeds and not (args.table3 and Path(args.table3_seeds).is_file()):
        parser.error(f"--table3-seeds {args.table3_seeds!r}: needs --table3 and an existing file")
    jobs = args.jobs if args.jobs is not None else (os.cpu_count() or 1)
    if jobs < 1:
        parser.error(f"--jobs {jobs}: expected at least 1")

    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"uvcosim reproduce: cannot create the output directory {out}: {exc.strerror}", file=sys.stderr)
        return 1

    # build the FMU once here, so that parallel cases do not race to build it
    try:
        from uvcosim.fmu_plant.build import ensure_fmu
        fmu_path = ensure_fmu(fmi_version=2)
    except Exception as exc:  # a missing compiler, a failed build: say so and stop
        print(f"uvcosim reproduce: cannot build the plant FMU: {exc}", file=sys.stderr)
        return 1

    conditions = list(SENSING_CHOICES[args.sensing]) + (["saturated"] if args.saturated else [])
    fmu_loop = not args.overrides and not args.exchange  # a --set or --exchange: the Python systems, as named
    cases = [Case(n, c, (out if cond == "ideal" else out / cond) / n / c, cond, fmu_loop)
             for cond in conditions for n, c in selected]
    progress = Progress(cases, args.tf)
    progress.event(f"uvcosim reproduce: {len(cases)} case(s), Tf = {args.tf:g} s, h = {args.step:g} s, "
                   f"{min(jobs, len(cases))} at a time; plant FMU {fmu_path}")
    t0 = time.monotonic()
    try:
        run_cases(cases, args.tf, args.step, args.seed_current, args.seed_noise, jobs, progress,
                  args.record_format, _run_options(args))
    except KeyboardInterrupt:
        print("uvcosim reproduce: interrupted; the running cases were stopped", file=sys.stderr)
        return 1

    doc = {"settings": {"tf": args.tf, "step": args.step, "seed_current": args.seed_current,
                        "seed_noise": args.seed_noise, "vehicle": _vehicle_name(),
                        "current_enabled": _plant_parameter(cases[0].system_file, "current_enabled"),
                        "wall_time_s": round(time.monotonic() - t0, 1), "conditions": conditions,
                        "condition_overrides": {c: CONDITIONS[c] for c in conditions},
                        "set": list(args.overrides), "exchange": args.exchange},
           "cases": {}}
    failed = []
    from uvcosim.study import report
    # the metrics of each case and the figures of each noise setting (of the paper's ideal loop)
    # are independent: computed in parallel on the cases' cores (picklable copies: no process handles)
    done = [replace(c, process=None, log_file=None) for c in cases]
    figure_sets = [] if args.no_figures else [
        {(c.noise, c.controller): c.out_dir for c in done
         if c.noise == noise and c.returncode == 0 and c.condition == "ideal"}
        for noise in NOISE_CASES]
    figures = []
    if any(figure_sets):  # pyplot imported once here, not once in each worker forked below (0.4 s of CPU each)
        report._pyplot()
    with ProcessPoolExecutor(max_workers=max(1, min(jobs, len(done) + len(figure_sets)))) as pool:
        figure_jobs = [pool.submit(report.write_figures, subset, out) for subset in figure_sets if subset]
        results = list(pool.map(case_result, done))
        for job in figure_jobs:
            figures += job.result()
    for case, result in zip(cases, results):
        # the paper's ideal loop under "cases" as before; every other condition under "conditions"
        target = doc["cases"] if case.condition == "ideal" else \
            doc.setdefault("conditions", {}).setdefault(case.condition, {})
        target.setdefault(case.noise, {})[case.controller] = result
        if "error" in result:
            failed.append(case.name)
    doc["failed"] = failed
    metrics_path = out / "metrics.json"
    metrics_path.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    tables_path = report.write_tables(doc, out)
    print(f"metrics:  {metrics_path}")
    print(f"tables:   {tables_path}")
    if figures:
        print(f"figures:  {len(figures)} PNG in {out}")
    print(f"runs:     {out}/<noise>/<controller>/ ({args.record_format.upper()}, metadata, run.log)")
    if args.table3:  # issue 27 item 5, behind its option (study/table3.py)
        from uvcosim.study import table3
        from uvcosim.study.realistic import read_seed_pairs
        pairs = read_seed_pairs(args.table3_seeds) if args.table3_seeds else [(args.seed_noise, args.seed_current)]
        table3.run(out, args.tf, args.step, pairs, jobs, figures=not args.no_figures)
        print(f"table 3:  {out / 'table3' / 'table3.md'}")
    if failed:
        print(f"uvcosim reproduce: {len(failed)} case(s) failed: {', '.join(failed)} (see their run.log)",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
