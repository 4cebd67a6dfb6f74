"""Table 3 of the comparison (issue 27 item 5), one seed or a few: ``uvcosim reproduce --table3``.

The paper's three controllers (``builtin:proposed``, ``backstepping``, ``conventional``: their monitored FMU
loops where they give the same metrics, :func:`uvcosim.study.fmu_twins.fmu_loop_for`) and the noise-aware
variant on the coupled navigation EKF (``builtin:noise_aware_ekf-fmu``, bit for bit ``builtin:noise_aware_ekf``)
under each named sensing case of docs/sensing.md, with the settings of the campaign ``builtin:table3``
(``study/campaigns/table3.toml``: the cases' plant parameters, and the variant's EKF told the case's noise levels
and its settings chosen on the tuning pairs). The seed is ``uvcosim reproduce``'s (``--seed-current``,
``--seed-noise``), or each pair of ``--table3-seeds FILE`` (``noise current`` per line, as
study/seeds/evaluation_27.txt); the 100-pair table is the campaign's (``uvcosim campaign builtin:table3``).

Writes into ``DIR/table3/`` (DIR: reproduce's ``--out``):

    table3.md        per sensing case and controller: the columns of Tables 1 and 2 (reachability of the band
                     by the true and the measured error, energy, chattering, each over the proposed controller's,
                     worst |e|/b with its time and axis), and with more than one seed pair the share of runs that
                     kept the band with its 95 % Wilson interval
    metrics.json     every run's kept metrics (uvcosim.study.realistic.KEEP) and the summary per cell
    table3_worst.png worst |e|/b (true error) against the sensing case, one marker per controller, the band at 1
    <case>/<controller>[/<pair>]/run.log   each run's log (its record files are deleted once its metrics are read)

A loop that diverges (the paper's controllers under ``acoustic`` sensing do within seconds) is a finding of the
table, shown as such: it does not make ``uvcosim reproduce`` fail.
"""
from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

CONTROLLERS = ("proposed", "backstepping", "conventional", "variant")
LABELS = {"proposed": "Proposed", "backstepping": "Backstepping", "conventional": "Conventional",
          "variant": "Variant on the EKF"}
CAMPAIGN = Path(__file__).resolve().parent / "campaigns" / "table3.toml"
VARIANT_SYSTEM = Path(__file__).resolve().parent / "systems" / "noise_aware_ekf-fmu.toml"


