"""The FMU Compliance Checker (FMI 2.0) on every FMI 2.0 FMU the kit builds (issue 24 points 2 and 3).

The checker (modelica-tools/FMUComplianceChecker, a C program built with FMI Library) is found
through the environment variable ``FMUCHECK`` or at ``../shared/tools/fmucheck/fmuCheck.linux64``
beside the checkout; every test skips, saying so, where it is absent. Two runs per FMU, 2 s at
h = 1 ms, both required to end with "FMU reported: 0 warning(s) and error(s)" and "Checker
reported: 0 Warning(s) 0 Error(s)" and no fatal error:

* the default test: default start values, nothing connected (the controller-side FMUs then hold
  the initial operating point of their parameters, issue 24 point 1, so the open loop stays finite);
* a closed-loop test: the FMU's inputs recorded from our run of the shipped all-FMU loop
  (``uvcosim run`` of proposed-fmu, backstepping-fmu or conventional-fmu, Gauss-Seidel) given
  as the checker's input file (``-i``), its outputs compared with ``uvcosim run FMU --input`` on the
  same file (our master, the same FMU alone, which in Gauss-Seidel sees exactly the inputs it saw
  in the loop).

What the checker does differently, and so what is compared: it writes the row of t_k after the
step that ends at t_k and before it sets the inputs of t_k (its input columns at row k are the
inputs of t_(k-1), checked below), so an output with direct feedthrough is reported as the FMU's
answer to the previous inputs; it accumulates time (t_k = t_(k-1) + h, 1.0000000000000007 after
1000 steps) and interpolates the input file linearly at that time. The outputs WITHOUT direct
feedthrough (ModelStructure) are compared: max_k |checker_k - ours_k| / max_k |ours_k| <= RTOL per
output. Measured over 2 s: the plant 5.1e-14, the high-gain observer 1.4e-13, the three
controllers and the path at most 1.6e-14 (RTOL 1e-9: the interpolation's 1e-13 s of accumulated
time); the Nussbaum observer amplifies that perturbation as it amplifies any
(tests/test_native_equivalence.py): 4.1e-3 (``NussbaumObserver`` xi_1[3]) and 3.0e-3
(``ProposedDigitalController``), RTOL_NUSSBAUM 1e-2. The outputs with direct feedthrough (u, e1,
nu_hat, delta_1, ...) are the FMU's answer to the previous inputs in the checker's file and are not
compared with ours (docs/hosts.md).
"""
from __future__ import annotations

import csv
import os
import platform
import re
import subprocess
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

ROOT = Path(__file__).resolve().parents[1]
SHARED_CHECKER = ROOT.parent / "shared" / "tools" / "fmucheck" / "fmuCheck.linux64"
STOP, STEP = 2.0, 0.001
RTOL = 1e-9
# the Nussbaum observer (alone and in the one-FMU controller) amplifies the 1e-13 of the checker's
# interpolation at its accumulated time: measured 4.1e-3 (xi_1[3]) and 3.0e-3 over 2 s
RTOL_NUSSBAUM = 1e-2
NUSSBAUM = ("NussbaumObserver", "ProposedDigitalController")
# the navigation EKF's updates amplify rounding (tests/test_navigation_ekf.py): measured 2.1e-9 (noise_hat[3])
RTOL_NAVIGATION = 1e-7
FMUS = ["RexROV", "ReferenceTrajectory", "NussbaumObserver", "RegionTrackingController", "BacksteppingController",
        "HighGainObserver", "ConventionalRegionController", "NoiseAwareRegionController", "ProposedDigitalController", "NavigationEKF"]
CONTROLLER_INPUTS = {"eta_meas": "plant.eta_meas", "x1_hat": "observer.x1_hat", "x2_hat": "observer.x2_hat",
                     "x_d": "trajectory.x_d", "x_d_dot": "trajectory.x_d_dot"}
OBSERVER_INPUTS = {"eta_meas": "plant.eta_meas", "u": "controller.u", "F_hat": "controller.F_hat"}
# FMU -> (the shipped loop it sits in, its input -> the output that feeds it there)
SOURCES = {
    "RexROV": ("proposed-fmu", {"u": "controller.u"}),
    "ReferenceTrajectory": ("proposed-fmu", {}),
    "NussbaumObserver": ("proposed-fmu", OBSERVER_INPUTS),
    "RegionTrackingController": ("proposed-fmu", CONTROLLER_INPUTS),
    "NoiseAwareRegionController": ("proposed-fmu", CONTROLLER_INPUTS),  # the proposed loop's controller inputs
    "ProposedDigitalController": ("proposed-fmu", {"eta_meas": "plant.eta_meas"}),
    "BacksteppingController": ("backstepping-fmu", CONTROLLER_INPUTS),
    "NavigationEKF": ("noise_aware_ekf", {"eta_meas": "plant.eta_meas", "eta_meas_time": "plant.eta_meas_time",
                                          "u": "thrust_to_observer.u"}),
    "HighGainObserver": ("conventional-fmu", OBSERVER_INPUTS),
    "ConventionalRegionController": ("conventional-fmu", {"eta_meas": "plant.eta_meas", "nu_hat": "observer.nu_hat",
                                                          "x_d": "trajectory.x_d", "x_d_dot": "trajectory.x_d_dot"}),
}


