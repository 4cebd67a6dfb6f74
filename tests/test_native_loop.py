"""The native loop (issue 29.2; uvcosim.cosim.algorithm.fixed_step, "The native loop"): the steps of an
all-FMU system run in C, with the Python loop's results bit for bit, its failure messages, and the
choice said in the run's result and metadata.

Real FMUs built from C (the shipped loops), real record files; each run is compared with the same
system run by the Python loop (``native=False`` / ``UVCOSIM_NATIVE_LOOP=0``).
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from uvcosim.cosim.algorithm.fixed_step import NATIVE_LOOP, FixedStepAlgorithm
from uvcosim.cosim.formats.system_file import load_system
from uvcosim.cosim.recording.memory import MemoryRecorder
from uvcosim.cosim.slaves import fastcall
from uvcosim.cosim.system.registry import system_path

pytestmark = pytest.mark.skipif(fastcall.module() is None, reason="no C compiler or Python headers: no fastcall")

NOISE = {"plant.noise_enabled": True, "plant.seed_noise": 5}


def run(system: str, native, stop_time=1.0, overrides=NOISE, observers=(), exchange=None, step=None):
    loaded = load_system(system_path(system) if str(system).startswith("builtin:") else system, stop_time=stop_time, overrides=overrides, step=step,
                         exchange=exchange).prepare()
    s = loaded.settings
    rec = MemoryRecorder(loaded.system)  # every output and input of every slave, every point
    algorithm = FixedStepAlgorithm(loaded.system, s.step, s.start, n_steps=s.n_steps, exchange=s.exchange,
                                   observers=[rec, *observers], native=native)
    return algorithm.run(), rec


@pytest.mark.parametrize("system", ["builtin:proposed-fmu", "builtin:backstepping-fmu", "builtin:conventional-fmu",
                                    "builtin:proposed-digital-fmu"])
def test_the_four_fmu_loops_give_the_python_loops_records_bit_for_bit(system):
    python, rows_python = run(system, False)
    native, rows_native = run(system, None)
    assert python.ok and native.ok, (python.message, native.message)
    assert native.loop == NATIVE_LOOP
    assert python.loop.startswith("python: the native loop is switched off")
    assert rows_native.rows.shape == rows_python.rows.shape == (1001, 1 + len(rows_python.columns))
    assert np.array_equal(rows_native.rows, rows_python.rows)  # bit for bit, every column, every point
    assert (native.steps_completed, native.last_time) == (python.steps_completed, python.last_time)


def test_the_fmi3_loop_gives_the_python_loops_records_bit_for_bit(tmp_path, fmu3):
    """The proposed loop with every FMU in its FMI 3.0 build (fmi3GetFloat64, fmi3SetFloat64, fmi3DoStep
    with its flags through the native loop)."""
    from uvcosim.fmu_controllers.build import ensure_fmu
    text = Path(system_path("builtin:proposed-fmu")).read_text().replace('"builtin:RexROV"', repr(str(fmu3)))
    for model in ("ReferenceTrajectory", "NussbaumObserver", "RegionTrackingController"):
        text = text.replace(f'"builtin:{model}"', repr(str(ensure_fmu(model, 3))))
    assert "fmu = \"builtin:" not in text
    system = tmp_path / "proposed-fmi3.toml"
    system.write_text(text)
    python, a = run(system, False, 0.5)
    native, b = run(system, None, 0.5)
    assert python.ok and native.ok and native.loop == NATIVE_LOOP
    assert {s.fmi_version for s in load_system(system).system.slaves.values()} == {3}
    assert np.array_equal(a.rows, b.rows) and a.rows.shape[0] == 501


def test_jacobi_gives_the_python_loops_records_bit_for_bit():
    python, a = run("builtin:proposed-fmu", False, 0.3, exchange="jacobi")
    native, b = run("builtin:proposed-fmu", None, 0.3, exchange="jacobi")
    assert python.ok and native.ok and native.loop == NATIVE_LOOP
    assert np.array_equal(a.rows, b.rows)


@pytest.mark.parametrize("record_format", ["npy", "csv"])
def test_the_monitored_loop_records_files_and_monitor_metadata_as_the_python_loop(tmp_path, monkeypatch, record_format):
    """The campaigns' system (run monitor with its C kernel, two record blocks): the files (4001 rows:
    the C loop hands two full row blocks to the recorder's writer on the way), the monitor's counts and
    first occurrences (the start-up transient ends at 1 s, inside the run: that step runs in Python)
    are the Python loop's."""
    from uvcosim.cosim.cli.run import run_system_file
    from uvcosim.study.fmu_twins import fmu_loop_for
    system = fmu_loop_for("proposed")
    outputs = {}
    for flag in ("0", "1"):
        monkeypatch.setenv("UVCOSIM_NATIVE_LOOP", flag)
        out = tmp_path / flag
        with pytest.warns(Warning):  # the monitor's thrust warnings
            result = run_system_file(system, out, overrides={**NOISE, "plant.seed_current": 3}, stop_time=4.0,
                                     record_format=record_format)
        assert result.ok, result.message
        outputs[flag] = out
    for name in (f"fast.{record_format}", f"slow.{record_format}"):
        assert (outputs["0"] / name).read_bytes() == (outputs["1"] / name).read_bytes()
    rows = np.load(outputs["1"] / "fast.npy") if record_format == "npy" else \
        np.loadtxt(outputs["1"] / "fast.csv", delimiter=",", skiprows=1)
    assert rows.shape[0] == 4001 and np.array_equal(rows[:, 0], np.arange(4001) * 1e-3)
    meta = {flag: json.loads((outputs[flag] / f"fast.{record_format}.meta.json").read_text()) for flag in outputs}
    assert meta["1"]["loop"] == NATIVE_LOOP
    assert meta["0"]["loop"] == "python: the native loop is switched off (UVCOSIM_NATIVE_LOOP=0)"
    assert meta["0"]["fmus"]["monitor"] == meta["1"]["fmus"]["monitor"]
    assert meta["1"]["fmus"]["monitor"]["points"] == 4001


