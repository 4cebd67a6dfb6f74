"""valgrind: no leak and no invalid access over repeated instantiate/step/free cycles."""
from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import pytest

from fmu_plant.build import compiler, ensure_fmu, fmi_include_dir

# next to this file in the checkout (the driver is not installed with the package)
DRIVER = Path(__file__).resolve().parents[1] / "fmu_plant" / "tests" / "fmi2_driver.c"


@pytest.fixture(scope="module")
def driver_and_binary(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("valgrind")
    fmu = ensure_fmu(2)
    md = fmpy.read_model_description(str(fmu))
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(tmp / "fmu")
    binary = next((tmp / "fmu" / "binaries").rglob("RexROV.*"))
    exe = tmp / "fmi2_driver"
    subprocess.run([compiler(), "-std=c99", "-Wall", "-Wextra", "-Werror", "-g", f"-I{fmi_include_dir()}",
                    "-o", str(exe), str(DRIVER), "-ldl", "-lm"], check=True)
    return exe, binary, md.guid


def test_driver_passes_without_valgrind(driver_and_binary):
    exe, binary, guid = driver_and_binary
    proc = subprocess.run([str(exe), str(binary), guid, "20"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_no_leak_no_invalid_access_under_valgrind(driver_and_binary):
    exe, binary, guid = driver_and_binary
    proc = subprocess.run(["valgrind", "--error-exitcode=1", "--leak-check=full", "--errors-for-leak-kinds=all",
                           "--show-leak-kinds=all", str(exe), str(binary), guid, "5"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "ERROR SUMMARY: 0 errors" in proc.stderr
    assert "definitely lost: 0" in proc.stderr or "no leaks are possible" in proc.stderr
