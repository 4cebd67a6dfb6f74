"""The summary of the variant's evaluation on the navigation EKF (issue 27 item 4; docs/navigation.md).

Reads the output folders of ``python -m uvcosim.study.realistic seeds`` (``DIR/sweep.json`` with every run's
metrics, ``DIR/<run>/run.log`` with the run monitor's first exit from the band) and prints the table of
docs/navigation.md: per sensing case the runs that kept the band with the 95 % Wilson interval, the worst |e|/b,
the energy over the same pair's noise-free run, and for the dropout case how long the band held after the fixes
stopped (the runs inside the band at the dropout's start; a dropout run is its pair's ``navigation`` run until
then)::

    python -m uvcosim.study.navigation_eval --case paper=eval/paper --case navigation=eval/navigation \\
        --case navigation-dropout=eval/dropout --noise-free eval/noise-free [--proposed eval/proposed]

Several folders per case may be given (``--case paper=A --case paper=B``: chunks of one seed file).
"""
from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
from pathlib import Path

FIRST_EXIT = re.compile(r"true error outside the band at .*?first after at t = ([\d.]+) s")
FIRST_AXIS = re.compile(r"true error outside the band on axis (\w+)")


def read_runs(folders: list[Path]) -> dict[str, dict]:
    """run name -> its kept metrics and the monitor's first exit time and axis (None: never left)."""
    runs = {}
    for folder in folders:
        doc = json.loads((folder / "sweep.json").read_text())
        for name, entry in doc["runs"].items():
            log = folder / name / "run.log"
            text = log.read_text(errors="replace") if log.is_file() else ""
            first, axis = FIRST_EXIT.search(text), FIRST_AXIS.search(text)
            runs[name] = {**entry, "first_exit": float(first.group(1)) if first else None,
                          "first_axis": axis.group(1) if axis else None}
    return runs


def summary(runs: dict[str, dict], noise_free: dict[str, dict]) -> dict:
    from uvcosim.study.realistic import wilson_interval
    judged = [r for r in runs.values() if "error" not in r]
    kept = sum(1 for r in judged if r.get("region_reachable_true") is True)
    worst = sorted(r["worst_ratio_true"] for r in judged if r.get("worst_ratio_true") is not None)
    energy = sorted(r["energy_N2s"] for r in judged if r.get("energy_N2s"))
    ratios = sorted(r["energy_N2s"] / noise_free[n]["energy_N2s"] for n, r in runs.items()
                    if n in noise_free and r.get("energy_N2s") and noise_free[n].get("energy_N2s"))
    lo, hi = wilson_interval(kept, len(judged))
    return {"pairs": len(judged), "kept": kept, "wilson95": [lo, hi],
            "worst_median": statistics.median(worst) if worst else None, "worst_max": worst[-1] if worst else None,
            "energy_median": statistics.median(energy) if energy else None,
            "energy_ratio": [statistics.median(ratios), ratios[0], ratios[-1], len(ratios)] if ratios else None,
            "stopped": sum(1 for r in judged if r.get("returncode") != 0)}


def dropout_holds(dropout: dict[str, dict], navigation: dict[str, dict], start: float, duration: float) -> dict:
    """How long the band held after the fixes stopped at ``start``, over the runs inside at ``start``."""
    before = [n for n, r in dropout.items() if r["first_exit"] is not None and r["first_exit"] < start]
    same = sum(1 for n in before if n in navigation and navigation[n]["first_exit"] == dropout[n]["first_exit"])
    inside = {n: r for n, r in dropout.items() if n not in before}
    during = sorted(r["first_exit"] - start for r in inside.values()
                    if r["first_exit"] is not None and r["first_exit"] <= start + duration)
    later = sorted(r["first_exit"] - start for r in inside.values()
                   if r["first_exit"] is not None and r["first_exit"] > start + duration)
    kept_nav = [n for n, r in navigation.items() if r.get("region_reachable_true") is True and n in dropout]
    lost = sorted(dropout[n]["first_exit"] - start for n in kept_nav if dropout[n]["first_exit"] is not None)
    return {"out_before": len(before), "out_before_same_as_navigation": same, "inside_at_start": len(inside),
            "left_during": len(during), "hold_s": [min(during), statistics.median(during), max(during)] if during else None,
            "left_later": len(later), "never_left": len(inside) - len(during) - len(later),
            "navigation_kept": len(kept_nav), "of_those_lost": len(lost),
            "their_hold_s": [min(lost), statistics.median(lost), max(lost)] if lost else None}


def markdown(table: dict[str, dict]) -> str:
    def g(x):
        return "-" if x is None else f"{x:.3g}"
    lines = ["| sensing | pairs | band kept (true error) | 95 % Wilson | worst \\|e\\|/b median / max | energy median (N^2 s) "
             "| energy / own noise-free run, same pair: median (range) | runs that stopped |", "|---|---|---|---|---|---|---|---|"]
    for case, s in table.items():
        ratio = s["energy_ratio"]
        lines.append(f"| `{case}` | {s['pairs']} | {s['kept']} of {s['pairs']} | {100 * s['wilson95'][0]:.1f}-"
                     f"{100 * s['wilson95'][1]:.1f} % | {g(s['worst_median'])} / {g(s['worst_max'])} | {g(s['energy_median'])} | "
                     + (f"{ratio[0]:.3g} x ({ratio[1]:.3g}-{ratio[2]:.3g}, {ratio[3]} pairs)" if ratio else "-")
                     + f" | {s['stopped']} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m uvcosim.study.navigation_eval", description=__doc__.split("\n\n")[0])
    p.add_argument("--case", action="append", default=[], metavar="NAME=DIR", help="a sensing case's sweep folder")
    p.add_argument("--noise-free", action="append", default=[], metavar="DIR", help="the variant's runs without noise")
    p.add_argument("--proposed", action="append", default=[], metavar="DIR",
                   help="the paper's proposed controller without noise, the same pairs")
    p.add_argument("--dropout-start", type=float, default=100.0)
    p.add_argument("--dropout-duration", type=float, default=10.0)
    args = p.parse_args(argv)
    cases: dict[str, list[Path]] = {}
    for item in args.case:
        name, _, folder = item.partition("=")
        if not folder:
            p.error(f"--case {item!r}: expected NAME=DIR")
        cases.setdefault(name, []).append(Path(folder))
    noise_free = read_runs([Path(f) for f in args.noise_free])
    runs = {name: read_runs(folders) for name, folders in cases.items()}
    table = {name: summary(r, noise_free) for name, r in runs.items()}
    if noise_free:
        table["ideal (no noise)"] = summary(noise_free, noise_free)
    print(markdown(table))
    out = {"table": table}
    if args.proposed:
        proposed = read_runs([Path(f) for f in args.proposed])
        common = sorted(set(proposed) & set(noise_free))
        ratios = sorted(noise_free[n]["energy_N2s"] / proposed[n]["energy_N2s"] for n in common)
        out["noise_free_against_proposed"] = {
            "pairs": len(common), "proposed_kept": sum(proposed[n].get("region_reachable_true") is True for n in common),
            "variant_kept": sum(noise_free[n].get("region_reachable_true") is True for n in common),
            "energy_ratio_median_min_max": [statistics.median(ratios), ratios[0], ratios[-1]] if ratios else None}
    if "navigation-dropout" in runs and "navigation" in runs:
        out["dropout"] = dropout_holds(runs["navigation-dropout"], runs["navigation"], args.dropout_start,
                                       args.dropout_duration)
    print(json.dumps({k: v for k, v in out.items() if k != "table"}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