def _toml_value(value) -> str:
    """A Python value as the TOML text ``uvcosim run --set`` takes."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    raise ValueError(f"{CAMPAIGN}: condition value {value!r} is not a number, Boolean or list")


def conditions() -> dict[str, dict[str, dict[str, str]]]:
    """sensing case -> controller -> the ``--set`` overrides of its run, from the campaign builtin:table3."""
    doc = tomllib.loads(CAMPAIGN.read_text())
    out: dict[str, dict[str, dict[str, str]]] = {}
    for case, entries in doc["conditions"].items():
        out[case] = {}
        for ctrl in CONTROLLERS:
            sets = {}
            for key, value in entries.items():
                name, _, only = key.partition("@")
                if not only or only == ctrl:
                    sets[name] = _toml_value(value)
            out[case][ctrl] = sets
    return out


def system_for(controller: str, sets: dict[str, str]) -> Path:
    from uvcosim.study.fmu_twins import SYSTEMS_DIR, fmu_loop_for
    if controller == "variant":
        return VARIANT_SYSTEM
    return fmu_loop_for(controller, [f"{k}={v}" for k, v in sets.items()]) or SYSTEMS_DIR / f"{controller}.toml"


def _command(system: Path, out_dir: Path, tf: float, step: float, sets: dict[str, str]) -> list[str]:
    from uvcosim.study.realistic import run_command
    cmd = run_command(str(system), out_dir, tf, sets)
    return cmd[:cmd.index("--no-progress")] + ["--step", repr(step)] + cmd[cmd.index("--no-progress"):]


def _cell(runs: list[dict]) -> dict:
    """The summary of one (case, controller) cell over its seed pairs."""
    from uvcosim.study.realistic import wilson_interval
    judged = [r for r in runs if "error" not in r]
    kept = sum(1 for r in judged if r.get("region_reachable_true") is True)
    worst = sorted(r["worst_ratio_true"] for r in judged if r.get("worst_ratio_true") is not None)
    lo, hi = wilson_interval(kept, len(judged))
    return {"runs": len(runs), "judged": len(judged), "kept": kept, "wilson95": [lo, hi],
            "diverged": sum(1 for r in judged if r.get("returncode") != 0 or r.get("finite") is False),
            "worst_median": worst[len(worst) // 2] if worst else None, "worst_min_max": [worst[0], worst[-1]] if worst else None}


def _fmt(x, digits=3) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "NO"
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return f"{x:.{digits}g}" if abs(x) < 1e4 else f"{x:.{digits}e}"


def markdown(doc: dict) -> str:
    pairs = doc["settings"]["seed_pairs"]
    many = len(pairs) > 1
    lines = ["# Table 3: the paper's controllers and the variant under each sensing case", "",
             f"Tf = {doc['settings']['tf']:g} s, h = {doc['settings']['step']:g} s, current on; seed pairs (noise, current): "
             + ", ".join(f"{a}/{b}" for a, b in pairs[:10]) + (" ..." if len(pairs) > 10 else "")
             + f" ({len(pairs)}). Sensing cases: docs/sensing.md; settings: study/campaigns/table3.toml. "
             "Reachability: the true (measured) error inside the band b = 1.7 exp(-0.1 t) + 0.3 at every step; "
             "/prop.: over the proposed controller's in the same sensing case (- where its loop diverged)"
             + ("; with several seed pairs the columns show the first pair's run and 'band kept' counts all." if many else "."),
             ""]
    head = "| Sensing | Strategy | Reachability (true / meas) | Energy (N^2 s) | /prop. | Chattering (N) | /prop. | worst \\|e\\|/b true (t, axis) |"
    rule = "|---|---|---|---|---|---|---|---|"
    if many:
        head += " band kept | 95 % Wilson | worst \\|e\\|/b median / max |"
        rule += "---|---|---|"
    lines += [head, rule]
    for case, by_ctrl in doc["cases"].items():
        ref = (by_ctrl.get("proposed", {}).get("runs") or [{}])[0]
        if ref.get("returncode") != 0:  # the proposed controller's loop diverged: no ratio to it
            ref = {}
        for ctrl in CONTROLLERS:
            cell = by_ctrl.get(ctrl)
            if cell is None:
                continue
            m = cell["runs"][0]
            if "error" in m:
                row = f"| {case} | {LABELS[ctrl]} | FAILED: {str(m['error']).splitlines()[0][:80]} | - | - | - | - | - |"
            else:
                status = "" if m.get("returncode") == 0 else " (diverged: the run stopped)"
                where = ""
                if m.get("worst_ratio_time") is not None:
                    where = f" ({_fmt(m['worst_ratio_time'])} s, {m.get('worst_ratio_axis')})"

                def rel(key):
                    a, b = m.get(key), ref.get(key)
                    return _fmt(a / b) if isinstance(a, (int, float)) and isinstance(b, (int, float)) and b else "-"
                row = (f"| {case} | {LABELS[ctrl]} | {_fmt(m.get('region_reachable_true'))} / "
                       f"{_fmt(m.get('region_reachable_measured'))}{status} | {_fmt(m.get('energy_N2s'))} | "
                       f"{rel('energy_N2s')} | {_fmt(m.get('chattering_tv_N'))} | {rel('chattering_tv_N')} | "
                       f"{_fmt(m.get('worst_ratio_true'))}{where} |")
            if many:
                s = cell["summary"]
                row += (f" {s['kept']} of {s['judged']} | {100 * s['wilson95'][0]:.1f}-{100 * s['wilson95'][1]:.1f} % | "
                        f"{_fmt(s['worst_median'])} / {_fmt((s['worst_min_max'] or [None, None])[1])} |")
            lines.append(row)
    return "\n".join(lines) + "\n"


def figure(doc: dict, path: Path) -> Path:
    """Worst |e|/b of the true error against the sensing case, one marker per controller, the band at 1."""
    from uvcosim.study import report
    plt = report._pyplot()
    cases = list(doc["cases"])
    markers = {"proposed": "o", "backstepping": "s", "conventional": "^", "variant": "D"}
    fig, ax = plt.subplots(figsize=(8, 4.5))
    top = 1.0
    for k, ctrl in enumerate(CONTROLLERS):
        xs, ys, lo, hi, failed = [], [], [], [], []
        for i, case in enumerate(cases):
            cell = doc["cases"][case].get(ctrl)
            if cell is None:
                continue
            worst = [r.get("worst_ratio_true") for r in cell["runs"] if r.get("worst_ratio_true") is not None]
            worst = [w for w in worst if math.isfinite(w)]
            x = i + (k - 1.5) * 0.12
            if not worst:
                failed.append(x)
                continue
            worst.sort()
            xs.append(x)
            ys.append(worst[len(worst) // 2])
            lo.append(ys[-1] - worst[0])
            hi.append(worst[-1] - ys[-1])
            top = max(top, worst[-1])
        ax.errorbar(xs, ys, yerr=[lo, hi] if any(lo) or any(hi) else None, fmt=markers[ctrl], label=LABELS[ctrl],
                    capsize=3)
        if failed:
            ax.plot(failed, [top * 1.5] * len(failed), "x", color="k")
    ax.axhline(1.0, color="r", lw=1, ls="--", label="band (|e| = b)")
    ax.set_yscale("log")
    ax.set_xticks(range(len(cases)))
    ax.set_xticklabels(cases)
    ax.set_ylabel("worst |e|/b (true error)")
    n = len(doc["settings"]["seed_pairs"])
    ax.set_title(f"Table 3: worst |e|/b per sensing case ({n} seed pair{'s' if n > 1 else ''}"
                 + ("; median, bars min-max" if n > 1 else "") + f"; Tf = {doc['settings']['tf']:g} s)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run(out: Path, tf: float, step: float, seed_pairs: list[tuple[int, int]], jobs: int, figures: bool = True) -> dict:
    """Run every case, write DIR/table3/{table3.md, metrics.json, table3_worst.png}; returns the metrics doc."""
    from uvcosim.study.realistic import run_many
    base = Path(out) / "table3"
    conds = conditions()
    runs, index = [], []
    for case, by_ctrl in conds.items():
        for ctrl, sets in by_ctrl.items():
            system = system_for(ctrl, sets)
            for noise, current in seed_pairs:
                run_dir = base / case / ctrl / (f"{noise}_{current}" if len(seed_pairs) > 1 else "")
                all_sets = {**sets, "plant.seed_noise": str(noise), "plant.seed_current": str(current)}
                name = f"{case}/{ctrl}/{noise}_{current}"
                runs.append((name, _command(system, run_dir, tf, step, all_sets), run_dir))
                index.append((case, ctrl, system))
    results = run_many(runs, jobs)
    doc = {"settings": {"tf": tf, "step": step, "seed_pairs": [list(p) for p in seed_pairs],
                        "campaign": "study/campaigns/table3.toml"}, "cases": {}}
    for (name, _cmd, _dir), (case, ctrl, system) in zip(runs, index):
        cell = doc["cases"].setdefault(case, {}).setdefault(ctrl, {"system_file": f"study/systems/{system.name}",
                                                                   "runs": []})
        cell["runs"].append({"name": name, **results[name]})
    for by_ctrl in doc["cases"].values():
        for cell in by_ctrl.values():
            cell["summary"] = _cell(cell["runs"])
    base.mkdir(parents=True, exist_ok=True)
    (base / "metrics.json").write_text(json.dumps(doc, indent=1, default=str) + "\n")
    (base / "table3.md").write_text(markdown(doc))
    if figures:
        figure(doc, base / "table3_worst.png")
    return doc
