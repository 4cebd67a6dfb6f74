/*
 * ProposedDigitalController as a model core of the shared FMI layer: the reference path (53) (or sines),
 * the Nussbaum state observer (7)-(10) and the region tracking controller (37) of one computer,
 * in their internal order (fmu_controllers/combined.py), over the kernels of controllers/native:
 * at t_k the path, then the observer's outputs, then the controller's from them; over the step
 * the observer with u(t_k), F_hat(t_k), the controller with its inputs of t_k. The parameters are
 * the three slaves', prefixed trajectory., observer., controller. (P_trajectory_offset, ...).
 */
#include <math.h>

#include "glibc_compat.h"
#include "uvcosim_native.h"

#include "ctl_vars.h"
#include "ctl_path.h"

#define OUT_CTL 0                                     /* controller outputs in out[] (UVN_CTL_OUT_SIZE) */
#define OUT_OBS UVN_CTL_OUT_SIZE                      /* then the observer's (UVN_OBS_OUT_SIZE) */
#define OUT_TRJ (UVN_CTL_OUT_SIZE + UVN_OBS_OUT_SIZE) /* then x_d, x_d_dot (12) */

typedef struct {
    ctl_path_t path;
    uvn_observer_params op;
    uvn_controller_params cp;
    double obs_state[UVN_OBS_STATE_SIZE];
    double ctl_state[UVN_CTL_STATE_SIZE];
    double obs_in[UVN_OBS_IN_SIZE]; /* eta_meas, u, F_hat */
    double ctl_in[UVN_CTL_IN_SIZE]; /* eta_meas, x1_hat, x2_hat, x_d, x_d_dot */
} ctl_model_t;
#define CTL_MUTABLE_FROM obs_state /* the parameters come first, a step changes what follows */

#include "ctl_core.h"
#include "ctl_checks.h"

static int range(const ctl_data_t *d, const char *name, int at, int count, double low, double high, int low_incl,
                 const char *source, char *err, size_t n)
{ return ctl_require_range(d, name, at, count, low, high, low_incl, 0, source, err, n); }

