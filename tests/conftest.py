"""Fixtures shared by the test modules (no test module imports another).

Support code that several test modules use lives in plain modules beside this file
(``numpy_closed_loop.py``: the numpy RexROV closed loop); this folder is put on ``sys.path`` here so
that they import the same way under every pytest import mode.
"""
from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

import pytest

TESTS_DIR = Path(__file__).resolve().parent
if str(TESTS_DIR) not in sys.path:
    sys.path.insert(0, str(TESTS_DIR))


@pytest.hookimpl(tryfirst=True)
def pytest_cmdline_main(config):
    """The default run in parallel (issue 25.9): with pytest-xdist installed (the test extra) and no
    ``-n`` given, one worker per core, each test file on one worker (``--dist loadfile``: a module's
    fixtures are built once). The timing tests (``-m timing``) always run serially, alone, as
    their marker says; ``-n 0`` or ``-p no:xdist`` runs everything serially."""
    if hasattr(config, "workerinput") or os.environ.get("PYTEST_XDIST_WORKER"):
        return  # a worker: never start workers of its own
    if not config.pluginmanager.hasplugin("xdist") or config.getoption("numprocesses", None) is not None:
        return
    marks = config.getoption("markexpr", "") or ""
    if "timing" in marks.replace("not timing", "") or getattr(config.option, "collectonly", False):
        return
    config.option.numprocesses = "auto"
    if getattr(config.option, "dist", "no") == "no":
        config.option.dist = "loadfile"


@pytest.fixture(scope="session")
def fmu2() -> Path:
    """The plant FMU (FMI 2.0), built from its C sources on first use (uvcosim.fmu_plant.build.ensure_fmu)."""
    from uvcosim.fmu_plant import build
    return Path(build.ensure_fmu(fmi_version=2))


@pytest.fixture(scope="session")
def fmu3() -> Path:
    """The plant FMU (FMI 3.0), built from its C sources on first use."""
    from uvcosim.fmu_plant import build
    return Path(build.ensure_fmu(fmi_version=3))


# A suite started in the background of a non-interactive shell (`cmd &`, nohup) inherits SIGINT
# ignored, and Python then installs no KeyboardInterrupt handler: every Ctrl-C test would see its
# interrupt vanish (and so would the children it starts). Start from Python's own default.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def _sigint_state() -> tuple[bool, bool] | None:
    """(blocked, ignored) of SIGINT for this process's main thread, from /proc (Linux), else None."""
    try:
        fields = dict(line.split(":", 1) for line in Path("/proc/self/status").read_text().splitlines() if ":" in line)
    except OSError:
        return None
    bit = 1 << (2 - 1)  # SIGINT = 2
    return bool(int(fields["SigBlk"], 16) & bit), bool(int(fields["SigIgn"], 16) & bit)


@pytest.fixture(autouse=True)
def _sigint_left_as_found():
    """A test that leaves SIGINT blocked or ignored fails: every later Ctrl-C test in the same worker
    (and every child it starts, which inherits both) would see its interrupt never arrive."""
    before = _sigint_state()
    yield
    after = _sigint_state()
    assert after == before, f"SIGINT (blocked, ignored) was {before} before this test and {after} after it"