@pytest.mark.filterwarnings("ignore::Warning")
def test_a_system_with_a_python_slave_runs_the_python_loop_and_says_why():
    result, _ = run("builtin:proposed", None, 0.05)
    assert result.ok
    assert result.loop.startswith("python: slave '") and "has no native exchange" in result.loop


def test_a_failing_dostep_is_reported_as_by_the_python_loop():
    """The plant refuses a step that needs too many RK4 sub-steps: the same slave, time and message."""
    kwargs = {"stop_time": 40.0, "step": 20.0, "overrides": {"plant.solver_step": 1e-6}}
    python, _ = run("builtin:proposed-fmu", False, **kwargs)
    native, _ = run("builtin:proposed-fmu", None, **kwargs)
    assert native.loop == NATIVE_LOOP
    assert native.status == python.status == "failed"
    assert native.failed_slave == python.failed_slave == "plant"
    assert native.message == python.message and "fmi2DoStep returned error" in native.message
    assert (native.steps_completed, native.last_time, native.failure_time) == \
        (python.steps_completed, python.last_time, python.failure_time) == (0, 0.0, 0.0)


class Raises:
    """An observer (called back from C) that raises ``exc`` at point ``at``."""

    def __init__(self, at: int, exc: BaseException):
        self.at, self.exc = at, exc

    def observe(self, k, t):
        if k == self.at:
            raise self.exc


@pytest.mark.parametrize("exc", [ValueError("bad row"), KeyboardInterrupt()])
def test_an_observer_that_raises_stops_the_run_where_the_python_loop_stops(exc):
    python, a = run("builtin:proposed-fmu", False, 0.2, observers=[Raises(57, exc)])
    native, b = run("builtin:proposed-fmu", None, 0.2, observers=[Raises(57, exc)])
    assert native.loop == NATIVE_LOOP
    assert native.status == python.status == ("interrupted" if isinstance(exc, KeyboardInterrupt) else "failed")
    assert native.message == python.message
    assert (native.steps_completed, native.last_time, native.failure_time) == \
        (python.steps_completed, python.last_time, python.failure_time)
    assert np.array_equal(a.rows, b.rows) and len(a.rows) == 58  # the recorder observed point 57 before


def test_dask_local_cluster_workers_run_without_the_profiler():
    """The campaign's Dask workers (issue 29.3): no 10 ms profiler, a 1 s event-loop tick and memory
    monitor, glibc's own trim threshold and one malloc arena (study/campaign_run.py, DASK_WORKER_CONFIG),
    as the worker processes themselves report."""
    pytest.importorskip("distributed", reason="dask's distributed is not installed (pip install '.[dask]')")
    from uvcosim.study.campaign_run import DASK_WORKER_CONFIG, DaskExecutor

    def worker_config():
        import os

        import dask
        return ({key: dask.config.get(key) for key in DASK_WORKER_CONFIG},
                (os.environ.get("MALLOC_TRIM_THRESHOLD_"), os.environ.get("MALLOC_ARENA_MAX")))

    executor = DaskExecutor(None, 1)
    try:
        ((seen, trim),) = executor.client.run(worker_config).values()
    finally:
        executor.close()
    assert seen == DASK_WORKER_CONFIG
    # not Dask's trim threshold of 65536, and one arena: the allocator of the local pool's worker
    assert trim == (os.environ.get("MALLOC_TRIM_THRESHOLD_"), os.environ.get("MALLOC_ARENA_MAX", "1"))
    assert seen["distributed.worker.profile.enabled"] is False


