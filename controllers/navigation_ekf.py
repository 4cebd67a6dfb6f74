"""An extended Kalman filter on the vehicle's full nominal model, fed by each sensor channel at its own times
(issue 27 item 3: the coupled observer).

The per-axis Kalman observer (hydrodynamic_observer.py) propagates the nonlinear model but designs its gains
axis by axis about rest, so a heading error never moves its estimate of the water's velocity and a
sway error never enters its yaw moment (docs/realistic_loop.md, fifth round). This filter keeps one
covariance over the whole state and linearises the whole model at the estimate, so the gains carry those
couplings: the heading inside the rotation of the water velocity into the body frame, the Coriolis and Munk
(C_A(nu_r) nu_r) cross terms, the restoring moments.

**State** (30): x = [eta (6), nu (6), v_c (3), d (3), n1 (6), n (6)]: the pose (NED, ZYX Euler), the body velocity,
the water's velocity in NED (the current, and whatever steady force the nominal model misses on x, y, z), an
angular eta-acceleration bias d, and per channel the two states of the sensor's colored noise.

**Model** (docs/plant.md; the same as the per-axis observer's)::

    eta_dot = J(eta) nu                                                                 (Fossen 2011, 2.40)
    nu_dot  = M^-1 (B u - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g(eta)) + J(eta)^-1 [0, 0, 0, d] + w_nu
    nu_r    = nu - [R(Theta)^T v_c ; 0],   v_c_dot = w_c,   d_dot = w_d
    n1_dot  = (w_n - n1) / tau,   n_dot = (n1 - n) / tau                  (the plant's noise filter, tau = noise_tau)

M from the added mass the paper's controllers know (``model``, D1), the nominal damping (``damping``), the file's
weight, buoyancy and centres. w_nu, w_c, w_d, w_n are white: intensities ``accel_noise`` (per body axis),
``current_walk``, ``bias_walk``, and w_n's chosen so that n's stationary std is ``noise_rms`` of the channel.

**Measurements**: channel c reads y_c = eta_c + n_c + r_c, r_c white of std ``fix_noise`` (per fix). A fix is a
change of the plant's ``eta_meas_time[c]`` (the time of the sample channel c holds, docs/plant.md) by at least
``min_fix_interval`` - h/2; it describes that time, however late it arrives. No velocity is measured.

**Discretisation**: the covariance lives on a grid of nodes ``cov_period`` apart (a multiple of the communication
step, aligned to the start). Leaving a node, the model is linearised at the estimate (forward differences on
eta, nu, v_c, d; the noise block exact) and discretised exactly over the interval with the process covariance
(Van Loan 1978); the mean is propagated at every communication step with the held thrust (Heun's method on
eta, nu; the noise states' exact transition). A fix describes the node nearest its sample time.

**Late fixes** (re-computation, Larsen et al. 1998): each node keeps its a-priori mean and covariance, the thrust
of every step after it and the fixes that describe it. A fix describing an earlier node goes back there, applies
every fix of that node (sequential scalar updates) and runs forward again to now, re-applying each later node's
fixes: a fix that arrives 1 s late corrects the estimate as if it had come on time, up to the linearisation (the
transitions of the re-run keep the Jacobians of the first pass). A fix older than ``history`` s is dropped and
counted (``late_fixes_dropped`` in the metadata).

**The limit where the couplings vanish**: for a vehicle with diagonal M, no restoring moments (r_g = r_b, W = B)
linearised at rest (nu = 0, v_c = 0, Theta = 0), the Jacobian splits into six independent axes [p, v, c, n1, n]:
v_dot = -(D_lin / M_ii) v + (D_lin / M_ii) c (x, y, z: c = v_c along the axis) or v_dot = -(D_lin / M_ii) v + d
(angles). There the filter is exactly six copies of the per-axis observer's linear design (its ``axis_model``
with damping_rate D_lin / M_ii, no stiffness), each with its own fixes: tests/test_navigation_ekf.py checks the
covariance against that recursion.

**Outputs without jumps** (``correction_time``, as the per-axis observer's): a 1 Hz acoustic fix is a step in the
estimate; with correction_time > 0 the outputs take it in as an offset that decays as exp(-t / correction_time).

**Implementations** (docs/navigation.md): the whole filter step in C (controllers/native/uvcosim_navigation.c,
``backend = "c"``, the default where it builds), which the controller-side FMU ``NavigationEKF`` also runs, and the
numpy filter of this module (``backend = "python"``), the reference the tests hold the C one to.

Initial state: eta = eta_meas(t0), nu = 0, v_c = 0, d = 0, n = 0; covariance: the pose the first fix (its noise
stationary and correlated with it), the velocity ``initial_velocity_std``^2 (1 (m/s, rad/s)^2), v_c
``initial_current_std``^2 (0.5^2 (m/s)^2), d 0.01^2 (rad/s^2)^2.
"""
from __future__ import annotations