def find_checker() -> Path:
    """The checker, or a skip saying where it was looked for."""
    given = os.environ.get("FMUCHECK")
    if given:
        path = Path(given)
        if not (path.is_file() and os.access(path, os.X_OK)):
            pytest.fail(f"FMUCHECK={given!r} is not an executable file")
        return path
    if not (sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64")):
        pytest.skip(f"the shared FMU Compliance Checker is built for Linux x86-64, not {sys.platform} "
                    f"{platform.machine()}; set FMUCHECK to a checker for this platform")
    if not SHARED_CHECKER.is_file():
        pytest.skip(f"FMU Compliance Checker not found: FMUCHECK is not set and {SHARED_CHECKER} does not exist "
                    "(it is not on any package registry; build it with ../shared/tools/fmucheck/build_fmucheck.sh)")
    return SHARED_CHECKER


def uvcosim(*args) -> str:
    proc = subprocess.run([sys.executable, "-m", "uvcosim.cosim.cli.main", *args], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, f"uvcosim {' '.join(args)} failed (exit {proc.returncode}):\n{proc.stdout}{proc.stderr}"
    return (proc.stdout.strip().splitlines() or [""])[-1]


@pytest.fixture(scope="module")
def checker():
    return find_checker()


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """name -> the FMI 2.0 FMU as ``uvcosim build-fmu NAME`` builds it (cached)."""
    return {}


def fmu_of(built, name) -> Path:
    if name not in built:
        built[name] = Path(uvcosim("build-fmu", name))
    return built[name]


def read_table(path: Path) -> tuple[list[str], np.ndarray]:
    """Header and numbers of a CSV (the checker quotes names and writes String parameters as text: NaN)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))

    def number(text):
        try:
            return float(text)
        except ValueError:
            return np.nan
    return rows[0], np.array([[number(x) for x in row] for row in rows[1:]])


def run_checker(checker: Path, fmu: Path, out: Path, inputs: Path | None = None) -> tuple[str, list[str], np.ndarray]:
    args = [str(checker), "-l", "3", "-h", repr(STEP), "-s", repr(STOP), "-n", "0", "-f", "-o", str(out)]
    if inputs is not None:
        args += ["-i", str(inputs)]
    proc = subprocess.run([*args, str(fmu)], capture_output=True, text=True, timeout=300, cwd=out.parent)
    log = proc.stdout + proc.stderr
    summary = re.search(r"FMU reported:\s*(\d+) warning\(s\) and error\(s\)\s*Checker reported:\s*(\d+) Warning\(s\)\s*"
                        r"(\d+) Error\(s\)", log)
    assert summary, f"{fmu.name}: no summary from the checker (exit {proc.returncode}):\n{log[-3000:]}"
    counts = tuple(int(x) for x in summary.groups())
    assert counts == (0, 0, 0) and "[FATAL]" not in log, (
        f"{fmu.name}: FMU reported {counts[0]} warning(s) and error(s), the checker {counts[1]} warning(s) and "
        f"{counts[2]} error(s):\n" + "\n".join(line for line in log.splitlines()
                                               if "WARNING" in line or "ERROR" in line or "FATAL" in line)[-3000:])
    header, data = read_table(out)
    return log, header, data


@pytest.mark.parametrize("name", FMUS)
def test_default_test_completes_without_warnings(name, checker, built, tmp_path):
    """Default start values, nothing connected, 2 s at 1 ms: 0 warnings, 0 errors, finite outputs to the end."""
    fmu = fmu_of(built, name)
    _log, header, data = run_checker(checker, fmu, tmp_path / "out.csv")
    assert data[-1, 0] == pytest.approx(STOP, abs=1e-9), f"{name}: the checker's run ended at t = {data[-1, 0]}"
    outputs = [v.name for v in read_model_description(str(fmu)).modelVariables if v.causality == "output"]
    values = data[:, [header.index(o) for o in outputs]]
    assert np.all(np.isfinite(values)), f"{name}: non-finite outputs in the default test"


@pytest.fixture(scope="module")
def loop_runs(tmp_path_factory):
    """system -> (header, data): every output that feeds an FMU of SOURCES, recorded at every
    communication point of our Gauss-Seidel run of the shipped loop over STOP seconds."""
    out = {}
    folder = tmp_path_factory.mktemp("loops")
    for system in sorted({s for s, _ in SOURCES.values()}):
        text = (resources.files("uvcosim.study") / "systems" / f"{system}.toml").read_text()
        head = text.split("[[record]]")[0]
        wanted = sorted({src for s, feeds in SOURCES.values() if s == system for src in feeds.values()})
        path = folder / f"{system}.toml"
        path.write_text(head + '\n[[record]]\nfile = "io.csv"\nvariables = ' + repr(wanted).replace("'", '"') +
                        "\ndecimation = 1\n")
        uvcosim("run", str(path), "--stop-time", repr(STOP), "-o", str(folder / system), "--no-progress")
        out[system] = read_table(folder / system / "io.csv")
    return out


def no_feedthrough_outputs(fmu: Path) -> list[str]:
    md = read_model_description(str(fmu))
    return [u.variable.name for u in md.outputs if not u.dependencies]


@pytest.mark.parametrize("name", FMUS)
def test_closed_loop_inputs_from_our_run(name, checker, built, loop_runs, tmp_path):
    fmu = fmu_of(built, name)
    system, feeds = SOURCES[name]
    header, data = loop_runs[system]
    col = {h: i for i, h in enumerate(header)}
    md = read_model_description(str(fmu))
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    table = None
    if inputs:
        table = tmp_path / "inputs.csv"
        sources = [col[f"{feeds[n.split('[')[0]]}[{n.split('[')[1]}"] for n in inputs]
        with open(table, "w") as f:
            f.write(",".join(["time", *inputs]) + "\n")
            for row in data:
                f.write(",".join(repr(float(row[i])) for i in [0, *sources]) + "\n")
    _log, chk_header, chk = run_checker(checker, fmu, tmp_path / "checker.csv", table)
    ours_args = ["run", str(fmu), "--stop-time", repr(STOP), "-o", str(tmp_path / "ours"), "--no-progress"]
    uvcosim(*(ours_args + (["--input", str(table)] if table else [])))
    ours_header, ours = read_table(tmp_path / "ours" / "results.csv")
    assert chk.shape[0] == ours.shape[0] == round(STOP / STEP) + 1
    np.testing.assert_allclose(chk[:, 0], ours[:, 0], rtol=0, atol=1e-12)  # accumulated time vs k h
    if inputs:  # the checker's row k shows the inputs of t_(k-1): it writes the row before setting new inputs
        got = chk[1:, [chk_header.index(n) for n in inputs]]
        given = data[:-1, sources]
        np.testing.assert_allclose(got, given, rtol=1e-12, atol=1e-9)
    worst = []
    for output in no_feedthrough_outputs(fmu):
        a, b = chk[:, chk_header.index(output)], ours[:, ours_header.index(f"{name}.{output}")]  # ours: slave.var
        scale = np.abs(b).max()
        worst.append((float(np.abs(a - b).max() / scale) if scale > 0 else float(np.abs(a).max()), output))
    if name == "NavigationEKF":  # every output reads eta_meas: compare them where the checker's lag cannot show
        worst = _navigation_rows_compared(fmu, chk, chk_header, ours, ours_header, data, sources)
    assert worst, f"{name}: no output without direct feedthrough to compare"
    worst.sort()
    tolerance = RTOL_NUSSBAUM if name in NUSSBAUM else RTOL_NAVIGATION if name == "NavigationEKF" else RTOL
    assert worst[-1][0] <= tolerance, f"{name}: checker against our run, largest relative differences {worst[-3:]}"


def _navigation_rows_compared(fmu, chk, chk_header, ours, ours_header, data, sources):
    """The navigation EKF's outputs all read eta_meas and eta_meas_time, but only through the fixes they bring:
    the checker's row k shows the outputs before the inputs of t_k are set, ours after, while both step with
    the inputs of t_k. So they agree at every point that brings no new fix (the filter's rule: a channel's
    sample time moved on by at least min_fix_interval - h/2, navigation_ekf.py); compare those rows."""
    md = read_model_description(str(fmu))
    names = [v.name for v in md.modelVariables if v.causality == "input"]
    times = data[:, [sources[i] for i, n in enumerate(names) if n.startswith("eta_meas_time")]]
    interval = float(next(v.start for v in md.modelVariables if v.name == "min_fix_interval"))
    last, quiet = times[0].copy(), []
    for k in range(len(times)):
        new = times[k] > last + interval - 0.5 * STEP
        last[new] = times[k][new]
        quiet.append(not new.any())
    rows = np.flatnonzero(quiet)
    assert 0.5 * len(times) < len(rows) < len(times), f"{len(rows)} of {len(times)} rows bring no fix"
    worst = []
    for output in [u.variable.name for u in md.outputs]:
        a, b = chk[rows, chk_header.index(output)], ours[rows, ours_header.index(f"NavigationEKF.{output}")]
        scale = np.abs(b).max()
        worst.append((float(np.abs(a - b).max() / scale) if scale > 0 else float(np.abs(a).max()), output))
    return worst
