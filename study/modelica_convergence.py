"""The co-simulation's own error: the monolithic Modelica loop against the co-simulated loop (issue 28.3).

The reference is ``UVCosim.Examples.<Loop>`` (one Modelica model: plant, path, observer, controller)
simulated by rumoca at a tight tolerance; the co-simulated loop is the kit's own
(``uvcosim run study/systems/<loop>.toml``: plant FMU, Python slaves, held inputs) at communication
steps h, with the Gauss-Seidel and the Jacobi exchange. Both run without current and noise (the
Modelica plant's random streams are not the FMU's) from the paper's initial state over [0, tf].

The reference's solver: rumoca's implicit ``bdf`` (default for the proposed and the backstepping loop)
or its explicit ``rk-like`` (default for the conventional loop: faster there, 5.8 s against 11.4 s for
1 s, energies equal to 4e-7). The Nussbaum
observer's sign(Delta1) and |Delta1|^p (p < 1) terms make both crawl once Delta1 reaches 0 (the
explicit solver: 2,324 s of wall time for 0.5 s of the proposed loop), so for the proposed and the
backstepping loop the reference runs the observer with its Modelica-only parameter ``smoothing`` = w
(default 1e-9): sig(Delta1, p) -> Delta1 (Delta1^2 + w^2)^((p - 1)/2), sign(Delta1) -> Delta1 / sqrt(Delta1^2
+ w^2), which a stiff solver integrates in minutes (smoothing sign alone leaves |Delta1|^(1/3), whose
unbounded slope at 0 makes bdf crawl). ``--check-reference`` measures what that and the tolerance cost: the same reference at
w / 100 and at tolerance / 100, and (``--exact-window T``) the exact law (w = 0, ``rk-like``) over [0, T].

Per run, on the 10 ms grid of the reference: the largest pose difference max |eta_cosim - eta_mo| (m or
rad, over the six components), the largest thrust difference max |u_cosim - u_mo| (N), the energy
sum_j int u_j^2 dt of both (trapezoid rule on each run's own grid; the Modelica loop integrates it as a
state), the worst true |e|/b of (51) and its verdict (uvcosim.study.metrics.region_check), the
observed order of convergence p between successive h: log(d(h1)/d(h2)) / log(h1/h2), and the same
differences by time window (:data:`WINDOWS`: the start, the Nussbaum seeking phase 15-28 s, the rest),
position (m) and angles (rad) apart; and, needing no reference, each co-simulated run against the run
at the next smaller h (``successive``).

Command line (CPU-heavy: run under nice)::

    python -m uvcosim.study.modelica_convergence --loop proposed --stop-time 200 --output results/convergence
    python -m uvcosim.study.modelica_convergence --loop backstepping --stop-time 200 --check-reference
    python -m uvcosim.study.modelica_convergence --loop conventional --stop-time 20 --solver rk-like \\
        --steps 0.01 0.005 0.002 0.001 0.0005 0.0002 --exchange gauss-seidel jacobi

It writes ``<output>/<loop>.json`` and prints Markdown tables; ``--figure A.json B.json`` draws
``<output>/modelica_convergence.png`` from such reports. The reference is kept in
``<output>/<loop>_reference_<key>.npz`` and reused by a later run with the same settings and package
(``--fresh-reference`` recomputes it); the co-simulated runs (NPY records, run first) are deleted once
compared (``--keep-runs`` keeps them, and a later call reuses a kept run). The package ``modelica/UVCosim`` is read from the source checkout
(``--package`` to point elsewhere).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from uvcosim.study.metrics import energy, read_record, region_check

LOOPS = {"proposed": "ProposedLoop", "backstepping": "BacksteppingLoop", "conventional": "ConventionalLoop"}
STEPS = (0.01, 0.005, 0.002, 0.001, 0.0005, 0.0002)
EXCHANGES = ("gauss-seidel", "jacobi")
GRID = 0.01  # s, the grid the runs are compared on
DEFAULT_PACKAGE = Path(__file__).resolve().parent.parent / "modelica" / "UVCosim"
SYSTEMS = Path(__file__).resolve().parent / "systems"


NUSSBAUM_LOOPS = ("proposed", "backstepping")  # the loops whose observer takes ``smoothing``
SOLVERS = ("bdf", "rk-like")
DEFAULT_SMOOTHING = 1e-9  # m, rad: the observer's smoothing width w of sign(Delta1), sig(Delta1, p) in the reference
# (start, end) s: the start, the Nussbaum seeking phase where an earlier comparison found 0.12 m / 0.16 rad
# (issue 28), the rest of the paper's 200 s
WINDOWS = ((0.0, 15.0), (15.0, 28.0), (28.0, 200.0))


def reference_source(loop: str, smoothing: float) -> str:
    """The Modelica model of the reference: the example with current and noise off (and the smoothing)."""
    modifiers = "current_enabled = false, noise_enabled = false"
    if loop in NUSSBAUM_LOOPS and smoothing > 0:
        modifiers += f", observer(smoothing = {smoothing!r})"
    return f"model Loop\n  extends UVCosim.Examples.{LOOPS[loop]}({modifiers});\nend Loop;\n"


def _package_digest(package: Path) -> str:
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.mo")):
        digest.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:12]


def modelica_reference(loop: str, tf: float, tol: float, package: Path = DEFAULT_PACKAGE, solver: str = "bdf",
                       smoothing: float = DEFAULT_SMOOTHING, cache_dir: Path | None = None, reuse: bool = True) -> dict:
    """The monolithic loop by rumoca (rtol = atol = tol), on the GRID: t, eta, x_d, u, energy, wall_s.

    With ``cache_dir``, the result is kept there as an .npz named by the settings and the package's
    digest, and (``reuse``) read back instead of simulating again.
    """
    if not (package / "package.mo").is_file():
        raise SystemExit(f"modelica_convergence: no Modelica package at {package} (use --package)")
    if solver not in SOLVERS:
        raise ValueError(f"modelica_convergence: solver {solver!r} is not one of {SOLVERS}")
    if loop not in NUSSBAUM_LOOPS:
        smoothing = 0.0
    key = f"{tf:g}_{solver}_{tol:g}_{smoothing:g}_{_package_digest(package)}"
    cached = None if cache_dir is None else Path(cache_dir) / f"{loop}_reference_{key}.npz"
    if cached is not None and reuse and cached.is_file():
        with np.load(cached) as data:
            return {k: (data[k] if data[k].ndim else data[k].item()) for k in data.files} | {"solver": solver, "cached": str(cached)}
    import rumoca
    session = rumoca.Session(roots=[str(package.parent)])
    model = session.loads(reference_source(loop, smoothing), model="Loop")
    start = time.perf_counter()
    result = model.simulate((0.0, tf), dt=GRID, config=rumoca.SimConfig(solver=solver, rtol=tol, atol=tol))
    wall = time.perf_counter() - start
    t_all = np.asarray(result.time)
    grid = np.arange(0, int(round(tf / GRID)) + 1) * GRID
    idx = np.searchsorted(t_all, grid + 1e-9) - 1  # the value after an event at a grid point
    if np.max(np.abs(t_all[idx] - grid)) > 1e-9:
        raise RuntimeError(f"the Modelica run ({solver}) does not report the {GRID} s grid up to {tf} s")

    def cols(name, n):
        return np.column_stack([np.asarray(result[f"{name}[{i + 1}]"])[idx] for i in range(n)])
    ref = {"t": grid, "eta": cols("plant.eta", 6), "x_d": cols("trajectory.x_d", 6), "u": cols("controller.u", 8),
           "energy": float(np.asarray(result["energy"])[-1]), "wall_s": wall, "tolerance": tol, "smoothing": smoothing}
    if cached is not None:
        cached.parent.mkdir(parents=True, exist_ok=True)
        np.savez(cached, **ref)
    return ref | {"solver": solver}


def cosim_run(loop: str, tf: float, h: float, exchange: str, out: Path) -> dict:
    """``uvcosim run`` of the loop's system file without current and noise, into ``out`` (NPY records);
    a finished run found there (its ``done.json``) is not run again. Its fast record on its own grid."""
    done = out / "done.json"
    if not done.is_file():
        cmd = [sys.executable, "-m", "uvcosim.cosim.cli.main", "run", str(SYSTEMS / f"{loop}.toml"), "--stop-time", repr(tf),
               "--step", repr(h), "--exchange", exchange, "--set", "plant.current_enabled=false",
               "--set", "plant.noise_enabled=false", "--no-progress", "--no-warnings", "--record-format", "npy", "-o", str(out)]
        start = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
        done.write_text(json.dumps({"tf": tf, "h": h, "exchange": exchange, "wall_s": time.perf_counter() - start}))
    table = read_record(out / "fast.npy")

    def group(name, n):
        return np.column_stack([table.columns[f"{name}[{i + 1}]"] for i in range(n)])
    return {"t": table.time, "eta": group("plant.eta", 6), "u": group("controller.u", 8), "x_d": group("trajectory.x_d", 6),
            "wall_s": json.loads(done.read_text())["wall_s"]}


def _windows(tf: float) -> list[tuple[float, float]]:
    return [(a, min(b, tf)) for a, b in WINDOWS if a < tf]


def differences(ref: dict, t: np.ndarray, eta: np.ndarray, u: np.ndarray) -> dict:
    """Largest differences of (eta, u) on ref's grid from the reference: overall and by window."""
    d_eta = np.abs(eta - ref["eta"])
    d_u = np.abs(u - ref["u"])
    k_eta = np.unravel_index(np.argmax(d_eta), d_eta.shape)
    out = {"pose": float(d_eta.max()), "pose_time": float(t[k_eta[0]]), "pose_component": int(k_eta[1]) + 1,
           "thrust": float(d_u.max()), "windows": []}
    for a, b in _windows(float(t[-1])):
        sel = (t >= a - 1e-9) & (t <= b + 1e-9)
        out["windows"].append({"t0": a, "t1": b, "position": float(d_eta[sel, :3].max()), "angle": float(d_eta[sel, 3:].max()),
                               "thrust": float(d_u[sel].max())})
    # the largest pose difference per second, for the figure's time panel
    per_s = max(1, int(round(1.0 / GRID)))
    n = (len(t) - 1) // per_s
    out["trace"] = [float(d_eta[k * per_s:(k + 1) * per_s + 1].max()) for k in range(n)] if n else [float(d_eta.max())]
    return out