import ctypes
import math

import numpy as np
import scipy.linalg

from uvcosim.cosim.system.slave import Input, Output, Parameter, PythonSlave

from . import native_library
from .slave_parameters import require_range
from .vehicle import J_apply, J_inv_apply, _check_pitch, load_hydrodynamics, rotation_matrix

NX = 30
I_ETA, I_NU, I_VC, I_D, I_N1, I_N = 0, 6, 12, 15, 18, 24
# the C kernel's limits and its output vector (UVN_NAV_* of controllers/native/uvcosim_navigation.h)
NAV_MAX_NODES, NAV_MAX_STEPS, NAV_MAX_NODE_FIXES, NAV_N_OUT = 256, 16384, 32, 42
_OUT_SLICES = [("x1_hat", 0, 6), ("x2_hat", 6, 12), ("eta_dot_hat", 12, 18), ("nu_hat", 18, 24),
               ("current_hat", 24, 27), ("bias_hat", 27, 30), ("noise_hat", 30, 36), ("pose_std", 36, 42)]


def model_block(hyd) -> np.ndarray:
    """The C kernel's model block (UVN_NAV_MODEL_SIZE doubles, uvcosim_navigation.h) of a Hydrodynamics: M^-1, M_RB,
    the symmetric part of M_A (row-major), D_lin, D_quad, W, B (buoyancy), r_g, r_b."""
    return np.concatenate([hyd.vehicle.M_inv.ravel(), hyd.M_RB.ravel(), hyd.M_A_sym.ravel(), hyd.D_lin, hyd.D_quad,
                           [hyd.W, hyd.Bu], hyd.r_g, hyd.r_b]).astype(float)


def noise_intensity(rms: float, tau: float) -> float:
    """Intensity of w_n that gives the stationary std ``rms`` of n (n1_dot = (w_n - n1)/tau, n_dot = (n1 - n)/tau)."""
    a = 1.0 / tau
    A = np.array([[-a, 0.0], [a, -a]])
    P = scipy.linalg.solve_continuous_lyapunov(A, -np.diag([a * a, 0.0]))  # unit intensity
    return rms * rms / P[1, 1]


def discretise(F: np.ndarray, Qc: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Qd) of x_dot = F x + w, E[w w^T] = Qc delta, over T: Van Loan's exponential (below) by its
    Taylor series to third order, Phi = I + F T + (F T)^2/2 + (F T)^3/6, Qd = Qc T + (F Qc + Qc F^T) T^2/2 +
    (F^2 Qc + 2 F Qc F^T + Qc F^T^2) T^3/6 (error O((|F| T)^4): |F| T is about 0.02 at T = 10 ms)."""
    n = F.shape[0]
    FT = F * T
    FT2 = FT @ FT
    Phi = np.eye(n) + FT + 0.5 * FT2 + FT2 @ FT / 6.0
    FQ = F @ Qc
    Qd = Qc * T + (FQ + FQ.T) * (T * T / 2.0) + (F @ FQ + 2.0 * FQ @ F.T + (F @ FQ).T) * (T ** 3 / 6.0)
    return Phi, 0.5 * (Qd + Qd.T)


def van_loan(F: np.ndarray, Qc: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Qd) of x_dot = F x + w, E[w w^T] = Qc delta, over T (Van Loan 1978), exactly (the reference)."""
    n = F.shape[0]
    G = np.zeros((2 * n, 2 * n))
    G[:n, :n], G[:n, n:], G[n:, n:] = -F, Qc, F.T
    E = scipy.linalg.expm(G * T)
    Phi = E[n:, n:].T
    Qd = Phi @ E[:n, n:]
    return Phi, 0.5 * (Qd + Qd.T)