def test_a_subclass_that_overrides_a_per_step_method_keeps_the_python_loop(monkeypatch):
    """An FmuSlave subclass whose set_input does more than the FMU call is never bypassed by C."""
    from uvcosim.cosim.slaves.fmu import FmuSlave
    calls = []

    class Counting(FmuSlave):
        def set_input(self, name, value):
            calls.append(name)
            super().set_input(name, value)

    loaded = load_system(system_path("builtin:proposed-fmu"), stop_time=0.01).prepare()
    plant = loaded.system.slaves["plant"]
    monkeypatch.setattr(plant, "__class__", Counting)
    s = loaded.settings
    result = FixedStepAlgorithm(loaded.system, s.step, s.start, n_steps=s.n_steps).run()
    assert result.ok and result.loop == "python: slave 'plant' (Counting) has no native exchange"
    assert calls.count("u") == 11  # every point's input, through the subclass


@pytest.fixture(scope="module")
def test_fmus(tmp_path_factory):
    """The type-test FMUs of tests/fmus (built from C): String outputs, and stop_at, which ends the run."""
    sys.path.insert(0, str(Path(__file__).resolve().parent / "fmus"))
    from build_test_fmu import build
    out = tmp_path_factory.mktemp("native_loop_fmus")
    return {name: build(name, out) for name in ("Types2", "Types3")}


@pytest.mark.parametrize("name, port, step, stop_at, last", [("Types3", "f64", 0.1, 0.55, 0.6),
                                                              ("Types2", "r", 0.25, 0.5, 0.5)])
def test_an_fmu_that_ends_the_run_ends_it_where_the_python_loop_does(test_fmus, tmp_path, name, port, step, stop_at,
                                                                     last):
    """FMI 3 terminateSimulation and FMI 2 discard + fmi2Terminated from a doStep made in C; the FMUs'
    String outputs are read back in Python at every point (a callback of the native loop)."""
    system = tmp_path / f"{name}.toml"
    system.write_text(f'connections = ["a.{port}_out -> a.{port}_in"]\n[simulation]\nstep = {step}\nstop = 2.0\n'
                      f'[slaves.a]\nfmu = {str(test_fmus[name])!r}\n[slaves.a.parameters]\nstop_at = {stop_at}\n')
    results = {}
    for native in (False, None):
        loaded = load_system(system).prepare()
        s = loaded.settings
        rec = MemoryRecorder(loaded.system, [f"a.{port}_out"])
        texts = []

        class Strings:  # what update_outputs read from the String output at each point
            def observe(self, k, t, slave=loaded.system.slaves["a"]):
                texts.append(list(slave.get_output("s_out")))
        algorithm = FixedStepAlgorithm(loaded.system, s.step, s.start, n_steps=s.n_steps, observers=[rec, Strings()],
                                       native=native)
        results[native] = (algorithm.run(), rec.rows.copy(), texts)
    (python, a, ta), (native, b, tb) = results[False], results[None]
    assert native.loop == NATIVE_LOOP
    assert native.status == python.status == "completed"
    assert native.ended_by == python.ended_by == "a" and native.ended_at == python.ended_at == pytest.approx(last)
    assert native.message == python.message and "asked to end the simulation" in native.message
    assert (native.steps_completed, native.last_time) == (python.steps_completed, python.last_time)
    assert np.array_equal(a, b) and a[-1, 0] == pytest.approx(last)
    assert ta == tb and len(ta) == len(a) and ta[0] != ta[-1]


def test_a_failing_get_in_c_is_reported_as_by_the_python_loop():
    """A reference path of amplitude 1e300 makes the controller's thrust overflow at the first step:
    its fmi2GetReal returns error at t = 1 ms, in the C loop; the same slave, time and message (the
    FMU's log included) as the Python loop's."""
    overrides = {"trajectory.path": "sines", "trajectory.amplitude": [1e300] + [0.0] * 23,
                 "trajectory.omega": [2.0] + [0.0] * 23, "trajectory.phase": [1.5707963267948966] + [0.0] * 23}
    python, _ = run("builtin:proposed-fmu", False, 0.1, overrides=overrides)
    native, _ = run("builtin:proposed-fmu", None, 0.1, overrides=overrides)
    assert native.loop == NATIVE_LOOP
    assert native.status == python.status == "failed"
    assert native.failed_slave == python.failed_slave == "controller"
    assert native.message == python.message and "fmi2GetReal returned error" in native.message
    assert "is not finite at t = 0.001 s" in native.message
    assert (native.steps_completed, native.last_time, native.failure_time) == \
        (python.steps_completed, python.last_time, python.failure_time) == (1, 0.0, 0.001)
