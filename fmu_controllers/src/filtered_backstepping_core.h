/*
 * The command-filtered backstepping controllers as model cores of the shared FMI layer: the
 * proposed region tracking controller (CTL_LAW 0, paper (25)-(29), (35)-(38), (51)) and the
 * observer-based backstepping controller (CTL_LAW 1, (54)-(55)), in the kernel uvn_controller_*
 * of controllers/native (the one controllers/filtered_backstepping.py runs). B^+ M (D1) is the
 * vehicle file's for the choice of `model`, fixed when the FMU is built (ctl_vars.h). Included by
 * the law's .c file.
 *
 * CTL_NOISE_AWARE (noise_aware_controller_core.c): the variant of
 * controllers/noise_aware_region_controller.py on law 0, unchanged: the kernel is fed the
 * predicted pose p = x1_hat + tau v_hat, v_hat = x2_hat + T1 x1_hat, in place of eta_meas and
 * v_hat - T1 p in place of x2_hat (pose_source = 'observer'), and runs the barrier on the internal
 * band rho_0 - delta, rho_inf - delta, eps1 (rho_inf - delta) / rho_inf (delta = noise_margin).
 * The outputs are the kernel's on those inputs, as the slave's, whose kernels read the same
 * substituted buffers.
 */
#include <math.h>

#include "glibc_compat.h"
#include "uvcosim_native.h"

typedef struct {
    uvn_controller_params p;
    double state[UVN_CTL_STATE_SIZE]; /* x2c (6), W_hat (6 x 54), Xi_hat, violations, last counted t */
    /* Phi and alpha_c of the last evaluation, for the step from there (uvn_controller_kept) */
    uvn_controller_kept kept;
    double kept_in[UVN_CTL_IN_SIZE], kept_t; /* the kernel inputs and time they are of */
    int kept_valid, reserved;
} ctl_model_t;
#define CTL_ADVANCE_ATOMIC /* the kernel writes its state only when the step succeeds */

#include "ctl_core.h"
#include "ctl_checks.h"

#define FB_GUARD 1e-9 /* relative floor of rho - z in the denominators (spec 6.4) */

#ifdef CTL_NOISE_AWARE
#define NA_POSE_OBSERVER 0 /* choice index of 'observer' in STRING_RULES["pose_source"] */

/* The variant's own checks, in the slave's order (before those of the paper's law). */
static int noise_aware_check(const ctl_data_t *d, char *err, size_t n)
{
    const double tau = d->par[P_prediction];
    int i;
    if (!(tau >= 0.0 && isfinite(tau))) {
        snprintf(err, n, "parameter 'prediction' = %.17g s must be >= 0", tau);
        return -1;
    }
    if (tau > 0.0 && d->spar[S_pose_source] != NA_POSE_OBSERVER) {
        snprintf(err, n, "'prediction' = %.17g s needs pose_source = 'observer' (it uses the observer's velocity)",
                 tau);
        return -1;
    }
    for (i = 0; i < 6; i++) {
        const double delta = d->par[P_noise_margin + i], ri = d->par[P_rho_inf + i];
        if (!(0.0 <= delta && delta < ri)) {
            snprintf(err, n,
                     "DOF %d: need 0 <= noise_margin < rho_inf (the internal band rho_inf - noise_margin must stay "
                     "positive), got noise_margin = %.17g, rho_inf = %.17g",
                     i + 1, delta, ri);
            return -1;
        }
    }
    return 0;
}
#endif

