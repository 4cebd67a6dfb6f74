"""Flags raised while a run goes, never silence (issue 14, point 2): the run monitor slave.

:class:`RunMonitor` watches the loop from outside the controllers. The simulation knows the
truth, so the monitor reads the plant's *true* pose and the reference, the commanded thrust and
the observer's and the network's states, and at every communication point t_k checks:

====================  ===========================================================================
kind                  condition (counted once per communication point)
====================  ===========================================================================
``true_error``        some axis has |eta_i(t_k) - x_d,i(t_k)| >= b(t_k) = (rho_0 - rho_inf)
                      exp(-mu_rho t_k) + rho_inf (eq. 51, the band; the true error, spec D19)
``thrust``            some commanded |u_j(t_k)| > ``thrust_max`` (the plant's rating, N)
``state_bound``       |xi_1| or |xi_2| > ``xi_max`` (the Nussbaum observer's arguments, (9)-(10)),
                      or ``W_hat_norm`` or |``Xi_hat``| > ``adaptation_max`` (m/s^2)
``non_finite``        some input value is NaN or inf
====================  ===========================================================================

Each kind is warned about when it first occurs (``warning: monitor: ... at t = T s``, a
:class:`uvcosim.cosim.system.kit_warnings.SlaveWarning` naming the axis or channel, the time and
the value), again when it first occurs after the start-up transient, and once more when the run
ends, with how often it fired: ``thrust over the rating at 461 of 20001 points (2.3 %): 461 in
the start-up transient (t < 1 s), none after``. The **start-up transient** is the first
``startup`` seconds (default 1 s; the paper's noise-free loop commands more than the rating for
its first 0.46 s, 461 of 20,000 points, and never after), counted apart (``counts_startup``,
``counts_after_startup``), so a nominal run and one that spends 14 % of its steps over the rating
no longer print the same line. The counts, the first occurrences and the warnings' texts go into
the run's metadata (``fmus.<monitor>`` in every ``.meta.json``, written again when the run ends)
and the counts are outputs (``true_error_outside``, ``thrust_over_rating``, ``states_over_bound``,
``non_finite``, ``worst_ratio``), so the user sees them without running the metrics.
``uvcosim run --no-warnings`` counts the warnings without printing them.

Documented bounds (defaults):

* ``xi_max = 20``: the Nussbaum arguments xi_1, xi_2 of the paper's loop stay below 1.3 and 6.5
  over 200 s with and without noise (measured: ``max_abs_xi_1``/``max_abs_xi_2`` of the metrics'
  diagnostics); with saturation and noise they jump to about 31 while the velocity estimate
  degrades. 20 is three times the clean maximum: past it the observer is seeking a gain sign again.
* ``adaptation_max = 10 m/s^2``: W_hat Phi and Xi_hat are accelerations of eta; the eight 2 kN
  thrusters together give the RexROV at most 16 kN / 2.64 t (1.86 t plus 0.78 t of added mass in
  surge, its lightest axis) = 6 m/s^2, an upper bound since they are not all aligned, so an
  estimate above 10 m/s^2 cannot be a model of the vehicle.
* ``thrust_max``: the plant's rating (its default comes from the vehicle file, 2000 N); set
  ``monitor.thrust_max`` with ``plant.thrust_max`` (the metrics read the plant's from the run).
* the band: **the controller's** (issue 25.10): the monitor reads ``rho_0``, ``rho_inf`` and
  ``mu_rho`` from the slave connected to its input ``u`` (the controller) when that slave has
  them, as the metrics (``uvcosim.study.metrics``) read the band the controller recorded, so the
  run's warnings, counts and metrics agree; a ``monitor.rho_0`` (...) given in the system file or
  by ``--set`` wins; without a controller band, the paper's. ``bounds.band_source`` in the
  metadata says which.

The monitor only reads: it changes nothing in the loop (the paper's cases give the same numbers
with and without it).
"""
from __future__ import annotations

import ctypes
import math

import numpy as np

from uvcosim.controllers import native_library
from uvcosim.controllers.backends import KernelSlave, backend_parameter, choose_kernel
from uvcosim.cosim.system import kit_warnings
from uvcosim.cosim.system.slave import Input, Output, Parameter