def compare(ref: dict, run: dict) -> dict:
    idx = np.searchsorted(run["t"], ref["t"] - 1e-9)
    if idx[-1] >= len(run["t"]) or np.max(np.abs(run["t"][idx] - ref["t"])) > 1e-9:
        raise RuntimeError("the co-simulated run does not reach the comparison grid")
    check = region_check(run["t"], run["eta"] - run["x_d"])
    return {**differences(ref, ref["t"], run["eta"][idx], run["u"][idx]), "energy": energy(run["t"], run["u"]),
            "worst_ratio": check["worst_ratio"], "reachable": check["reachable"], "wall_s": run["wall_s"]}


def reference_check(loop: str, tf: float, tol: float, package: Path, solver: str, smoothing: float, ref: dict,
                    cache_dir: Path | None, exact_window: float | None) -> list[dict]:
    """The reference's own error: the same reference with 10 w (cheaper than w / 10), with tolerance / 100
    and (over [0, exact_window]) the exact law by the explicit solver, each against ``ref``. The smoothed
    loop approaches the exact one as about w^(1/3) (docs/modelica.md), so the w-reference is off the exact
    law by about the 10 w difference / (10^(1/3) - 1) = / 1.15 (the row's ``estimated_error``)."""
    variants = []
    if loop in NUSSBAUM_LOOPS and smoothing > 0:
        variants.append(("smoothing x 10", tf, solver, tol, smoothing * 10))
    variants.append(("tolerance / 100", tf, solver, tol / 100, smoothing))
    if exact_window:
        variants.append(("exact law, rk-like", min(exact_window, tf), "rk-like", tol, 0.0))
    out = []
    for label, t_end, s_name, s_tol, s_w in variants:
        other = modelica_reference(loop, t_end, s_tol, package, s_name, s_w, cache_dir)
        n = len(other["t"])
        sub = {"t": ref["t"][:n], "eta": ref["eta"][:n], "u": ref["u"][:n]}
        diff = differences(sub, sub["t"], other["eta"], other["u"])
        out.append({"variant": label, "tf": t_end, "solver": s_name, "tolerance": s_tol, "smoothing": s_w,
                    "wall_s": other["wall_s"], "pose": diff["pose"], "pose_time": diff["pose_time"],
                    "thrust": diff["thrust"], "windows": diff["windows"],
                    "energy_rel": (other["energy"] - ref["energy"]) / ref["energy"] if t_end == tf else None})
        if label.startswith("smoothing"):
            out[-1]["estimated_error"] = {"pose": diff["pose"] / (10 ** (1 / 3) - 1), "thrust": diff["thrust"] / (10 ** (1 / 3) - 1),
                                          "windows": [{k: (v / (10 ** (1 / 3) - 1) if k in ("position", "angle", "thrust") else v)
                                                       for k, v in w.items()} for w in diff["windows"]]}
        print(f"reference check {label}: {out[-1]}", file=sys.stderr, flush=True)
    return out


