"""uvcosim run / inspect and run_system_file on a toy system with a closed form."""
import json
from math import comb
from pathlib import Path

import numpy as np
import pytest

from cosim.run_cli import inspect_main, run_main, run_system_file

CHAIN = Path(__file__).parent / "systems" / "chain.toml"


def read_csv(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def test_run_system_file_closed_forms_in_every_record_block(tmp_path):
    result = run_system_file(CHAIN, tmp_path)
    assert result.ok and result.steps_completed == 20 and result.last_time == 10.0
    header, data = read_csv(tmp_path / "all.csv")
    col = {name: data[:, i] for i, name in enumerate(header)}
    k = np.arange(21)
    assert np.array_equal(col["time"], 0.5 * k)
    assert np.array_equal(col["acc1.y"], 3.0 * k)
    assert np.array_equal(col["gain.y"], 6.0 * k)
    assert np.array_equal(col["acc2.y"], [6.0 * comb(int(i), 2) for i in k])
    assert np.array_equal(col["acc_fb.y"], 0.5 ** k)
    header, slow = read_csv(tmp_path / "slow.csv")
    assert header == ["time", "acc2.y", "acc_fb.y"]
    assert np.array_equal(slow[:, 0], [0.0, 2.0, 4.0, 6.0, 8.0, 10.0])
    assert np.array_equal(slow[:, 1], [6.0 * comb(int(i), 2) for i in range(0, 21, 4)])
    import scipy.io
    mat = scipy.io.loadmat(tmp_path / "fast.mat")
    assert np.array_equal(mat["data"].ravel(), 6.0 * k)
    meta = json.loads((tmp_path / "slow.csv.meta.json").read_text())
    import hashlib
    assert meta["system_sha256"] == hashlib.sha256(CHAIN.read_bytes()).hexdigest()
    assert meta["decimation"] == 4 and meta["completed"] is True


def test_cli_overrides_step_stop_and_parameters(tmp_path, capsys):
    out = tmp_path / "o"
    code = run_main([str(CHAIN), "--stop-time", "3", "--step", "0.25", "--set", "c.value=1.5",
                     "--set", "fb.k=-0.25", "--output-dir", str(out)])
    assert code == 0, capsys.readouterr().err
    header, data = read_csv(out / "all.csv")
    col = {name: data[:, i] for i, name in enumerate(header)}
    k = np.arange(13)
    assert np.array_equal(col["time"], 0.25 * k)
    assert np.array_equal(col["acc1.y"], 1.5 * k)
    assert np.array_equal(col["acc_fb.y"], 0.75 ** k)
    assert "completed 12 steps" in capsys.readouterr().err


def test_cli_failure_exit_1_with_partial_results(tmp_path, capsys):
    system = tmp_path / "fail.toml"
    system.write_text('connections = ["clock.y -> bad.u"]\n[simulation]\nstep = 0.1\nstop = 10.0\n'
                      '[slaves.clock]\npython = "cosim.toy_slaves:Clock"\n'
                      '[slaves.bad]\npython = "cosim.toy_slaves:FailAt"\nparameters = { fail_time = 0.25 }\n')
    out = tmp_path / "o"
    assert run_main([str(system), "-o", str(out), "--plot"]) == 1
    err = capsys.readouterr().err
    assert "error: slave 'bad' at t = 0.3 s: RuntimeError: deliberate failure in do_step" in err
    _, data = read_csv(out / "results.csv")
    assert np.array_equal(data[:, 0], [0.0, 0.1, 0.2, 0.30000000000000004])
    assert (out / "results.png").stat().st_size > 1000
    assert json.loads((out / "results.csv.meta.json").read_text())["completed"] is False


def test_cli_ctrl_c_exit_130(tmp_path, capsys):
    system = tmp_path / "int.toml"
    system.write_text('[simulation]\nstep = 0.1\nstop = 10.0\n'
                      '[slaves.user]\npython = "cosim.toy_slaves:Interrupt"\nparameters = { at_time = 0.2 }\n')
    assert run_main([str(system), "-o", str(tmp_path / "o")]) == 130
    assert "interrupted by the user (Ctrl-C) at t = 0.2 s" in capsys.readouterr().err
    _, data = read_csv(tmp_path / "o" / "results.csv")
    assert data.shape[0] == 3


def test_default_output_dir_is_results_stem(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert run_main([str(CHAIN), "--stop-time", "1"]) == 0
    assert (tmp_path / "results" / "chain" / "all.csv").is_file()


def test_inspect_system_lists_order_ports_and_connections(capsys):
    assert inspect_main([str(CHAIN)]) == 0
    out = capsys.readouterr().out
    assert "evaluation order: c -> acc1 -> gain -> acc2 -> acc_fb -> fb" in out
    assert "acc1.y -> gain.u" in out and "depends on u" in out and "state only" in out


def test_inspect_bad_target(capsys):
    assert inspect_main(["missing.fmu"]) == 64
    assert "does not exist" in capsys.readouterr().err


def test_progress_bar_draws_only_after_the_delay():
    import io

    from cosim.algorithm import FixedStepAlgorithm
    from cosim.run_cli import ProgressBar
    from cosim.system import System
    from cosim.toy_slaves import Clock
    s = System()
    s.add(Clock("c"))
    quiet, eager = io.StringIO(), io.StringIO()
    FixedStepAlgorithm(s, 0.001, n_steps=3000, hooks=[ProgressBar(quiet, delay=60.0),
                                                      ProgressBar(eager, delay=0.0, every=1, interval=0.0)]).run()
    assert quiet.getvalue() == ""
    assert "%" in eager.getvalue() and eager.getvalue().endswith("\n")


def test_real_sigint_stops_the_run_cleanly(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time
    system = tmp_path / "long.toml"
    system.write_text('connections = ["c.y -> acc.u"]\n[simulation]\nstep = 0.001\nstop = 100000.0\n'
                      '[slaves.c]\npython = "cosim.toy_slaves:Constant"\nparameters = { value = 1.0 }\n'
                      '[slaves.acc]\npython = "cosim.toy_slaves:Accumulator"\n')
    out = tmp_path / "o"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).parents[1]) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", str(system), "-o", str(out)],
                            stderr=subprocess.PIPE, text=True, env=env)
    csv = out / "results.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not csv.exists() or csv.stat().st_size < 100_000):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted by the user (Ctrl-C)" in err
    meta = json.loads((out / "results.csv.meta.json").read_text())
    assert meta["completed"] is False and meta["status"] == "interrupted"
    _, data = read_csv(csv)
    assert data.shape[0] == meta["rows"] > 1000
    assert np.array_equal(data[:, 2], np.arange(data.shape[0], dtype=float))  # acc.y = k: no row lost
