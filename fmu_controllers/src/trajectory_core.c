/*
 * ReferenceTrajectory as a model core of the shared FMI layer: x_d(t) and x_d_dot(t) as sums
 * of sinusoids, the paper's (53) (`path` = 'paper', the default) or the parameters' (`path` =
 * 'sines'), uvn_trajectory_evaluate of controllers/native, the kernel the Python slave
 * controllers/trajectory.py runs. No inputs, no state.
 */
#include <math.h>

#include "glibc_compat.h"
#include "uvcosim_native.h"

#include "ctl_vars.h"
#include "ctl_path.h"

typedef struct {
    ctl_path_t path;
} ctl_model_t;
#define CTL_ADVANCE_ATOMIC /* no state: a step has nothing to restore */

#include "ctl_core.h"

static int ctl_check(const ctl_data_t *d, char *err, size_t n)
{
    (void)d;
    (void)err;
    (void)n; /* every value finite (set_real), path one of its choices (set_string); any sinusoid is a path */
    return 0;
}

static void ctl_prepare(ctl_data_t *d)
{
    ctl_path_prepare(&d->m.path, d->spar[S_path], d->par + P_offset, d->par + P_amplitude, d->par + P_omega,
                     d->par + P_phase);
}

static void ctl_operating_point(ctl_data_t *d) { (void)d; } /* no inputs */

static int ctl_start(ctl_data_t *d, double t, char *err, size_t n)
{
    (void)d;
    (void)t;
    (void)err;
    (void)n;
    return 0;
}

static int ctl_evaluate(ctl_data_t *d, double t, char *err, size_t n)
{
    (void)err;
    (void)n;
    ctl_path_evaluate(&d->m.path, t, d->out);
    return 0;
}

static int ctl_advance(ctl_data_t *d, double t, double h, char *err, size_t n)
{
    (void)d;
    (void)t;
    (void)h;
    (void)err;
    (void)n;
    return 0; /* no state: the outputs are functions of t */
}

static double ctl_substeps(const ctl_data_t *d, double h)
{
    (void)d;
    (void)h;
    return 1.0;
}
