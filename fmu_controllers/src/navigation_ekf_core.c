/*
 * NavigationEKF as a model core of the shared FMI layer: the extended Kalman filter on the vehicle's full
 * nominal model, each sensor channel's fixes at their own sample times (eta_meas_time), the late-fix re-run
 * (issue 27 item 3), kernel uvn_nav_* of controllers/native/uvcosim_navigation.c (reference: the numpy filter of
 * controllers/navigation_ekf.py). The model block (M^-1, M_RB, M_A, damping, restoring) of each choice of
 * `model` and `damping`, and the thruster matrix, are fixed when the FMU is built.
 *
 * The kernel's state is large (the nodes of the last `history` seconds, ~6 MB): a failing call keeps and
 * restores its head only (uvcosim_navigation.h says why that leaves the data as they were).
 */
#include <math.h>

#include "glibc_compat.h"
#include "uvcosim_navigation.h"

typedef struct {
    uvn_nav_params p;
    uvn_nav_state s;
} ctl_model_t;

#define CTL_KEPT_T           uvn_nav_head
#define CTL_KEEP(kept, m)    ((kept) = (m).s.head)
#define CTL_RESTORE(m, kept) ((m).s.head = (kept))
#define CTL_VALIDATE_MODEL

#include "ctl_core.h"
#include "ctl_checks.h"

static int ctl_check(const ctl_data_t *d, char *err, size_t n)
{
    const double history = d->par[P_history], cov_period = d->par[P_cov_period];
    if (ctl_require_range(d, "T1", P_T1, 6, 0.0, NAN, 0, 0, "T1 is a positive-definite diagonal matrix, paper (3)", err,
                          n) ||
        ctl_require_range(d, "noise_rms", P_noise_rms, 6, 0.0, NAN, 1, 0, "a standard deviation", err, n) ||
        ctl_require_range(d, "noise_tau", P_noise_tau, 1, 0.0, NAN, 0, 0, "a time constant", err, n) ||
        ctl_require_range(d, "fix_noise", P_fix_noise, 6, 0.0, NAN, 0, 0,
                          "a standard deviation (> 0: every update needs R > 0)", err, n) ||
        ctl_require_range(d, "accel_noise", P_accel_noise, 6, 0.0, NAN, 1, 0, "an intensity", err, n) ||
        ctl_require_range(d, "current_walk", P_current_walk, 1, 0.0, NAN, 1, 0, "an intensity", err, n) ||
        ctl_require_range(d, "bias_walk", P_bias_walk, 1, 0.0, NAN, 1, 0, "an intensity", err, n) ||
        ctl_require_range(d, "min_fix_interval", P_min_fix_interval, 1, 0.0, NAN, 1, 0, "a time", err, n) ||
        ctl_require_range(d, "cov_period", P_cov_period, 1, 0.0, NAN, 0, 0, "a time", err, n) ||
        ctl_require_range(d, "history", P_history, 1, 0.0, 60.0, 0, 1, "a time", err, n) ||
        ctl_require_range(d, "correction_time", P_correction_time, 1, 0.0, NAN, 1, 0, "a time constant", err, n) ||
        ctl_require_range(d, "initial_velocity_std", P_initial_velocity_std, 1, 0.0, NAN, 0, 0, "a standard deviation",
                          err, n) ||
        ctl_require_range(d, "initial_current_std", P_initial_current_std, 1, 0.0, NAN, 0, 0, "a standard deviation",
                          err, n))
        return -1;
    if (ceil(history / cov_period) + 2 > UVN_NAV_MAX_NODES) {
        snprintf(err, n,
                 "parameters history = %.17g s, cov_period = %.17g s: the C kernel keeps at most %d covariance "
                 "periods of history",
                 history, cov_period, UVN_NAV_MAX_NODES - 2);
        return -1;
    }
    return 0;
}

static void ctl_prepare(ctl_data_t *d)
{
    double raw[UVN_NAV_RAW_SIZE];
    const double *par = d->par;
    memcpy(raw, CTL_NAV_MODEL_BY_MODEL[d->spar[S_model]] + UVN_NAV_MODEL_SIZE * d->spar[S_damping],
           UVN_NAV_MODEL_SIZE * sizeof(double));
    memcpy(raw + 128, CTL_B_BY_MODEL[d->spar[S_model]], 48 * sizeof(double));
    memcpy(raw + 176, par + P_T1, 6 * sizeof(double));
    memcpy(raw + 182, par + P_noise_rms, 6 * sizeof(double));
    memcpy(raw + 188, par + P_fix_noise, 6 * sizeof(double));
    memcpy(raw + 194, par + P_accel_noise, 6 * sizeof(double));
    raw[200] = par[P_noise_tau];
    raw[201] = par[P_current_walk];
    raw[202] = par[P_bias_walk];
    raw[203] = par[P_min_fix_interval];
    raw[204] = par[P_cov_period];
    raw[205] = par[P_history];
    raw[206] = par[P_correction_time];
    raw[207] = par[P_initial_velocity_std];
    raw[208] = par[P_initial_current_std];
    uvn_nav_prepare(&d->m.p, raw);
}

