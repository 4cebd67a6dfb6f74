"""study.noise_floor: the noise it draws is the plant FMU's, and its figures follow from it."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.signal
import scipy.stats

from fmu_plant.testing import open_plant
from study import noise_floor


def test_stationary_std_is_the_impulse_response_sum():
    a = np.exp(-0.01 / 0.5)
    h1 = (1 - a) * a ** np.arange(5000)
    h2 = np.convolve(h1, h1)[:5000]
    assert noise_floor.stationary_std() == pytest.approx(float(np.sqrt(np.sum(h2 ** 2))), rel=1e-9)
    assert noise_floor.stationary_std() == pytest.approx(0.071, abs=0.001)  # docs/plant.md


def test_the_largest_noise_of_a_run_is_distributed_as_the_fmus():
    """max over 6 channels and 20 s of |n| against a constant band of 1: 30 FMU seeds against
    2000 draws of the module (two-sample Kolmogorov-Smirnov; a wrong filter constant or grid
    moves the median by more than the test's resolution)."""
    fmu = []
    for seed in range(1, 31):
        plant = open_plant(2, {"current_enabled": False, "noise_enabled": True, "seed_noise": seed})
        out = plant.run(20.0, 0.01, None, groups=("eta", "eta_meas"))
        plant.close()
        fmu.append(np.abs(out["eta_meas"] - out["eta"]).max())
    ours = noise_floor.noise_reach(runs=2000, tf=20.0, rho_0=1.0, rho_inf=1.0)
    assert scipy.stats.ks_2samp(fmu, ours).pvalue > 1e-3
    slower = noise_floor.noise_reach(runs=2000, tf=20.0, rho_0=1.0, rho_inf=1.0, tau_n=1.0)
    assert scipy.stats.ks_2samp(fmu, slower).pvalue < 1e-3  # the test can tell a different noise apart


def test_shares_grow_with_the_run_and_bad_input_is_named(capsys):
    short = noise_floor.noise_reach(runs=300, tf=60.0, seed=3)
    long = noise_floor.noise_reach(runs=300, tf=200.0, seed=3)  # the same draws, continued
    assert np.all(long >= short)
    # the same draws through scipy's IIR filter (the two sections as one transfer function) and the band
    a = np.exp(-0.01 / 0.5)
    white = np.random.default_rng(3).standard_normal((6000, 300, 6))
    n = scipy.signal.lfilter([(1 - a) ** 2], [1.0, -2 * a, a * a], white, axis=0)
    band = 1.7 * np.exp(-0.1 * 0.01 * np.arange(6000)) + 0.3
    np.testing.assert_allclose(short, (np.abs(n).max(axis=2) / band[:, None]).max(axis=0), rtol=1e-9)
    with pytest.raises(ValueError, match="runs=0"):
        noise_floor.noise_reach(runs=0)
    assert noise_floor.main(["--runs", "50", "--tf", "30"]) == 0
    assert "reaches 1.0" in capsys.readouterr().out


def test_the_estimator_floor_is_the_observers_filter_on_the_same_draws():
    """--estimator: the filter is the observer's own at steady state, its error on the module's draws
    equals scipy's state-space simulation of the same filter, and with a process noise so large that
    the filter follows the measurement it is the one-channel noise floor of the same draws."""
    from controllers.hydrodynamic_observer import HydrodynamicObserver

    obs = HydrodynamicObserver("obs")
    obs.setup(0.0)
    for axis in (0, 5):
        _, K = noise_floor.estimator_filter(axis, obs.p["accel_noise"][axis], obs.p["bias_walk"][axis])
        np.testing.assert_allclose(K, obs._steady_gains[axis], rtol=1e-9)
    runs, tf = 12, 40.0
    ours = noise_floor.estimator_reach(5, 0.1, 0.01, runs=runs, tf=tf, seed=4)
    Phi, K = noise_floor.estimator_filter(5, 0.1, 0.01)
    A = (np.eye(5) - np.outer(K, [1.0, 0.0, 0.0, 0.0, 1.0])) @ Phi
    steps, a = 4000, np.exp(-0.01 / 0.5)
    white = np.random.default_rng(4).standard_normal((steps, runs))
    n = scipy.signal.lfilter([(1 - a) ** 2], [1.0, -2 * a, a * a], white, axis=0)
    band = 1.7 * np.exp(-0.1 * 0.01 * np.arange(steps)) + 0.3
    system = (A, K[:, None], A[:1], K[:1, None], 0.01)  # state x+_(k-1), output x+_k[0]
    theirs = [np.max(np.abs(scipy.signal.dlsim(system, n[:, j])[1][:, 0]) / band) for j in range(runs)]
    np.testing.assert_allclose(ours, theirs, rtol=1e-9)
    follows = noise_floor.estimator_reach(5, 1e3, 0.01, runs=200, tf=tf, seed=4)
    alone = noise_floor.noise_reach(runs=200, tf=tf, seed=4, channels=1)
    np.testing.assert_allclose(follows, alone, rtol=0.02)
    assert np.median(noise_floor.estimator_reach(5, 0.01, 0.001, runs=200, tf=tf, seed=4)) < 0.8 * np.median(alone)


def test_the_estimator_floor_names_bad_input(capsys):
    with pytest.raises(ValueError, match="axis = 6"):
        noise_floor.estimator_filter(6, 0.1, 0.01)
    with pytest.raises(ValueError, match="accel_noise = -1"):
        noise_floor.estimator_reach(5, -1.0, 0.01, runs=2, tf=1.0)
    with pytest.raises(ValueError, match="runs=0"):
        noise_floor.estimator_reach(5, 0.1, 0.01, runs=0)
    with pytest.raises(SystemExit):
        noise_floor.main(["--accel-noise", "0.1"])
    assert "need --estimator" in capsys.readouterr().err
    assert noise_floor.main(["--estimator", "psi", "--runs", "20", "--tf", "20"]) == 0
    out = capsys.readouterr().out
    assert "on psi" in out and "process noise 0.1," in out and "reaches 1.0" in out
    assert noise_floor.main(["--estimator", "psi", "--sensing", "acoustic", "--runs", "5", "--tf", "5"]) == 0
    assert "a fix every 0.5 s, 0.3 s late, weight 0.04" in capsys.readouterr().out


def test_sparse_late_fixes_follow_the_filter_written_out():
    """A fix every 0.5 s describing the noise 0.3 s before its arrival: between arrivals the estimate is
    the last fix's posterior carried forward by the model, recomputed here grid point by grid point as
    Phi_h^(k - s) x+_s from the same draws (matrix powers, not the module's stepwise propagation)."""
    runs, tf, every, lag = 5, 12.0, 50, 30
    ours = noise_floor.estimator_reach(5, 0.1, 0.01, runs=runs, tf=tf, seed=9, fix_period=0.5, latency=0.3,
                                       fix_noise_density=0.04)
    Phi_T, K = noise_floor.estimator_filter(5, 0.1, 0.01, 0.04, fix_period=0.5)
    Phi_h, _ = noise_floor.estimator_filter(5, 0.1, 0.01, 0.04, fix_period=0.01)
    H = np.array([1.0, 0.0, 0.0, 0.0, 1.0])
    steps, a = 1200, np.exp(-0.01 / 0.5)
    n = scipy.signal.lfilter([(1 - a) ** 2], [1.0, -2 * a, a * a],
                             np.random.default_rng(9).standard_normal((steps, runs)), axis=0)
    band = 1.7 * np.exp(-0.1 * 0.01 * np.arange(steps)) + 0.3
    for j in range(runs):
        post, s, worst = np.zeros(5), None, 0.0
        for k in range(steps):
            if k - lag >= every and (k - lag) % every == 0:
                prior = Phi_T @ post
                post, s = prior + K * (n[k - lag, j] - H @ prior), k - lag
            est = np.zeros(5) if s is None else np.linalg.matrix_power(Phi_h, k - s) @ post
            worst = max(worst, abs(est[0]) / band[k])
        assert ours[j] == pytest.approx(worst, rel=1e-9)
    with pytest.raises(ValueError, match="fix_period = 0.505"):
        noise_floor.estimator_reach(5, 0.1, 0.01, runs=2, tf=1.0, fix_period=0.505)
