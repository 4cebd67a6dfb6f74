"""The paper's controllers under real conditions (issue 14, points 4 and 5): seed and latency sweeps.

Each run is an ordinary ``uvcosim run`` of a shipped system file with ``--set`` overrides, in its
own process, at most ``--jobs`` at a time; its metrics (:func:`uvcosim.study.metrics.case_metrics`) are
kept and its CSV files deleted (a 200 s run at 1 ms writes about 100 MB). Results go to
``DIR/sweep.json`` (each run's ``run.log`` stays in ``DIR/<run>/``): one entry per run (the overrides and the metrics that matter) and a summary
with 95 % Wilson score intervals for the share of runs whose true error stayed inside the band.

    python -m uvcosim.study.realistic seeds --system noise_aware --noise --sensing acoustic --seeds 1-50 --tf 60 --out DIR
    python -m uvcosim.study.realistic latency --system proposed --latencies 0,0.1,0.2,0.3,0.5,1.0 --tf 40 --out DIR

Sensing: the named cases of :mod:`uvcosim.study.sensing` (docs/sensing.md says where the figures come from):
their sensor timing and noise levels per channel; ``--noise`` switches the noise on (``paper``, ``navigation`` and
``navigation-dropout`` have it on by themselves; ``ideal`` and ``acoustic`` only with ``--noise``, as before):

* ``ideal``: the paper's sensor, a new pose at every communication point, no latency;
* ``paper``: the same with the paper's noise;
* ``acoustic``: an acoustic (USBL-class) positioning fix at 2 Hz delivered 0.3 s late on every channel
  (``sensor_period = [0.5] * 6``, ``sensor_latency = [0.3] * 6``);
* ``navigation``, ``navigation-dropout``: a work-class ROV's navigation suite, channel by channel (the
  second with a 10 s acoustic dropout from 100 s). A system whose slave ``observer`` knows its
  sensor (the variants': ``noise_aware`` on the hydrodynamic observer, ``noise_aware_delayed_fix`` on the
  delayed-fix one) is also told the sensor's period and latency and the acoustic tuning
  (``SENSING_OBSERVER``; ``--set`` overrides them).

Wilson score interval for k successes in n trials at z = 1.96 (Wilson 1927):
``(p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)``, p = k/n.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

SYSTEMS_DIR = Path(__file__).resolve().parent / "systems"
def _sensing_table() -> dict[str, dict[str, str]]:
    """Each named case's plant overrides: its sensor timing on every case, its noise levels and the noise
    switch where the case has noise of its own (``ideal`` and ``acoustic`` leave the switch to --noise)."""
    from uvcosim.study.sensing import CASES
    table = {}
    for name, c in CASES.items():
        sets = c.plant_overrides()
        if name in ("ideal", "acoustic"):  # as before issue 27: --noise decides, at the paper's noise level
            sets.pop("plant.noise_enabled")
            sets.pop("plant.noise_std", None)
        if name == "ideal":  # the defaults: every channel continuous
            sets = {}
        table[name] = sets
    return table


SENSING = _sensing_table()
EKF_OBSERVER = "uvcosim.controllers.navigation_ekf:NavigationEKF"
# what a system whose observer knows the sensor is told of it, per observer class (docs/realistic_loop.md):
# the delayed-fix Nussbaum observer (the variant's second round): its latency, the linear injection for sparse
# fixes and the acoustic tuning chosen on noise seeds 101 and 102 (the paper's L1, no barrier margin); the
# hydrodynamic Kalman observer (the shipped variant): the fix period and latency, the fix weight, the corrections
# spread over one fix period in its outputs, and no barrier margin (chosen on noise seeds 101 and 102; the trials
# are in docs/realistic_loop.md)
DELAYED_FIX_OBSERVER = "uvcosim.controllers.delayed_fix_observer:DelayedFixObserver"
HYDRODYNAMIC_OBSERVER = "uvcosim.controllers.hydrodynamic_observer:HydrodynamicObserver"
SENSING_OBSERVER = {
    DELAYED_FIX_OBSERVER: {"ideal": {}, "acoustic": {"observer.latency": "0.3", "observer.injection": '"linear"',
                                                     "observer.L1": "4.365", "controller.noise_margin": "0"}},
    HYDRODYNAMIC_OBSERVER: {"ideal": {}, "acoustic": {"observer.fix_period": "0.5", "observer.latency": "0.3",
                                                      "observer.fix_noise_density": "0.04",
                                                      "observer.correction_time": "0.5",
                                                      "controller.noise_margin": "0"}},
}
# the coupled EKF reads each channel's sample time (eta_meas_time), so it needs no period or latency: it is
# told only the noise levels (the stationary rms per channel) of the case
SENSING_OBSERVER[EKF_OBSERVER] = {}
# an observer FMU that runs the kernel of one of these Python slaves takes the same settings (the same names)
OBSERVER_FMUS = {"builtin:NavigationEKF": EKF_OBSERVER, "builtin:NavigationEKF_fmi3": EKF_OBSERVER}


def _ekf_hints() -> None:
    from uvcosim.study.sensing import CASES, EKF_SETTINGS
    for name, c in CASES.items():
        rms = c.rms if name not in ("ideal",) else CASES["paper"].rms  # ideal: --noise gives the paper's noise
        SENSING_OBSERVER[EKF_OBSERVER][name] = {"observer.noise_rms": "[" + ", ".join(repr(float(r)) for r in rms)
                                                + "]", **EKF_SETTINGS[name]}


_ekf_hints()
KEEP = ("region_reachable_true", "region_reachable_measured", "worst_ratio_true", "worst_ratio_time",
        "worst_ratio_axis", "violating_samples_true", "energy_N2s", "chattering_tv_N", "energy_after_1s_N2s",
        "max_abs_u_N", "samples_above_thrust_max", "finite", "not_finite_reason", "completed", "band_is_paper",
        "energy_applied_N2s", "chattering_tv_applied_N")


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval (lower, upper) of a proportion k/n (module docstring)."""
    if n <= 0:
        return (0.0, 1.0)
    p = k / n
    centre = p + z * z / (2 * n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # clamped: at k = 0 or k = n the bound is 0 or 1 exactly, which rounding can miss by 1e-17
    return (max(0.0, (centre - half) / (1 + z * z / n)), min(1.0, (centre + half) / (1 + z * z / n)))


def system_path(system: str) -> Path:
    return Path(system) if system.endswith(".toml") else SYSTEMS_DIR / f"{system}.toml"


def sensing_overrides(system: str, sensing: str) -> dict[str, str]:
    """The plant's sensor parameters of ``sensing``, and, for a system whose slave ``observer`` is one that
    knows its sensor (the variants'), the same sensor's period, latency and tuning (``SENSING_OBSERVER``)."""
    import tomllib
    sets = dict(SENSING[sensing])
    slaves = tomllib.loads(system_path(system).read_text()).get("slaves", {})
    observer = slaves.get("observer", {}).get("python") or OBSERVER_FMUS.get(slaves.get("observer", {}).get("fmu"))
    if observer in SENSING_OBSERVER:
        sets.update(SENSING_OBSERVER[observer][sensing])
    return sets


RECORD_FORMAT = "npy"  # the runs' record files: the same float64 rows as CSV (so the same metrics), ~4x less CPU


def run_command(system: str, out_dir: Path, tf: float, sets: dict[str, str], record_format: str = RECORD_FORMAT) -> list[str]:
    path = system_path(system)
    cmd = [sys.executable, "-m", "uvcosim.cosim.cli.main", "run", str(path), "--output-dir", str(out_dir), "--stop-time", repr(tf),
           "--record-format", record_format, "--no-progress"]
    for key, value in sets.items():
        cmd += ["--set", f"{key}={value}"]
    return cmd


def run_many(runs: list[tuple[str, list[str], Path]], jobs: int, keep_files: bool = False) -> dict[str, dict]:
    """Run (name, command, out_dir) triples, ``jobs`` at a time; returns name -> kept metrics or error."""
    from uvcosim.study.metrics import MetricsError, case_metrics
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parent.parent)] +
                                        [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")
    pending, running, results = list(runs), [], {}
    while pending or running:
        while pending and len(running) < jobs:
            name, cmd, out = pending.pop(0)
            out.mkdir(parents=True, exist_ok=True)
            log = open(out / "run.log", "w")
            running.append((name, out, log, time.monotonic(),
                            subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)))
        time.sleep(0.2)
        for item in list(running):
            name, out, log, t0, proc = item
            if proc.poll() is None:
                continue
            running.remove(item)
            log.close()
            entry: dict = {"returncode": proc.returncode, "wall_s": round(time.monotonic() - t0, 1)}
            try:
                m = case_metrics(out)
                entry.update({k: m.get(k) for k in KEEP})
                entry["monitor_counts"] = (m.get("monitor") or {}).get("counts")
            except (MetricsError, OSError, ValueError) as exc:
                entry["error"] = f"{exc}; log: {(out / 'run.log').read_text(errors='replace')[-400:]}"
            results[name] = entry
            if not keep_files:
                for f in [*out.glob("*.csv"), *out.glob("*.npy")]:
                    f.unlink()
            print(f"{name}: rc {proc.returncode}, reach true {entry.get('region_reachable_true')}, "
                  f"worst {entry.get('worst_ratio_true')}, energy {entry.get('energy_N2s')}", flush=True)
    return results