/* the state starts from the host's eta_meas and eta_meas_time at the first step, as the Python slave's */
static void ctl_operating_point(ctl_data_t *d) { (void)d; }

static int ctl_status(const ctl_data_t *d, int status, double t, char *err, size_t n)
{
    const uvn_nav_head *h = &d->m.s.head;
    switch (status) {
    case UVN_NAV_OK: return 0;
    case UVN_NAV_EPITCH:
        snprintf(err, n, "pitch theta = %.17g rad of the estimate: |cos(theta)| < 1e-9, J(eta) is singular at +-90 deg",
                 h->x[4]);
        break;
    case UVN_NAV_ENONFINITE: snprintf(err, n, "the estimate became non-finite at t = %.15g s", t); break;
    case UVN_NAV_EGRID:
        snprintf(err, n, "parameter cov_period = %.15g s is not a multiple of the communication step %.15g s",
                 d->par[P_cov_period], (double)d->h_ns / 1e9);
        break;
    case UVN_NAV_ESTEP:
        snprintf(err, n,
                 "communication step %.15g s differs from the first (%.15g s): the covariance grid needs a fixed step",
                 (double)d->h_ns / 1e9, h->h);
        break;
    case UVN_NAV_EHISTORY:
        snprintf(err, n,
                 "parameters history = %.15g s, cov_period = %.15g s with the communication step %.15g s need more "
                 "than the C kernel's %d nodes or %d steps",
                 d->par[P_history], d->par[P_cov_period], (double)d->h_ns / 1e9, UVN_NAV_MAX_NODES, UVN_NAV_MAX_STEPS);
        break;
    case UVN_NAV_EFIXES:
        snprintf(err, n,
                 "more than %d fixes describe one covariance node (min_fix_interval = %.15g s is too short for "
                 "cov_period = %.15g s)",
                 UVN_NAV_MAX_NODE_FIXES, d->par[P_min_fix_interval], d->par[P_cov_period]);
        break;
    default: snprintf(err, n, "the navigation kernel failed with status %d at t = %.15g s", status, t);
    }
    return -1;
}

/* the inputs eta_meas, eta_meas_time to the kernel when they changed (it then looks for new fixes) */
static void ctl_meas(ctl_data_t *d)
{
    uvn_nav_head *h = &d->m.s.head;
    if (memcmp(h->y, d->in, sizeof(h->y)) != 0 || memcmp(h->yt, d->in + 6, sizeof(h->yt)) != 0)
        uvn_nav_set_meas(&d->m.s, d->in, d->in + 6);
}

static int ctl_start(ctl_data_t *d, double t, char *err, size_t n)
{
    if (ctl_require_finite_inputs(d, 0, 12, err, n)) return -1;
    return ctl_status(d, uvn_nav_init(&d->m.p, &d->m.s, d->in, d->in + 6, t), t, err, n);
}

static int ctl_evaluate(ctl_data_t *d, double t, char *err, size_t n)
{
    uvn_nav_head kept = d->m.s.head; /* taking fixes may fail half-way: the head as it was */
    int status;
    ctl_meas(d);
    status = uvn_nav_evaluate(&d->m.p, &d->m.s, t, d->out);
    if (status != UVN_NAV_OK) {
        d->m.s.head = kept;
        return ctl_status(d, status, t, err, n);
    }
    return 0;
}

static int ctl_advance(ctl_data_t *d, double t, double h, char *err, size_t n)
{
    ctl_meas(d);
    return ctl_status(d, uvn_nav_advance(&d->m.p, &d->m.s, t, h, d->in + 12), t + h, err, n);
}

static double ctl_substeps(const ctl_data_t *d, double h)
{
    (void)d;
    (void)h;
    return 1.0;
}

static int ctl_validate_model(const ctl_data_t *d, char *err, size_t n)
{
    if (d->started && uvn_nav_validate(&d->m.s.head) != UVN_NAV_OK) {
        snprintf(err, n,
                 "the FMU state's navigation filter fields (its grid, ring indices or counts) are out of range");
        return -1;
    }
    return 0;
}