static int ctl_check(const ctl_data_t *d, char *err, size_t n)
{
    static const char *const positive[] = { "observer.k0", "observer.k1", "observer.k2", "observer.k3", "observer.k4",
                                            "observer.k5", "observer.k6", "observer.a1", "observer.a2" };
    static const int at[] = { P_observer_k0, P_observer_k1, P_observer_k2, P_observer_k3, P_observer_k4,
                              P_observer_k5, P_observer_k6, P_observer_a1, P_observer_a2 };
    size_t k;
    int i;
    /* the observer (nussbaum_observer_core.c) */
    if (range(d, "observer.T1", P_observer_T1, 6, 0.0, NAN, 0, "T1 is a positive-definite diagonal matrix, paper (3)",
              err, n) ||
        range(d, "observer.alpha", P_observer_alpha, 1, 0.0, 1.0, 0, "paper (9)", err, n) ||
        range(d, "observer.obs_gamma1", P_observer_obs_gamma1, 1, 0.0, 1.0, 0, "paper (9)", err, n) ||
        range(d, "observer.obs_gamma2", P_observer_obs_gamma2, 1, 1.0, NAN, 0, "paper (9)", err, n))
        return -1;
    for (k = 0; k < sizeof(at) / sizeof(at[0]); k++)
        if (range(d, positive[k], at[k], 1, 0.0, NAN, 0, "a positive constant, paper (9)", err, n)) return -1;
    if (range(d, "observer.P1", P_observer_P1, 6, 0.0, NAN, 0, "positive-definite diagonal matrix, paper (9) and (11)",
              err, n) ||
        range(d, "observer.P2", P_observer_P2, 6, 0.0, NAN, 0, "positive-definite diagonal matrix, paper (9) and (11)",
              err, n) ||
        range(d, "observer.p0", P_observer_p0, 1, 0.0, NAN, 0,
              "p1(t) = p2(t) = p0 + tanh(t/p_tau) are positive, paper (9)", err, n) ||
        range(d, "observer.p_tau", P_observer_p_tau, 1, 0.0, NAN, 0, "time constant of p1(t), p2(t), paper (9)", err,
              n) ||
        range(d, "observer.substep", P_observer_substep, 1, 0.0, NAN, 0, "internal RK4 step", err, n))
        return -1;
    for (i = 0; i < 6; i++) {
        double T1 = d->par[P_observer_T1 + i], L1 = d->par[P_observer_L1 + i], L2 = d->par[P_observer_L2 + i];
        if (!(L1 > 0.0 && T1 * L1 + L2 > 0.0)) {
            snprintf(err, n,
                     "DOF %d: gains observer.T1 = %.17g, observer.L1 = %.17g, observer.L2 = %.17g make the observer "
                     "error matrix A0 = [[T1 - L1, 1], [-T1^2 - L2, -T1]] not Hurwitz (unstable); need L1 > 0 and "
                     "T1 L1 + L2 > 0 (Lemma 2: (11) with P > 0 needs A0 Hurwitz)",
                     i + 1, T1, L1, L2);
            return -1;
        }
    }
    /* the controller (filtered_backstepping_core.h, law 0) */
    if (range(d, "controller.T1", P_controller_T1, 6, 0.0, NAN, 0,
              "T1 is a positive-definite diagonal matrix, paper (3)", err, n) ||
        range(d, "controller.theta", P_controller_theta, 1, 0.0, NAN, 0, "command filter time constant, paper (27)",
              err, n) ||
        range(d, "controller.b3", P_controller_b3, 1, 0.0, NAN, 0, "positive gain of u1, paper (37) and (55)", err,
              n) ||
        range(d, "controller.rho_b", P_controller_rho_b, 1, 0.0, NAN, 0, "positive tanh width, paper (37) and (38)",
              err, n) ||
        range(d, "controller.Gamma1", P_controller_Gamma1, 1, 0.0, NAN, 0,
              "positive adaptation gain, paper (38) and (39)", err, n) ||
        range(d, "controller.Gamma2", P_controller_Gamma2, 1, 0.0, NAN, 0,
              "positive adaptation gain, paper (38) and (39)", err, n) ||
        range(d, "controller.beta1", P_controller_beta1, 1, 0.0, NAN, 1, "leakage of the adaptive law, paper (38)", err,
              n) ||
        range(d, "controller.beta2", P_controller_beta2, 1, 0.0, NAN, 1, "leakage of the adaptive law, paper (38)", err,
              n) ||
        range(d, "controller.sigma", P_controller_sigma, 1, 0.0, NAN, 0, "RBF width, paper (35)", err, n) ||
        range(d, "controller.mu_rho", P_controller_mu_rho, 6, 0.0, NAN, 0,
              "decay rate of the performance function, Sec. 3.2 and (51)", err, n) ||
        range(d, "controller.eps1", P_controller_eps1, 6, 0.0, NAN, 0,
              "eps1 is a positive vector, the dead zone of H_n (25)", err, n) ||
        range(d, "controller.substep", P_controller_substep, 1, 0.0, NAN, 0, "internal RK4 step", err, n) ||
        range(d, "controller.b1", P_controller_b1, 1, 0.0, NAN, 0, "positive gain of alpha_c, paper (29) and (49)", err,
              n) ||
        range(d, "controller.b2", P_controller_b2, 1, 0.0, NAN, 0, "positive gain of alpha_c, paper (29)", err, n) ||
        range(d, "controller.l1", P_controller_l1, 1, 0.0, NAN, 0,
              "positive exponent of z/(rho - z) in alpha_c, paper (29)", err, n))
        return -1;
    for (i = 0; i < 6; i++) {
        double r0 = d->par[P_controller_rho_0 + i], ri = d->par[P_controller_rho_inf + i],
               e = d->par[P_controller_eps1 + i];
        if (!(r0 > ri && ri > e && e > 0.0)) {
            snprintf(err, n,
                     "DOF %d: need controller.rho_0 > controller.rho_inf > controller.eps1 > 0 (Sec. 3.2, (51): the "
                     "band must contain the dead zone), got %.17g, %.17g, %.17g",
                     i + 1, r0, ri, e);
            return -1;
        }
    }
    return 0;
}