def summary(results: dict[str, dict]) -> dict:
    """Share of runs whose true error stayed inside the band, over every run the metrics could read
    (a run that failed, e.g. a diverged loop, counts as outside: its record already left the band,
    and a YES needs a completed run); energies and worst ratios over the completed runs."""
    judged = [r for r in results.values() if "error" not in r]
    ok = [r for r in judged if r.get("returncode") == 0]
    inside = sum(1 for r in judged if r.get("region_reachable_true") is True)
    lo, hi = wilson_interval(inside, len(judged))
    energies = sorted(r["energy_N2s"] for r in ok if r.get("energy_N2s") is not None)
    worst = sorted(r["worst_ratio_true"] for r in ok if r.get("worst_ratio_true") is not None)
    return {"runs": len(results), "judged": len(judged), "completed": len(ok), "failed": len(judged) - len(ok),
            "true_inside": inside, "true_inside_share": inside / len(judged) if judged else None, "wilson95": [lo, hi],
            "energy_median_N2s": energies[len(energies) // 2] if energies else None,
            "energy_min_max_N2s": [energies[0], energies[-1]] if energies else None,
            "worst_ratio_median": worst[len(worst) // 2] if worst else None,
            "worst_ratio_max": worst[-1] if worst else None}


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out += list(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    return out


def read_seed_pairs(path) -> list[tuple[int, int]]:
    """Seed pairs from a file: one 'noise_seed current_seed' per line, '#' starts a comment."""
    pairs = []
    for number, line in enumerate(Path(path).read_text().splitlines(), 1):
        text = line.split("#", 1)[0].split()
        if not text:
            continue
        if len(text) != 2 or not all(t.lstrip("-").isdigit() for t in text):
            raise SystemExit(f"{path}:{number}: expected two integer seeds (noise current), got {line.strip()!r}")
        pairs.append((int(text[0]), int(text[1])))
    return pairs


def _sets(items: list[str]) -> dict[str, str]:
    result = {}
    for item in items:
        key, _, value = item.partition("=")
        if not value:
            raise SystemExit(f"--set {item!r}: expected SLAVE.VAR=VALUE")
        result[key] = value
    return result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m uvcosim.study.realistic", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    for name in ("seeds", "latency"):
        q = sub.add_parser(name)
        q.add_argument("--system", default="proposed", help="shipped system name or a .toml path")
        q.add_argument("--tf", type=float, default=40.0, help="final time [s] (short default; the paper: 200)")
        q.add_argument("--noise", action="store_true", help="sensor noise on")
        q.add_argument("--sensing", choices=tuple(SENSING), default="ideal")
        q.add_argument("--set", action="append", default=[], metavar="SLAVE.VAR=VALUE")
        q.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
        q.add_argument("--out", required=True)
        q.add_argument("--keep-files", action="store_true")
        q.add_argument("--record-format", choices=("npy", "csv"), default=RECORD_FORMAT,
                       help="format of each run's record files (deleted once its metrics are read, unless --keep-files)")
    sub.choices["seeds"].add_argument("--seeds", default="1-50", help="noise seeds, e.g. 1-50 or 2,3,4")
    sub.choices["seeds"].add_argument("--seeds-file", help="a file of seed pairs (study/seeds/*.txt: 'noise current' "
                                      "per line); overrides --seeds and varies the current's seed too")
    sub.choices["latency"].add_argument("--latencies", default="0,0.05,0.1,0.2,0.3,0.5,0.75,1.0",
                                        help="sensor latencies [s] (comma list)")
    sub.choices["latency"].add_argument("--seed-noise", type=int, default=2)
    # the plant's sensor delays samples, so a latency needs a sampling period: 20 Hz keeps the
    # pose fresh against the 1 ms loop and holds 1.5 s of latency in the FMU's 30-sample buffer
    sub.choices["latency"].add_argument("--period", type=float, default=0.05,
                                        help="sensor update period [s] of the latency sweep (default 0.05: 20 Hz)")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    base = {"plant.noise_enabled": "true" if args.noise else "false", **sensing_overrides(args.system, args.sensing), **_sets(args.set)}
    runs = []
    if args.command == "seeds" and args.seeds_file:
        for noise_seed, current_seed in read_seed_pairs(args.seeds_file):
            name = f"seed{noise_seed}_{current_seed}"
            sets = {**base, "plant.seed_noise": str(noise_seed), "plant.seed_current": str(current_seed)}
            runs.append((name, run_command(args.system, out / name, args.tf, sets, args.record_format), out / name))
    elif args.command == "seeds":
        for seed in _seeds(args.seeds):
            sets = {**base, "plant.seed_noise": str(seed)}
            runs.append((f"seed{seed}", run_command(args.system, out / f"seed{seed}", args.tf, sets, args.record_format),
                         out / f"seed{seed}"))
    else:
        for lat in (float(x) for x in args.latencies.split(",")):
            sets = {**base, "plant.seed_noise": str(args.seed_noise), "plant.sensor_latency": repr([lat] * 6),
                    "plant.sensor_period": repr([args.period] * 6)}
            runs.append((f"latency{lat:g}", run_command(args.system, out / f"latency{lat:g}", args.tf, sets, args.record_format),
                         out / f"latency{lat:g}"))
    t0 = time.monotonic()
    results = run_many(runs, args.jobs, args.keep_files)
    doc = {"command": args.command, "system": args.system, "tf": args.tf, "overrides": base,
           "wall_s": round(time.monotonic() - t0, 1), "summary": summary(results), "runs": results}
    (out / "sweep.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(json.dumps(doc["summary"], indent=1))
    return 0 if all("error" not in r for r in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