class NavigationEKF(PythonSlave):
    """Extended Kalman filter on the full nominal model, each channel's fixes at their own times (module docstring)."""

    INPUTS = [Input("eta_meas", 6, "m, rad", "measured pose, channel by channel (held between fixes)"),
              Input("eta_meas_time", 6, "s", "time of the sample each channel of eta_meas holds (the plant's)"),
              Input("u", 8, "N", "thrust the vehicle receives (the same u the plant receives)")]
    OUTPUTS = [Output("x1_hat", 6, "m, rad", "estimate of x1 = eta (now)"),
               Output("x2_hat", 6, "m/s, rad/s", "estimate of x2 = eta_dot - T1 eta (the law's coordinates (3))"),
               Output("eta_dot_hat", 6, "m/s, rad/s", "velocity estimate J(eta_hat) nu_hat (eta frame)"),
               Output("nu_hat", 6, "m/s, rad/s", "body velocity estimate"),
               Output("current_hat", 3, "m/s", "estimate of the water's velocity (NED) that the damping sees"),
               Output("bias_hat", 3, "rad/s^2", "estimate d of the unmodelled angular eta-acceleration"),
               Output("noise_hat", 6, "m, rad", "estimate of the sensor's colored noise now"),
               Output("pose_std", 6, "m, rad", "the filter's standard deviation of the pose estimate at the last node")]
    PARAMETERS = [
        Parameter("vehicle", "", description="vehicle file (JSON like fmu_plant/rexrov.json); empty: the project's RexROV file"),
        Parameter("model", "truth", description="added mass in M: 'truth' (the file's full M_A, D1) or 'nominal'"),
        Parameter("damping", "nominal", description="damping assumed: 'nominal' (nominal_model_for_controllers) or 'truth'"),
        Parameter("T1", 2.5, 6, "1/s", "the law's coordinate gain T1 (3), for x2_hat; paper 2.5 I"),
        Parameter("noise_rms", 0.0707, 6, "m, rad", "stationary std of each channel's colored noise (the sensing case's)"),
        Parameter("noise_tau", 0.5, unit="s", description="time constant of each of the noise's two low-pass sections"),
        Parameter("fix_noise", [0.02, 0.02, 0.02, 0.02, 0.02, 0.02], 6, "m, rad",
                  "std of the white error of one fix the filter assumes (its measurement weight; > 0)"),
        Parameter("accel_noise", [0.03, 0.03, 0.03, 0.1, 0.1, 0.03], 6, "m/s^2/sqrt(Hz), rad/s^2/sqrt(Hz)",
                  "white body acceleration the model misses"),
        Parameter("current_walk", 0.01, unit="m/s/sqrt(s)", description="random-walk intensity of the water's velocity"),
        Parameter("bias_walk", 0.003, unit="rad/s^2/sqrt(s)", description="random-walk intensity of the angular bias d"),
        Parameter("min_fix_interval", 0.01, unit="s", description="least time between two fixes of one channel (a "
                                                                  "continuous channel gives one every this)"),
        Parameter("cov_period", 0.01, unit="s", description="spacing of the covariance nodes (a multiple of the step)"),
        Parameter("history", 2.0, unit="s", description="how far back a late fix may describe (the longest latency)"),
        Parameter("correction_time", 0.0, unit="s", description="time constant over which a fix's correction "
                                                                 "enters the outputs (0: at once)"),
        Parameter("initial_velocity_std", 1.0, unit="m/s, rad/s", description="std of the initial body velocity (nu = 0)"),
        Parameter("initial_current_std", 0.5, unit="m/s", description="std of the initial water velocity (v_c = 0)"),
        Parameter("backend", "auto", description="the filter that runs: 'c' (the whole filter in "
                                                 "controllers/native/uvcosim_navigation.c), 'python' (this module's "
                                                 "numpy filter, the reference), 'auto' (c if it builds, else python)"),
    ]
    FEEDTHROUGH = {p.name: ["eta_meas", "eta_meas_time"] for p in OUTPUTS}
    backend: str | None = None  # "c" or "python" once set up (metadata may be asked before)
    fixes = 0
    late_fixes_dropped = 0

    def operating_point(self):
        """No input is replaced at t0: the filter starts from the host's first eta_meas, eta_meas_time (its first
        fix), in the Python slave and in the FMU alike (fmu_controllers/src/navigation_ekf_core.c)."""
        return {}

    # -- set-up -------------------------------------------------------------------------------
    def setup(self, start_time):
        p = self.p
        require_range(self, "T1", "T1 is a positive-definite diagonal matrix, paper (3)", low=0.0)
        require_range(self, "noise_rms", "a standard deviation", low=0.0, low_inclusive=True)
        require_range(self, "noise_tau", "a time constant", low=0.0)
        require_range(self, "fix_noise", "a standard deviation (> 0: every update needs R > 0)", low=0.0)
        require_range(self, "accel_noise", "an intensity", low=0.0, low_inclusive=True)
        require_range(self, "current_walk", "an intensity", low=0.0, low_inclusive=True)
        require_range(self, "bias_walk", "an intensity", low=0.0, low_inclusive=True)
        require_range(self, "min_fix_interval", "a time", low=0.0, low_inclusive=True)
        require_range(self, "cov_period", "a time", low=0.0)
        require_range(self, "history", "a time", low=0.0, high=60.0, high_inclusive=True)
        require_range(self, "correction_time", "a time constant", low=0.0, low_inclusive=True)
        require_range(self, "initial_velocity_std", "a standard deviation", low=0.0)
        require_range(self, "initial_current_std", "a standard deviation", low=0.0)
        try:
            self._hyd = load_hydrodynamics(p["vehicle"], p["model"], p["damping"])
        except ValueError as exc:
            raise ValueError(f"{self.name}: parameters vehicle = {p['vehicle']!r}, model = {p['model']!r}, "
                             f"damping = {p['damping']!r}: {exc}") from None
        if self._hyd.vehicle.n_thrusters != self.ports["u"].size:
            raise ValueError(f"{self.name}: the vehicle file has {self._hyd.vehicle.n_thrusters} thrusters, input u has "
                             f"{self.ports['u'].size}")
        self._Minv, self._B = self._hyd.vehicle.M_inv, self._hyd.vehicle.B
        hyd = self._hyd
        self._model = model_block(hyd)
        self._c = None
        if p["backend"] not in ("auto", "python", "c"):
            raise ValueError(f"{self.name}: parameter backend = {p['backend']!r} is not one of auto, python, c")
        if p["backend"] != "python":
            try:
                self._c = _c_kernel()
            except native_library.NativeUnavailable as exc:
                if p["backend"] == "c":
                    raise ValueError(f"{self.name}: backend = 'c': {exc}") from None
        self.backend = "c" if self._c is not None else "python"
        if self._c is not None and math.ceil(p["history"] / p["cov_period"]) + 2 > NAV_MAX_NODES:
            raise ValueError(f"{self.name}: parameters history = {p['history']!r} s, cov_period = {p['cov_period']!r} s: "
                             f"the C kernel keeps at most {NAV_MAX_NODES - 2} covariance periods of history "
                             f"(backend = 'python' keeps any)")
        self._a = 1.0 / p["noise_tau"]
        rms = np.asarray(p["noise_rms"], dtype=float)
        self._s_n = np.array([noise_intensity(r, p["noise_tau"]) for r in rms])
        q = np.zeros(NX)
        q[I_NU:I_NU + 6] = np.asarray(p["accel_noise"], dtype=float) ** 2
        q[I_VC:I_VC + 3] = p["current_walk"] ** 2
        q[I_D:I_D + 3] = p["bias_walk"] ** 2
        q[I_N1:I_N1 + 6] = self._s_n * self._a ** 2
        self._Qc = np.diag(q)
        self._R = np.asarray(p["fix_noise"], dtype=float) ** 2
        # the noise block of the Jacobian (exact, constant)
        self._F_noise = np.zeros((12, 12))
        a = self._a
        self._F_noise[:6, :6] = -a * np.eye(6)
        self._F_noise[6:, :6] = a * np.eye(6)
        self._F_noise[6:, 6:] = -a * np.eye(6)
        # stationary covariance of (n1, n) per channel
        A = np.array([[-a, 0.0], [a, -a]])
        self._Pn = [scipy.linalg.solve_continuous_lyapunov(A, -np.diag([s * a * a, 0.0])) for s in self._s_n]
        self._T1 = np.array(p["T1"], dtype=float)
        self._y = np.array(self.inp["eta_meas"], dtype=float)
        self._yt = np.array(self.inp["eta_meas_time"], dtype=float)
        self._fresh = True
        self.fixes = 0
        self.late_fixes_dropped = 0
        if self._c is not None:  # the whole filter in C (uvcosim_navigation.c): parameters and its state
            raw = np.concatenate([self._model, self._B.ravel(), self._T1, rms, np.asarray(p["fix_noise"], dtype=float),
                                  np.asarray(p["accel_noise"], dtype=float),
                                  [p["noise_tau"], p["current_walk"], p["bias_walk"], p["min_fix_interval"],
                                   p["cov_period"], p["history"], p["correction_time"], p["initial_velocity_std"],
                                   p["initial_current_std"]]]).astype(float)
            self._cp = ctypes.create_string_buffer(self._c.params_size)
            self._cs = ctypes.create_string_buffer(self._c.state_size)
            self._c.prepare(self._cp, _ptr(raw))
            self._cout = np.zeros(NAV_N_OUT)
            # the mean and the covariance at the newest node, read in place from the C state's head
            self._x = np.frombuffer(self._cs, dtype=float, count=NX)
            self._P = np.frombuffer(self._cs, dtype=float, count=NX * NX, offset=8 * NX).reshape(NX, NX)

    def _c_status(self, status: int, t: float) -> None:
        """A ValueError for a C kernel status (uvcosim_navigation.h), naming the value."""
        if status == 0:
            return
        x = self._x
        msg = {-1: f"pitch theta = {x[4]!r} rad: J(eta) is singular at +-90 deg",
               -2: f"the estimate became non-finite at t = {t:.6g} s",
               -3: f"parameter cov_period = {self.p['cov_period']!r} s is not a multiple of the communication step "
                   f"{self._h!r} s",
               -4: f"communication step differs from the first ({self._h} s): the covariance grid needs a fixed step",
               -5: f"parameters history = {self.p['history']!r} s, cov_period = {self.p['cov_period']!r} s with step "
                   f"{self._h!r} s need more than the C kernel's {NAV_MAX_NODES} nodes or {NAV_MAX_STEPS} steps",
               -6: f"more than {NAV_MAX_NODE_FIXES} fixes describe one covariance node (min_fix_interval = "
                   f"{self.p['min_fix_interval']!r} s is too short for cov_period = {self.p['cov_period']!r} s)",
               -7: "a non-finite input (eta_meas, eta_meas_time or u)"}.get(status, f"C kernel status {status}")
        raise ValueError(f"{self.name}: {msg}")

    # -- the model ------------------------------------------------------------------------------
    def rates(self, x18: np.ndarray, Bu: np.ndarray) -> np.ndarray:
        """d/dt of [eta, nu, v_c, d] (the model of the module docstring, without the white noises)."""
        hyd = self._hyd
        eta, nu, vc, d = x18[0:6], x18[6:12], x18[12:15], x18[15:18]
        nu_r = nu.copy()
        nu_r[:3] -= rotation_matrix(eta[3], eta[4], eta[5]).T @ vc
        nu_dot = self._Minv @ (Bu - hyd.coriolis_times(hyd.M_RB, nu) - hyd.coriolis_times(hyd.M_A_sym, nu_r)
                               - (hyd.D_lin + hyd.D_quad * np.abs(nu_r)) * nu_r - hyd.restoring(eta))
        d6 = np.zeros(6)
        d6[3:] = d
        out = np.zeros(18)
        out[0:6] = J_apply(eta, nu)
        out[6:12] = nu_dot + J_inv_apply(eta, d6)
        return out

    def jacobian(self, x: np.ndarray, Bu: np.ndarray) -> np.ndarray:
        """F = df/dx at x (forward differences on the first 18 states; B u enters affinely, so any u)."""
        F = np.zeros((NX, NX))
        if self._c is not None:
            F18 = np.zeros(18 * 18)
            xc = np.ascontiguousarray(x, dtype=float)
            if self._c.jacobian(_ptr(self._model), _ptr(xc), _ptr(np.ascontiguousarray(Bu, dtype=float)), _ptr(F18)):
                raise ValueError(f"{self.name}: pitch theta = {x[4]!r} rad: J(eta) is singular at +-90 deg")
            F[:18, :18] = F18.reshape(18, 18)
            F[18:, 18:] = self._F_noise
            return F
        x18 = x[:18].copy()
        f0 = self.rates(x18, Bu)
        for i in range(18):
            e = 1e-6 * max(1.0, abs(x18[i]))
            x18[i] += e
            F[:18, i] = (self.rates(x18, Bu) - f0) / e
            x18[i] -= e
        F[18:, 18:] = self._F_noise
        return F

    def _propagate_many(self, x: np.ndarray, h: float, Bu: np.ndarray) -> np.ndarray:
        """The mean over len(Bu) steps of h, B u held over each (rows of Bu)."""
        if self._c is not None:
            x = np.ascontiguousarray(x, dtype=float).copy()
            Bu = np.ascontiguousarray(Bu, dtype=float)
            if self._c.propagate(_ptr(self._model), _ptr(x), _ptr(Bu), len(Bu), h, self._a):
                raise ValueError(f"{self.name}: pitch theta = {x[4]!r} rad: J(eta) is singular at +-90 deg")
            return x
        for row in Bu:
            x = self._propagate(x, h, row)
        return x

    def _propagate(self, x: np.ndarray, h: float, Bu: np.ndarray) -> np.ndarray:
        """The mean from t to t + h with B u held: Heun on [eta, nu] (v_c, d constant), exact on the noise states."""
        x = x.copy()
        k1 = self.rates(x[:18], Bu)
        xp = x[:18] + h * k1
        k2 = self.rates(xp, Bu)
        x[:12] += 0.5 * h * (k1[:12] + k2[:12])
        decay = math.exp(-self._a * h)
        n1, n = x[I_N1:I_N1 + 6].copy(), x[I_N:I_N + 6].copy()
        x[I_N1:I_N1 + 6] = decay * n1
        x[I_N:I_N + 6] = decay * (n + self._a * h * n1)
        _check_pitch(x[4])
        return x

    def _update(self, x: np.ndarray, P: np.ndarray, c: int, y: float) -> tuple[np.ndarray, np.ndarray]:
        """Scalar update with channel c's fix y = eta_c + n_c + r_c."""
        PH = P[:, c] + P[:, I_N + c]
        S = PH[c] + PH[I_N + c] + self._R[c]
        K = PH / S
        r = y - x[c] - x[I_N + c]
        x = x + K * r
        P = P - np.outer(K, PH)
        return x, 0.5 * (P + P.T)

    # -- the slave ------------------------------------------------------------------------------
    def set_input(self, name, value):
        if name in ("eta_meas", "eta_meas_time"):
            (self._y if name == "eta_meas" else self._yt)[:] = value
            self._fresh = True
            if getattr(self, "_c", None) is not None and getattr(self, "_c_started", False):
                self._c.set_meas(self._cs, _ptr(self._y), _ptr(self._yt))
        else:
            super().set_input(name, value)

    def initialize(self, t):
        if self._c is not None:
            self._h = None
            self._c_status(self._c.init(self._cp, self._cs, _ptr(self._y), _ptr(self._yt), t), t)
            self._c_started = True
            self._fresh = False
            return
        x = np.zeros(NX)
        x[:6] = self._y
        P = np.zeros((NX, NX))
        for c in range(6):
            Pn = self._Pn[c]
            P[c, c] = Pn[1, 1] + self._R[c]  # eta = y - n - r
            P[c, I_N + c] = P[I_N + c, c] = -Pn[1, 1]
            P[c, I_N1 + c] = P[I_N1 + c, c] = -Pn[0, 1]
            P[I_N1 + c, I_N1 + c], P[I_N1 + c, I_N + c] = Pn[0, 0], Pn[0, 1]
            P[I_N + c, I_N1 + c], P[I_N + c, I_N + c] = Pn[1, 0], Pn[1, 1]
            P[I_NU + c, I_NU + c] = self.p["initial_velocity_std"] ** 2
        for i in range(3):
            P[I_VC + i, I_VC + i] = self.p["initial_current_std"] ** 2
            P[I_D + i, I_D + i] = 1e-4
        self._x = x                        # the mean now (updated in place from here on)
        self._P = P                        # at the newest node, after its fixes
        self._bu_now = np.zeros(6)
        if self._c is not None:            # the addresses the per-step C call takes
            self._addr = (_ptr(self._model), _ptr(self._x), _ptr(self._bu_now))
        self._t0 = t
        self._k = 0                        # communication steps since t0
        self._h = None
        self._last_fix_t = self._yt.copy()  # the newest sample time taken, per channel
        self._offset_eta, self._offset_rate = np.zeros(6), np.zeros(6)
        self._tc = float(self.p["correction_time"])
        self._fresh = False

    def _setup_grid(self, h):
        self._h = h
        n_per = self.p["cov_period"] / h
        self._N = int(round(n_per))
        if self._N < 1 or abs(n_per - self._N) > 1e-6:
            raise ValueError(f"{self.name}: parameter cov_period = {self.p['cov_period']!r} s is not a multiple of the "
                             f"communication step {h!r} s")
        self._Dt = self._N * h
        self._nodes = int(math.ceil(self.p["history"] / self._Dt)) + 2
        self._xp = np.zeros((self._nodes, NX))          # a-priori mean at node j (ring index j % nodes)
        self._Pp = np.zeros((self._nodes, NX, NX))      # a-priori covariance
        self._Phi = np.zeros((self._nodes, NX, NX))     # transition from node j to j + 1
        self._Qd = np.zeros((self._nodes, NX, NX))
        self._fixes: dict[int, list[tuple[int, float]]] = {}
        self._Bu = np.zeros((self._nodes * self._N, 6))  # B u of every step (the thrust's generalised force)
        self._xp[0], self._Pp[0] = self._x, self._P
        self._phi_ready = -1                            # newest node whose transition is computed

    def _node_now(self) -> int:
        return self._k // self._N

    def _collect_fixes(self, t) -> list[tuple[int, int, float]]:
        """New fixes (node, channel, value) from the channels whose sample time moved on."""
        h = self._h or 0.0
        new = []
        for c in range(6):
            ts = float(self._yt[c])
            if ts > self._last_fix_t[c] + self.p["min_fix_interval"] - 0.5 * h and ts <= t + 0.5 * h:
                self._last_fix_t[c] = ts
                j = int(round((ts - self._t0) / self._Dt)) if self._h else 0
                new.append((min(j, self._node_now()) if self._h else 0, c, float(self._y[c])))
        return new

    def _rerun(self, j0: int) -> None:
        """From node j0's a-priori state forward to now, applying every stored fix (module docstring)."""
        jn, nodes, N = self._node_now(), self._nodes, self._N
        x, P = self._xp[j0 % nodes].copy(), self._Pp[j0 % nodes].copy()
        for j in range(j0, jn + 1):
            if j > j0:
                self._xp[j % nodes], self._Pp[j % nodes] = x, P
            for c, y in self._fixes.get(j, ()):
                x, P = self._update(x, P, c, y)
            last = self._k if j == jn else (j + 1) * N
            if last > j * N:  # the steps of node j's interval lie in one stretch of the ring (N divides it)
                m0 = (j * N) % (nodes * N)
                x = self._propagate_many(x, self._h, self._Bu[m0:m0 + last - j * N])
            if j < jn:
                Phi, Qd = self._Phi[j % nodes], self._Qd[j % nodes]
                P = Phi @ P @ Phi.T + Qd
        self._x[:] = x  # in place: the C kernel holds its address
        self._P = 0.5 * (P + P.T)

    def _take_fixes(self, t) -> None:
        new = self._collect_fixes(t)
        if not new:
            return
        if self._h is None:  # before the first step: the fixes describe t0
            for _, c, y in new:
                x, self._P = self._update(self._x, self._P, c, y)
                self._x[:] = x
                self.fixes += 1
            return
        jn = self._node_now()
        oldest = max(jn - self._nodes + 2, 0)  # a sample time before t0 describes no node
        for j, c, y in new:
            if j < oldest:
                self.late_fixes_dropped += 1
                continue
            self._fixes.setdefault(j, []).append((c, y))
            self.fixes += 1
        kept = [j for j, _, _ in new if j >= oldest]
        if kept:
            before = (self._x[:6].copy(), J_apply(self._x[:6], self._x[6:12]))
            self._rerun(min(kept))
            if self._tc > 0:
                self._offset_eta += before[0] - self._x[:6]
                self._offset_rate += before[1] - J_apply(self._x[:6], self._x[6:12])
        for j in [j for j in self._fixes if j < oldest]:
            del self._fixes[j]

    def evaluate(self, t):
        if self._c is not None:
            self._c_status(self._c.evaluate(self._cp, self._cs, t, _ptr(self._cout)), t)
            v, out = self._cout, self.out
            for name, a, b in _OUT_SLICES:
                out[name][:] = v[a:b]
            return
        if self._fresh:
            self._fresh = False
            self._take_fixes(t)
        x, out = self._x, self.out
        eta = x[:6] + self._offset_eta
        eta_dot = J_apply(x[:6], x[6:12]) + self._offset_rate
        out["x1_hat"][:] = eta
        out["eta_dot_hat"][:] = eta_dot
        out["x2_hat"][:] = eta_dot - self._T1 * eta
        out["nu_hat"][:] = J_inv_apply(eta, eta_dot)
        out["current_hat"][:] = x[I_VC:I_VC + 3]
        out["bias_hat"][:] = x[I_D:I_D + 3]
        out["noise_hat"][:] = x[I_N:I_N + 6]
        out["pose_std"][:] = np.sqrt(np.maximum(np.diag(self._P)[:6], 0.0))

    def advance(self, t, h):
        if self._c is not None:
            if self._h is None:
                self._h = h
            u = np.ascontiguousarray(self.inp["u"], dtype=float)
            self._c_status(self._c.advance(self._cp, self._cs, t, h, _ptr(u)), t + h)
            return
        if self._fresh:
            self.evaluate(t)
        if self._h is None:
            self._setup_grid(h)
        elif abs(h - self._h) > 1e-12 * max(1.0, h):
            raise ValueError(f"{self.name}: communication step {h} s differs from the first ({self._h} s): the "
                             f"covariance grid needs a fixed step")
        nodes, N = self._nodes, self._N
        j = self._node_now()
        Bu = self._bu_now
        np.dot(self._B, self.inp["u"], out=Bu)
        if self._k % N == 0 and self._phi_ready < j:  # leaving node j: linearise at the estimate
            F = self.jacobian(self._x, Bu)
            self._Phi[j % nodes], self._Qd[j % nodes] = discretise(F, self._Qc, self._Dt)
            self._phi_ready = j
        self._Bu[self._k % (nodes * N)] = Bu
        if self._c is not None:
            if self._c.propagate(*self._addr, 1, h, self._a):
                raise ValueError(f"{self.name}: pitch theta = {self._x[4]!r} rad: J(eta) is singular at +-90 deg")
        else:
            self._x[:] = self._propagate(self._x, h, Bu)
        self._k += 1
        if self._k % N == 0:  # arriving at node j + 1: its a-priori covariance
            Phi, Qd = self._Phi[j % nodes], self._Qd[j % nodes]
            self._P = Phi @ self._P @ Phi.T + Qd
            self._P = 0.5 * (self._P + self._P.T)
            self._xp[(j + 1) % nodes], self._Pp[(j + 1) % nodes] = self._x, self._P
            self._fixes.pop(j + 1 - nodes, None)
        if self._tc > 0:
            decay = math.exp(-h / self._tc)
            self._offset_eta *= decay
            self._offset_rate *= decay
        if not np.all(np.isfinite(self._x)):
            raise ValueError(f"{self.name}: the estimate became non-finite at t = {t + h:.6g} s")

    def metadata(self) -> dict:
        if getattr(self, "_c", None) is not None and getattr(self, "_c_started", False):
            fixes, dropped = ctypes.c_int64(), ctypes.c_int64()
            self._c.counts(self._cs, ctypes.byref(fixes), ctypes.byref(dropped))
            self.fixes, self.late_fixes_dropped = fixes.value, dropped.value
        return {"backend": self.backend, "fixes": self.fixes, "late_fixes_dropped": self.late_fixes_dropped, "model": self.p["model"],
                "damping": self.p["damping"], "noise_rms": list(map(float, self.p["noise_rms"]))}


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.c_void_p)


