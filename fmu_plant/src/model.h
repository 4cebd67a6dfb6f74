/*
 * RexROV plant: the FMI-free model core.
 *
 * 6-DOF vehicle (Fossen body-frame form, plant.md / paper eq. 1), 8 thrusters with optional
 * saturation and first-order lag, ocean current (paper eq. 52, spec D16), position sensor noise
 * (paper Sec. 4.2, spec D17), seeded portable random streams (xoshiro256** seeded by
 * splitmix64, Gaussian by Marsaglia's polar method) and a fixed-step RK4 that sub-steps any
 * communication step.
 *
 * Everything in model_t is plain data (no pointers), so an FMU state is a memcpy of it.
 * Time is kept as an integer count of nanoseconds since the start time so that it never
 * drifts; every random sample belongs to its own grid index (t_ns / grid_ns).
 */
#ifndef REXROV_MODEL_H
#define REXROV_MODEL_H

#include <stddef.h>
#include <stdint.h>

#include "rexrov_vars.h"

/* Version of the model_t layout in serialised FMU states: bump when model_t changes. */
#define MODEL_LAYOUT_VERSION 6u

#define MODEL_NX      (12 + MODEL_N_THRUSTERS) /* eta(6), nu(6), delivered thrust(8) */
#define MODEL_ERR_LEN 512

/* Pitch limit: |theta| within 1 deg of +-90 deg is refused (T(Theta) has 1/cos(theta)). */
#define MODEL_PITCH_LIMIT_DEG 89.0

/* RK4 stability on the thruster lag (eigenvalue -1/T): solver_step / T must stay below 2.78;
 * 2.5 keeps a margin. */
#define MODEL_LAG_STEP_RATIO_MAX 2.5

/* FMU time since the start time is an int64 count of ns; capped at 1e18 ns (about 31.7 years)
 * so that no grid arithmetic can overflow. */
#define MODEL_MAX_TIME_NS 1000000000000000000LL

/* Samples of one sensor channel taken but not yet delivered (sensor_latency / sensor_period
 * + 1 of them at most): a ring buffer of this many per channel. */
#define MODEL_SENSOR_BUFFER 32

/* The sensor's period, when positive, is at least this (s): finer would cost more than it shows. */
#define MODEL_SENSOR_PERIOD_MIN 1e-6

typedef struct {
    int64_t t_ns; /* when it was taken, ns since start */
    double value; /* the channel's pose + noise at t_ns */
} model_sample_t;

/* One channel of the pose sensor with sensor_period > 0: samples at k * sp_ns (k >= 1), each
 * delivered sl_ns later unless it falls in the dropout window of a dropout channel. */
typedef struct {
    int64_t ks;              /* index of the newest sampling instant passed (taken or lost) */
    int32_t n_pending, head; /* taken, not yet delivered: ring buffer from head */
    model_sample_t pending[MODEL_SENSOR_BUFFER];
    double meas;       /* the newest delivered sample */
    int64_t meas_t_ns; /* when it was taken (0 = the start: eta0 before the first delivery) */
} model_channel_t;

typedef struct {
    uint64_t s[4];
    int has_spare; /* the polar method makes pairs: the second one is kept here */
    double spare;
} model_rng_t;

/* The sines and cosines of the Euler angles (and tan(theta)) of one pose. */
typedef struct {
    double sph, cph, sth, cth, sps, cps, tth;
} model_angles_t;

/* What the importer sets. */
typedef struct {
    double p[MODEL_N_REAL_PARAMS];
    int pi[MODEL_N_INT_PARAMS];
    int pb[MODEL_N_BOOL_PARAMS];
} model_params_t;

/* Everything that evolves in time (the part a step may roll back). */
typedef struct {
    int64_t t_ns;       /* time since start, ns */
    double x[MODEL_NX]; /* eta, nu, delivered thrust */
    /* current magnitude: V_k on the h_c grid */
    model_rng_t rng_V, rng_beta, rng_alpha;
    int64_t kV; /* grid index of V */
    double V;
    /* current direction: knots j and j+1 on the h_dir grid (rad) */
    int64_t jdir;
    double beta_a, beta_b, alpha_a, alpha_b;
    /* sensor noise: filter states on the h_n grid */
    model_rng_t rng_noise;
    int64_t kn;
    double y1[6], y[6];
    /* the pose sensor, channel by channel (used where that channel's sensor_period > 0) */
    model_channel_t ch[6];
} model_dyn_t;

typedef struct {
    model_params_t par;
    /* derived at initialisation (model_initialize) */
    double t_start; /* s */
    int64_t solver_ns, hc_ns, hdir_ns, hn_ns, sp_ns[6], sl_ns[6];
    int64_t drop_lo_ns, drop_hi_ns; /* dropout window [lo, hi) in ns since start (lo = hi: none) */
    double M_RB[36], M_A_sym[36], Minv[36];
    double a_noise; /* exp(-h_n / tau_n) */
    double cos_pitch_limit;
    /* state */
    model_dyn_t dyn;
    /* inputs (commanded thrust, N) */
    double u_cmd[MODEL_N_THRUSTERS];
    /* outputs at dyn.t_ns; u_applied = thrust delivered at the end of the last step (after
     * saturation and lag), a function of the state and the inputs held over that step only */
    double eta_dot[6], eta_meas[6], v_current[3], u_applied[MODEL_N_THRUSTERS];
    double eta_meas_time[6]; /* absolute time of the sample each eta_meas channel holds, s */
    /* sin, cos of the Euler angles of dyn.x and tan(theta), computed with the outputs: the next
     * step's first RK4 stage is at that pose (model_validate checks them like the outputs) */
    model_angles_t angles;
} model_t;

/* Parameters to the defaults of rexrov_vars.h; state zero; u = 0. */
void model_set_defaults(model_t *m);

/* Check every parameter, derive the constants and set the initial state at t_start.
 * Returns 0, or -1 with a message naming the variable and its value in err. */
int model_initialize(model_t *m, double t_start, char *err, size_t errlen);

/* Advance by h_ns nanoseconds (RK4 sub-steps). On failure the state is unchanged and err
 * names the variable and value (pitch singularity, non-finite state). */
int model_step(model_t *m, int64_t h_ns, char *err, size_t errlen);

/* Absolute time of the model, s. */
double model_time(const model_t *m);

/* Check one parameter value as it is set against its declared range (MODEL_*_PARAM_MIN/MAX,
 * the model description's min/max); 0 or -1 with err naming the value and the range. */
int model_check_real_param(int index, double value, char *err, size_t errlen);
int model_check_int_param(int index, int value, char *err, size_t errlen);

/* Internal steps (RK4 sub-steps plus random samples) that advancing by h_ns would take. */
double model_substeps(const model_t *m, int64_t h_ns);

/* Every field of a model restored from outside (a deserialised FMU state) is in range:
 * parameters within bounds, the derived constants equal to those the parameters give, grid
 * counters consistent with the time, random generators not degenerate, values finite and the
 * outputs those of the state. `initialized` = model_initialize has run. 0 or -1 with err. */
int model_validate(const model_t *m, int initialized, char *err, size_t errlen);

#endif
