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