static int ctl_check(const ctl_data_t *d, char *err, size_t n)
{
    int i;
#ifdef CTL_NOISE_AWARE
    if (noise_aware_check(d, err, n)) return -1;
#endif
    if (ctl_require_range(d, "T1", P_T1, 6, 0.0, NAN, 0, 0, "T1 is a positive-definite diagonal matrix, paper (3)", err,
                          n) ||
        ctl_require_range(d, "theta", P_theta, 1, 0.0, NAN, 0, 0, "command filter time constant, paper (27)", err, n) ||
        ctl_require_range(d, "b3", P_b3, 1, 0.0, NAN, 0, 0, "positive gain of u1, paper (37) and (55)", err, n) ||
        ctl_require_range(d, "rho_b", P_rho_b, 1, 0.0, NAN, 0, 0, "positive tanh width, paper (37) and (38)", err, n) ||
        ctl_require_range(d, "Gamma1", P_Gamma1, 1, 0.0, NAN, 0, 0, "positive adaptation gain, paper (38) and (39)",
                          err, n) ||
        ctl_require_range(d, "Gamma2", P_Gamma2, 1, 0.0, NAN, 0, 0, "positive adaptation gain, paper (38) and (39)",
                          err, n) ||
        ctl_require_range(d, "beta1", P_beta1, 1, 0.0, NAN, 1, 0, "leakage of the adaptive law, paper (38)", err, n) ||
        ctl_require_range(d, "beta2", P_beta2, 1, 0.0, NAN, 1, 0, "leakage of the adaptive law, paper (38)", err, n) ||
        ctl_require_range(d, "sigma", P_sigma, 1, 0.0, NAN, 0, 0, "RBF width, paper (35)", err, n) ||
        ctl_require_range(d, "mu_rho", P_mu_rho, 6, 0.0, NAN, 0, 0,
                          "decay rate of the performance function, Sec. 3.2 and (51)", err, n) ||
        ctl_require_range(d, "eps1", P_eps1, 6, 0.0, NAN, 0, 0, "eps1 is a positive vector, the dead zone of H_n (25)",
                          err, n) ||
        ctl_require_range(d, "substep", P_substep, 1, 0.0, NAN, 0, 0, "internal RK4 step", err, n))
        return -1;
    for (i = 0; i < 6; i++) {
        double r0 = d->par[P_rho_0 + i], ri = d->par[P_rho_inf + i], e = d->par[P_eps1 + i];
        if (!(r0 > ri && ri > e && e > 0.0)) {
            snprintf(err, n,
                     "DOF %d: need rho_0 > rho_inf > eps1 > 0 (Sec. 3.2, (51): the band must contain the dead "
                     "zone), got rho_0 = %.17g, rho_inf = %.17g, eps1 = %.17g",
                     i + 1, r0, ri, e);
            return -1;
        }
    }
#if CTL_LAW == 0
    if (ctl_require_range(d, "b1", P_b1, 1, 0.0, NAN, 0, 0, "positive gain of alpha_c, paper (29) and (49)", err, n) ||
        ctl_require_range(d, "b2", P_b2, 1, 0.0, NAN, 0, 0, "positive gain of alpha_c, paper (29)", err, n) ||
        ctl_require_range(d, "l1", P_l1, 1, 0.0, NAN, 0, 0, "positive exponent of z/(rho - z) in alpha_c, paper (29)",
                          err, n))
        return -1;
#else
    if (ctl_require_range(d, "b1", P_b1, 1, 0.0, NAN, 0, 0, "positive gain of alpha_c, paper (54)", err, n) ||
        ctl_require_range(d, "b2", P_b2, 1, 0.0, NAN, 0, 0, "positive gain of alpha_c, paper (54)", err, n) ||
        ctl_require_range(d, "b4", P_b4, 1, 0.0, NAN, 0, 0, "positive gain of sig(e2, gamma2), paper (55), D9", err,
                          n) ||
        ctl_require_range(d, "bs_gamma1", P_bs_gamma1, 1, 0.0, 1.0, 0, 0,
                          "exponent of sig(., gamma) in (54)-(55), paper gamma1 = gamma2 = 1/3", err, n) ||
        ctl_require_range(d, "bs_gamma2", P_bs_gamma2, 1, 0.0, 1.0, 0, 0,
                          "exponent of sig(., gamma) in (54)-(55), paper gamma1 = gamma2 = 1/3", err, n))
        return -1;
#endif
    return 0;
}

