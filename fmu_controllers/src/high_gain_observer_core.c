/*
 * HighGainObserver as a model core of the shared FMI layer: the high-gain state observer (57)
 * of the conventional scheme, kernel uvn_hgo_* of controllers/native/uvcosim_conventional.c
 * (reference: controllers/high_gain_observer.py). M^-1 B (D1) is fixed when the FMU is built.
 */
#include <math.h>

#include "glibc_compat.h"
#include "uvcosim_conventional.h"

typedef struct {
    uvn_hgo_params p;
    double state[UVN_HGO_STATE_SIZE]; /* per DOF [x1_hat, x2_hat] */
} ctl_model_t;
#define CTL_MUTABLE_FROM state /* the parameters come first, a step changes what follows */

#include "ctl_core.h"
#include "ctl_checks.h"

static int ctl_check(const ctl_data_t *d, char *err, size_t n)
{
    if (ctl_require_range(d, "T1", P_T1, 6, 0.0, NAN, 1, 0, "coordinate gain of (57), paper 0", err, n) ||
        ctl_require_range(d, "substep", P_substep, 1, 0.0, NAN, 0, 0, "internal RK4 step", err, n))
        return -1;
    return ctl_require_hurwitz(d, "the high-gain observer (57): s^2 + L1 s + (T1 L1 + L2) must be Hurwitz", err, n);
}

static void ctl_prepare(ctl_data_t *d)
{
    int i;
    for (i = 0; i < 6; i++) {
        d->m.p.T1[i] = d->par[P_T1 + i];
        d->m.p.L1[i] = d->par[P_L1 + i];
        d->m.p.L2[i] = d->par[P_L2 + i];
    }
    d->m.p.substep = d->par[P_substep];
    memcpy(d->m.p.MinvB, CTL_MINVB_BY_MODEL[d->spar[S_model]], sizeof(d->m.p.MinvB));
}

/* issue 24: eta_meas(t0) = x1_hat0, so the state starts at x1_hat0 (same as the Python slave) */
static void ctl_operating_point(ctl_data_t *d) { memcpy(d->in, d->par + P_x1_hat0, 6 * sizeof(double)); }

static int ctl_start(ctl_data_t *d, double t, char *err, size_t n)
{
    (void)t;
    if (ctl_require_finite_inputs(d, 0, 6, err, n)) return -1;
    return uvn_hgo_initialize(&d->m.p, d->m.state, d->in);
}

static int ctl_evaluate(ctl_data_t *d, double t, char *err, size_t n)
{
    (void)t;
    if (uvn_hgo_evaluate(&d->m.p, d->m.state, d->in, d->out) != UVN_OK) return ctl_pitch_error(d->in, err, n);
    return 0;
}

static int ctl_advance(ctl_data_t *d, double t, double h, char *err, size_t n)
{
    int status = uvn_hgo_advance(&d->m.p, d->m.state, d->in, h);
    if (status == UVN_EPITCH) return ctl_pitch_error(d->in, err, n);
    if (status != UVN_OK) {
        if (ctl_require_finite_inputs(d, 0, UVN_HGO_IN_SIZE, err, n)) return -1;
        snprintf(err, n, "observer state became non-finite over [%.17g, %.17g] s with finite inputs", t, t + h);
        return -1;
    }
    return 0;
}

static double ctl_substeps(const ctl_data_t *d, double h) { return ceil(h / d->par[P_substep]); }
