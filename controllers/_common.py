"""Pieces shared by the observer and controller slaves: vehicle parameters, sub-stepping, checks, RK4."""
from __future__ import annotations

import math

import numpy as np

from cosim.slave import Parameter

from .vehicle import VehicleModel, load_vehicle


def vehicle_parameters():
    """The two parameters of every slave that needs M and B (issue point 2)."""
    return [Parameter("vehicle", "", description="vehicle file (JSON like fmu_plant/rexrov.json); empty: the project's RexROV file"),
            Parameter("model", "truth", description="'truth' (the file's full M_A, as the paper assumes) or 'nominal' "
                                                     "(the rounded diagonal M_A, for model-mismatch studies)")]


def substep_parameter():
    return Parameter("substep", 0.001, unit="s",
                     description="largest internal RK4 step; a communication step h is split into ceil(h/substep) equal sub-steps")


def load_model_of(slave) -> VehicleModel:
    try:
        return load_vehicle(slave.p["vehicle"], slave.p["model"])
    except ValueError as exc:
        raise ValueError(f"{slave.name}: parameters vehicle = {slave.p['vehicle']!r}, model = {slave.p['model']!r}: {exc}") from None


def substeps(h: float, substep: float) -> tuple[int, float]:
    """(n, h/n): n = ceil(h/substep) equal sub-steps (a relative 1e-9 slack absorbs round-off of h)."""
    if not (h > 0 and math.isfinite(h)):
        raise ValueError(f"communication step h = {h!r} s: must be a positive finite number")
    n = max(1, math.ceil(h / substep * (1.0 - 1e-9)))
    return n, h / n


def require_positive(slave, *names):
    for name in names:
        value = np.asarray(slave.p[name])
        if not np.all(value > 0):
            raise ValueError(f"{slave.name}: parameter {name!r} = {slave.p[name]!r} must be > 0")


def check_finite_inputs(slave, names):
    """Name the first non-finite input: a NaN/inf from upstream must not become a silent NaN here."""
    for name in names:
        value = slave.inp[name]
        if not np.all(np.isfinite(value)):
            raise ValueError(f"{slave.name}: input {name!r} is not finite: {value.tolist()}")


def rk4_decay_step(y: float, rate: float, a1: float, a2: float, a3: float, a4: float, h: float) -> float:
    """Classical RK4 step of dy/dt = a(t) - rate*y with a given at the four stage points.

    a(t) must not depend on y; a2 and a3 are both at t + h/2 but may differ through other stage
    states (e.g. e2 at the filter's stages). Returns y(t + h).
    """
    k1 = a1 - rate * y
    k2 = a2 - rate * (y + 0.5 * h * k1)
    k3 = a3 - rate * (y + 0.5 * h * k2)
    k4 = a4 - rate * (y + h * k3)
    return y + h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)