AXES = ("x", "y", "z", "phi", "theta", "psi")
KINDS = ("true_error", "thrust", "state_bound", "non_finite")
# the order in which the kinds flagged at one point are counted and first recorded (metadata "first")
FLAG_ORDER = ("non_finite", "true_error", "thrust", "state_bound")
BIT = {kind: 1 << k for k, kind in enumerate(KINDS)}  # the C kernel's mask (uvcosim_monitor.c)
BAND = ("rho_0", "rho_inf", "mu_rho")
LABEL = {"true_error": "true error outside the band", "thrust": "commanded thrust over the rating",
         "state_bound": "observer/adaptation state past its bound", "non_finite": "non-finite input"}
STATE_INPUTS = (("xi_1", "xi_max"), ("xi_2", "xi_max"), ("W_hat_norm", "adaptation_max"), ("Xi_hat", "adaptation_max"))


def _default_thrust_max() -> float:
    from uvcosim.fmu_plant.build import load_vehicle
    return float(load_vehicle()["thrust_max_N"])


class RunMonitor(KernelSlave):
    """Live flags of a run: true error outside the band, thrust over the rating, observer and
    adaptation states past their bounds, non-finite values (module docstring).

    The checks run in a kernel (:mod:`uvcosim.controllers.backends`, parameter ``backend``): the Python
    reference code or its C twin (``controllers/native/uvcosim_monitor.c``), which count the
    same points; the first occurrence of each kind is described in Python on both."""

    INPUTS = [Input("eta", 6, "m, rad", "true pose (the plant's eta)"),
              Input("x_d", 6, "m, rad", "desired pose"),
              Input("u", 8, "N", "commanded thrust"),
              Input("xi_1", 6, "", "Nussbaum arguments xi_1, per axis (optional)", start=0.0),
              Input("xi_2", 6, "", "Nussbaum arguments xi_2, per axis (optional)", start=0.0),
              Input("W_hat_norm", 1, "m/s^2", "network weight norm (optional)", start=0.0),
              Input("Xi_hat", 1, "m/s^2", "robust gain estimate (optional)", start=0.0)]
    OUTPUTS = [Output("true_error_outside", 1, "", "communication points so far with some true |e_i| >= b(t)"),
               Output("thrust_over_rating", 1, "", "communication points so far with some |u_j| > thrust_max"),
               Output("states_over_bound", 1, "", "communication points so far with an observer/adaptation state past its bound"),
               Output("non_finite", 1, "", "communication points so far with a non-finite input"),
               Output("worst_ratio", 1, "", "largest true |e_i|/b(t) so far")]
    PARAMETERS = [Parameter("rho_0", 2.0, 6, "m, rad", "band at t0 (51); the controller's rho_0 (paper 2)"),
                  Parameter("rho_inf", 0.3, 6, "m, rad", "final band (51); the controller's rho_inf (paper 0.3)"),
                  Parameter("mu_rho", 0.1, 6, "1/s", "band decay rate (51); the controller's mu_rho (paper 0.1)"),
                  Parameter("thrust_max", 0.0, unit="N", description="thruster rating; 0 (default): the plant FMU's default from the vehicle file"),
                  Parameter("xi_max", 20.0, description="bound on |xi_1|, |xi_2| (module docstring)"),
                  Parameter("adaptation_max", 10.0, unit="m/s^2", description="bound on W_hat_norm and |Xi_hat| (module docstring)"),
                  Parameter("startup", 1.0, unit="s",
                            description="start-up transient: flags at t < t0 + startup are counted apart (module docstring)"),
                  backend_parameter()]
    FEEDTHROUGH = {name: ["eta", "x_d", "u", "xi_1", "xi_2", "W_hat_norm", "Xi_hat"]
                   for name in ("true_error_outside", "thrust_over_rating", "states_over_bound", "non_finite",
                                "worst_ratio")}

    def set_parameter(self, name, value, where="the system"):
        super().set_parameter(name, value, where)
        self.__dict__.setdefault("_given", set()).add(name)  # given by the system or --set: wins over the controller's

    def bind_sources(self, sources: dict) -> None:
        """The slaves that feed each input (:meth:`uvcosim.cosim.system.structure.System.setup_slaves`):
        the one feeding ``u`` is the controller whose band the monitor judges against."""
        self._u_source = sources.get("u")

    def _band(self) -> tuple[dict, str]:
        """{rho_0, rho_inf, mu_rho} and where they come from (module docstring)."""
        given = getattr(self, "_given", set())
        source = getattr(self, "_u_source", None)
        theirs = getattr(source, "p", None) if source is not None else None
        band, origin = {}, []
        for k in BAND:
            if k in given:
                band[k], where = self.p[k], "monitor"
            elif isinstance(theirs, dict) and k in theirs:
                band[k], where = theirs[k], f"controller {source.name!r}"
            else:
                band[k], where = self.p[k], "paper (eq. 51)"
            origin.append(where)
        kinds = list(dict.fromkeys(origin))
        text = kinds[0] if len(kinds) == 1 else ", ".join(f"{k}: {w}" for k, w in zip(BAND, origin))
        return band, text

    def setup(self, start_time):
        p = self.p
        band, self.band_source = self._band()
        if "controller" in self.band_source and not _valid_band(band):
            # the controller refuses its own band, at its own line: the monitor does not say it a second time
            band = {k: p[k] for k in BAND}
            self.band_source = "monitor (the controller's band is refused by the controller)"
        self.band_used = {k: [float(x) for x in np.broadcast_to(np.asarray(band[k], dtype=float), (6,))] for k in BAND}
        self._rho_0, self._rho_inf, self._mu = (np.array(self.band_used[k]) for k in BAND)
        if not np.all(self._rho_0 > self._rho_inf) or not np.all(self._rho_inf > 0) or not np.all(self._mu > 0):
            raise ValueError(f"{self.name}: need rho_0 > rho_inf > 0 and mu_rho > 0 (51), got rho_0 = {band['rho_0']}, "
                             f"rho_inf = {band['rho_inf']}, mu_rho = {band['mu_rho']} ({self.band_source})")
        if p["thrust_max"] < 0:
            raise ValueError(f"{self.name}: parameter thrust_max = {p['thrust_max']!r} N must be > 0 (0: the plant's default)")
        self._thrust_max = float(p["thrust_max"]) if p["thrust_max"] > 0 else _default_thrust_max()
        for name in ("xi_max", "adaptation_max"):
            if not p[name] > 0:
                raise ValueError(f"{self.name}: parameter {name} = {p[name]!r} must be > 0")
        if not p["startup"] >= 0:
            raise ValueError(f"{self.name}: parameter startup = {p['startup']!r} s must be >= 0")
        self.first: dict[str, dict] = {}
        self.first_after_startup: dict[str, dict] = {}
        self.warnings: list[str] = []
        self._start, self._startup_end = float(start_time), float(start_time) + float(p["startup"])
        self.startup_counts: dict[str, int] | None = None
        self._steps = 0
        self._b_axes = [(float(a - r), float(m), float(r)) for a, r, m in zip(self._rho_0, self._rho_inf, self._mu)]
        self._uniform = all(b == self._b_axes[0] for b in self._b_axes)
        self._kernel = choose_kernel(self, MonitorPythonKernel, MonitorCKernel)
        self._kernel.initialize(start_time)
        if self._startup_end <= self._start:
            self.startup_counts = dict.fromkeys(KINDS, 0)

    def native_exchange(self) -> dict | None:
        """The C kernel's checks for the master's native loop (:meth:`MonitorCKernel.native_exchange`);
        None with the Python kernel."""
        method = getattr(self._kernel, "native_exchange", None)
        cls = type(self)
        if any(getattr(cls, name) is not getattr(RunMonitor, name) for name in ("update_outputs", "do_step", "set_input",
                                                                                 "get_output", "record_first")):
            return None  # a subclass does more per step than the kernel's call: it keeps the Python loop
        return method() if method is not None else None

    def end_startup(self) -> None:
        """Called by the kernels' ``advance`` once the next point is past the start-up transient."""
        self.startup_counts = self.counts

    def terminate(self):
        """One warning per kind that fired: how often, in and after the start-up transient."""
        if self._kernel.backend is None or not hasattr(self, "warnings") or getattr(self, "_summarised", False):
            return
        self._summarised = True
        for kind, n in self.counts.items():
            if n:
                self.warnings.append(kit_warnings.warn(self.name, self._summary(kind, n)))

    def _summary(self, kind: str, n: int) -> str:
        points = self._steps + 1
        startup = (self.startup_counts or self.counts)[kind]
        after = n - startup
        where = (f"{startup} in the start-up transient (t < {self._startup_end:.9g} s), "
                 + (f"{after} after (first after at t = {self.first_after_startup[kind]['time']:.9g} s)"
                    if after and kind in self.first_after_startup else f"{after or 'none'} after"))
        return f"{LABEL[kind]} at {n} of {points} points ({100.0 * n / points:.3g} %): {where}"
    # the live record of both kernels (read by metadata and tests)
    @property
    def counts(self) -> dict[str, int]:
        return self._kernel.counts()

    @property
    def worst(self) -> dict:
        return self._kernel.worst()

    def band(self, t: float) -> tuple[float, ...]:
        """b(t) of eq. (51) per axis, as the kernels compute it (the paper's band: one value six times)."""
        if self._uniform:
            a, mu, r = self._b_axes[0]
            return (a * math.exp(-mu * t) + r,) * 6
        return tuple(a * math.exp(-m * t) + r for a, m, r in self._b_axes)

    def record_first(self, mask: int, t: float) -> None:
        """The first occurrence of each kind in ``mask`` (flagged at t) not seen before, and the
        first after the start-up transient: its detail in the metadata and one warning
        (:func:`uvcosim.cosim.system.kit_warnings.warn`) naming the axis or channel, the time and the value."""
        inp = self.inp
        after = t >= self._startup_end
        for kind in FLAG_ORDER:
            if not mask & BIT[kind]:
                continue
            if kind not in self.first:
                which = "first of its kind" + (", after the start-up transient" if after else
                                               f", in the start-up transient t < {self._startup_end:.9g} s")
            elif after and kind not in self.first_after_startup:
                which = "first after the start-up transient"
            else:
                continue
            detail, text = getattr(self, f"_describe_{kind}")(inp, t)
            if kind not in self.first:
                self.first[kind] = {"time": t, **detail}
            if after:
                self.first_after_startup[kind] = {"time": t, **detail}
            self.warnings.append(kit_warnings.warn(self.name, f"{text} at t = {t:.9g} s ({which}; the count follows "
                                                              f"when the run ends)"))

    def _describe_non_finite(self, inp, t):
        for name in ("eta", "x_d", "u", "xi_1", "xi_2", "W_hat_norm", "Xi_hat"):
            bad = [k for k, v in enumerate(inp[name].tolist()) if not math.isfinite(v)]
            if bad:
                return ({"input": f"{name}[{bad[0] + 1}]", "value": float(inp[name][bad[0]])},
                        f"non-finite value {name}[{bad[0] + 1}] = {inp[name][bad[0]]}")
        raise AssertionError("non_finite flagged without a non-finite input")

    def _describe_true_error(self, inp, t):
        eta, x_d = inp["eta"].tolist(), inp["x_d"].tolist()
        b0 = self.band(t)
        _, axis = worst_axis(eta, x_d, b0)
        e = abs(eta[axis] - x_d[axis])
        return ({"axis": AXES[axis], "abs_error": e, "bound": b0[axis]},
                f"true error outside the band on axis {AXES[axis]}: |eta - x_d| = {e:.4g} >= b(t) = {b0[axis]:.4g}")

    def _describe_thrust(self, inp, t):
        u = inp["u"].tolist()
        j = [abs(x) for x in u].index(max(map(abs, u)))
        return ({"thruster": j + 1, "value": u[j], "thrust_max": self._thrust_max},
                f"commanded thrust u[{j + 1}] = {u[j]:.4g} N above the rating thrust_max = {self._thrust_max:g} N")

    def _describe_state_bound(self, inp, t):
        for name, bound_name in STATE_INPUTS:
            values, bound = inp[name].tolist(), self.p[bound_name]
            big = max(map(abs, values))
            if big > bound:
                k = [abs(x) for x in values].index(big)
                label = f"{name}[{AXES[k]}]" if len(values) == 6 else name
                return ({"state": label, "value": values[k], "bound": bound},
                        f"state {label} = {values[k]:.4g} past its documented bound {bound:g}")
        raise AssertionError("state_bound flagged without a state past its bound")

    def metadata(self) -> dict:
        """Counts and first occurrences of every kind, and the bounds used (recorded in .meta.json)."""
        set_up = self._kernel.backend is not None
        counts = self.counts if set_up else None
        startup = (self.startup_counts or counts) if set_up else None
        return {"counts": counts,
                "startup_s": self.p["startup"],
                "counts_startup": startup,
                "counts_after_startup": {k: counts[k] - startup[k] for k in KINDS} if set_up else None,
                "points": self._steps + 1 if set_up else None,
                "first": dict(getattr(self, "first", {})),
                "first_after_startup": dict(getattr(self, "first_after_startup", {})),
                "warnings": list(getattr(self, "warnings", [])),
                "worst_true_ratio": self.worst if set_up else {},
                "bounds": {"thrust_max_N": getattr(self, "_thrust_max", None), "xi_max": self.p["xi_max"],
                           "adaptation_max": self.p["adaptation_max"],
                           "band": getattr(self, "band_used", None) or
                           {k: [float(x) for x in np.broadcast_to(np.asarray(self.p[k], dtype=float), (6,))] for k in BAND},
                           "band_source": getattr(self, "band_source", None)}}


