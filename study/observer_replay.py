"""Replay one slave of a recorded run offline: its recorded inputs in, other parameters, its outputs out.

Tuning an observer by re-running the loop costs a whole co-simulation per trial (38 s for 200 s of
the variant). An observer's estimate depends on the loop only through its inputs, the measured pose
and the thrust, and both are in the record; so a trial of other observer parameters on the same
inputs takes the observer's own time (about 30 s for 200 s at h = 1 ms in Python) and needs no plant,
law or master. What it cannot show is the loop's answer to a different estimate: the thrust stays the
recorded one. Use it to find where an estimate's error comes from and to sort candidates, then run the
loop on the few that are left (docs/realistic_loop.md, fifth round, did so).

The slave is rebuilt from the run's metadata (`.meta.json` beside each record: the slave's class,
the system file's parameters and the run's ``--set`` overrides, the step and the connections); its
inputs come from the columns of their sources, which must be recorded at every communication point
(``decimation = 1``). An input whose source is not recorded (in the shipped variant the observer's
thrust comes through ``thrust_to_observer``) is named with ``--input NAME=SLAVE.PORT``.

    python -m study.observer_replay RUN_DIR [--slave observer] [--set observer.accel_noise=[...]]
        [--input u=controller.u] [--compare x1_hat=plant.eta] [--after 30] [--stop T]
"""
from __future__ import annotations

import argparse
import importlib
import math
from pathlib import Path

import numpy as np

from cosim.slave import PythonSlave
from cosim.systemfile import module_allowed, parse_override
from study.metrics import MetricsError, Recording


class ReplayError(ValueError):
    """A run that cannot be replayed: the message names the file, slave, port or value."""


def _slave_class(meta: dict, slave: str):
    classes = meta.get("slaves") or {}
    if slave not in classes:
        raise ReplayError(f"the run has no slave {slave!r} (its slaves: {', '.join(sorted(classes)) or 'none recorded'})")
    target = classes[slave]
    if not isinstance(target, str) or target.count(":") != 1:
        raise ReplayError(f"slave {slave!r} is {target!r}, not a Python slave (package.module:Class): only Python "
                          f"slaves can be replayed")
    module, name = target.split(":")
    if not module_allowed(module, []):  # importing runs code: a crafted .meta.json names no module of its own
        raise ReplayError(f"slave {slave!r}: module {module!r} is not part of an installed package; the replay "
                          f"imports only those (docs/security.md)")
    try:
        cls = getattr(importlib.import_module(module), name, None)
    except ImportError as exc:
        raise ReplayError(f"slave {slave!r}: cannot import {module!r}: {exc}") from None
    if not (isinstance(cls, type) and issubclass(cls, PythonSlave)):
        raise ReplayError(f"slave {slave!r}: {target} is not a Python slave class (only Python slaves can be "
                          f"replayed)")
    return cls


def _parameters(meta: dict, slave: str, overrides) -> dict:
    params = dict((meta.get("parameters") or {}).get(slave, {}))
    for text in list(meta.get("overrides") or []) + list(overrides):
        try:
            target, var, value = parse_override(text)
        except ValueError as exc:
            raise ReplayError(f"--set {text!r}: {exc}") from None
        if target == slave:
            params[var] = value
    return params


def _sources(meta: dict, slave: str, inputs: dict[str, str]) -> dict[str, str]:
    found = {}
    for text in meta.get("connections") or []:
        source, _, target = (s.strip() for s in text.partition("->"))
        if target.startswith(slave + "."):
            found[target[len(slave) + 1:]] = source
    found.update(inputs)
    return found


def replay(run_dir, slave: str = "observer", overrides=(), inputs: dict[str, str] | None = None,
           stop: float | None = None) -> tuple[np.ndarray, dict[str, np.ndarray], dict]:
    """Re-run ``slave`` of the run in ``run_dir`` on its recorded inputs, with the run's parameters and then
    ``overrides`` ("slave.var=VALUE"). Returns (time [s], {output: array (N, size)}, the parameters used).
    Its outputs are taken at every communication point after the inputs of that point are set, as the
    master does; ``stop`` (s) ends the replay early."""
    try:
        rec = Recording.from_path(run_dir)
    except MetricsError as exc:
        raise ReplayError(str(exc)) from None
    table = rec.tables[0]  # the record with the most rows: every communication point if any is
    meta = table.meta
    if not meta:
        raise ReplayError(f"{table.path}: no .meta.json beside it; the replay needs the run's metadata")
    cls = _slave_class(meta, slave)
    params = _parameters(meta, slave, overrides)
    step = meta.get("step")
    if not (isinstance(step, (int, float)) and step > 0):
        raise ReplayError(f"{table.path}.meta.json: step = {step!r}: expected a positive number of seconds")
    if table.meta.get("decimation", 1) != 1:
        raise ReplayError(f"{table.path}: recorded every {table.meta['decimation']}th point; the replay needs a "
                          f"record of every communication point (decimation = 1)")
    try:
        obj = cls(slave, **params)
    except Exception as exc:  # the slave's own parameter check
        raise ReplayError(f"slave {slave!r} with parameters {params}: {exc}") from None
    sources = _sources(meta, slave, inputs or {})
    signals = {}
    for port in cls.INPUTS:
        source = sources.get(port.name)
        if source is None:
            raise ReplayError(f"input {slave}.{port.name} has no connection in the run; name its recorded source "
                              f"with --input {port.name}=SLAVE.PORT")
        data = table.signal(source)
        if data is None:
            raise ReplayError(f"input {slave}.{port.name}: its source {source} is not in {table.path.name} (recorded: "
                              f"{', '.join(sorted(table.signal_names()))}); name a recorded source with "
                              f"--input {port.name}=SLAVE.PORT")
        data = data.reshape(len(table.time), -1)
        if data.shape[1] != port.size:
            raise ReplayError(f"input {slave}.{port.name} has size {port.size}, its source {source} {data.shape[1]}")
        signals[port.name] = data
    n = len(table.time)
    if stop is not None:
        n = min(n, int(math.floor((stop - table.time[0]) / step + 1e-9)) + 1)
    try:
        obj.setup(float(table.time[0]))
    except Exception as exc:  # the slave's own checks of its parameters
        raise ReplayError(f"slave {slave!r} with parameters {params}: {exc}") from None
    out = {p.name: np.empty((n, p.size)) for p in cls.OUTPUTS}
    t = float(table.time[0])
    try:
        for k in range(n):
            t = float(table.time[0]) + k * step  # integer steps: the master's communication points
            for name, data in signals.items():
                obj.set_input(name, data[k])
            obj.update_outputs(t)
            for name, buf in out.items():
                buf[k] = obj.out[name]
            if k < n - 1:
                obj.do_step(t, step)
    except Exception as exc:
        raise ReplayError(f"slave {slave!r} failed in the replay at t = {t:.6g} s: {type(exc).__name__}: {exc}") from None
    return table.time[:n], out, params