static void ctl_prepare(ctl_data_t *d)
{
    uvn_observer_params *o = &d->m.op;
    uvn_controller_params *p = &d->m.cp;
    static const double lin[3] = { -0.5, 0.0, 0.5 }, ang[2] = { -0.2, 0.2 };
    int i, j, uniform = 1;
    double sigma = d->par[P_controller_sigma];
    ctl_path_prepare(&d->m.path, d->spar[S_trajectory_path], d->par + P_trajectory_offset,
                     d->par + P_trajectory_amplitude, d->par + P_trajectory_omega, d->par + P_trajectory_phase);
    for (i = 0; i < 6; i++) { /* as nussbaum_observer_core.c */
        double T1 = d->par[P_observer_T1 + i];
        o->T1[i] = T1;
        o->L1[i] = d->par[P_observer_L1 + i];
        o->L2[i] = d->par[P_observer_L2 + i];
        o->f2_gain[i] = (T1 * T1 + 1.0) * d->par[P_observer_P1 + i] / d->par[P_observer_P2 + i];
    }
    o->alpha = d->par[P_observer_alpha];
    o->g1 = d->par[P_observer_obs_gamma1];
    o->g2 = d->par[P_observer_obs_gamma2];
    o->k0 = d->par[P_observer_k0];
    o->k1 = d->par[P_observer_k1];
    o->k2 = d->par[P_observer_k2];
    o->k3 = d->par[P_observer_k3];
    o->k4 = d->par[P_observer_k4];
    o->k5 = d->par[P_observer_k5];
    o->k6 = d->par[P_observer_k6];
    o->a1 = d->par[P_observer_a1];
    o->a2 = d->par[P_observer_a2];
    o->p0 = d->par[P_observer_p0];
    o->p_tau = d->par[P_observer_p_tau];
    o->substep = d->par[P_observer_substep];
    memcpy(o->MinvB, CTL_MINVB_BY_MODEL[d->spar[S_observer_model]], sizeof(o->MinvB));
    o->share_W = d->bpar[PB_observer_share_W];
    p->kind = 0; /* as filtered_backstepping_core.h, law 0 */
    for (i = 0; i < 6; i++) {
        p->T1[i] = d->par[P_controller_T1 + i];
        p->eps1[i] = d->par[P_controller_eps1 + i];
        p->rho_0[i] = d->par[P_controller_rho_0 + i];
        p->rho_inf[i] = d->par[P_controller_rho_inf + i];
        p->mu_rho[i] = d->par[P_controller_mu_rho + i];
        if (p->eps1[i] != p->eps1[0] || p->rho_0[i] != p->rho_0[0] || p->rho_inf[i] != p->rho_inf[0] ||
            p->mu_rho[i] != p->mu_rho[0])
            uniform = 0;
    }
    p->uniform_band = uniform;
    p->theta = d->par[P_controller_theta];
    p->b3 = d->par[P_controller_b3];
    p->rho_b = d->par[P_controller_rho_b];
    p->Gamma1 = d->par[P_controller_Gamma1];
    p->beta1 = d->par[P_controller_beta1];
    p->Gamma2 = d->par[P_controller_Gamma2];
    p->beta2 = d->par[P_controller_beta2];
    p->substep = d->par[P_controller_substep];
    p->ff = CTL_FF_SIGN_VALUES[d->spar[S_controller_ff_sign]]; /* D8: +1 corrected (default), -1 paper */
    p->b1 = d->par[P_controller_b1];
    p->b2 = d->par[P_controller_b2];
    p->l1 = d->par[P_controller_l1];
    p->guard = 1e-9; /* spec 6.4 */
    p->inv_s2 = 1.0 / (sigma * sigma);
    for (j = 0; j < UVN_NRBF; j++) {
        double mu[6] = { lin[j / 18], lin[(j / 6) % 3], lin[(j / 2) % 3], 0.0, 0.0, ang[j % 2] }, s = 0.0;
        for (i = 0; i < 6; i++) {
            p->twice_mu_scaled[j * 6 + i] = 2.0 * mu[i] * p->inv_s2;
            s += mu[i] * mu[i];
        }
        p->mu2_scaled[j] = s * p->inv_s2;
    }
    memcpy(p->BpM, CTL_BPM_BY_MODEL[d->spar[S_controller_model]], sizeof(p->BpM));
    d->m.ctl_state[UVN_CTL_LAST_COUNTED] = NAN;
}