class _CKernel:
    def __init__(self, lib):
        vp, d, i = ctypes.c_void_p, ctypes.c_double, ctypes.c_int
        if lib.uvn_nav_model_size() != 128:
            raise native_library.NativeUnavailable("uvcosim_navigation.c: model block size differs from the binding's")
        self.rates = lib.uvn_nav_rates
        self.rates.argtypes, self.rates.restype = [vp, vp, vp, vp], i
        self.propagate = lib.uvn_nav_propagate
        self.propagate.argtypes, self.propagate.restype = [vp, vp, vp, i, d, d], i
        self.jacobian = lib.uvn_nav_jacobian
        self.jacobian.argtypes, self.jacobian.restype = [vp, vp, vp, vp], i
        lib.uvn_nav_params_size.restype = lib.uvn_nav_state_size.restype = ctypes.c_long
        self.params_size, self.state_size = lib.uvn_nav_params_size(), lib.uvn_nav_state_size()
        for name, args, res in (("prepare", [vp, vp], None), ("init", [vp, vp, vp, vp, d], i),
                                ("set_meas", [vp, vp, vp], None), ("evaluate", [vp, vp, d, vp], i),
                                ("advance", [vp, vp, d, d, vp], i), ("counts", [vp, vp, vp], None)):
            fn = getattr(lib, "uvn_nav_" + name)
            fn.argtypes, fn.restype = args, res
            setattr(self, name, fn)


_KERNEL: _CKernel | None = None


def _c_kernel() -> _CKernel:
    """The C model of the shared native library (built with the other kernels, native_library)."""
    global _KERNEL
    if _KERNEL is None:
        _KERNEL = _CKernel(native_library.load_library().lib)
    return _KERNEL