def compare(run_dir, time: np.ndarray, out: dict[str, np.ndarray], output: str, reference: str,
            after: float = 30.0, slave: str = "observer") -> dict:
    """The replayed ``output`` against the recorded ``reference`` (for example x1_hat against plant.eta), per
    component after ``after`` s: rms and largest abs of the difference; with the recorded in-loop output beside
    it where the run recorded it (at its own points)."""
    rec = Recording.from_path(run_dir)
    if output not in out:
        raise ReplayError(f"--compare {output}={reference}: the slave has no output {output!r} (its outputs: "
                          f"{', '.join(out)})")
    ref = rec.tables[0].signal(reference)
    if ref is None:
        raise ReplayError(f"--compare {output}={reference}: {reference} is not recorded at every point")
    ref = ref.reshape(len(rec.tables[0].time), -1)[: len(time)]
    keep = time >= after
    if not keep.any():
        raise ReplayError(f"--after {after}: the replay ends at {time[-1]:g} s")
    diff = out[output][keep] - ref[keep]
    result = {"rms": np.sqrt(np.mean(diff ** 2, axis=0)).tolist(), "max": np.abs(diff).max(axis=0).tolist()}
    for table in rec.tables:  # the in-loop output, wherever it was recorded
        name = f"{table.meta.get('file', table.path.name)}"
        loop = table.signal(f"{slave}.{output}")
        if loop is None:
            continue
        idx = np.searchsorted(time, table.time)
        ok = (idx < len(time)) & (table.time >= after)
        ok[ok] &= np.isclose(time[idx[ok]], table.time[ok], atol=1e-9)
        loop = loop.reshape(len(table.time), -1)[ok]
        d_loop = loop - ref[idx[ok]]
        result["in_loop"] = {"file": name, "rms": np.sqrt(np.mean(d_loop ** 2, axis=0)).tolist(),
                             "max": np.abs(d_loop).max(axis=0).tolist(),
                             "replay_minus_loop_max": float(np.abs(out[output][idx[ok]] - loop).max())}
        break
    return result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m study.observer_replay", description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", help="a run's output directory (its records and their .meta.json)")
    p.add_argument("--slave", default="observer", help="the Python slave to replay (default observer)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SLAVE.VAR=VALUE",
                   help="a parameter of the replayed slave, after the run's own")
    p.add_argument("--input", dest="inputs", action="append", default=[], metavar="NAME=SLAVE.PORT",
                   help="the recorded source of an input (default: the run's connection)")
    p.add_argument("--compare", default="x1_hat=plant.eta", metavar="OUTPUT=SIGNAL",
                   help="output against a recorded signal (default x1_hat=plant.eta: the pose estimate's error)")
    p.add_argument("--after", type=float, default=30.0, help="compare from this time on, s (default 30)")
    p.add_argument("--stop", type=float, default=None, help="end the replay here, s")
    args = p.parse_args(argv)
    try:
        inputs = {}
        for text in args.inputs:
            name, sep, source = text.partition("=")
            if not sep or "." not in source:
                raise ReplayError(f"--input {text!r}: expected NAME=SLAVE.PORT")
            inputs[name.strip()] = source.strip()
        output, sep, reference = args.compare.partition("=")
        if not sep:
            raise ReplayError(f"--compare {args.compare!r}: expected OUTPUT=SIGNAL")
        time, out, params = replay(args.run_dir, args.slave, args.overrides, inputs, args.stop)
        result = compare(args.run_dir, time, out, output, reference, args.after, args.slave)
    except ReplayError as exc:
        print(f"error: {exc}")
        return 2
    fmt = lambda v: "[" + ", ".join(f"{x:.4f}" for x in v) + "]"  # noqa: E731
    print(f"{args.slave} replayed on {Path(args.run_dir)} ({len(time)} points to {time[-1]:g} s) with {params}")
    print(f"  {output} - {reference} after {args.after:g} s: rms {fmt(result['rms'])}, max {fmt(result['max'])}")
    if "in_loop" in result:
        loop = result["in_loop"]
        print(f"  in the run ({loop['file']}):{' ' * 6}rms {fmt(loop['rms'])}, max {fmt(loop['max'])}; "
              f"replay minus run at its points: {loop['replay_minus_loop_max']:.3g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