def _valid_band(band: dict) -> bool:
    """rho_0 > rho_inf > 0 and mu_rho > 0 on every axis (51), for finite 6-vectors or scalars."""
    try:
        rho_0, rho_inf, mu = (np.broadcast_to(np.asarray(band[k], dtype=float), (6,)) for k in BAND)
    except (TypeError, ValueError):
        return False
    return bool(np.all(rho_0 > rho_inf) and np.all(rho_inf > 0) and np.all(mu > 0) and np.all(np.isfinite(rho_0)))


def worst_axis(eta: list, x_d: list, b0) -> tuple[float, int]:
    """(max_i |eta_i - x_d,i| / b_i, its first axis); a NaN ratio never wins; (-1, 0) if all are NaN."""
    worst, axis = -1.0, 0
    for i in range(6):
        r = abs(eta[i] - x_d[i]) / b0[i]
        if r > worst:
            worst, axis = r, i
    return worst, axis


class MonitorPythonKernel:
    """The reference code of the checks (module docstring), scalar arithmetic on lists: it runs at
    every step of a 1 ms loop."""

    backend = "python"
    library_path = None

    def __init__(self, slave: RunMonitor):
        self.slave = slave

    def initialize(self, t):
        self._counts = dict.fromkeys(KINDS, 0)
        self._worst = {"ratio": 0.0, "time": None, "axis": None}
        self._last_t = None

    def counts(self) -> dict[str, int]:
        return dict(self._counts)

    def worst(self) -> dict:
        return dict(self._worst)

    def evaluate(self, t):
        slave = self.slave
        if t != self._last_t:  # evaluated again at the same point: counted once
            self._last_t = t
            mask = self._check(slave, t)
            for kind in FLAG_ORDER:
                if mask & BIT[kind]:
                    self._counts[kind] += 1
            if mask:
                slave.record_first(mask, t)
        out, counts = slave.out, self._counts
        out["true_error_outside"][0] = counts["true_error"]
        out["thrust_over_rating"][0] = counts["thrust"]
        out["states_over_bound"][0] = counts["state_bound"]
        out["non_finite"][0] = counts["non_finite"]
        out["worst_ratio"][0] = self._worst["ratio"]

    def _check(self, slave, t) -> int:
        """The kinds flagged at t (bits of :data:`BIT`); keeps the worst true ratio."""
        inp, p = slave.inp, slave.p
        eta, x_d, u = inp["eta"].tolist(), inp["x_d"].tolist(), inp["u"].tolist()
        states = [(inp[name].tolist(), p[bound]) for name, bound in STATE_INPUTS]
        mask = 0
        total = sum(eta) + sum(x_d) + sum(u) + sum(sum(v) for v, _ in states)
        if not math.isfinite(total):  # a NaN or inf somewhere (or an overflowing sum): look for it
            if not all(math.isfinite(v) for name in inp for v in inp[name].tolist()):
                mask |= BIT["non_finite"]
        worst, axis = worst_axis(eta, x_d, slave.band(t))
        if math.isfinite(worst):
            if worst > self._worst["ratio"]:
                self._worst = {"ratio": worst, "time": t, "axis": AXES[axis]}
            if worst >= 1.0:
                mask |= BIT["true_error"]
        if max(map(abs, u)) > slave._thrust_max:
            mask |= BIT["thrust"]
        if any(max(map(abs, values)) > bound for values, bound in states):
            mask |= BIT["state_bound"]
        return mask

    def advance(self, t, h):
        slave = self.slave
        slave._steps += 1
        if slave.startup_counts is None and t + h >= slave._startup_end:  # the next point is past the start-up
            slave.end_startup()