/* The 54 RBF centres of D4: {-0.5, 0, 0.5}^3 x {0} x {0} x {-0.2, 0.2}, last component fastest. */
static void rbf_centre(int j, double *mu)
{
    static const double lin[3] = { -0.5, 0.0, 0.5 }, ang[2] = { -0.2, 0.2 };
    mu[0] = lin[j / 18];
    mu[1] = lin[(j / 6) % 3];
    mu[2] = lin[(j / 2) % 3];
    mu[3] = 0.0;
    mu[4] = 0.0;
    mu[5] = ang[j % 2];
}

static void ctl_prepare(ctl_data_t *d)
{
    uvn_controller_params *p = &d->m.p;
    int i, j, uniform = 1;
    double sigma = d->par[P_sigma];
    p->kind = CTL_LAW;
    for (i = 0; i < 6; i++) {
        p->T1[i] = d->par[P_T1 + i];
        p->eps1[i] = d->par[P_eps1 + i];
        p->rho_0[i] = d->par[P_rho_0 + i];
        p->rho_inf[i] = d->par[P_rho_inf + i];
        p->mu_rho[i] = d->par[P_mu_rho + i];
        if (p->eps1[i] != p->eps1[0] || p->rho_0[i] != p->rho_0[0] || p->rho_inf[i] != p->rho_inf[0] ||
            p->mu_rho[i] != p->mu_rho[0])
            uniform = 0;
    }
    p->uniform_band = uniform;
    p->theta = d->par[P_theta];
    p->b3 = d->par[P_b3];
    p->rho_b = d->par[P_rho_b];
    p->Gamma1 = d->par[P_Gamma1];
    p->beta1 = d->par[P_beta1];
    p->Gamma2 = d->par[P_Gamma2];
    p->beta2 = d->par[P_beta2];
    p->substep = d->par[P_substep];
    p->ff = CTL_FF_SIGN_VALUES[d->spar[S_ff_sign]]; /* D8: +1 corrected (default), -1 paper */
    p->b1 = d->par[P_b1];
    p->b2 = d->par[P_b2];
#if CTL_LAW == 0
    p->l1 = d->par[P_l1];
#else
    p->b4 = d->par[P_b4];
    p->bs_gamma1 = d->par[P_bs_gamma1];
    p->bs_gamma2 = d->par[P_bs_gamma2];
#endif
    p->guard = FB_GUARD;
    p->inv_s2 = 1.0 / (sigma * sigma); /* rbf.RBFNetwork, the same operation order */
    for (j = 0; j < UVN_NRBF; j++) {
        double mu[6], s = 0.0;
        rbf_centre(j, mu);
        for (i = 0; i < 6; i++) {
            p->twice_mu_scaled[j * 6 + i] = 2.0 * mu[i] * p->inv_s2;
            s += mu[i] * mu[i];
        }
        p->mu2_scaled[j] = s * p->inv_s2;
    }
    memcpy(p->BpM, CTL_BPM_BY_MODEL[d->spar[S_model]], sizeof(p->BpM));
    d->m.state[UVN_CTL_LAST_COUNTED] = NAN; /* no communication point counted yet */
#ifdef CTL_NOISE_AWARE
    uniform = 1; /* the internal band b(t) - delta; the parameters keep the promised band */
    for (i = 0; i < 6; i++) {
        const double delta = d->par[P_noise_margin + i], ri = d->par[P_rho_inf + i];
        p->rho_0[i] = d->par[P_rho_0 + i] - delta;
        p->rho_inf[i] = ri - delta;
        p->eps1[i] = d->par[P_eps1 + i] * (ri - delta) / ri;
        if (p->eps1[i] != p->eps1[0] || p->rho_0[i] != p->rho_0[0] || p->rho_inf[i] != p->rho_inf[0] ||
            p->mu_rho[i] != p->mu_rho[0])
            uniform = 0;
    }
    p->uniform_band = uniform;
#endif
}

/* The inputs the kernel reads: d->in, or for the variant with pose_source = 'observer' the
 * predicted pose substituted into a copy in buf (the slave's substitute_pose, same operations). */
