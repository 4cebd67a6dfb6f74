"""The navigation EKF's C kernel on its own: built warning-free (-Wall -Wextra -Werror at -O0 to -O3) from
controllers/native, driven over 3 s of the navigation suite's timing (tests/c/navigation_kernel_drive.c), and run
under valgrind's memcheck where valgrind is installed (no error, no leak)."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from uvcosim.controllers.navigation_ekf import NavigationEKF

ROOT = Path(__file__).resolve().parents[1]
KERNEL = ROOT / "controllers" / "native"
DRIVE = ROOT / "tests" / "c" / "navigation_kernel_drive.c"


def _raw(tmp_path) -> Path:
    s = NavigationEKF("o", backend="python", correction_time=0.5)
    s.setup(0.0)
    p = s.p
    raw = np.concatenate([s._model, s._B.ravel(), s._T1, np.asarray(p["noise_rms"], float), np.asarray(p["fix_noise"], float),
                          np.asarray(p["accel_noise"], float),
                          [p["noise_tau"], p["current_walk"], p["bias_walk"], p["min_fix_interval"], p["cov_period"],
                           p["history"], p["correction_time"], p["initial_velocity_std"], p["initial_current_std"]]])
    assert raw.size == 209  # UVN_NAV_RAW_SIZE
    path = tmp_path / "raw.bin"
    raw.astype(float).tofile(path)
    return path


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    out = {}
    for level in ("-O0", "-O1", "-O2", "-O3"):
        exe = tmp_path_factory.mktemp("drive") / f"drive{level}"
        proc = subprocess.run([cc, "-std=c99", "-g", level, "-Wall", "-Wextra", "-Werror", "-ffp-contract=off",
                               f"-I{KERNEL}", str(DRIVE), str(KERNEL / "uvcosim_navigation.c"), "-lm", "-o", str(exe)],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, f"{level}: {proc.stderr}"
        out[level] = exe
    return out


def test_the_kernel_builds_warning_free_and_takes_every_fix(built, tmp_path):
    raw = _raw(tmp_path)
    for level, exe in built.items():
        proc = subprocess.run([str(exe), str(raw)], capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, (level, proc.stdout, proc.stderr)
        assert proc.stdout.split()[:2] == ["fixes", "390"], proc.stdout  # 2 x 2 + 29 + 2 x 149 + 59 (see the drive)


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_the_kernel_is_clean_under_valgrind(built, tmp_path):
    proc = subprocess.run(["valgrind", "--error-exitcode=9", "--leak-check=full", "--errors-for-leak-kinds=all", "-q",
                           str(built["-O1"]), str(_raw(tmp_path))], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.startswith("fixes 390")
