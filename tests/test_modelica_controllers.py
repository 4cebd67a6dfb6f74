"""The controller side of the Modelica package (issue 28): records, blocks, closed loops, blocks against slaves.

* The generated records (``UVCosim.Data.<FMU>Data``, ``ControllerVehicleData``, ``UVCosim.Types``) are
  what ``uvcosim.fmu_controllers.modelica_records`` writes, and their literals are the start values of
  the built controller FMUs (read back by fmpy) and the matrices of ``uvcosim.controllers.vehicle``.
* Every block of ``UVCosim.Controllers`` flattens balanced with the slave's inputs and outputs.
* Each block is fed, in Modelica, the inputs its Python slave got in a closed loop (plant FMU and the
  Python slaves at h = 10 ms), held over each step; its outputs at the grid are the slave's: exactly
  (the path, the RBF features), to the slave's RK4 error (the controllers, the high-gain observer),
  and for the Nussbaum observer, whose sign and fractional-power terms make RK4 less than first
  order, to a difference that shrinks as the slave's sub-step does.
* The closed-loop examples flatten balanced and simulate (0.2 s by default; the 200 s runs behind
  the opt-in marker ``modelica_long``) and follow the Python loop over the same time.

rumoca is required under CI, as in tests/test_modelica.py.
"""
from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from uvcosim.controllers.rbf import RBFNetwork, rbf_centres
from uvcosim.controllers.vehicle import load_vehicle
from uvcosim.fmu_controllers import build as ctl_build
from uvcosim.fmu_controllers import modelica_records

from modelica_replay import PACKAGE_DIR, after_events, python_loop, replay_model

H = 0.01       # s, communication step of the recorded loop
TF = 0.3       # s, length of the recorded loop
RTOL = 1e-10   # the Modelica integrator's tolerance in the replays
BLOCKS = {"observer": {"proposed": "NussbaumObserver", "backstepping": "NussbaumObserver", "conventional": "HighGainObserver"},
          "controller": {"proposed": "RegionTrackingController", "backstepping": "BacksteppingController",
                         "conventional": "ConventionalRegionController"}}


def _rumoca():
    try:
        import rumoca
    except ImportError as exc:
        if os.environ.get("CI"):
            pytest.fail(f"rumoca is not installed ({exc}): .ci/run installs it with the test extra")
        pytest.skip(f"the Modelica simulator rumoca cannot be imported here ({exc}); pip install rumoca")
    return rumoca


def _session():
    return _rumoca().Session(roots=[str(PACKAGE_DIR.parent)])


def _simulate(model, tf, tol=RTOL, source=None, dt=H):
    rumoca = _rumoca()
    session = _session()
    compiled = session.load(str(PACKAGE_DIR / "package.mo"), model=model) if source is None else session.loads(source, model=model)
    return compiled.simulate((0.0, tf), dt=dt, config=rumoca.SimConfig(solver="rk-like", rtol=tol, atol=tol))


# ----------------------------------------------------------------------------------------------
# the generated records
# ----------------------------------------------------------------------------------------------
def test_committed_records_are_what_the_generator_writes():
    assert modelica_records.stale_files(PACKAGE_DIR) == [], "run python -m uvcosim.fmu_controllers.modelica_records"