/* The path and the observer's outputs at t, and the controller's inputs from them. */
static int upstream(ctl_data_t *d, double t, char *err, size_t n)
{
    int i;
    ctl_path_evaluate(&d->m.path, t, d->out + OUT_TRJ);
    for (i = 0; i < 6; i++) d->m.obs_in[i] = d->in[i];
    if (uvn_observer_evaluate(&d->m.op, d->m.obs_state, d->m.obs_in, d->out + OUT_OBS) != UVN_OK)
        return ctl_pitch_error(d->in, err, n);
    for (i = 0; i < 6; i++) {
        d->m.ctl_in[i] = d->in[i];
        d->m.ctl_in[6 + i] = d->out[OUT_OBS + i];      /* x1_hat */
        d->m.ctl_in[12 + i] = d->out[OUT_OBS + 6 + i]; /* x2_hat */
        d->m.ctl_in[18 + i] = d->out[OUT_TRJ + i];     /* x_d */
        d->m.ctl_in[24 + i] = d->out[OUT_TRJ + 6 + i]; /* x_d_dot */
    }
    return 0;
}

/* issue 24: eta_meas(t0) = observer.x1_hat0; the observer starts there (D2), the path is internal */
static void ctl_operating_point(ctl_data_t *d) { memcpy(d->in, d->par + P_observer_x1_hat0, 6 * sizeof(double)); }

static int ctl_start(ctl_data_t *d, double t, char *err, size_t n)
{
    int i;
    if (ctl_require_finite_inputs(d, 0, 6, err, n)) return -1;
    for (i = 0; i < 6; i++) d->m.obs_in[i] = d->in[i];
    uvn_observer_initialize(&d->m.op, d->m.obs_state, d->m.obs_in); /* D2 */
    if (upstream(d, t, err, n)) return -1;
    if (uvn_controller_initialize(&d->m.cp, d->m.ctl_state, d->m.ctl_in, t) != UVN_OK) { /* D5 */
        snprintf(err, n, "the filter state x2c(0) = alpha_c(0) is not finite at t = %.17g s", t);
        return -1;
    }
    return 0;
}

static int ctl_evaluate(ctl_data_t *d, double t, char *err, size_t n)
{
    int i, status;
    if (upstream(d, t, err, n)) return -1;
    status = uvn_controller_evaluate(&d->m.cp, d->m.ctl_state, d->m.ctl_in, d->out + OUT_CTL, t);
    if (status == UVN_EPITCH) return ctl_pitch_error(d->in, err, n);
    if (status != UVN_OK) {
        snprintf(err, n, "u is not finite at t = %.17g s (arithmetic overflow: the loop has diverged)", t);
        return -1;
    }
    for (i = 0; i < UVN_NTHR; i++) /* the observer integrates with the u and F_hat of this point (D3) */
        d->m.obs_in[6 + i] = d->out[OUT_CTL + i];
    for (i = 0; i < 6; i++) d->m.obs_in[6 + UVN_NTHR + i] = d->out[OUT_CTL + UVN_NTHR + i];
    return 0;
}

static int ctl_advance(ctl_data_t *d, double t, double h, char *err, size_t n)
{
    int status;
    if (ctl_ensure_evaluated(d, err, n)) return -1; /* the outputs of t, whatever the master read */
    status = uvn_observer_advance(&d->m.op, d->m.obs_state, d->m.obs_in, t, h);
    if (status == UVN_EPITCH) return ctl_pitch_error(d->in, err, n);
    if (status != UVN_OK) {
        snprintf(err, n, "observer state became non-finite over [%.17g, %.17g] s (the loop has diverged)", t, t + h);
        return -1;
    }
    if (uvn_controller_advance(&d->m.cp, d->m.ctl_state, d->m.ctl_in, t, h) != UVN_OK) {
        snprintf(err, n, "controller state overflowed over [%.17g, %.17g] s (the loop has diverged)", t, t + h);
        return -1;
    }
    return 0;
}

static double ctl_substeps(const ctl_data_t *d, double h)
{ return ceil(h / d->par[P_observer_substep]) + ceil(h / d->par[P_controller_substep]); }