def observed_orders(rows: list[dict], key: str) -> list[float | None]:
    """p between each row and the previous (coarser) one: log(d1/d2) / log(h1/h2)."""
    out: list[float | None] = [None]
    for a, b in zip(rows, rows[1:]):
        out.append(math.log(a[key] / b[key]) / math.log(a["h"] / b["h"]) if a[key] > 0 and b[key] > 0 else None)
    return out


def _p(value) -> str:
    return "" if value is None else f"{value:.2f}"


def describe_reference(ref: dict) -> str:
    how = f"rumoca {ref.get('solver', 'rk-like')}, tolerance {ref['tolerance']:g}"
    if ref.get("smoothing"):
        how += f", observer smoothing w = {ref['smoothing']:g}"
    return how


def markdown(report: dict) -> str:
    ref = report["reference"]
    lines = [f"{report['loop']} loop, [0, {report['tf']:g}] s, current and noise off; monolithic Modelica loop "
             f"({describe_reference(ref)}, {ref['wall_s']:.0f} s wall): energy {ref['energy']:.6g} N2.s, "
             f"worst |e|/b {ref['worst_ratio']:.4f}", "",
             "| exchange | h (ms) | max pose diff | p | max thrust diff (N) | p | energy (N2.s) | energy rel. diff | worst abs(e)/b | verdict |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for exchange, rows in report["runs"].items():
        p_pose, p_u = observed_orders(rows, "pose"), observed_orders(rows, "thrust")
        for r, pp, pu in zip(rows, p_pose, p_u):
            lines.append(f"| {exchange} | {1e3 * r['h']:g} | {r['pose']:.3e} | {_p(pp)} | "
                         f"{r['thrust']:.3e} | {_p(pu)} | {r['energy']:.6g} | "
                         f"{(r['energy'] - ref['energy']) / ref['energy']:+.2e} | {r['worst_ratio']:.4f} | "
                         f"{'YES' if r['reachable'] else 'NO'} |")
    windows = next((r["windows"] for rows in report["runs"].values() for r in rows), [])
    if len(windows) > 1:
        head = " | ".join(f"{w['t0']:g}-{w['t1']:g} s: pos (m) | p | ang (rad) | p" for w in windows)
        lines += ["", "By time window (largest position and angle differences, observed order p):", "",
                  f"| exchange | h (ms) | {head} |", "|---|---|" + "---|---|---|---|" * len(windows)]
        for exchange, rows in report["runs"].items():
            cells = {i: {} for i in range(len(windows))}
            for i in range(len(windows)):
                flat = [{"h": r["h"], "position": r["windows"][i]["position"], "angle": r["windows"][i]["angle"]} for r in rows]
                cells[i] = (observed_orders(flat, "position"), observed_orders(flat, "angle"))
            for k, r in enumerate(rows):
                parts = [f"{r['windows'][i]['position']:.3e} | {_p(cells[i][0][k])} | {r['windows'][i]['angle']:.3e} | {_p(cells[i][1][k])}"
                         for i in range(len(windows))]
                lines.append(f"| {exchange} | {1e3 * r['h']:g} | " + " | ".join(parts) + " |")
    if report.get("successive"):
        lines += ["", "The co-simulated runs against each other (each h against the next smaller one, no reference):", "",
                  "| exchange | h vs h_next (ms) | max pose diff | max thrust diff (N) | by window: pos, ang (m, rad) |", "|---|---|---|---|---|"]
        for exchange, rows in report["successive"].items():
            for r in rows:
                wins = "; ".join(f"{w['t0']:g}-{w['t1']:g} s: {w['position']:.2e}, {w['angle']:.2e}" for w in r["windows"])
                lines.append(f"| {exchange} | {1e3 * r['h']:g} vs {1e3 * r['h_next']:g} | {r['pose']:.3e} | {r['thrust']:.3e} | {wins} |")
    if report.get("reference_check"):
        lines += ["", "The reference's own error (each variant against the reference above):", "",
                  "| variant | window (s) | max pose diff | max thrust diff (N) | energy rel. diff | wall (s) | by window: pos, ang (m, rad) |",
                  "|---|---|---|---|---|---|---|"]
        for c in report["reference_check"]:
            e = "" if c["energy_rel"] is None else f"{c['energy_rel']:+.2e}"
            wins = "; ".join(f"{w['t0']:g}-{w['t1']:g} s: {w['position']:.1e}, {w['angle']:.1e}" for w in c["windows"])
            lines.append(f"| {c['variant']} ({describe_reference(c)}) | 0-{c['tf']:g} | {c['pose']:.3e} | "
                         f"{c['thrust']:.3e} | {e} | {c['wall_s']:.0f} | {wins} |")
            if "estimated_error" in c:
                est = c["estimated_error"]
                wins = "; ".join(f"{w['t0']:g}-{w['t1']:g} s: {w['position']:.1e}, {w['angle']:.1e}" for w in est["windows"])
                lines.append(f"| estimated error of the reference (the row above / (10^(1/3) - 1)) | 0-{c['tf']:g} | "
                             f"{est['pose']:.3e} | {est['thrust']:.3e} | | | {wins} |")
    return "\n".join(lines)


def figure(reports: list[dict], path: Path) -> Path:
    """Log-log plots of the largest pose and thrust differences against h, per loop and exchange, and the
    largest pose difference per second over time (Gauss-Seidel) of the longest report."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.3))
    for report in reports:
        for exchange, rows in report["runs"].items():
            h = np.array([r["h"] for r in rows]) * 1e3
            style = "-o" if exchange == "gauss-seidel" else "--s"
            label = f"{report['loop']} ({report['tf']:g} s), {exchange}"
            axes[0].loglog(h, [r["pose"] for r in rows], style, label=label)
            axes[1].loglog(h, [r["thrust"] for r in rows], style, label=label)
    first = next(iter(reports[0]["runs"].values()))[0]  # the first report's largest h: the slope-1 line starts there
    for ax, key, what in zip(axes[:2], ("pose", "thrust"), ("max |eta_cosim - eta_modelica| (m, rad)", "max |u_cosim - u_modelica| (N)")):
        hs = np.array([0.2, 1e3 * first["h"]])
        ax.loglog(hs, first[key] * hs / hs[-1], ":", color="gray", label="slope 1 (first order in h)")
        ax.set_xlabel("communication step h (ms)")
        ax.set_ylabel(what)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    longest = max(reports, key=lambda r: r["tf"])
    for exchange, rows in longest["runs"].items():
        if exchange != "gauss-seidel":
            continue
        for r in rows:
            trace = r.get("trace") or []
            axes[2].semilogy(np.arange(len(trace)) + 0.5, trace, label=f"h = {1e3 * r['h']:g} ms")
    for a, b in WINDOWS[1:2]:
        axes[2].axvspan(a, b, color="orange", alpha=0.15, label="seeking phase 15-28 s")
    axes[2].set_xlim(0, longest["tf"])
    axes[2].set_xlabel("t (s)")
    axes[2].set_ylabel("max pose difference in each second (m, rad)")
    axes[2].set_title(f"{longest['loop']} loop, gauss-seidel", fontsize=9)
    axes[2].grid(True, which="both", alpha=0.3)
    axes[2].legend(fontsize=7)
    fig.suptitle("co-simulated loop against the monolithic Modelica loop (current and noise off)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def merge_reports(reports: list[dict]) -> dict:
    """One report from several of the same loop, horizon and reference, with every exchange's rows."""
    first = reports[0]
    same = ("loop", "tf")
    for other in reports[1:]:
        if any(other[k] != first[k] for k in same) or other["reference"] != first["reference"]:
            raise SystemExit(f"modelica_convergence: cannot merge reports of different loops, horizons or references "
                             f"({first['loop']} {first['tf']:g} s and {other['loop']} {other['tf']:g} s)")
    merged = {**first, "runs": {}}
    for report in reports:
        merged["runs"].update(report["runs"])
        merged.setdefault("successive", {}).update(report.get("successive", {}))
        if report.get("reference_check"):
            merged["reference_check"] = report["reference_check"]
    merged["runs"] = {e: merged["runs"][e] for e in EXCHANGES if e in merged["runs"]}
    return merged


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uvcosim.study.modelica_convergence", description=__doc__.split("\n\n")[0])
    parser.add_argument("--loop", choices=list(LOOPS), default="proposed")
    parser.add_argument("--stop-time", type=float, default=1.0, help="horizon tf in s (default 1)")
    parser.add_argument("--tolerance", type=float, default=1e-8, help="the Modelica run's rtol = atol (default 1e-8)")
    parser.add_argument("--solver", choices=SOLVERS, help="rumoca's solver for the reference (default: bdf for the proposed and "
                        "backstepping loops, rk-like for the conventional loop, whose law has no sliding mode)")
    parser.add_argument("--smoothing", type=float, default=DEFAULT_SMOOTHING,
                        help=f"the Nussbaum observer's smoothing width w in the reference (default {DEFAULT_SMOOTHING:g}; "
                             "0: the exact law; ignored for the conventional loop)")
    parser.add_argument("--check-reference", action="store_true",
                        help="also run the reference at 10 x smoothing and tolerance / 100 and report the differences")
    parser.add_argument("--exact-window", type=float, metavar="T",
                        help="with --check-reference: also the exact law (w = 0) by rk-like over [0, T] (slow: minutes per 0.1 s)")
    parser.add_argument("--steps", type=float, nargs="+", default=list(STEPS), help="communication steps h in s")
    parser.add_argument("--exchange", nargs="+", choices=EXCHANGES, default=list(EXCHANGES))
    parser.add_argument("--output", type=Path, default=Path("results/modelica_convergence"))
    parser.add_argument("--package", type=Path, default=DEFAULT_PACKAGE, help="the Modelica package directory UVCosim")
    parser.add_argument("--runs-only", action="store_true",
                        help="only run and keep the co-simulated runs, for a later call (e.g. while the reference runs elsewhere)")
    parser.add_argument("--fresh-reference", action="store_true", help="simulate the reference even if a kept one matches")
    parser.add_argument("--keep-runs", action="store_true", help="keep the co-simulated runs' records (a later call reuses them)")
    parser.add_argument("--merge", type=Path, nargs="+", metavar="REPORT.json",
                        help="only join reports of one loop, horizon and reference run by exchange (e.g. one process per "
                             "exchange) into <output>/<loop>.json and print its tables")
    parser.add_argument("--figure", type=Path, nargs="+", metavar="REPORT.json",
                        help="only draw the figure of earlier reports (written to <output>/modelica_convergence.png)")
    args = parser.parse_args(argv)
    if args.figure:
        args.output.mkdir(parents=True, exist_ok=True)
        print(figure([json.loads(Path(p).read_text()) for p in args.figure], args.output / "modelica_convergence.png"))
        return 0
    if args.merge:
        args.output.mkdir(parents=True, exist_ok=True)
        merged = merge_reports([json.loads(Path(p).read_text()) for p in args.merge])
        (args.output / f"{merged['loop']}.json").write_text(json.dumps(merged, indent=1))
        print(markdown(merged))
        return 0
    if not (args.stop_time > 0 and math.isfinite(args.stop_time)):
        parser.error(f"--stop-time {args.stop_time}: must be a positive number")
    if not (args.tolerance > 0 and math.isfinite(args.tolerance)):
        parser.error(f"--tolerance {args.tolerance}: must be a positive number")
    if not (args.smoothing >= 0 and math.isfinite(args.smoothing)):
        parser.error(f"--smoothing {args.smoothing}: must be a number >= 0")
    for h in args.steps:
        ratio = GRID / h
        if not (h > 0 and abs(ratio - round(ratio)) < 1e-9):
            parser.error(f"--steps {h}: must divide the comparison grid of {GRID} s")
    if args.solver is None:
        args.solver = "bdf" if args.loop in NUSSBAUM_LOOPS else "rk-like"
    args.output.mkdir(parents=True, exist_ok=True)
    run_dirs = {(e, h): args.output / f"{args.loop}_{e}_{h:g}_{args.stop_time:g}" for e in args.exchange for h in args.steps}
    for (exchange, h), out in run_dirs.items():  # the co-simulated runs first: a kept reference may appear meanwhile
        cosim_run(args.loop, args.stop_time, h, exchange, out)
        print(f"ran {exchange} h = {h:g}", file=sys.stderr, flush=True)
    if args.runs_only:
        return 0
    ref = modelica_reference(args.loop, args.stop_time, args.tolerance, args.package, args.solver, args.smoothing,
                             args.output, reuse=not args.fresh_reference)
    print(f"reference: {describe_reference(ref)}, {ref['wall_s']:.0f} s wall", file=sys.stderr, flush=True)
    check = region_check(ref["t"], ref["eta"] - ref["x_d"])
    report = {"loop": args.loop, "tf": args.stop_time,
              "reference": {"energy": ref["energy"], "wall_s": ref["wall_s"], "tolerance": ref["tolerance"],
                            "solver": ref["solver"], "smoothing": ref["smoothing"],
                            "worst_ratio": check["worst_ratio"], "reachable": check["reachable"]},
              "runs": {}}
    if args.check_reference:
        report["reference_check"] = reference_check(args.loop, args.stop_time, args.tolerance, args.package, args.solver,
                                                    ref["smoothing"], ref, args.output, args.exact_window)
    on_grid: dict = {}
    for exchange in args.exchange:
        rows = []
        for h in sorted(args.steps, reverse=True):
            out = run_dirs[(exchange, h)]
            run = cosim_run(args.loop, args.stop_time, h, exchange, out)
            rows.append({"h": h, **compare(ref, run)})
            idx = np.searchsorted(run["t"], ref["t"] - 1e-9)
            on_grid[(exchange, h)] = (run["eta"][idx], run["u"][idx])
            if not args.keep_runs:
                shutil.rmtree(out, ignore_errors=True)
            print(f"{exchange} h = {h:g}: " + json.dumps({k: v for k, v in rows[-1].items() if k != "trace"}),
                  file=sys.stderr, flush=True)
        report["runs"][exchange] = rows
        # the runs against each other (no reference): each h against the next smaller one
        hs = sorted(args.steps, reverse=True)
        report.setdefault("successive", {})[exchange] = [
            {"h": a, "h_next": b, **{k: v for k, v in differences({"eta": on_grid[(exchange, b)][0], "u": on_grid[(exchange, b)][1]},
                                                                   ref["t"], *on_grid[(exchange, a)]).items() if k != "trace"}}
            for a, b in zip(hs, hs[1:])]
    name = args.loop if len(args.exchange) == len(EXCHANGES) else f"{args.loop}_{'_'.join(args.exchange)}"
    (args.output / f"{name}.json").write_text(json.dumps(report, indent=1))
    print(markdown(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
