/*
 * ConventionalRegionController as a model core of the shared FMI layer: the conventional region
 * tracking controller (56) with the spec's PROPOSED gains (D13; the paper gives none), kernel
 * uvn_conv_* of controllers/native/uvcosim_conventional.c (reference:
 * controllers/conventional_region.py). M, M^-1 and B^+ (D1) are fixed when the FMU is built.
 */
#include <math.h>

#include "glibc_compat.h"
#include "uvcosim_conventional.h"

typedef struct {
    uvn_conv_params p;
    double state[UVN_CONV_STATE_SIZE]; /* v_sf (6), Wc (6 x 54) */
} ctl_model_t;
#define CTL_MUTABLE_FROM state /* the parameters come first, a step changes what follows */

#include "ctl_core.h"
#include "ctl_checks.h"

static int ctl_check(const ctl_data_t *d, char *err, size_t n)
{
    return ctl_require_range(d, "r", P_r, 6, 0.0, NAN, 0, 0, "inner region radius r_i of (56), D13", err, n) ||
                   ctl_require_range(d, "kappa", P_kappa, 6, 0.0, NAN, 0, 0, "potential gain of (56), D13", err, n) ||
                   ctl_require_range(d, "alpha_v", P_alpha_v, 1, 0.0, NAN, 0, 0, "position-loop gain of v_s (56), D13",
                                     err, n) ||
                   ctl_require_range(d, "kd_over_m", P_kd_over_m, 1, 0.0, NAN, 0, 0,
                                     "K_d positive-definite in (56), D13", err, n) ||
                   ctl_require_range(d, "kp_over_m", P_kp_over_m, 1, 0.0, NAN, 0, 0,
                                     "K_p positive-definite in (56), D13", err, n) ||
                   ctl_require_range(d, "theta_v", P_theta_v, 1, 0.0, NAN, 0, 0, "dirty-derivative time constant, D12",
                                     err, n) ||
                   ctl_require_range(d, "Gamma1", P_Gamma1, 1, 0.0, NAN, 0, 0,
                                     "positive adaptation gain, (38) with v_tilde, D11", err, n) ||
                   ctl_require_range(d, "sigma", P_sigma, 1, 0.0, NAN, 0, 0, "RBF width, paper (35)", err, n) ||
                   ctl_require_range(d, "substep", P_substep, 1, 0.0, NAN, 0, 0, "internal RK4 step", err, n) ||
                   ctl_require_range(d, "k_s", P_k_s, 1, 0.0, NAN, 1, 0, "switching gain of (56), D13 (0: none)", err,
                                     n) ||
                   ctl_require_range(d, "beta1", P_beta1, 1, 0.0, NAN, 1, 0,
                                     "leakage of the adaptive law, D11 (0: none)", err, n)
               ? -1
               : 0;
}

static void ctl_prepare(ctl_data_t *d)
{
    uvn_conv_params *p = &d->m.p;
    int i, j;
    double sigma = d->par[P_sigma];
    const double *M = CTL_M_BY_MODEL[d->spar[S_model]];
    static const double lin[3] = { -0.5, 0.0, 0.5 }, ang[2] = { -0.2, 0.2 };
    for (i = 0; i < 6; i++) {
        p->r[i] = d->par[P_r + i];
        p->kappa[i] = d->par[P_kappa + i];
        p->K_d[i] = d->par[P_kd_over_m] * M[i * 6 + i];
        p->K_p[i] = d->par[P_kp_over_m] * M[i * 6 + i];
    }
    p->alpha_v = d->par[P_alpha_v];
    p->k_s = d->par[P_k_s];
    p->theta_v = d->par[P_theta_v];
    p->Gamma1 = d->par[P_Gamma1];
    p->beta1 = d->par[P_beta1];
    p->substep = d->par[P_substep];
    p->inv_s2 = 1.0 / (sigma * sigma);
    for (j = 0; j < UVN_NRBF; j++) { /* centres of D4, last component fastest (rbf.py) */
        double mu[6] = { lin[j / 18], lin[(j / 6) % 3], lin[(j / 2) % 3], 0.0, 0.0, ang[j % 2] }, s = 0.0;
        for (i = 0; i < 6; i++) {
            p->twice_mu_scaled[j * 6 + i] = 2.0 * mu[i] * p->inv_s2;
            s += mu[i] * mu[i];
        }
        p->mu2_scaled[j] = s * p->inv_s2;
    }
    memcpy(p->M, M, sizeof(p->M));
    memcpy(p->M_inv, CTL_M_INV_BY_MODEL[d->spar[S_model]], sizeof(p->M_inv));
    memcpy(p->B_pinv, CTL_B_PINV_BY_MODEL[d->spar[S_model]], sizeof(p->B_pinv));
}

/* issue 24: the inputs at t0 are the scenario's start: eta_meas = eta0, nu_hat = 0 (the high-gain
 * observer's start), x_d = x_d0, x_d_dot = x_d_dot0 (ConventionalRegionController.operating_point) */
static void ctl_operating_point(ctl_data_t *d)
{
    int i;
    for (i = 0; i < 6; i++) {
        d->in[i] = d->par[P_eta0 + i];
        d->in[6 + i] = 0.0;
        d->in[12 + i] = d->par[P_x_d0 + i];
        d->in[18 + i] = d->par[P_x_d_dot0 + i];
    }
}

static int ctl_start(ctl_data_t *d, double t, char *err, size_t n)
{
    (void)t;
    if (ctl_require_finite_inputs(d, 0, UVN_CONV_IN_SIZE, err, n)) return -1;
    if (uvn_conv_initialize(&d->m.p, d->m.state, d->in) != UVN_OK) return ctl_pitch_error(d->in, err, n);
    return 0;
}

static int ctl_evaluate(ctl_data_t *d, double t, char *err, size_t n)
{
    int status = uvn_conv_evaluate(&d->m.p, d->m.state, d->in, d->out);
    if (status == UVN_EPITCH) return ctl_pitch_error(d->in, err, n);
    if (status != UVN_OK) {
        if (ctl_require_finite_inputs(d, 0, UVN_CONV_IN_SIZE, err, n)) return -1;
        snprintf(err, n, "u is not finite at t = %.17g s with finite inputs", t);
        return -1;
    }
    return 0;
}

static int ctl_advance(ctl_data_t *d, double t, double h, char *err, size_t n)
{
    int status = uvn_conv_advance(&d->m.p, d->m.state, d->in, h);
    if (status == UVN_EPITCH) return ctl_pitch_error(d->in, err, n);
    if (status != UVN_OK) {
        snprintf(err, n, "controller state became non-finite over [%.17g, %.17g] s", t, t + h);
        return -1;
    }
    return 0;
}

static double ctl_substeps(const ctl_data_t *d, double h) { return ceil(h / d->par[P_substep]); }
