"""FMI4j (a JVM importer of FMUs) for the tests that run our FMUs in it: its classpath, resolved
by Maven in offline mode from the local repository (a test run never downloads), or a skip that
says why (java or Maven missing, FMI4j not fetched yet)."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

FMI4J_DIR = Path(__file__).resolve().parent / "interop" / "fmi4j"


def fmi4j_classpath(tmp_path: Path) -> str:
    """The classpath of FMI4j (tests/interop/fmi4j/pom.xml), or pytest.skip with the reason."""
    if shutil.which("java") is None or shutil.which("mvn") is None:
        pytest.skip("java or Maven (mvn) is not installed")
    out = tmp_path / "classpath.txt"
    proc = subprocess.run(["mvn", "-o", "-q", "-B", "-f", str(FMI4J_DIR / "pom.xml"), "dependency:build-classpath",
                           f"-Dmdep.outputFile={out}"], capture_output=True, text=True, timeout=300, check=False)
    if proc.returncode != 0 or not out.is_file():
        pytest.skip("FMI4j is not in the local Maven repository (offline); fetch it once with "
                    f"mvn -f {FMI4J_DIR / 'pom.xml'} dependency:resolve")
    return out.read_text().strip()
