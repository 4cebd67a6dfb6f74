"""The kernel's cheaper powers (``power`` and ``cube`` of controllers/native/uvcosim_native.c) against
the glibc ``pow`` they replace, on random and edge inputs: within 1e-15 relative (issue 29 item 1).

sig(x, a) = sign(x)|x|^a of the observer (9) and the controllers (29), (54), (55) with the paper's
exponents 1/2, 1/3 and 3/2, and the cubes of (51) and (54), are glibc ``pow`` calls; built with
-DUVCOSIM_CHEAP_POWERS (opt-in: the closed loop amplifies their rounding) they are sqrt(x), a cube
root of its own (root3), x sqrt(x) and x x x, whose roundings differ from pow's by about one unit
in the last place. A harness compiled here includes the kernel's source with that define, so the
very functions the opt-in build runs are evaluated next to ``pow`` on the same
inputs (docs/component_set.md, "Powers")."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from uvcosim.controllers.native_library import SOURCE_DIR

HARNESS = r"""
#include "uvcosim_native.c" /* the kernel itself: its static power() and cube() */
#include <stdio.h>
#include <stdlib.h>

/* argv: y (or "cube"), input file of doubles, output file: per x the pair pow(x, y), power(x, y) */
int main(int argc, char **argv)
{
    FILE *in, *out;
    double x, pair[2];
    const int is_cube = argc == 4 && argv[1][0] == 'c';
    const double y = is_cube ? 3.0 : atof(argv[1]);
    if (argc != 4 || !(in = fopen(argv[2], "rb")) || !(out = fopen(argv[3], "wb"))) return 2;
    while (fread(&x, sizeof(x), 1, in) == 1) {
        pair[0] = pow(x, y);
        pair[1] = is_cube ? cube(x) : power(x, y);
        if (fwrite(pair, sizeof(pair), 1, out) != 1) return 3;
    }
    fclose(in);
    return fclose(out) != 0;
}
"""

N_RANDOM = 1_000_000
TOLERANCE = 1e-15


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    if not sys.platform.startswith("linux"):
        pytest.skip("the harness compares against glibc's pow")
    from uvcosim.fmi_layer.toolchain import compiler
    work = tmp_path_factory.mktemp("powers")
    (work / "harness.c").write_text(HARNESS)
    exe = work / "harness"
    # the FMUs' flags (fmi_layer/build.py: -O3; the kernel's -ffp-contract=off)
    subprocess.run([compiler(), "-std=c99", "-O3", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror",
                    "-Wno-unused-function", "-DUVCOSIM_CHEAP_POWERS", f"-I{SOURCE_DIR}", "-o", str(exe), str(work / "harness.c"), "-lm"],
                   check=True, capture_output=True, text=True)
    return exe, work


def edge_inputs() -> np.ndarray:
    tiny = np.nextafter(0.0, 1.0)
    points = [0.0, tiny, 1e-320, 2.2250738585072014e-308, 1e-300, 2.0 ** -1000, 1e-250, 1e-200, 1e-150, 1e-100,
              1e-50, 1e-16, 1e-8, 1e-3, 0.1, 0.5, 1.0, 2.0, 3.0, 7.999999, 8.0, 10.0, 1e3, 1e8, 1e50, 1e100,
              1e150, 1e200, 2.0 ** 1000, 1e300, 1.7976931348623157e308, np.inf, np.nan]
    near = [np.nextafter(p, d) for p in points if np.isfinite(p) and p > 0 for d in (0.0, np.inf)]
    powers_of_two = [2.0 ** k for k in range(-1074, 1024, 7)]
    return np.array(points + near + powers_of_two, dtype=float)


def random_inputs(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    log_uniform = 10.0 ** rng.uniform(-320.0, 308.0, N_RANDOM // 2)  # every exponent
    small = rng.uniform(0.0, 10.0, N_RANDOM // 4)  # what |Delta1|, |e1|, z / g are in a run
    near_one = 1.0 + rng.uniform(-1e-3, 1e-3, N_RANDOM // 4)
    return np.concatenate([log_uniform, small, near_one])


def evaluate(harness, y: str, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    exe, work = harness
    x.astype("<f8").tofile(work / f"in{y}")
    subprocess.run([str(exe), y, str(work / f"in{y}"), str(work / f"out{y}")], check=True)
    pairs = np.fromfile(work / f"out{y}", dtype="<f8").reshape(-1, 2)
    assert len(pairs) == len(x)
    return pairs[:, 0], pairs[:, 1]


def relative_difference(old: np.ndarray, new: np.ndarray) -> np.ndarray:
    """|new - old| / |old| where both are finite and old != 0; 0 where they are equal (inf, 0)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.where(old == new, 0.0, np.abs(new - old) / np.abs(old))
    return rel


@pytest.mark.parametrize("y", ["0.5", repr(1.0 / 3.0), "1.5", "3.0", "cube"])
def test_each_cheaper_power_is_within_1e_15_of_pow(harness, y):
    x = np.concatenate([edge_inputs(), random_inputs(29)])
    if y == "cube":  # any sign: base of (51) may be negative in principle
        x = np.concatenate([x, -x])
    old, new = evaluate(harness, y, x)
    assert np.array_equal(np.isnan(old), np.isnan(new)), "NaN where pow gives a number, or the reverse"
    assert np.array_equal(np.isinf(old), np.isinf(new)) and np.array_equal(old[np.isinf(old)], new[np.isinf(new)])
    assert np.array_equal(old == 0.0, new == 0.0), "a zero where pow is not zero, or the reverse"
    rel = relative_difference(old, new)
    finite = np.isfinite(old)
    worst = int(np.argmax(np.where(finite, rel, 0.0)))
    assert rel[finite].max() <= TOLERANCE, (f"y = {y}: x = {x[worst]!r}: pow {old[worst]!r}, new {new[worst]!r}, "
                                            f"relative {rel[worst]:.3g}")
    # about one unit in the last place at most (2^-52 = 2.2e-16), and usually none
    assert rel[finite].max() <= 2.3e-16
    assert np.mean(rel[finite] > 0) < 0.5


def test_other_exponents_are_pow_itself(harness):
    x = np.concatenate([edge_inputs(), random_inputs(7)[:100_000]])
    for y in ("0.25", "2.0", "0.7", repr(1.0 / 3.0 + 1e-16), "1.5000000000000002"):
        old, new = evaluate(harness, y, x)
        assert np.array_equal(old, new, equal_nan=True), y
