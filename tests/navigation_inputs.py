"""Recorded inputs of the navigation EKF for its tests (tests/test_navigation_ekf.py, test_navigation_ekf_fmu.py):
a support module, not a test module."""
from __future__ import annotations

import math

import numpy as np

NAV_PERIOD = (1.0, 1.0, 0.1, 0.02, 0.02, 0.05)  # the navigation suite's timing (study/sensing.py)
NAV_LATENCY = (1.0, 1.0, 0.1, 0.02, 0.02, 0.05)


def recorded_inputs(t_end, h=0.001, seed=1, period=NAV_PERIOD, latency=NAV_LATENCY):
    """(eta_meas, eta_meas_time, u) at every communication point: a moving pose sampled per channel at its
    period, delivered its latency late and held (the plant's sensor rule, docs/plant.md), a sinusoidal thrust."""
    rng = np.random.default_rng(seed)
    held, held_t = np.zeros(6), np.zeros(6)
    pending: list[list[tuple[float, float]]] = [[] for _ in range(6)]
    rows = []
    steps = int(round(t_end / h))
    for k in range(steps + 1):
        t = k * h
        for c in range(6):
            while pending[c] and pending[c][0][0] + latency[c] <= t + 1e-9:
                held_t[c], held[c] = pending[c].pop(0)
        rows.append((held.copy(), held_t.copy(), 300.0 * np.sin(0.7 * t + np.arange(8))))
        t1 = (k + 1) * h
        pose = np.array([0.3 * math.sin(0.2 * t1), 0.2 * math.cos(0.15 * t1), 0.1 * t1, 0.01 * math.sin(t1),
                         0.02 * math.sin(0.5 * t1), 0.3 * math.sin(0.1 * t1)])
        for c in range(6):
            if period[c] == 0 or abs(t1 / period[c] - round(t1 / period[c])) < 1e-9:
                pending[c].append((t1, pose[c] + rng.normal() * 0.01))
    return rows
