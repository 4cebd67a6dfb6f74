/*
 * NussbaumObserver as a model core of the shared FMI layer: the Nussbaum-type state observer,
 * paper (7), (9), (10), in the kernel uvn_observer_* of controllers/native (the one the Python
 * slave controllers/nussbaum_observer.py runs). M^-1 B (D1) is the vehicle file's, fixed when
 * the FMU is built (ctl_vars.h).
 */
#include <math.h>

#include "glibc_compat.h"
#include "uvcosim_native.h"

typedef struct {
    uvn_observer_params p;
    double state[UVN_OBS_STATE_SIZE]; /* per DOF [x1_hat, x2_hat, q1, q2] */
    /* cos, sin of the angles of the last evaluation, for the step from there (uvn_observer_kept) */
    uvn_observer_kept kept;
    double kept_angles[3]; /* the eta_meas[3..5] they are of */
    int kept_valid, reserved;
} ctl_model_t;
#define CTL_ADVANCE_ATOMIC /* the kernel writes its state only when the step succeeds */

#include "ctl_core.h"
#include "ctl_checks.h"

static int ctl_check(const ctl_data_t *d, char *err, size_t n)
{
    static const char *const positive[] = { "k0", "k1", "k2", "k3", "k4", "k5", "k6", "a1", "a2" };
    static const int at[] = { P_k0, P_k1, P_k2, P_k3, P_k4, P_k5, P_k6, P_a1, P_a2 };
    size_t i;
    if (ctl_require_range(d, "T1", P_T1, 6, 0.0, NAN, 0, 0, "T1 is a positive-definite diagonal matrix, paper (3)", err,
                          n) ||
        ctl_require_range(d, "alpha", P_alpha, 1, 0.0, 1.0, 0, 0, "paper (9)", err, n) ||
        ctl_require_range(d, "obs_gamma1", P_obs_gamma1, 1, 0.0, 1.0, 0, 0, "paper (9)", err, n) ||
        ctl_require_range(d, "obs_gamma2", P_obs_gamma2, 1, 1.0, NAN, 0, 0, "paper (9)", err, n))
        return -1;
    for (i = 0; i < sizeof(at) / sizeof(at[0]); i++)
        if (ctl_require_range(d, positive[i], at[i], 1, 0.0, NAN, 0, 0, "a positive constant, paper (9)", err, n))
            return -1;
    if (ctl_require_range(d, "P1", P_P1, 6, 0.0, NAN, 0, 0, "positive-definite diagonal matrix, paper (9) and (11)",
                          err, n) ||
        ctl_require_range(d, "P2", P_P2, 6, 0.0, NAN, 0, 0, "positive-definite diagonal matrix, paper (9) and (11)",
                          err, n) ||
        ctl_require_range(d, "p0", P_p0, 1, 0.0, NAN, 0, 0,
                          "p1(t) = p2(t) = p0 + tanh(t/p_tau) are positive, paper (9)", err, n) ||
        ctl_require_range(d, "p_tau", P_p_tau, 1, 0.0, NAN, 0, 0, "time constant of p1(t), p2(t), paper (9)", err, n) ||
        ctl_require_range(d, "substep", P_substep, 1, 0.0, NAN, 0, 0, "internal RK4 step", err, n))
        return -1;
    return ctl_require_hurwitz(d, "Lemma 2: (11) with P > 0 needs A0 Hurwitz", err, n);
}

static void ctl_prepare(ctl_data_t *d)
{
    uvn_observer_params *p = &d->m.p;
    int i;
    for (i = 0; i < 6; i++) {
        double T1 = d->par[P_T1 + i];
        p->T1[i] = T1;
        p->L1[i] = d->par[P_L1 + i];
        p->L2[i] = d->par[P_L2 + i];
        p->f2_gain[i] = (T1 * T1 + 1.0) * d->par[P_P1 + i] / d->par[P_P2 + i]; /* (T1^2 + 1) P1/P2, typo 6 */
    }
    p->alpha = d->par[P_alpha];
    p->g1 = d->par[P_obs_gamma1];
    p->g2 = d->par[P_obs_gamma2];
    p->k0 = d->par[P_k0];
    p->k1 = d->par[P_k1];
    p->k2 = d->par[P_k2];
    p->k3 = d->par[P_k3];
    p->k4 = d->par[P_k4];
    p->k5 = d->par[P_k5];
    p->k6 = d->par[P_k6];
    p->a1 = d->par[P_a1];
    p->a2 = d->par[P_a2];
    p->p0 = d->par[P_p0];
    p->p_tau = d->par[P_p_tau];
    p->substep = d->par[P_substep];
    memcpy(p->MinvB, CTL_MINVB_BY_MODEL[d->spar[S_model]], sizeof(p->MinvB));
    p->share_W = d->bpar[PB_share_W];
}

/* issue 24: eta_meas(t0) = x1_hat0, so D2 starts the state at x1_hat0 (same as the Python slave) */
static void ctl_operating_point(ctl_data_t *d) { memcpy(d->in, d->par + P_x1_hat0, 6 * sizeof(double)); }

static int ctl_start(ctl_data_t *d, double t, char *err, size_t n)
{
    (void)t;
    if (ctl_require_finite_inputs(d, 0, 6, err, n)) return -1; /* D2 uses eta_meas(t0) */
    return uvn_observer_initialize(&d->m.p, d->m.state, d->in);
}

static int ctl_evaluate(ctl_data_t *d, double t, char *err, size_t n)
{
    (void)t;
    d->m.kept_valid = 0;
    if (uvn_observer_evaluate_keep(&d->m.p, d->m.state, d->in, d->out, &d->m.kept) != UVN_OK)
        return ctl_pitch_error(d->in, err, n);
    memcpy(d->m.kept_angles, d->in + 3, sizeof(d->m.kept_angles));
    d->m.kept_valid = 1;
    return 0;
}

static int ctl_advance(ctl_data_t *d, double t, double h, char *err, size_t n)
{
    /* the evaluation's cos and sin if they are of these angles (bit for bit), else computed afresh */
    const int same = d->m.kept_valid == 1 && memcmp(d->m.kept_angles, d->in + 3, sizeof(d->m.kept_angles)) == 0;
    int status = uvn_observer_advance_kept(&d->m.p, d->m.state, d->in, t, h, same ? &d->m.kept : NULL);
    if (status == UVN_EPITCH) return ctl_pitch_error(d->in, err, n);
    if (status != UVN_OK) {
        snprintf(err, n,
                 "observer state became non-finite over [%.17g, %.17g] s (the loop has diverged: max |u| "
                 "and the pose are the inputs of this step)",
                 t, t + h);
        return -1;
    }
    return 0;
}

static double ctl_substeps(const ctl_data_t *d, double h) { return ceil(h / d->par[P_substep]); }
