"""Drive a controller-side FMU and its Python slave side by side on the same inputs (tests, scripts).

    fmu, py = open_pair("NussbaumObserver", fmi_version=2)
    out_fmu, out_py = run_open_loop(fmu, py, inputs, t0=0.0, h=0.001)

Both go through the master's slave protocol (uvcosim.cosim.slaves.fmu.FmuSlave over fmpy, and the Python
slave class), in the order the master uses: set the inputs of t_k, read the outputs, do_step.
"""
from __future__ import annotations

import importlib

import numpy as np

from uvcosim.cosim.slaves.fmu import FmuSlave

H = 0.001  # the communication step of the comparisons (s)
_PERIOD = np.array([0.1, 0.1, 0.05, 0.02, 0.02, 0.05])  # eta_meas_time's sensor: short periods, so that 300 steps
_LATENCY = np.array([0.1, 0.1, 0.05, 0.02, 0.02, 0.05])  # see fixes on every channel, each late


def python_slave(model_name: str, name: str = "slave", **parameters):
    """The Python slave of a controller-side FMU model (backend as given, default 'auto')."""
    from uvcosim.fmu_controllers.build import model_of
    module, cls = model_of(model_name).slave.split(":")
    return getattr(importlib.import_module(module), cls)(name, **parameters)


def open_pair(model_name: str, fmi_version: int = 2, parameters: dict | None = None, backend: str = "auto",
              t0: float = 0.0):
    """(FmuSlave, Python slave), both set up at t0 with the same parameters."""
    from uvcosim.fmu_controllers.build import ensure_fmu
    parameters = dict(parameters or {})
    fmu = FmuSlave("slave", ensure_fmu(model_name, fmi_version))
    py_params = dict(parameters)
    if any(p.name == "backend" for p in python_slave(model_name).PARAMETERS):
        py_params["backend"] = backend
    py = python_slave(model_name, **py_params)
    for name, value in parameters.items():
        fmu.set_parameter(name, value)
    fmu.setup(t0)
    py.setup(t0)
    return fmu, py


def run_open_loop(fmu, py, inputs: dict[str, np.ndarray], t0: float, h: float, n_steps: int):
    """Feed both slaves the inputs (name -> (n_steps + 1, size) arrays, row k at t0 + k h) and
    return ({output: (n_steps + 1, size)} of the FMU, the same of the Python slave)."""
    outputs = list(py.ports_of("output"))
    res = [{o: np.zeros((n_steps + 1, py.ports[o].size)) for o in outputs} for _ in range(2)]
    for k in range(n_steps + 1):
        t = t0 + k * h
        for slave, out in zip((fmu, py), res):
            for name, values in inputs.items():
                slave.set_input(name, values[k])
            slave.update_outputs(t)
            for o in outputs:
                out[o][k] = slave.get_output(o)
            if k < n_steps:
                slave.do_step(t, h)
    return res


def recorded_inputs(model_name: str, n: int, seed: int = 3) -> dict[str, np.ndarray]:
    """Inputs for n + 1 points as a loop would give them: smooth poses, noisy forces and estimates
    (name -> (n + 1, size), row k at k H), for the inputs of the controller-side FMU ``model_name``."""
    from uvcosim.fmu_controllers.build import model_of, slave_class
    rng = np.random.default_rng(seed)
    t = np.arange(n + 1) * H
    eta = np.stack([(0.5 + 0.1 * i) * np.sin(0.7 * t + i) for i in range(6)], axis=1)
    eta[:, :3] += [1.0, 1.0, -1.0]
    x_d = eta * 0.8 + 0.3
    table = {"eta_meas": eta, "u": rng.normal(0.0, 800.0, (n + 1, 8)), "F_hat": rng.normal(0.0, 0.05, (n + 1, 6)),
             "x1_hat": eta + rng.normal(0.0, 0.01, (n + 1, 6)), "x2_hat": rng.normal(0.0, 0.4, (n + 1, 6)),
             "x_d": x_d, "x_d_dot": rng.normal(0.0, 0.2, (n + 1, 6)), "nu_hat": rng.normal(0.0, 0.3, (n + 1, 6)),
             # the time of the sample each channel holds (the navigation EKF's): sampled every period, held latency
             "eta_meas_time": np.maximum(np.floor((t[:, None] - _LATENCY) / _PERIOD + 1e-9) * _PERIOD, 0.0)}
    inputs = {p.name: table[p.name] for p in slave_class(model_of(model_name)).INPUTS}
    # row 0 at the default parameters' initial operating point, which both take at t0 (issue 24)
    for name, value in start_inputs(model_name).items():
        inputs[name][0] = value
    return inputs


def start_inputs(model_name: str) -> dict[str, np.ndarray]:
    """The inputs that the FMU ``model_name`` and its Python slave take at t0 with default parameters
    (the initial operating point, issue 24): name -> values."""
    from uvcosim.controllers.slave_parameters import SCENARIO_ETA0
    if model_name == "ProposedDigitalController":  # one FMU; its observer starts at observer.x1_hat0
        return {"eta_meas": np.array(SCENARIO_ETA0)}
    slave = python_slave(model_name)
    return {name: np.broadcast_to(np.asarray(v, dtype=float), (slave.ports[name].size,)).copy()
            for name, v in slave.operating_point().items()}


def start_from_inputs(slave):
    """Let the Python ``slave`` start from the inputs a unit test sets at its first point, not from its
    parameters' initial operating point (issue 24): for tests of a kernel's equations at arbitrary
    inputs. Returns the slave."""
    slave.operating_point = dict  # no inputs replaced: {} (the instance attribute shadows the method)
    return slave
