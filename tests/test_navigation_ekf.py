"""The coupled navigation EKF (issue 27 item 3), against computations of its own:

* its C model against its Python twin, and the Jacobian against central differences;
* the limit where the couplings vanish (diagonal M, no restoring moments, at rest): six independent copies of the
  per-axis observer's linear design (hydrodynamic_observer.axis_model, Van Loan), each with its own fixes;
* a Monte Carlo run of its own design: a truth drawn from the filter's model (the numpy vehicle written out
  here, process and sensor noise of the filter's intensities, fixes per channel at their own periods and
  latencies); the average normalised estimation error squared (NEES) over the runs lies in its chi-square band;
* in the loop with the plant FMU: the fixes it counts are those the sensor's rule delivers.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.stats

from navigation_inputs import recorded_inputs

from uvcosim.controllers.hydrodynamic_observer import axis_model
from uvcosim.controllers.navigation_ekf import I_D, I_N, I_N1, I_NU, I_VC, NX, NavigationEKF, _ptr, noise_intensity
from uvcosim.controllers.vehicle import J_apply, J_inv_apply, default_vehicle_file, load_hydrodynamics, rotation_matrix


def make(backend="auto", **params):
    s = NavigationEKF("obs", backend=backend, **params)
    s.setup(0.0)
    return s


def test_the_c_model_is_the_python_model():
    c, py = make("c"), make("python")
    rng = np.random.default_rng(5)
    for _ in range(20):
        x = np.concatenate([rng.normal(size=6) * 0.5, rng.normal(size=6) * 0.3, rng.normal(size=6) * 0.3,
                            rng.normal(size=12) * 0.1])
        Bu = c._B @ (rng.normal(size=8) * 300)
        out = np.zeros(18)
        assert c._c.rates(_ptr(c._model), _ptr(x), _ptr(Bu), _ptr(out)) == 0
        assert np.allclose(out, py.rates(x[:18], Bu), rtol=1e-13, atol=1e-13)
        assert np.allclose(c.jacobian(x, Bu), py.jacobian(x, Bu), rtol=1e-7, atol=1e-7)
        steps = np.tile(Bu, (7, 1))
        assert np.allclose(c._propagate_many(x, 0.001, steps), py._propagate_many(x, 0.001, steps), rtol=1e-13,
                           atol=1e-15)
        # the forward-difference Jacobian against central differences of the Python rates
        F = c.jacobian(x, Bu)
        for i in range(18):
            e = 1e-5
            xp, xm = x[:18].copy(), x[:18].copy()
            xp[i] += e
            xm[i] -= e
            col = (py.rates(xp, Bu) - py.rates(xm, Bu)) / (2 * e)
            assert np.allclose(F[:18, i], col, rtol=1e-4, atol=1e-5), i


def _decoupled_vehicle(tmp_path):
    data = json.loads(default_vehicle_file().read_text())
    data["M_A"] = np.diag(np.diag(np.array(data["M_A"]))).tolist()
    data["I_b"] = np.diag(np.diag(np.array(data["I_b"]))).tolist()
    data["r_g"] = data["r_b"] = [0.0, 0.0, 0.0]
    data["B"] = data["W"]
    data["D_quad"] = [0.0] * 6
    path = tmp_path / "decoupled.json"
    path.write_text(json.dumps(data))
    return path, data


def test_without_couplings_it_is_six_per_axis_filters(tmp_path):
    path, data = _decoupled_vehicle(tmp_path)
    rms = [0.2, 0.1, 0.03, 0.002, 0.003, 0.004]
    fix = [0.05, 0.04, 0.01, 0.001, 0.001, 0.002]
    accel = [0.03, 0.02, 0.04, 0.1, 0.2, 0.05]
    s = make(vehicle=str(path), damping="truth", noise_rms=rms, fix_noise=fix, accel_noise=accel,
             current_walk=0.02, bias_walk=0.004)
    h = 0.01
    for name, value in (("eta_meas", np.zeros(6)), ("eta_meas_time", np.zeros(6)), ("u", np.zeros(8))):
        s.set_input(name, value)
    s.initialize(0.0)
    P0 = s._P.copy()
    idx = [[i, I_NU + i, (I_VC + i) if i < 3 else (I_D + i - 3), I_N1 + i, I_N + i] for i in range(6)]
    mask = np.zeros((NX, NX), bool)
    for ix in idx:
        mask[np.ix_(ix, ix)] = True
    assert np.all(P0[~mask] == 0.0)  # no couplings at the start
    M = np.diag(load_hydrodynamics(str(path), "truth", "truth").vehicle.M)
    F = s.jacobian(np.zeros(NX), np.zeros(6))
    for i, ix in enumerate(idx):  # the documented axis: p_dot = v, v_dot = -(D/M) v + (D/M) c or + d
        k = data["D_lin"][i] / M[i]
        block = F[np.ix_(ix, ix)]
        assert block[0, 1] == pytest.approx(1.0, abs=1e-9) and block[1, 1] == pytest.approx(-k, rel=1e-6)
        assert block[1, 2] == pytest.approx(k if i < 3 else 1.0, rel=1e-6)
    F_off = F.copy()
    F_off[mask] = 0.0
    assert np.max(np.abs(F_off)) < 1e-6
    steps = 80
    for k in range(steps + 1):
        t = k * h
        s.set_input("eta_meas", np.zeros(6))
        s.set_input("eta_meas_time", np.full(6, t))  # continuous channels: a fix every 10 ms
        s.evaluate(t)
        if k < steps:
            s.advance(t, h)
    H = np.array([1.0, 0.0, 0.0, 0.0, 1.0])
    for i, ix in enumerate(idx):
        walk = 0.02 if i < 3 else 0.004
        k_damp = data["D_lin"][i] / M[i]
        Phi, Qd, R, _ = axis_model(h, rms[i], 0.5, accel[i], walk, fix[i], k_damp, 0.0, i < 3)
        P = P0[np.ix_(ix, ix)]
        for _ in range(steps):
            P = Phi @ P @ Phi.T + Qd
            PH = P @ H
            K = PH / (PH @ H + R)
            P = P - np.outer(K, PH)
        got = s._P[np.ix_(ix, ix)]
        assert np.allclose(got, P, rtol=2e-4, atol=1e-12 * np.max(np.abs(P))), (i, got.diagonal(), P.diagonal())
    assert np.max(np.abs(s._P[~mask])) < 1e-9 * np.max(np.abs(s._P))


# ------------------------------------------------------------------------------------------------------------
# Monte Carlo consistency
# ------------------------------------------------------------------------------------------------------------
PERIOD = [0.5, 0.5, 0.1, 0.05, 0.05, 0.1]
LATENCY = [0.3, 0.3, 0.05, 0.02, 0.02, 0.05]
RMS = [0.1, 0.1, 0.03, 0.002, 0.002, 0.003]
FIX = [0.03, 0.03, 0.01, 0.001, 0.001, 0.001]


def _truth_rates(hyd, eta, nu, vc, d, Bu):
    """The numpy vehicle (docs/plant.md) with the water's velocity and an angular bias, written out here."""
    nu_r = nu.copy()
    nu_r[:3] -= rotation_matrix(*eta[3:]).T @ vc
    f = (Bu - hyd.coriolis_times(hyd.M_RB, nu) - hyd.coriolis_times(hyd.M_A_sym, nu_r)
         - (hyd.D_lin + hyd.D_quad * np.abs(nu_r)) * nu_r - hyd.restoring(eta))
    return J_apply(eta, nu), hyd.vehicle.M_inv @ f + J_inv_apply(eta, np.concatenate([np.zeros(3), d]))


