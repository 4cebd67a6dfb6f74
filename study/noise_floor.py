"""How often the paper's sensor noise alone reaches the band: a floor for any region claim under noise.

A controller fed the measured pose, or an observer that follows it at low frequencies (any
observer on an axis without a restoring force: x, y, z and yaw, where a slow sensor error and a
slow true offset look the same), holds the *measured* pose near the path, so its true error
contains the noise's slow part. This module draws the plant's sensor noise exactly as the FMU
does (docs/plant.md, "Position sensor": per channel two first-order sections with tau_n = 0.5 s
on a 10 ms grid, unit white input, starting from zero) for many independent runs, and reports
the share of runs in which some channel's |n(t)| reaches a share of the paper's band
b(t) = (rho_0 - rho_inf) exp(-mu_rho t) + rho_inf over [0, T]. It runs no loop and no FMU: it is
an independent reference for the region figures of docs/realistic_loop.md.

    python -m study.noise_floor [--runs 4000] [--tf 200] [--seed 7]
"""
from __future__ import annotations

import argparse
import math

import numpy as np

SHARES = (0.7, 0.8, 0.9, 1.0)


def stationary_std(tau_n: float = 0.5, h_n: float = 0.01) -> float:
    """Closed-form stationary std of the two-section filter with unit white input (docs/plant.md).

    y1_k = a y1_(k-1) + (1-a) w_k, y_k = a y_(k-1) + (1-a) y1_k: the impulse response of w -> y is
    (1-a)^2 (k+1) a^k, so var = (1-a)^4 sum (k+1)^2 a^(2k) = (1-a)^4 (1 + a^2) / (1 - a^2)^3.
    """
    a = math.exp(-h_n / tau_n)
    return math.sqrt((1 - a) ** 4 * (1 + a * a) / (1 - a * a) ** 3)


def noise_reach(runs: int = 4000, tf: float = 200.0, seed: int = 7, tau_n: float = 0.5, h_n: float = 0.01,
                rho_0: float = 2.0, rho_inf: float = 0.3, mu_rho: float = 0.1, channels: int = 6,
                batch: int = 1000) -> np.ndarray:
    """The largest max_channel |n(t)| / b(t) over [0, tf] of each of ``runs`` independent runs."""
    if runs < 1 or tf <= 0 or h_n <= 0 or tau_n <= 0:
        raise ValueError(f"noise_reach: need runs >= 1, tf > 0, h_n > 0, tau_n > 0 (got runs={runs}, tf={tf}, "
                         f"h_n={h_n}, tau_n={tau_n})")
    rng = np.random.default_rng(seed)
    a = math.exp(-h_n / tau_n)
    steps = int(round(tf / h_n))
    t = np.arange(steps) * h_n
    inv_b = 1.0 / ((rho_0 - rho_inf) * np.exp(-mu_rho * t) + rho_inf)
    out = []
    for start in range(0, runs, batch):
        n = min(batch, runs - start)
        y1, y, worst = np.zeros((n, channels)), np.zeros((n, channels)), np.zeros(n)
        for k in range(steps):  # n(t) = y_k on [k h_n, (k + 1) h_n): the grid points are its every value
            y1 = a * y1 + (1 - a) * rng.standard_normal((n, channels))
            y = a * y + (1 - a) * y1
            np.maximum(worst, np.abs(y).max(axis=1) * inv_b[k], out=worst)
        out.append(worst)
    return np.concatenate(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m study.noise_floor", description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=4000, help="independent noise draws (default 4000)")
    p.add_argument("--tf", type=float, default=200.0, help="run length in s (default 200, the paper's)")
    p.add_argument("--seed", type=int, default=7, help="seed of the draws (not the FMU's seed_noise)")
    args = p.parse_args(argv)
    try:
        worst = noise_reach(args.runs, args.tf, args.seed)
    except ValueError as exc:
        p.error(str(exc))
    print(f"the paper's sensor noise alone (std {stationary_std():.4f} per channel, 6 channels), {args.runs} runs "
          f"of {args.tf:g} s, against b(t) = 1.7 exp(-0.1 t) + 0.3:")
    for share in SHARES:
        print(f"  runs in which max |n(t)| / b(t) reaches {share:.1f}: {np.mean(worst >= share):.3f}")
    print(f"  median over runs of max |n(t)| / b(t): {np.median(worst):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