static const double *fb_kernel_inputs(const ctl_data_t *d, double *buf)
{
#ifdef CTL_NOISE_AWARE
    if (d->spar[S_pose_source] == NA_POSE_OBSERVER) {
        const double tau = d->par[P_prediction];
        int i;
        memcpy(buf, d->in, UVN_CTL_IN_SIZE * sizeof(double));
        for (i = 0; i < 6; i++) {
            const double T1 = d->par[P_T1 + i], x1 = d->in[6 + i];
            const double v_hat = d->in[12 + i] + T1 * x1; /* eta_dot_hat (spec 6.5) */
            const double pose = x1 + tau * v_hat;
            buf[i] = pose;                   /* eta_meas <- p */
            buf[12 + i] = v_hat - T1 * pose; /* x2_hat <- v_hat - T1 p */
        }
        return buf;
    }
#endif
    (void)buf;
    return d->in;
}

/* issue 24: the inputs at t0 are the scenario's start: eta_meas = x1_hat = eta0, x2_hat = -T1 eta0
 * (the observer's D2 start), x_d = x_d0, x_d_dot = x_d_dot0 (FilteredBacksteppingSlave.operating_point) */
static void ctl_operating_point(ctl_data_t *d)
{
    int i;
    for (i = 0; i < 6; i++) {
        const double eta0 = d->par[P_eta0 + i];
        d->in[i] = eta0;
        d->in[6 + i] = eta0;
        d->in[12 + i] = -d->par[P_T1 + i] * eta0;
        d->in[18 + i] = d->par[P_x_d0 + i];
        d->in[24 + i] = d->par[P_x_d_dot0 + i];
    }
}

static int ctl_start(ctl_data_t *d, double t, char *err, size_t n)
{
    double buf[UVN_CTL_IN_SIZE];
    const double *in = fb_kernel_inputs(d, buf);
    if (ctl_require_finite_inputs(d, 0, UVN_CTL_IN_SIZE, err, n)) return -1;
    if (uvn_controller_initialize(&d->m.p, d->m.state, in, t) != UVN_OK) {
        snprintf(err, n, "the filter state x2c(0) = alpha_c(0) is not finite at t = %.17g s", t);
        return -1;
    }
    return 0;
}

static int ctl_evaluate(ctl_data_t *d, double t, char *err, size_t n)
{
    double buf[UVN_CTL_IN_SIZE];
    const double *in = fb_kernel_inputs(d, buf);
    int status;
    d->m.kept_valid = 0;
    status = uvn_controller_evaluate_keep(&d->m.p, d->m.state, in, d->out, t, &d->m.kept);
    if (status == UVN_EPITCH) return ctl_pitch_error(in, err, n);
    if (status != UVN_OK) {
        snprintf(err, n, "u is not finite at t = %.17g s (arithmetic overflow: the loop has diverged)", t);
        return -1;
    }
    memcpy(d->m.kept_in, in, sizeof(d->m.kept_in));
    d->m.kept_t = t;
    d->m.kept_valid = 1;
    return 0;
}

static int ctl_advance(ctl_data_t *d, double t, double h, char *err, size_t n)
{
    double buf[UVN_CTL_IN_SIZE];
    const double *in = fb_kernel_inputs(d, buf);
    /* the evaluation's Phi and alpha_c(t) if it was of these inputs and this t (bit for bit), else afresh */
    const int same = d->m.kept_valid == 1 && d->m.kept_t == t && memcmp(d->m.kept_in, in, sizeof(d->m.kept_in)) == 0;
    if (uvn_controller_advance_kept(&d->m.p, d->m.state, in, t, h, same ? &d->m.kept : NULL) != UVN_OK) {
        snprintf(err, n, "controller state overflowed over [%.17g, %.17g] s (the loop has diverged)", t, t + h);
        return -1;
    }
    return 0;
}

static double ctl_substeps(const ctl_data_t *d, double h) { return ceil(h / d->par[P_substep]); }