def _one_run(seed, t_end, truth, told=None):
    """NEES at t_end of a filter told ``told`` (default: the truth's own parameters) on a truth drawn with ``truth``."""
    rng = np.random.default_rng(seed)
    s_params = truth
    s = NavigationEKF("obs", **(told or truth))
    s.setup(0.0)
    hyd = s._hyd
    h, sub = 0.01, 10
    dt = h / sub
    tau, a = 0.5, 2.0
    q_nu = np.asarray(s_params["accel_noise"]) ** 2
    s_n = np.array([noise_intensity(r, tau) for r in RMS])
    # the truth's start, drawn from the filter's initial covariance about y0 = 0
    Pn = [np.array([[0.0]])] * 6
    y0 = np.zeros(6)
    s.set_input("eta_meas", y0)
    s.set_input("eta_meas_time", np.zeros(6))
    s.set_input("u", np.zeros(8))
    s.initialize(0.0)
    x_true = rng.multivariate_normal(s._x, s._P)
    del Pn
    eta, nu, vc, d = x_true[:6].copy(), x_true[6:12].copy(), x_true[12:15].copy(), x_true[15:18].copy()
    n1, n = x_true[I_N1:I_N1 + 6].copy(), x_true[I_N:I_N + 6].copy()
    held = y0.copy()
    held_t = np.zeros(6)
    pending: list[list[tuple[float, float]]] = [[] for _ in range(6)]
    steps = int(round(t_end / h))
    for k in range(steps + 1):
        t = k * h
        for c in range(6):  # deliveries due by t
            while pending[c] and pending[c][0][0] + LATENCY[c] <= t + 1e-9:
                held_t[c], held[c] = pending[c].pop(0)
        s.set_input("eta_meas", held)
        s.set_input("eta_meas_time", held_t)
        u = 300.0 * np.sin(0.7 * t + np.arange(8))
        s.set_input("u", u)
        s.evaluate(t)
        if k == steps:
            break
        s.advance(t, h)
        Bu = hyd.vehicle.B @ u
        for m in range(sub):  # Euler-Maruyama of the filter's own model
            e_dot, nu_dot = _truth_rates(hyd, eta, nu, vc, d, Bu)
            eta = eta + dt * e_dot
            nu = nu + dt * nu_dot + rng.normal(size=6) * np.sqrt(q_nu * dt)
            vc = vc + rng.normal(size=3) * s_params["current_walk"] * math.sqrt(dt)
            d = d + rng.normal(size=3) * s_params["bias_walk"] * math.sqrt(dt)
            n1, n = n1 + dt * a * (-n1) + rng.normal(size=6) * np.sqrt(s_n * a * a * dt), n + dt * a * (n1 - n)
        t1 = (k + 1) * h
        for c in range(6):  # samples taken at t1
            if abs(t1 / PERIOD[c] - round(t1 / PERIOD[c])) < 1e-9:
                pending[c].append((t1, eta[c] + n[c] + rng.normal() * FIX[c]))
    x_true = np.concatenate([eta, nu, vc, d, n1, n])
    err = x_true - s._x
    return float(err @ np.linalg.solve(s._P, err))