def test_generator_command_line_check(tmp_path, capsys):
    package = tmp_path / "UVCosim"
    (package / "Data").mkdir(parents=True)
    (package / "Types").mkdir()
    args = ["--output-dir", str(package)]
    assert modelica_records.main(args + ["--check"]) == 1  # missing files
    assert modelica_records.main(args) == 0
    assert modelica_records.main(args + ["--check"]) == 0
    for rel in modelica_records.generated_files():
        assert (package / rel).read_text() == (PACKAGE_DIR / rel).read_text()
    target = package / "Data" / "NussbaumObserverData.mo"
    target.write_text(target.read_text().replace("4.365", "4.366"))
    capsys.readouterr()
    # the command itself, as a user runs it
    proc = subprocess.run([sys.executable, "-m", "uvcosim.fmu_controllers.modelica_records", *args, "--check"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 1 and "NussbaumObserverData.mo is out of date" in proc.stderr
    assert modelica_records.main(["--output-dir", str(tmp_path / "missing")]) == 1
    assert "does not exist" in capsys.readouterr().err


def _record_values(text):
    """name -> value of each parameter line of a generated record (floats as a flat list)."""
    out = {}
    pattern = re.compile(r"^\s*parameter (\S+) (\w+)(\[[\d, ]+\])?(\(.*?\))? = (.+?) \"[^\"]*\";$")
    for line in text.splitlines():
        if not line.strip().startswith("parameter"):
            continue
        match = pattern.match(line)
        assert match, f"cannot read the record line {line!r}"
        kind, name, _dims, _mods, value = match.groups()
        if kind == "Boolean":
            out[name] = value == "true"
        elif kind.startswith("UVCosim.Types."):
            out[name] = value.rsplit(".", 1)[1]
        else:
            out[name] = np.ravel(np.array(ast.literal_eval(value.replace("{", "[").replace("}", "]")), float)).tolist()
    return out


@pytest.mark.parametrize("fmu", modelica_records.BLOCKS)
def test_record_values_are_the_fmu_start_values(fmu):
    """Read independently: the record's literals against the built FMU's modelDescription.xml."""
    import fmpy
    md = fmpy.read_model_description(str(ctl_build.ensure_fmu(fmu, 2)))
    record = _record_values((PACKAGE_DIR / "Data" / f"{fmu}Data.mo").read_text())
    by_name = {}
    for v in md.modelVariables:
        if v.causality == "parameter":
            by_name.setdefault(v.name.split("[")[0], []).append(v)
    expected = {modelica_records.modelica_name(k): v for k, v in by_name.items() if k not in modelica_records.EXCLUDED}
    assert set(record) == set(expected)
    for name, members in expected.items():
        if members[0].type == "String":
            assert record[name] == members[0].start, name
        elif members[0].type == "Boolean":
            assert record[name] == (members[0].start in (True, "true")), name
        else:
            assert record[name] == [float(v.start) for v in members], name


def test_vehicle_record_holds_the_controllers_matrices():
    record = _record_values((PACKAGE_DIR / "Data" / "ControllerVehicleData.mo").read_text())
    for choice in ("truth", "nominal"):
        vehicle = load_vehicle("", choice)
        for name in modelica_records.MATRICES:
            assert record[f"{name}_{choice}"] == np.asarray(getattr(vehicle, name)).ravel().tolist(), (name, choice)
    assert record["MinvB_truth"] != record["MinvB_nominal"]


def test_observer_gains_are_certified_in_the_record():
    text = (PACKAGE_DIR / "Data" / "NussbaumObserverData.mo").read_text()
    from uvcosim.controllers.lmi import certify_observer_gains
    cert = certify_observer_gains(2.5, 4.365, -5.25, 0.0641, 0.0641, 0.1, 0.0)
    assert cert.holds and f"delta < {cert.delta_max:.4g}" in text


# ----------------------------------------------------------------------------------------------
# the blocks
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("fmu", modelica_records.BLOCKS)
def test_blocks_flatten_balanced_with_the_slaves_ports(fmu):
    compiled = _session().load(str(PACKAGE_DIR / "package.mo"), model=f"UVCosim.Controllers.{fmu}")
    structure = compiled.structure()
    assert structure.is_balanced and structure.is_matched, (structure.n_equations, structure.n_unknowns)
    flat = compiled.to_dict("flat")["variables"]
    interface = {name: (next(iter(v["causality"])), v["dims"] or [1]) for name, v in flat.items() if v["causality"] != "Empty"}
    cls = ctl_build.slave_class(ctl_build.model_of(fmu))
    expected = {p.name: ("Input", [p.size]) for p in cls.INPUTS} | {p.name: ("Output", [p.size]) for p in cls.OUTPUTS}
    assert interface == expected


def test_rbf_network_block_is_the_slaves_network():
    """Phi at an input near several centres (sigma = 0.4, so that many neurons are active): each of the
    54 features to 1e-12, which also pins the centres' order (D4); F_hat = W_hat Phi for a random W_hat."""
    rng = np.random.default_rng(3)
    v = np.array([0.3, -0.2, 0.1, 0.05, -0.05, 0.15])
    W = rng.normal(0.0, 1.0, (6, 54))
    lit = "{" + ", ".join(repr(float(x)) for x in v) + "}"
    wlit = "{" + ", ".join("{" + ", ".join(repr(float(x)) for x in row) + "}" for row in W) + "}"
    source = (f"model NetCheck\n  UVCosim.Controllers.RBFNetwork net(sigma = 0.4);\n"
              f"  parameter Real W[6, 54] = {wlit};\nequation\n  net.v = {lit};\n  net.W_hat = W;\nend NetCheck;\n")
    result = _simulate("NetCheck", 0.01, source=source)
    phi = np.array([np.asarray(result[f"net.phi[{j + 1}]"])[0] for j in range(54)])
    expected = RBFNetwork(0.4).phi(v)
    assert np.sort(expected)[-10] > 1e-3, "the check must exercise many neurons"
    np.testing.assert_allclose(phi, expected, rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose([np.asarray(result[f"net.F_hat[{i + 1}]"])[0] for i in range(6)], W @ expected, rtol=1e-12, atol=1e-15)
    # the centres themselves, through the features: the largest feature is the nearest centre's
    assert np.argmax(phi) == np.argmin(np.sum((rbf_centres() - v) ** 2, axis=1))


@pytest.fixture(scope="module", params=["proposed", "backstepping", "conventional"])
def recorded_loop(request):
    return request.param, python_loop(request.param, TF, H)


def _replay(block, recorder, times):
    inputs, outputs = recorder.arrays()
    result = _simulate("Replay", times[-1], source=replay_model(block, inputs, H))
    got = {}
    for name, values in outputs.items():
        names = [f"b.{name}[{i + 1}]" for i in range(values.shape[1])] if values.shape[1] > 1 else [f"b.{name}"]
        got[name] = after_events(result, names, times)
    return outputs, got


def _scaled_error(outputs, got):
    """Per output: max |Modelica - slave| / max(max |slave|, 1e-3)."""
    return {name: float(np.max(np.abs(got[name] - values)) / max(np.max(np.abs(values)), 1e-3)) for name, values in outputs.items()}


def test_trajectory_block_is_the_slave_exactly(recorded_loop):
    kind, (times, rec, _plant) = recorded_loop
    if kind != "proposed":
        pytest.skip("the path is the same in every loop")
    outputs, got = _replay("ReferenceTrajectory", rec["trajectory"], times)
    for name in ("x_d", "x_d_dot"):
        np.testing.assert_allclose(got[name], outputs[name], rtol=0, atol=1e-14)


def test_controller_block_is_the_slave_on_its_recorded_inputs(recorded_loop):
    """The controllers' laws are smooth in time while their inputs are held: the difference is RK4's at 1 ms."""
    kind, (times, rec, _plant) = recorded_loop
    outputs, got = _replay(BLOCKS["controller"][kind], rec["controller"], times)
    err = _scaled_error(outputs, got)
    print(kind, "controller", {k: f"{v:.1e}" for k, v in err.items()})
    assert max(err.values()) < 1e-8, err
    assert np.ptp(outputs["u"]) > 1000.0, "the recorded loop must drive the controller"


def test_observer_block_is_the_slave_on_its_recorded_inputs(recorded_loop):
    """High-gain observer: RK4's error at 1 ms (poles at -72/s). Nussbaum observer: its sign(Delta1) and
    |Delta1|^(1/3) terms make the slave's RK4 less than first order; the difference is below 0.5 % of each
    output's largest magnitude (0.4 % measured on nu_hat) and shrinks when the slave's sub-step does (0.1 ms: at least 1.5 times smaller)."""
    kind, (times, rec, _plant) = recorded_loop
    block = BLOCKS["observer"][kind]
    outputs, got = _replay(block, rec["observer"], times)
    err = _scaled_error(outputs, got)
    print(kind, block, {k: f"{v:.1e}" for k, v in err.items()})
    if block == "HighGainObserver":
        assert max(err.values()) < 1e-6, err
        return
    assert max(err.values()) < 5e-3, err
    if kind != "proposed":
        return  # the same observer as in the proposed loop
    # the same loop, the slave at a ten times finer sub-step: its difference to the block shrinks
    times_f, rec_f, _ = python_loop(kind, TF, H, substep=1e-4)
    outputs_f, got_f = _replay(block, rec_f["observer"], times_f)
    finer = _scaled_error(outputs_f, got_f)
    assert finer["x2_hat"] < err["x2_hat"] / 1.5, (err["x2_hat"], finer["x2_hat"])


# ----------------------------------------------------------------------------------------------
# the closed loops
# ----------------------------------------------------------------------------------------------
EXAMPLES = {"proposed": "ProposedLoop", "backstepping": "BacksteppingLoop", "conventional": "ConventionalLoop"}


@pytest.mark.parametrize("kind", list(EXAMPLES))
def test_examples_flatten_balanced(kind):
    structure = _session().load(str(PACKAGE_DIR / "package.mo"), model=f"UVCosim.Examples.{EXAMPLES[kind]}").structure()
    assert structure.is_balanced and structure.is_matched, (structure.n_equations, structure.n_unknowns)


def _loop_source(kind):
    return (f"model Loop\n  extends UVCosim.Examples.{EXAMPLES[kind]}(current_enabled = false);\nend Loop;\n")


# (loop, horizon s, tolerance): the Nussbaum observer's sliding mode makes rumoca's explicit solver take
# tiny steps (0.2 s of the proposed loop at 1e-8: 5 min), so the default runs are short; the full 0.2 s
# of every loop runs with -m modelica_long
# (the backstepping loop: 0.01 s by default, its blocks are checked by the replays)
SHORT = [("conventional", 0.1, 1e-8), ("proposed", 0.02, 1e-6), ("backstepping", 0.01, 1e-6)]
LONG = [pytest.param(kind, 0.2, 1e-8, marks=pytest.mark.modelica_long, id=f"{kind}-0.2s") for kind in EXAMPLES]


@pytest.mark.parametrize("kind, tf, tol", SHORT + LONG)
def test_examples_follow_the_python_loop(kind, tf, tol):
    """From the paper's start, current and noise off: the monolithic loop against the Python slaves and
    the plant FMU stepped at 1 ms (the co-simulation's own error, largest in the first instants when u
    is largest)."""
    result = _simulate("Loop", tf, tol=tol, source=_loop_source(kind))
    times, _rec, plant = python_loop(kind, tf, 0.001)
    grid = np.arange(0, int(round(tf / 0.01)) + 1) * 0.01
    idx = np.round(grid / 0.001).astype(int)
    eta = after_events(result, [f"plant.eta[{i + 1}]" for i in range(6)], grid)
    u = after_events(result, [f"controller.u[{i + 1}]" for i in range(8)], grid)
    d_eta = np.max(np.abs(eta - plant["eta"][idx]))
    d_u = np.max(np.abs(u - plant["u"][idx])) / np.max(np.abs(plant["u"]))
    print(kind, tf, f"max |eta diff| {d_eta:.2e}, max |u diff| / max |u| {d_u:.2e}")
    assert np.ptp(plant["eta"][:, 0]) > 1e-4, "the vehicle must move"
    assert d_eta < 2e-3, d_eta
    assert d_u < 0.05, d_u


@pytest.mark.parametrize("kind", list(EXAMPLES))
def test_examples_run_with_the_noise_on(kind):
    """Current and sensor noise on (the loops' noise_enabled switch): with the blocks started from their
    start parameters (issue 24) rather than from eta_meas(t0), which holds a discrete noise state,
    rumoca initialises and runs each loop; the observer starts at x1_hat0 although eta_meas(t0) is
    not the pose, and the noise reaches the controller through eta_meas = eta + noise."""
    source = (f"model Noisy\n  extends UVCosim.Examples.{EXAMPLES[kind]}(current_enabled = true, noise_enabled = true);\n"
              "end Noisy;\n")
    result = _simulate("Noisy", 0.05, tol=1e-6, source=source)
    noise = np.column_stack([np.asarray(result[f"plant.noise[{i + 1}]"]) for i in range(6)])
    eta = np.column_stack([np.asarray(result[f"plant.eta[{i + 1}]"]) for i in range(6)])
    meas = np.column_stack([np.asarray(result[f"plant.eta_meas[{i + 1}]"]) for i in range(6)])
    x1 = np.column_stack([np.asarray(result[f"observer.x1_hat[{i + 1}]"]) for i in range(6)])
    assert np.all(np.isfinite(eta)) and np.all(np.isfinite(np.asarray(result["energy"])))
    assert np.max(np.abs(noise[-1])) > 1e-6, "the sensor noise must be on"
    np.testing.assert_allclose(meas, eta + noise, rtol=0, atol=1e-12)
    np.testing.assert_allclose(x1[0], ETA0, rtol=0, atol=1e-12)  # x1_hat0, the plant's default eta0
    quiet = _simulate("Loop", 0.05, tol=1e-6, source=_loop_source(kind))
    d_u = max(np.max(np.abs(np.asarray(result[f"controller.u[{j + 1}]"])[-1] - np.asarray(quiet[f"controller.u[{j + 1}]"])[-1]))
              for j in range(8))
    assert d_u > 1e-6, "the noise (and the current) must reach the thrust"


@pytest.mark.modelica_long
@pytest.mark.parametrize("kind", list(EXAMPLES))
def test_examples_over_the_papers_200s(kind):
    """The documented 200 s run (docs/modelica.md): finite, and the energy the example integrates (the
    Nussbaum loops by bdf with the observer's smoothing, as the study's reference)."""
    if kind == "conventional":
        result = _simulate(f"UVCosim.Examples.{EXAMPLES[kind]}", 200.0, tol=1e-6, dt=0.1)
    else:
        source = f"model L\n  extends UVCosim.Examples.{EXAMPLES[kind]}(observer(smoothing = 1e-9));\nend L;\n"
        compiled = _session().loads(source, model="L")
        result = compiled.simulate((0.0, 200.0), dt=0.1, config=_rumoca().SimConfig(solver="bdf", rtol=1e-8, atol=1e-8))
    e = np.column_stack([np.asarray(result[f"e[{i + 1}]"]) for i in range(6)])
    assert np.all(np.isfinite(e)) and np.isfinite(np.asarray(result["energy"])[-1])


# ----------------------------------------------------------------------------------------------
# the co-simulation's own error (uvcosim.study.modelica_convergence)
# ----------------------------------------------------------------------------------------------
def test_observed_order_and_arguments():
    from uvcosim.study import modelica_convergence as mc
    rows = [{"h": 0.01, "pose": 4e-3}, {"h": 0.005, "pose": 2e-3}, {"h": 0.001, "pose": 1.6e-5}]
    p = mc.observed_orders(rows, "pose")
    assert p[0] is None and abs(p[1] - 1.0) < 1e-12 and abs(p[2] - 3.0) < 1e-12
    with pytest.raises(SystemExit):
        mc.main(["--steps", "0.003"])  # does not divide the 10 ms comparison grid


def test_convergence_study_command_brief(tmp_path, capsys):
    """The documented command, brief: 0.1 s of the proposed loop, the bdf reference with the observer's
    smoothing, two steps of the Gauss-Seidel exchange and the reference check (tolerance / 100 and 10 w
    must change the reference by far less than the co-simulation differs from it); the report, its
    tables and the kept reference (read back on a second call)."""
    _rumoca()
    from uvcosim.study import modelica_convergence as mc
    args = ["--loop", "proposed", "--stop-time", "0.1", "--steps", "0.01", "0.005", "--exchange", "gauss-seidel",
            "--output", str(tmp_path), "--package", str(PACKAGE_DIR)]
    assert mc.main(args + ["--check-reference"]) == 0
    text = capsys.readouterr().out
    assert "rumoca bdf, tolerance 1e-08, observer smoothing w = 1e-09" in text and "tolerance / 100" in text
    report = json.loads((tmp_path / "proposed_gauss-seidel.json").read_text())
    rows = report["runs"]["gauss-seidel"]
    assert rows[1]["pose"] < rows[0]["pose"] and all(r["reachable"] for r in rows)
    tol_check = next(c for c in report["reference_check"] if c["variant"] == "tolerance / 100")
    assert tol_check["pose"] < 0.01 * rows[1]["pose"], (tol_check, rows)
    w_check = next(c for c in report["reference_check"] if c["variant"] == "smoothing x 10")
    assert w_check["estimated_error"]["pose"] < 0.1 * rows[1]["pose"], (w_check, rows)
    assert "estimated error of the reference" in text
    kept = list(tmp_path.glob("proposed_reference_*.npz"))
    assert len(kept) == 3 and not list(tmp_path.glob("proposed_gauss-seidel_*")), "references kept, runs removed"
    ref = mc.modelica_reference("proposed", 0.1, 1e-8, PACKAGE_DIR, "bdf", 1e-9, tmp_path)
    assert "cached" in ref and ref["energy"] == report["reference"]["energy"]
    merged = mc.merge_reports([report])
    assert merged["runs"].keys() == {"gauss-seidel"} and merged["successive"]["gauss-seidel"][0]["h_next"] == 0.005
    assert mc.main(["--figure", str(tmp_path / "proposed_gauss-seidel.json"), "--output", str(tmp_path / "fig")]) == 0
    assert (tmp_path / "fig" / "modelica_convergence.png").stat().st_size > 10_000
    with pytest.raises(SystemExit):
        mc.merge_reports([report, {**report, "tf": 0.2}])


@pytest.mark.modelica_long
def test_cosimulated_loop_converges_to_the_monolithic_loop(tmp_path):
    """The kit's own run (uvcosim run, plant FMU, Python slaves) of the conventional loop over 0.05 s at
    h = 10 and 5 ms against the Modelica loop: the pose difference halves with h (first order, the held
    inputs), and both runs stay inside the band."""
    _rumoca()
    from uvcosim.study import modelica_convergence as mc
    assert mc.main(["--loop", "conventional", "--stop-time", "0.05", "--steps", "0.01", "0.005", "--exchange",
                    "gauss-seidel", "--output", str(tmp_path), "--package", str(PACKAGE_DIR)]) == 0
    report = json.loads((tmp_path / "conventional_gauss-seidel.json").read_text())
    rows = report["runs"]["gauss-seidel"]
    p = mc.observed_orders(rows, "pose")[1]
    assert 0.7 < p < 1.5, rows
    assert rows[1]["pose"] < 2e-3 and all(r["reachable"] for r in rows)
    assert abs(rows[1]["energy"] - report["reference"]["energy"]) < abs(rows[0]["energy"] - report["reference"]["energy"])


@pytest.mark.modelica_long
def test_convergence_study_over_the_seeking_phase(tmp_path):
    """The documented command over the Nussbaum seeking phase (30 s of the proposed loop, bdf reference with
    the observer's smoothing, Gauss-Seidel at 2 and 1 ms): the report has the three windows, every run
    stays in the band, and the reference's own tolerance error is far below the co-simulation's difference."""
    _rumoca()
    from uvcosim.study import modelica_convergence as mc
    assert mc.main(["--loop", "proposed", "--stop-time", "30", "--steps", "0.002", "0.001", "--exchange", "gauss-seidel",
                    "--check-reference", "--output", str(tmp_path), "--package", str(PACKAGE_DIR)]) == 0
    report = json.loads((tmp_path / "proposed_gauss-seidel.json").read_text())
    rows = report["runs"]["gauss-seidel"]
    assert [(w["t0"], w["t1"]) for w in rows[0]["windows"]] == [(0.0, 15.0), (15.0, 28.0), (28.0, 30.0)]
    assert all(r["reachable"] and np.isfinite(r["pose"]) for r in rows)
    tol_check = next(c for c in report["reference_check"] if c["variant"] == "tolerance / 100")
    assert tol_check["pose"] < 0.1 * rows[1]["pose"], (tol_check, rows)


def test_lmi_designed_gains_as_a_modifier():
    """The cvxpy design of (24) as a NussbaumObserver modifier: its gains satisfy (11), and the block takes them."""
    pytest.importorskip("cvxpy")
    from uvcosim.controllers.lmi import certify_observer_gains
    modifier = modelica_records.lmi_modifier(0.1, 1.0)
    values = {m.group(1): np.array(ast.literal_eval(m.group(2).replace("{", "[").replace("}", "]")))
              for m in re.finditer(r"(\w+) = (\{[^}]*\})", modifier)}
    assert set(values) == {"T1", "L1", "L2", "P1", "P2"}
    assert certify_observer_gains(values["T1"], values["L1"], values["L2"], values["P1"], values["P2"], 0.1, 1.0).holds
    source = (f"model Designed\n  UVCosim.Controllers.NussbaumObserver observer({modifier});\nequation\n"
              "  observer.eta_meas = {1, 1, -1, 0.5, 0.5, 0.5};\n  observer.u = zeros(8);\n  observer.F_hat = zeros(6);\nend Designed;\n")
    result = _simulate("Designed", 0.01, source=source)
    assert np.asarray(result["observer.x1_hat[1]"])[-1] == pytest.approx(1.0, abs=1e-3)
    with pytest.raises(ValueError, match="infeasible"):
        modelica_records.lmi_modifier(0.1, 2.0)  # delta above T1 / sqrt(2)


# ----------------------------------------------------------------------------------------------
# issue 24's start parameters: the blocks start from them, as the FMUs and the slaves do
# ----------------------------------------------------------------------------------------------
ETA0 = np.array([1.0, 1.0, -1.0, 0.698132, 0.698132, 0.698132])  # the plant's default eta0
X_D0, X_D_DOT0 = np.array([0.0, 0.0, -2.0, 0.0, 0.0, 0.0]), np.array([0.8, 0.0, 0.0, 0.0, 0.0, 0.0])
SHIFT = np.array([0.08, -0.05, 0.04, 0.03, -0.02, 0.05])
# block -> (start parameters unlike the inputs, the held inputs, the state compared at t0 (Modelica names))
STARTS = {
    "NussbaumObserver": ({"x1_hat0": ETA0 + SHIFT},
                         {"eta_meas": ETA0, "u": np.linspace(-300.0, 400.0, 8), "F_hat": 0.01 * SHIFT}, ("x1_hat", "x2_hat")),
    "HighGainObserver": ({"x1_hat0": ETA0 + SHIFT},
                         {"eta_meas": ETA0, "u": np.linspace(-300.0, 400.0, 8), "F_hat": 0.01 * SHIFT}, ("x1_hat", "x2_hat")),
    "RegionTrackingController": ({"eta0": ETA0 + SHIFT, "x_d0": X_D0 - 0.5 * SHIFT, "x_d_dot0": X_D_DOT0 + SHIFT},
                                 {"eta_meas": ETA0, "x1_hat": ETA0, "x2_hat": -2.5 * ETA0, "x_d": X_D0, "x_d_dot": X_D_DOT0}, ("x2c",)),
    "BacksteppingController": ({"eta0": ETA0 + SHIFT, "x_d0": X_D0 - 0.5 * SHIFT, "x_d_dot0": X_D_DOT0 + SHIFT},
                               {"eta_meas": ETA0, "x1_hat": ETA0, "x2_hat": -2.5 * ETA0, "x_d": X_D0, "x_d_dot": X_D_DOT0}, ("x2c",)),
    "ConventionalRegionController": ({"eta0": ETA0 + 3 * SHIFT, "x_d0": X_D0 - 0.5 * SHIFT, "x_d_dot0": X_D_DOT0 + SHIFT},
                                     {"eta_meas": ETA0, "nu_hat": 0.1 * SHIFT, "x_d": X_D0, "x_d_dot": X_D_DOT0}, ("v_sf",)),
}


def _slave_state(slave, name):
    if name in ("x1_hat", "x2_hat"):
        column = {"x1_hat": 0, "x2_hat": 1}[name]
        return np.array([row[column] for row in np.asarray(slave.state, dtype=float)])
    return np.array(getattr(slave, name), dtype=float)


@pytest.mark.parametrize("block", list(STARTS))
def test_block_starts_from_the_start_parameters_as_the_slave(block):
    """Issue 24: a block with start parameters (x1_hat0; eta0, x_d0, x_d_dot0) unlike its inputs at t0
    starts with the state the slave starts with under the same parameters and inputs (to 1e-12), not
    the one its inputs would give. Over the run, the slave holds its operating point over the first
    step (as the FMU does) and the inputs after it; the block fed the same held inputs gives the
    slave's outputs at the grid over 0.1 s (the slave's RK4 at 1 ms; the Nussbaum observer's less
    than first-order RK4, as above)."""
    import warnings
    starts, inputs, state_names = STARTS[block]
    cls = ctl_build.slave_class(ctl_build.model_of(block))
    slave = cls("b", backend="python", **{k: v.tolist() for k, v in starts.items()})
    slave.setup(0.0)
    h, n = 0.01, 10
    held = {name: [] for name in inputs}
    outputs = {p.name: [] for p in cls.OUTPUTS}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for k in range(n + 1):
            for name, value in inputs.items():
                slave.set_input(name, value)
            slave.update_outputs(k * h)
            if k == 0:
                start_state = {name: _slave_state(slave, name) for name in state_names}
            for name in inputs:
                held[name].append(np.array(slave.inp[name], dtype=float))  # over [t_k, t_k + h): the operating point at k = 0
            for p in cls.OUTPUTS:
                outputs[p.name].append(np.atleast_1d(np.array(slave.get_output(p.name), dtype=float)))
            if k < n:
                slave.do_step(k * h, h)
    assert any("initial operating point" in str(w.message) for w in caught), "the slave must warn that it starts from its parameters"
    modifiers = ", ".join(f"{k} = {_literal(v)}" for k, v in starts.items())
    # the state at t0, the inputs bound to their own values from t0 on
    source = (f"model Start\n  UVCosim.Controllers.{block} b({modifiers});\nequation\n"
              + "".join(f"  b.{name} = {_literal(value)};\n" for name, value in inputs.items()) + "end Start;\n")
    result = _simulate("Start", h, source=source)
    differs = 0.0
    for name in state_names:
        got = np.array([np.asarray(result[f"b.{name}[{i + 1}]"])[0] for i in range(6)])
        np.testing.assert_allclose(got, start_state[name], rtol=0, atol=1e-12, err_msg=f"{block}.{name} at t0")
        differs = max(differs, float(np.max(np.abs(got - _slave_state_from_inputs(block, name, inputs)))))
    assert differs > 1e-3, "the parameters' start must differ from the inputs' one"
    # the run: the block fed the slave's held inputs
    replay = replay_model(block, {k: np.array(v) for k, v in held.items()}, h, modifiers)
    result = _simulate("Replay", n * h, source=replay)
    times = np.arange(n + 1) * h
    err = {}
    for name, values in outputs.items():
        values = np.array(values)
        names = [f"b.{name}[{i + 1}]" for i in range(values.shape[1])] if values.shape[1] > 1 else [f"b.{name}"]
        err[name] = float(np.max(np.abs(after_events(result, names, times) - values)) / max(np.max(np.abs(values)), 1e-3))
    print(block, {k: f"{v:.1e}" for k, v in err.items()})
    assert max(err.values()) < (5e-3 if block == "NussbaumObserver" else 1e-6), err


def _literal(a):
    a = np.asarray(a, dtype=float)
    return "{" + ", ".join(repr(float(x)) for x in a.ravel()) + "}"


def _slave_state_from_inputs(block, name, inputs):
    """The state a start from the inputs at t0 would give (the pre-issue-24 start), to show the parameters matter."""
    cls = ctl_build.slave_class(ctl_build.model_of(block))
    slave = cls("b", backend="python")
    slave.setup(0.0)
    point = {k: np.asarray(v, dtype=float) for k, v in inputs.items()}
    slave.operating_point = lambda: point  # start from the inputs themselves
    for k, v in inputs.items():
        slave.set_input(k, v)
    slave.update_outputs(0.0)
    return _slave_state(slave, name)
