"""Build the controller-side FMUs (FMI 2.0 ``NAME.fmu``, FMI 3.0 ``NAME_fmi3.fmu``) from C.

Model cores of the shared FMI layer (:mod:`uvcosim.fmi_layer`: ``fmu_layer.c``, ``fmi2.c``,
``fmi3.c``), each over the C kernel its Python slave runs (``controllers/native``):

=================================  =========================================  ===========================
model identifier                   Python slave (the readable reference)       C kernel
=================================  =========================================  ===========================
``ReferenceTrajectory``            uvcosim.controllers.trajectory                      uvn_trajectory_evaluate
``NussbaumObserver``               uvcosim.controllers.nussbaum_observer               uvn_observer_*
``RegionTrackingController``       uvcosim.controllers.region_controller               uvn_controller_* (kind 0)
``BacksteppingController``         uvcosim.controllers.backstepping                    uvn_controller_* (kind 1)
``HighGainObserver``               uvcosim.controllers.high_gain_observer              uvn_hgo_*
``ConventionalRegionController``   uvcosim.controllers.conventional_region             uvn_conv_*
``NoiseAwareRegionController``     uvcosim.controllers.noise_aware_region_controller   uvn_controller_* (kind 0)
``NavigationEKF``                  uvcosim.controllers.navigation_ekf                  uvn_nav_* (uvcosim_navigation.c)
=================================  =========================================  ===========================

The variables are the Python slave's ports and parameters, read from the class itself, so the
names, sizes, units, descriptions and defaults cannot drift apart: a port ``x`` of size n is
``x[1]`` .. ``x[n]``, a size-1 port is ``x``. The slave's string parameters are String
parameters of the FMU (variability fixed), with the slave's names, start values and allowed
values (:data:`STRING_RULES`); a value the C FMU cannot honour is refused with an FMI error
saying why, never ignored: ``vehicle`` other than "" (the FMU carries the matrices of the
project's vehicle file for both ``model`` choices, "truth" and "nominal", computed by
:mod:`uvcosim.controllers.vehicle` when the FMU is built; it reads no file) and ``backend = "python"``
(the FMU is the C kernel; "auto" and "c" both run it).

Value references: inputs 1.., outputs 1001.., Real parameters 2001.., Boolean parameters 3001..,
String parameters 4001.., FMI 3.0 ``time`` 0. Outputs are computed from the inputs last set (direct feedthrough, declared
in ModelStructure as the Python slave's FEEDTHROUGH); the state is initialised at the first doStep
from the initial operating point, the inputs the state starts from taken from parameters
(``x1_hat0``, ``eta0``, ...), as the Python slave's first ``update_outputs`` (issue 24).

Command line: ``uvcosim build-fmu NAME [--fmi-version 3]`` (see :mod:`uvcosim.fmi_layer.command`).
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uvcosim.fmi_layer import cache, instantiation, sources
from uvcosim.fmi_layer.build import FmuBuild, compile_and_pack
from uvcosim.fmi_layer.errors import BuildError
from uvcosim.fmi_layer.instantiation import TOKEN_PLACEHOLDER
from uvcosim.fmi_layer.model_description import FmuDescription, model_description
from uvcosim.fmi_layer.variables import Variable, fmt as _fmt
from uvcosim.native_build import older_than_sources

PACKAGE_DIR = Path(__file__).resolve().parent
SRC_DIR = PACKAGE_DIR / "src"
KERNEL_DIR = PACKAGE_DIR.parent / "controllers" / "native"

CORE_HEADERS = ("ctl_core.h", "ctl_checks.h", "ctl_path.h", "filtered_backstepping_core.h")
KERNEL_HEADERS = ("uvcosim_native.h", "uvcosim_conventional.h", "uvcosim_navigation.h")
GENERATED_HEADER = "ctl_vars.h"
# -ffp-contract=off: no fused multiply-add, as the kernels' own library (bit-identical results)
CFLAGS = ("-ffp-contract=off",)
# glibc_compat.h in every file (the kernels' sources do not include it themselves)
LINUX_CFLAGS = ("-DUVCOSIM_PORTABLE_GLIBC", "-include", "glibc_compat.h")
# 2: the String parameters' choices in the data; 3: what an evaluation keeps for the step; 4: and its
# tanh(e2 / rho_b) and prepare_dof (issue 29)
LAYOUT_VERSION = 4

VR_TIME, VR_IN, VR_OUT, VR_REAL_PARAM, VR_BOOL_PARAM, VR_STRING_PARAM = 0, 1, 1001, 2001, 3001, 4001


@dataclass(frozen=True)
class StringRule:
    """What the FMU does with a string parameter of the Python slaves (named without prefix)."""

    python: tuple[str, ...] | None  # the values the Python slave accepts (None: any text, a file path)
    fmu: tuple[str, ...]            # the values the FMU honours; the C choice index is the position
    refused: str = ""               # why the FMU refuses a value the Python slave accepts


def _string_rules() -> dict[str, StringRule]:
    """The allowed values, read from the modules that check them so that they cannot drift apart."""
    from uvcosim.controllers.backends import BACKENDS
    from uvcosim.controllers.filtered_backstepping import FF_SIGNS
    from uvcosim.controllers.noise_aware_region_controller import POSE_SOURCES
    from uvcosim.controllers.trajectory import PATHS
    from uvcosim.controllers.vehicle import MODELS as VEHICLE_MODELS
    return {
        "vehicle": StringRule(None, ("",), "this FMU reads no vehicle file: it carries the matrices of the project's "
                                           "vehicle file fmu_plant/rexrov.json, computed when the FMU was built (use "
                                           "the Python slave for another vehicle file, or rebuild the FMU from an "
                                           "edited rexrov.json)"),
        "model": StringRule(tuple(VEHICLE_MODELS), tuple(VEHICLE_MODELS)),
        "damping": StringRule(tuple(VEHICLE_MODELS), tuple(VEHICLE_MODELS)),  # the navigation EKF's damping
        "backend": StringRule(tuple(BACKENDS), tuple(b for b in BACKENDS if b != "python"),
                              "this FMU is the C kernel of controllers/native ('auto' and 'c' both run it); the "
                              "Python reference code runs only in the Python slave"),
        "ff_sign": StringRule(tuple(FF_SIGNS), tuple(FF_SIGNS)),
        "path": StringRule(tuple(PATHS), tuple(PATHS)),
        "pose_source": StringRule(tuple(POSE_SOURCES), tuple(POSE_SOURCES)),
    }


STRING_RULES = _string_rules()


def _c_name(port: str) -> str:
    """A port name as a C identifier (the combined FMU's ``observer.T1`` -> ``observer_T1``)."""
    return port.replace(".", "_")


@dataclass(frozen=True)
class ControllerModel:
    """One controller-side FMU: its Python slave, C sources and what the core needs baked in."""

    name: str                        # FMI 2.0 model identifier; FMI 3.0 adds "_fmi3"
    slave: str                       # "module:Class" of the Python slave
    core: str                        # the model core in fmu_controllers/src
    kernel: str                      # the kernel source in controllers/native
    description: str
    matrices: tuple[str, ...] = ()   # vehicle matrices baked into ctl_vars.h (CTL_<NAME>)
    start_inputs: tuple[str, ...] = ()  # inputs the initial state is computed from (from parameters until the first step)
    defaults: dict = field(default_factory=dict)  # start values differing from the slave's
    extra_feedthrough: dict = field(default_factory=dict)  # output -> inputs beyond the slave's FEEDTHROUGH


def _paper_path_defaults() -> dict:
    """The trajectory's sinusoid parameters of the paper's path (53), padded to 6 x 4."""
    from uvcosim.controllers.trajectory import MAX_TERMS, paper_path_series
    offset, amplitude, omega, phase = paper_path_series()

    def pad(a):
        out = np.zeros((6, MAX_TERMS))
        out[:, :a.shape[1]] = a
        return out.ravel().tolist()
    return {"offset": offset.tolist(), "amplitude": pad(amplitude), "omega": pad(omega), "phase": pad(phase)}


_PAPER_PATH = _paper_path_defaults()

MODELS: dict[str, ControllerModel] = {m.name: m for m in [
    ControllerModel("ReferenceTrajectory", "uvcosim.controllers.trajectory:ReferenceTrajectory", "trajectory_core.c",
                    "uvcosim_native.c", "reference path x_d(t), x_d_dot(t): the paper's (53) or sums of sinusoids; "
                    "uvcosim controller-side component"),
    ControllerModel("NussbaumObserver", "uvcosim.controllers.nussbaum_observer:NussbaumObserver", "nussbaum_observer_core.c",
                    "uvcosim_native.c", "Nussbaum-type state observer (7), (9), (10) of the proposed scheme: "
                    "velocity estimate from the measured pose; uvcosim controller-side component",
                    ("MinvB",), ("eta_meas",)),
    ControllerModel("RegionTrackingController", "uvcosim.controllers.region_controller:RegionTrackingController",
                    "region_controller_core.c", "uvcosim_native.c",
                    "proposed observer-based region tracking controller (25)-(38), (51) with the RBF network; "
                    "uvcosim controller-side component", ("BpM",),
                    ("eta_meas", "x1_hat", "x2_hat", "x_d", "x_d_dot")),
    ControllerModel("BacksteppingController", "uvcosim.controllers.backstepping:BacksteppingController",
                    "backstepping_controller_core.c", "uvcosim_native.c",
                    "observer-based backstepping controller (54)-(55) with the RBF network; uvcosim "
                    "controller-side component", ("BpM",), ("eta_meas", "x1_hat", "x2_hat", "x_d", "x_d_dot")),
    ControllerModel("HighGainObserver", "uvcosim.controllers.high_gain_observer:HighGainObserver", "high_gain_observer_core.c",
                    "uvcosim_conventional.c", "high-gain state observer (57) of the conventional scheme; uvcosim "
                    "controller-side component", ("MinvB",), ("eta_meas",)),
    ControllerModel("ConventionalRegionController", "uvcosim.controllers.conventional_region:ConventionalRegionController",
                    "conventional_controller_core.c", "uvcosim_conventional.c",
                    "conventional region tracking controller (56) with the spec's PROPOSED gains (D13, the paper "
                    "gives none); uvcosim controller-side component", ("M", "M_inv", "B_pinv"),
                    ("eta_meas", "nu_hat", "x_d", "x_d_dot")),
    ControllerModel("NoiseAwareRegionController",
                    "uvcosim.controllers.noise_aware_region_controller:NoiseAwareRegionController",
                    "noise_aware_controller_core.c", "uvcosim_native.c",
                    "variant of the proposed region tracking controller (37) for real sensors: the law fed the "
                    "observer's predicted pose, the barrier on a band tightened by the sensor's accuracy (issue 14); "
                    "uvcosim controller-side component", ("BpM",),
                    ("eta_meas", "x1_hat", "x2_hat", "x_d", "x_d_dot"),
                    # the pose the law reads is x1_hat + tau v_hat when pose_source = 'observer': every output
                    # that reads eta_meas may read x1_hat and x2_hat instead (the slave's FEEDTHROUGH is the
                    # paper's law's, which under-declares for this choice)
                    extra_feedthrough={"e1": ("x1_hat", "x2_hat"), "rho_minus_z": ("x1_hat", "x2_hat"),
                                       "barrier_violations": ("x1_hat", "x2_hat")}),
    ControllerModel("NavigationEKF", "uvcosim.controllers.navigation_ekf:NavigationEKF", "navigation_ekf_core.c",
                    "uvcosim_navigation.c",
                    "extended Kalman filter on the vehicle's full nominal model, each sensor channel's fixes at their "
                    "own sample times (eta_meas_time), no velocity measurement (issue 27); uvcosim controller-side "
                    "component", ("NAV_MODEL", "B")),
    ControllerModel("ProposedDigitalController", "uvcosim.fmu_controllers.combined:ProposedDigitalController",
                    "digital_controller_core.c", "uvcosim_native.c",
                    "the proposed digital controller as one FMU: reference path (53), Nussbaum state observer "
                    "(7)-(10) and region tracking controller (37) in their internal order; uvcosim "
                    "controller-side component", ("MinvB", "BpM"), ("eta_meas",)),
]}


def model_of(name: str) -> ControllerModel:
    """The controller model ``name`` (its FMI 2.0 identifier), or a BuildError naming the known ones."""
    base = name[:-5] if name.endswith("_fmi3") else name
    if base not in MODELS:
        raise BuildError(f"unknown controller-side FMU {name!r} (known: {', '.join(MODELS)})")
    return MODELS[base]


def model_identifier(model: ControllerModel, fmi_version: int) -> str:
    return model.name if fmi_version == 2 else model.name + "_fmi3"


def fmu_file_name(model: ControllerModel, fmi_version: int) -> str:
    return model_identifier(model, fmi_version) + ".fmu"


# ----------------------------------------------------------------------------------------------
# the variable table, from the Python slave
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Var(Variable):
    """One scalar variable (``kind``: "Real" | "Boolean" | "String") and where the C core keeps it."""

    port: str = ""      # the Python port it belongs to
    offset: int = 0     # its index in the C array of its class


def slave_class(model: ControllerModel):
    module, cls = model.slave.split(":")
    return getattr(importlib.import_module(module), cls)


def _fmi_unit(unit: str) -> str:
    """A unit string of the Python ports in the FMI spelling (m/s^2 -> m/s2, 'N, N m' -> 'N'); none for a noise
    intensity (m/s/sqrt(s): FMI's base-unit exponents are integers; the Python slave's parameter says it)."""
    if "sqrt" in unit:
        return ""
    return unit.replace("^", "").replace(" ", ".") if unit else ""


def element_units(unit: str, size: int) -> list[str]:
    """The unit of each element: 'm, rad' on a 6-vector is m for the first three, rad for the rest."""
    parts = [p.strip() for p in unit.split(",")] if unit else [""]
    if len(parts) == 2 and size == 6:
        return [_fmi_unit(parts[0])] * 3 + [_fmi_unit(parts[1])] * 3
    return [_fmi_unit(parts[0])] * size


def variable_table(model: ControllerModel) -> list[Var]:
    """Every scalar variable of the FMU in ModelVariables order (FMI 2.0: no ``time``)."""
    cls = slave_class(model)
    out: list[Var] = []
    counters = {"input": 0, "output": 0, "real": 0, "bool": 0, "string": 0}

    def add(port, causality, kind, starts):
        key = causality if causality != "parameter" else {"Boolean": "bool", "String": "string"}.get(kind, "real")
        base = {"input": VR_IN, "output": VR_OUT, "real": VR_REAL_PARAM, "bool": VR_BOOL_PARAM,
                "string": VR_STRING_PARAM}[key]
        units = element_units(port.unit, port.size) if kind == "Real" else [""] * port.size
        names = port.scalar_names()
        for i, name in enumerate(names):
            k = counters[key]
            desc = port.description + (f", element {i + 1}" if port.size > 1 else "")
            variability = "fixed" if causality == "parameter" else ("discrete" if kind == "Boolean" else "continuous")
            out.append(Var(name, base + k, kind, causality, variability, desc, units[i], starts[i] if starts else None,
                           port=port.name, offset=k))
            counters[key] += 1

    for port in cls.INPUTS:
        start = port.start if port.start is not None else 0.0
        add(port, "input", "Real", list(np.broadcast_to(np.asarray(start, dtype=float), (port.size,)).tolist()))
    for port in cls.OUTPUTS:
        add(port, "output", "Real", None)
    for port in cls.PARAMETERS:
        start = model.defaults.get(port.name, port.start)
        if port.kind == "string":
            rule = STRING_RULES.get(port.name.rsplit(".", 1)[-1])
            if rule is None:
                raise BuildError(f"{model.name}: string parameter {port.name!r} has no entry in "
                                 "uvcosim.fmu_controllers.build.STRING_RULES (its allowed values in the FMU)")
            if port.size != 1 or start not in rule.fmu:
                raise BuildError(f"{model.name}: string parameter {port.name!r} has the default {start!r}, "
                                 f"which the FMU does not honour (it honours {rule.fmu})")
            add(port, "parameter", "String", [start])
        elif port.kind == "boolean":
            add(port, "parameter", "Boolean", [bool(start)] * port.size)
        elif port.kind == "real":
            values = np.broadcast_to(np.asarray(start, dtype=float), (port.size,)).tolist()
            add(port, "parameter", "Real", values)
        else:
            raise BuildError(f"{model.name}: parameter {port.name!r} of kind {port.kind!r} has no FMU counterpart")
    return out


def _feedthrough(model: ControllerModel) -> dict[str, list[str]]:
    feed = {k: list(v) for k, v in slave_class(model).FEEDTHROUGH.items()}
    for output, inputs in model.extra_feedthrough.items():
        feed[output] = feed.get(output, []) + [i for i in inputs if i not in feed.get(output, [])]
    return feed


# ----------------------------------------------------------------------------------------------
# generated files
# ----------------------------------------------------------------------------------------------
def _matrices(model: ControllerModel) -> dict[str, list[list[float]]]:
    """The vehicle matrices the core needs, row-major, from uvcosim.controllers.vehicle: one per choice of
    the parameter ``model`` (STRING_RULES["model"].fmu order, the C choice index)."""
    from uvcosim.controllers.vehicle import load_hydrodynamics, load_vehicle
    vehicles = [load_vehicle("", choice) for choice in STRING_RULES["model"].fmu]
    out = {}
    for name in model.matrices:
        if name == "NAV_MODEL":  # the navigation EKF's model block, one per choice of 'damping' after another
            from uvcosim.controllers.navigation_ekf import model_block
            out[name] = [np.concatenate([model_block(load_hydrodynamics("", choice, damping))
                                         for damping in STRING_RULES["damping"].fmu]).tolist()
                         for choice in STRING_RULES["model"].fmu]
        else:
            out[name] = [np.asarray(getattr(v, name), dtype=float).ravel().tolist() for v in vehicles]
    return out


def _c_string(text: str) -> str:
    """text as a C string literal (the choices and messages are plain ASCII)."""
    if not text.isascii():
        raise BuildError(f"string {text!r} is not ASCII")
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _quoted(values) -> str:
    return ", ".join(repr(v) for v in values)


def _string_header(strings: list[Var]) -> list[str]:
    """ctl_vars.h lines of the String parameters: names, starts, choices, and the texts of the refusals."""
    if not strings:
        return []
    lines = [f"#define CTL_VR_STRING_PARAM {VR_STRING_PARAM}", f"#define CTL_N_STRING_PARAMS {len(strings)}"]
    lines += [f"#define S_{_c_name(v.name)} {v.offset}" for v in strings]
    lines += ["static const char *const CTL_STRING_PARAM_NAMES[CTL_N_STRING_PARAMS] = {"]
    lines += [f"    {_c_string(v.name)}," for v in strings]
    lines += ["};", "static const char *const CTL_STRING_PARAM_STARTS[CTL_N_STRING_PARAMS] = {"]
    lines += [f"    {_c_string(v.start)}, /* {v.name} */" for v in strings]
    lines += ["};", "/* the values the FMU honours (the choice index is the position), NULL-terminated */"]
    for v in strings:
        rule = STRING_RULES[v.name.rsplit(".", 1)[-1]]
        lines.append(f"static const char *const CTL_CHOICES_{v.offset}[] = {{"
                     + "".join(f"{_c_string(c)}, " for c in rule.fmu) + "NULL};")
    lines += ["static const char *const *const CTL_STRING_CHOICES[CTL_N_STRING_PARAMS] = {"]
    lines += [f"    CTL_CHOICES_{v.offset}," for v in strings]
    lines += ["};", "/* the values the Python slave accepts, as its error lists them (NULL: any text) */",
              "static const char *const CTL_STRING_PYTHON_CHOICES[CTL_N_STRING_PARAMS] = {"]
    for v in strings:
        rule = STRING_RULES[v.name.rsplit(".", 1)[-1]]
        lines.append(f"    {_c_string('(' + _quoted(rule.python) + ')') if rule.python is not None else 'NULL'},")
    lines += ["};", "/* why the FMU refuses a value the Python slave accepts (\"\": it refuses none) */",
              "static const char *const CTL_STRING_REFUSED[CTL_N_STRING_PARAMS] = {"]
    for v in strings:
        lines.append(f"    {_c_string(STRING_RULES[v.name.rsplit('.', 1)[-1]].refused)},")
    lines.append("};")
    if any(v.name.rsplit(".", 1)[-1] == "ff_sign" for v in strings):
        from uvcosim.controllers.filtered_backstepping import FF_SIGNS
        lines += ["/* s_ff of D8 per choice of ff_sign */", "static const double CTL_FF_SIGN_VALUES[] = {"
                  + ", ".join(_fmt(FF_SIGNS[c]) for c in STRING_RULES["ff_sign"].fmu) + "};"]
    if any(v.name.rsplit(".", 1)[-1] == "path" for v in strings):
        lines.append("/* path = 'paper': the paper's (53) as sinusoids, 6 x 4 axis-major (uvcosim.controllers.trajectory) */")
        for key in ("offset", "amplitude", "omega", "phase"):
            values = _PAPER_PATH[key]
            lines.append(f"static const double CTL_PAPER_{key.upper()}[{len(values)}] = {{"
                         + ", ".join(_fmt(x) for x in values) + "};")
    return lines


def generate_header(model: ControllerModel, table: list[Var], token: str, fmi_version: int) -> str:
    """ctl_vars.h: identifiers, value references, the parameter layout, defaults, names, matrices."""
    ins = [v for v in table if v.causality == "input"]
    outs = [v for v in table if v.causality == "output"]
    reals = [v for v in table if v.causality == "parameter" and v.kind == "Real"]
    bools = [v for v in table if v.causality == "parameter" and v.kind == "Boolean"]
    strings = [v for v in table if v.causality == "parameter" and v.kind == "String"]
    lines = [f"/* Generated by fmu_controllers/build.py for {model.name}: do not edit. */",
             "#ifndef CTL_VARS_H", "#define CTL_VARS_H", "", "#include <stddef.h>", "#include <stdint.h>", "",
             f'#define CTL_INSTANTIATION_TOKEN "{token}"',
             f'#define CTL_MODEL_IDENTIFIER_FMI2 "{model_identifier(model, 2)}"',
             f'#define CTL_MODEL_IDENTIFIER_FMI3 "{model_identifier(model, 3)}"',
             f"#define CTL_LAYOUT_VERSION {LAYOUT_VERSION}",
             f"#define CTL_VR_TIME {VR_TIME}", f"#define CTL_VR_IN {VR_IN}", f"#define CTL_VR_OUT {VR_OUT}",
             f"#define CTL_VR_REAL_PARAM {VR_REAL_PARAM}", f"#define CTL_VR_BOOL_PARAM {VR_BOOL_PARAM}",
             f"#define CTL_N_IN {len(ins)}", f"#define CTL_N_OUT {len(outs)}",
             f"#define CTL_N_REAL_PARAMS {len(reals)}", f"#define CTL_N_BOOL_PARAMS {len(bools)}", ""]
    seen = set()
    for v in reals:
        if v.port not in seen:
            seen.add(v.port)
            lines.append(f"#define P_{_c_name(v.port)} {v.offset}")
    for v in bools:
        if v.port not in seen:
            seen.add(v.port)
            lines.append(f"#define PB_{_c_name(v.port)} {v.offset}")
    lines += ["", "/* defaults = the start values in modelDescription.xml */",
              "static const double CTL_REAL_PARAM_DEFAULTS[CTL_N_REAL_PARAMS] = {"]
    lines += [f"    {_fmt(v.start)}, /* {v.name} */" for v in reals]
    lines += ["};", "static const char *const CTL_REAL_PARAM_NAMES[CTL_N_REAL_PARAMS] = {"]
    lines += [f'    "{v.name}",' for v in reals]
    lines += ["};", "static const char *const CTL_OUTPUT_NAMES[CTL_N_OUT] = {"]
    lines += [f'    "{v.name}",' for v in outs]
    lines.append("};")
    if ins:
        lines += ["static const char *const CTL_INPUT_NAMES[CTL_N_IN] = {"]
        lines += [f'    "{v.name}",' for v in ins]
        lines += ["};", "static const double CTL_INPUT_STARTS[CTL_N_IN] = {"]
        lines += [f"    {_fmt(v.start)}, /* {v.name} */" for v in ins]
        lines.append("};")
    if bools:
        lines += ["static const int32_t CTL_BOOL_PARAM_DEFAULTS[CTL_N_BOOL_PARAMS] = {"]
        lines += [f"    {1 if v.start else 0}, /* {v.name} */" for v in bools]
        lines += ["};", "static const char *const CTL_BOOL_PARAM_NAMES[CTL_N_BOOL_PARAMS] = {"]
        lines += [f'    "{v.name}",' for v in bools]
        lines.append("};")
    lines += _string_header(strings)
    for name, per_model in _matrices(model).items():
        lines += [f"/* {name} of the project's vehicle file (uvcosim.controllers.vehicle), row-major, per choice of "
                  f"'model' ({_quoted(STRING_RULES['model'].fmu)}) */",
                  f"static const double CTL_{name.upper()}_BY_MODEL[{len(per_model)}][{len(per_model[0])}] = {{"]
        for values in per_model:
            lines += ["    {"] + [f"        {_fmt(x)}," for x in values] + ["    },"]
        lines.append("};")
    lines += ["", "#endif", ""]
    return "\n".join(lines)


# units of the controller FMUs: SI base-unit exponents (no quantity, no display unit)
UNITS: dict[str, dict] = {name: {"base": base} for name, base in {
    "m": {"m": 1}, "rad": {"rad": 1}, "N": {"kg": 1, "m": 1, "s": -2}, "s": {"s": 1},
    "m/s": {"m": 1, "s": -1}, "rad/s": {"rad": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "rad/s2": {"rad": 1, "s": -2},
    "m3": {"m": 3}, "rad3": {"rad": 3}, "1/s": {"s": -1}, "1/s2": {"s": -2}, "1/m2": {"m": -2},
}.items()}


def _fmu_sources(model: ControllerModel, fmi_version: int) -> list[str]:
    """The C files compiled into the binary (also listed in the FMU)."""
    return [model.core, model.kernel, *sources.LAYER_SOURCES, sources.FMI_SOURCE[fmi_version]]


def _headers() -> list[str]:
    return [*sources.LAYER_HEADERS, *CORE_HEADERS, *KERNEL_HEADERS]


def description(model: ControllerModel) -> FmuDescription:
    """What the model description says of the FMU ``model`` beside its variables."""
    return FmuDescription(
        model_name=model.name, description=model.description, generator="fmu_controllers/build.py",
        identifiers={v: model_identifier(model, v) for v in (2, 3)},
        sources={v: _fmu_sources(model, v) for v in (2, 3)},
        units=UNITS, units_table="uvcosim.fmu_controllers.build.UNITS")


def model_structure(model: ControllerModel, table: list[Var]) -> dict[str, tuple[list[str], list[str]]]:
    """Output -> (the inputs of the slave's FEEDTHROUGH, those less the start inputs and every parameter)."""
    feed = _feedthrough(model)
    ins = [v for v in table if v.causality == "input"]
    params = [v.name for v in table if v.causality == "parameter"]
    structure = {}
    for v in table:
        if v.causality == "output":
            direct = [w.name for w in ins if w.port in feed.get(v.port, [])]
            # before the first step the start inputs are the parameters' operating point (issue 24)
            initial = [w.name for w in ins if w.port in set(feed.get(v.port, [])) - set(model.start_inputs)]
            structure[v.name] = (direct, initial + params)
    return structure


def generate_model_description(model: ControllerModel, table: list[Var], token: str, fmi_version: int) -> str:
    """modelDescription.xml for FMI 2.0 or 3.0 (same variables and value references)."""
    return model_description(description(model), table, token, fmi_version, model_structure(model, table))


def source_files(model: ControllerModel) -> list[Path]:
    """Every file the FMU is built from (their age decides whether a rebuild is due)."""
    names = {*_fmu_sources(model, 2), *_fmu_sources(model, 3), *_headers()}
    # the Python side: this builder and the FMI layer's, the slaves whose ports and defaults the
    # FMU takes (all controllers modules: the combined FMU takes three) and the vehicle
    from uvcosim.controllers.vehicle import default_vehicle_file  # the matrices baked into the FMU come from it
    controllers_dir = Path(importlib.import_module("uvcosim.controllers").__file__).resolve().parent
    py = [Path(__file__).resolve(), Path(importlib.import_module(model.slave.split(":")[0]).__file__).resolve(),
          *sorted(controllers_dir.glob("*.py")), default_vehicle_file()]
    layer_py = [p for p in sources.layer_files() if p.suffix == ".py"]
    return sorted(sources.find_source(n, (SRC_DIR, KERNEL_DIR, sources.SRC_DIR)) for n in names) + layer_py + py


def instantiation_token(model: ControllerModel, table: list[Var], fmi_version: int) -> str:
    """A GUID that changes whenever a source, the generator or the model description changes."""
    return instantiation.instantiation_token(
        f"uvcosim-{model.name}", source_files(model),
        [generate_header(model, table, TOKEN_PLACEHOLDER, fmi_version),
         generate_model_description(model, table, TOKEN_PLACEHOLDER, fmi_version)])


def build_fmu(name: str, fmi_version: int, output_dir: Path) -> Path:
    """Generate, compile and pack the FMU ``name`` into ``output_dir``; return its path."""
    if fmi_version not in (2, 3):
        raise BuildError(f"fmi_version = {fmi_version!r}: choose 2 or 3")
    model = model_of(name)
    table = variable_table(model)
    token = instantiation_token(model, table, fmi_version)
    return compile_and_pack(FmuBuild(
        model_name=model.name, fmi_version=fmi_version, identifier=model_identifier(model, fmi_version),
        model_description=generate_model_description(model, table, token, fmi_version),
        sources=_fmu_sources(model, fmi_version), headers=_headers(), folders=[SRC_DIR, KERNEL_DIR],
        generated={GENERATED_HEADER: generate_header(model, table, token, fmi_version)},
        cflags=CFLAGS, linux_cflags=LINUX_CFLAGS), output_dir)


def default_output_dir(name: str) -> Path:
    """``$UVCOSIM_FMU_DIR``, else ``<user cache>/fmu/<digest of the FMU's sources>``."""
    return cache.default_output_dir(instantiation.files_digest(source_files(model_of(name))))


def ensure_fmu(name: str, fmi_version: int = 2, force: bool = False, output_dir: Path | None = None) -> Path:
    """Path of the FMU ``name``, built first if it is missing, older than its sources, or ``force``."""
    model = model_of(name)
    # absolute: the path returned and printed names one file wherever it is used
    out = (Path(output_dir) if output_dir is not None else default_output_dir(model.name)).absolute()
    fmu = out / fmu_file_name(model, fmi_version)
    return cache.ensure_built(fmu, lambda: not older_than_sources(fmu, source_files(model)),
                              lambda: build_fmu(model.name, fmi_version, out), force)


def names() -> list[str]:
    return list(MODELS)


if __name__ == "__main__":  # pragma: no cover - python -m uvcosim.fmu_controllers.build NAME [2|3]
    import sys
    print(ensure_fmu(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 2, force=True))