def test_monte_carlo_nees_lies_in_its_chi_square_band():
    params = dict(damping="truth", noise_rms=RMS, fix_noise=FIX, accel_noise=[0.05, 0.05, 0.05, 0.02, 0.02, 0.02],
                  current_walk=0.01, bias_walk=0.002, initial_velocity_std=0.05, initial_current_std=0.05,
                  backend="c")
    runs = 16  # measured: mean NEES 29.9 for 30 states (seeds 0-15, 2 s)
    nees = [_one_run(seed, 2.0, params) for seed in range(runs)]
    lo = scipy.stats.chi2.ppf(0.005, NX * runs) / runs
    hi = scipy.stats.chi2.ppf(0.995, NX * runs) / runs
    mean = float(np.mean(nees))
    assert lo <= mean <= hi, (mean, lo, hi, sorted(nees))
    # the test can fail: a filter told a tenth of the truth's acceleration noise is overconfident
    wrong = {**params, "accel_noise": [0.005] * 6, "current_walk": 0.001}
    runs = 6
    bad = float(np.mean([_one_run(seed, 2.0, params, wrong) for seed in range(100, 100 + runs)]))
    assert bad > scipy.stats.chi2.ppf(0.995, NX * runs) / runs, bad


def test_in_the_loop_it_takes_exactly_the_fixes_the_sensor_delivers(tmp_path):
    from uvcosim.study.sensing import CASES
    case = CASES["navigation"]
    t_end = 2.5
    cmd = [sys.executable, "-m", "uvcosim.cosim.cli.main", "run", "builtin:noise_aware_ekf", "--stop-time", str(t_end),
           "--output-dir", str(tmp_path), "--no-progress"]
    for k, v in case.plant_overrides().items():
        cmd += ["--set", f"{k}={v}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    meta = json.loads(next(tmp_path.glob("*.meta.json")).read_text())
    text = json.dumps(meta)
    i = text.index('"late_fixes_dropped"')
    fixes = int(text[text.rindex('"fixes":', 0, i) + 8:i].strip().rstrip(","))
    # the sensor's rule: channel c delivers its samples k * period (k >= 1) at k * period + latency <= t_end
    want = sum(int(math.floor((t_end - lat) / per + 1e-9)) for per, lat in zip(case.period, case.latency))
    assert fixes == want, (fixes, want)


# ------------------------------------------------------------------------------------------------------------
# the whole filter in C (uvcosim_navigation.c) against the numpy filter, on the same recorded inputs
# ------------------------------------------------------------------------------------------------------------
def replay(s, rows, h=0.001, every=50):
    """Feed the rows to the slave s as a master does; (x, P, outputs) every ``every`` points."""
    seen = []
    for k, (y, yt, u) in enumerate(rows):
        t = k * h
        s.set_input("eta_meas", y)
        s.set_input("eta_meas_time", yt)
        s.set_input("u", u)
        if k == 0:
            s.initialize(0.0)
        s.evaluate(t)
        if k % every == 0:
            seen.append(np.concatenate([s._x, s._P.ravel(), *[np.ravel(v) for v in s.out.values()]]))
        if k < len(rows) - 1:
            s.advance(t, h)
    return np.array(seen)


def test_the_c_filter_is_the_numpy_filter():
    """Mean, covariance and every output of the C filter (backend 'c') against the numpy one ('python'), given the
    C Jacobian (the model and its Jacobian are checked above): 3 s of the navigation suite's timing, so the 1 s late
    acoustic fixes re-run 100 nodes. Measured: x 4.6e-11, P 1.2e-11 of their largest values, the same as the numpy
    filter's own change when every input moves by one ulp (5.1e-11, 1.2e-11): the sequential updates with small
    fix noise amplify rounding, so agreement to 1e-12 is below what this computation can give."""
    rows = recorded_inputs(3.0)
    c = make("c", correction_time=0.5)
    py = make("python", correction_time=0.5)
    py.jacobian = c.jacobian
    a, b = replay(c, rows), replay(py, rows)
    scale = np.maximum(np.abs(b).max(axis=0), 1e-300)
    nx = NX + NX * NX
    assert np.max(np.abs(a[:, :NX] - b[:, :NX]) / scale[:NX]) < 5e-10
    assert np.max(np.abs(a[:, NX:nx] - b[:, NX:nx])) < 1e-10 * np.max(scale[NX:nx])
    assert np.max(np.abs(a[:, nx:] - b[:, nx:]) / scale[nx:]) < 5e-10
    assert c.metadata()["fixes"] == py.metadata()["fixes"] == 390
    assert c.metadata()["late_fixes_dropped"] == py.metadata()["late_fixes_dropped"] == 0
    # and with the numpy filter's own Jacobian: forward differences of rates that differ in the last bit
    py2 = make("python", correction_time=0.5)
    d = replay(py2, rows)
    assert np.max(np.abs(a[:, :NX] - d[:, :NX]) / scale[:NX]) < 5e-9
    # the comparison can fail: one fix weight changed by 1e-6 shows
    py3 = make("python", correction_time=0.5, fix_noise=[0.02 * (1 + 1e-6)] + [0.02] * 5)
    py3.jacobian = c.jacobian
    e = replay(py3, rows)
    assert np.max(np.abs(a[:, :NX] - e[:, :NX]) / scale[:NX]) > 1e-8


def test_the_c_filter_refuses_what_it_cannot_keep():
    with pytest.raises(ValueError, match="history = 5.0 s, cov_period = 0.01 s: the C kernel keeps at most 254"):
        make("c", history=5.0)
    assert make("python", history=5.0).backend == "python"
    for backend in ("c", "python"):
        s = make(backend, cov_period=0.015)
        for name, value in (("eta_meas", np.zeros(6)), ("eta_meas_time", np.zeros(6)), ("u", np.zeros(8))):
            s.set_input(name, value)
        s.initialize(0.0)
        s.evaluate(0.0)
        with pytest.raises(ValueError, match="cov_period = 0.015 s is not a multiple of the communication step 0.01"):
            s.advance(0.0, 0.01)


def test_metadata_before_setup():
    """A host (the campaigns' run_info) may ask a slave's metadata before its setup."""
    meta = NavigationEKF("obs").metadata()
    assert meta["backend"] is None and meta["fixes"] == 0