class MonitorCKernel:
    """The checks in C (``uvm_monitor_evaluate`` of ``controllers/native/uvcosim_monitor.c``): the
    same counts and worst ratio as :class:`MonitorPythonKernel`, in one call per step; Python only
    describes the first occurrence of each kind (:meth:`RunMonitor.record_first`)."""

    backend = "c"
    PARAMS, STATE = 21, 9  # doubles, as uvm_monitor_params_size() and uvm_monitor_state_size() say

    def __init__(self, slave: RunMonitor, library: native_library.NativeLibrary):
        self.slave = slave
        self.library_path = library.path
        lib = library.lib
        try:
            version, params, state = lib.uvm_abi_version(), lib.uvm_monitor_params_size(), lib.uvm_monitor_state_size()
        except AttributeError as exc:  # a library built without uvcosim_monitor.c
            raise ValueError(f"{slave.name}: the C kernel {library.path.name} has no run monitor ({exc})") from None
        if (version, params, state) != (1, self.PARAMS, self.STATE):
            raise ValueError(f"{slave.name}: the run monitor's C kernel has ABI {version} with {params} parameters and "
                             f"{state} states; study/monitor.py expects ABI 1, {self.PARAMS} and {self.STATE}")
        vp = ctypes.c_void_p
        functions = []
        for name, argtypes in (("uvm_monitor_initialize", [vp, vp, vp]),
                               ("uvm_monitor_evaluate", [vp, vp, vp, vp, ctypes.c_double]),
                               ("uvm_monitor_advance", [vp, vp, vp])):
            fn = getattr(lib, name)
            fn.argtypes, fn.restype = argtypes, ctypes.c_int
            functions.append(fn)
        values = [a for a, _, _ in slave._b_axes] + [m for _, m, _ in slave._b_axes] + [r for _, _, r in slave._b_axes]
        values += [slave._thrust_max, float(slave.p["xi_max"]), float(slave.p["adaptation_max"])]
        params = (ctypes.c_double * self.PARAMS)(*values)
        native_library.bind_kernel(self, slave, params, self.STATE, *functions)
        self._evaluate = self._c_evaluate
        self._evaluate_address = ctypes.cast(functions[1], ctypes.c_void_p).value
        self._record_first = slave.record_first
        # kinds not flagged yet, in a cell the master's native loop reads and clears too (native_exchange)
        self._unseen = np.array([(1 << len(KINDS)) - 1], dtype=np.int64)

    def initialize(self, t):
        self._c_initialize()

    def counts(self) -> dict[str, int]:
        return {kind: int(self._state[k]) for k, kind in enumerate(KINDS)}

    def worst(self) -> dict:
        axis = int(self._state[6])
        return {"ratio": float(self._state[4]), "time": float(self._state[5]) if axis >= 0 else None,
                "axis": AXES[axis] if axis >= 0 else None}

    def evaluate(self, t):
        mask = self._evaluate(t)
        unseen = self._unseen
        if mask & unseen[0]:  # a kind flagged for the first time: described in Python
            unseen[0] &= ~mask
            self._record_first(mask, t)

    def advance(self, t, h):
        slave = self.slave
        slave._steps += 1
        if slave.startup_counts is None and t + h >= slave._startup_end:  # the next point is past the start-up
            slave.end_startup()
            self._unseen[0] = (1 << len(KINDS)) - 1  # describe the first occurrence after the start-up too

    def native_exchange(self) -> dict:
        """The checks as one operation of the master's native loop (uvcosim.cosim.algorithm.fixed_step,
        "The native loop"): ``uvm_monitor_evaluate`` on the packed inputs, ``record_first`` called back
        for a kind's first occurrence; no C step: the steps the loop ran are counted afterwards
        (``advanced``), and the step that ends the start-up transient runs in Python (``python_steps``)."""
        slave = self.slave
        address = native_library.address

        def python_steps(t0: float, h: float, n_steps: int) -> list[int]:
            if slave.startup_counts is not None:
                return []
            end = slave._startup_end
            k = max(0, int((end - t0) / h) - 2)  # then the exact test of advance, t_k + h >= end
            while k > 0 and (t0 + (k - 1) * h) + h >= end:
                k -= 1
            while k < n_steps and not (t0 + k * h) + h >= end:
                k += 1
            return [k] if k < n_steps else []

        def advanced(n: int) -> None:
            slave._steps += n

        def record_first(mask: int, t: float) -> None:
            self._record_first(mask, t)

        return {"outputs": {name: (view.ctypes.data, view.size, view.dtype == np.float64)
                            for name, view in slave.out.items()},
                "inputs": {name: ("copy", view.ctypes.data, view.size) for name, view in slave.inp.items()},
                "evaluate": [((4, 0, self._evaluate_address, None, None, 0, None, 0, None,
                               ctypes.addressof(self._params), address(self._state), address(self._in),
                               address(self._out), self._unseen.ctypes.data, record_first), "uvm_monitor_evaluate")],
                "step": (0, None, None, None, None, None, None), "python_steps": python_steps, "advanced": advanced}

