/*
 * The coupled navigation EKF (controllers/navigation_ekf.py, issue 27 item 3) as one C kernel: the model, the
 * mean's propagation, the covariance on its grid of nodes, each channel's fixes at their own sample times and the
 * re-run from an earlier node for a late fix. Physics only, no FMI types: the Python slave NavigationEKF (backend
 * "c") and the controller-side FMU NavigationEKF (fmu_controllers/src/navigation_ekf_core.c) both run it.
 *
 * The state is plain data (no pointers) of fixed size, so that an FMU state is a copy of it: a head (the mean,
 * the covariance, the counters, ~8 KB) and a ring of the nodes of the last `history` seconds. A step or an
 * evaluation that fails leaves the data as they were if the head is restored: the ring is written only where the
 * restored head does not read (the a-priori mean and covariance of a node are kept twice, and a write goes to the
 * copy the head does not select, then flips the selection kept in the head).
 */
#ifndef UVCOSIM_NAVIGATION_H
#define UVCOSIM_NAVIGATION_H

#include <stdint.h>

#define UVN_NAV_NX         30
#define UVN_NAV_MODEL_SIZE 128
#define UVN_NAV_RAW_SIZE   209 /* uvn_nav_prepare's raw parameters, see below */
#define UVN_NAV_N_OUT \
    42 /* x1_hat, x2_hat, eta_dot_hat, nu_hat (6 each), current_hat, bias_hat (3), noise_hat, pose_std (6) */
#define UVN_NAV_MAX_NODES      256   /* covariance nodes kept: history / cov_period + 2 at most */
#define UVN_NAV_MAX_STEPS      16384 /* communication steps kept: nodes x (cov_period / h) at most */
#define UVN_NAV_MAX_NODE_FIXES 32    /* fixes one node may describe */

enum {
    UVN_NAV_OK = 0,
    UVN_NAV_EPITCH = -1,     /* |cos(theta)| < 1e-9: J(eta) singular */
    UVN_NAV_ENONFINITE = -2, /* the estimate became non-finite */
    UVN_NAV_EGRID = -3,      /* cov_period is not a multiple of the communication step */
    UVN_NAV_ESTEP = -4,      /* the communication step differs from the first */
    UVN_NAV_EHISTORY = -5,   /* history needs more nodes or steps than the kernel keeps */
    UVN_NAV_EFIXES = -6,     /* more than UVN_NAV_MAX_NODE_FIXES fixes describe one node */
    UVN_NAV_EINPUT = -7      /* a non-finite input */
};

typedef struct {
    /* the raw parameters (order of uvn_nav_prepare's raw array) */
    double model[UVN_NAV_MODEL_SIZE]; /* M^-1, M_RB, sym(M_A) (row-major 6x6 each), D_lin, D_quad, W, B, r_g, r_b */
    double B[48];                     /* thruster matrix, 6 x 8 row-major */
    double T1[6], noise_rms[6], fix_noise[6], accel_noise[6];
    double noise_tau, current_walk, bias_walk, min_fix_interval, cov_period, history, correction_time;
    double initial_velocity_std, initial_current_std;
    /* derived */
    double a;              /* 1 / noise_tau */
    double s_n[6];         /* intensity of w_n per channel */
    double Qc[UVN_NAV_NX]; /* diagonal of the process noise intensity */
    double R[6];           /* fix_noise^2 */
    double Pn[6][4];       /* stationary covariance of (n1, n) per channel, row-major 2 x 2 */
} uvn_nav_params;

typedef struct {
    double x[UVN_NAV_NX];              /* the mean now */
    double P[UVN_NAV_NX * UVN_NAV_NX]; /* the covariance at the newest node, after its fixes */
    double y[6], yt[6];                /* the inputs eta_meas, eta_meas_time last set */
    double last_fix_t[6];              /* the newest sample time taken, per channel */
    double off_eta[6], off_rate[6];    /* the output offsets (correction_time) */
    double bu_now[6];
    double t0, h, Dt;
    double Phi_n[144], Qd_n[144]; /* the noise block's transition over Dt (constant) */
    int64_t k;                    /* communication steps since t0 */
    int64_t phi_ready;            /* newest node whose transition is computed */
    int64_t fixes, dropped;
    int64_t fix_node[UVN_NAV_MAX_NODES]; /* the node a ring slot's fixes describe */
    int32_t fix_count[UVN_NAV_MAX_NODES];
    int32_t N, nodes, grid, fresh;
    uint8_t sel[UVN_NAV_MAX_NODES]; /* which copy of a slot's a-priori mean and covariance is current */
} uvn_nav_head;

typedef struct {
    double xp[UVN_NAV_MAX_NODES][2][UVN_NAV_NX];
    double Pp[UVN_NAV_MAX_NODES][2][UVN_NAV_NX * UVN_NAV_NX];
    double Phi[UVN_NAV_MAX_NODES][18 * 18]; /* the model block of the transition from node j to j + 1 */
    double Qd[UVN_NAV_MAX_NODES][18 * 18];
    double Bu[UVN_NAV_MAX_STEPS][6];
    double fix_y[UVN_NAV_MAX_NODES][UVN_NAV_MAX_NODE_FIXES];
    int32_t fix_ch[UVN_NAV_MAX_NODES][UVN_NAV_MAX_NODE_FIXES];
} uvn_nav_ring;

typedef struct {
    uvn_nav_head head;
    uvn_nav_ring ring;
} uvn_nav_state;

/* sizes for the bindings */
int uvn_nav_model_size(void);
long uvn_nav_params_size(void);
long uvn_nav_state_size(void);
long uvn_nav_head_size(void);

/* The model pieces (tests; the filter uses them). */
int uvn_nav_rates(const double *model, const double *x18, const double *Bu, double *out);
int uvn_nav_propagate(const double *model, double *x, const double *Bu, int n, double h, double a);
int uvn_nav_jacobian(const double *model, const double *x, const double *Bu, double *F);

/* raw: model (128), B (48), T1, noise_rms, fix_noise, accel_noise (6 each), noise_tau, current_walk, bias_walk,
 * min_fix_interval, cov_period, history, correction_time, initial_velocity_std, initial_current_std. */
void uvn_nav_prepare(uvn_nav_params *p, const double *raw);
/* The initial state from eta_meas y and eta_meas_time yt at t. */
int uvn_nav_init(const uvn_nav_params *p, uvn_nav_state *s, const double *y, const double *yt, double t);
/* The inputs eta_meas and eta_meas_time (the fixes are looked for at the next evaluate or advance). */
void uvn_nav_set_meas(uvn_nav_state *s, const double *y, const double *yt);
/* Take the new fixes (if inputs were set) and write the outputs at t. */
int uvn_nav_evaluate(const uvn_nav_params *p, uvn_nav_state *s, double t, double *out);
/* Over [t, t + h] with the thrust u (8) held. */
int uvn_nav_advance(const uvn_nav_params *p, uvn_nav_state *s, double t, double h, const double *u);
/* 0 if the head's fields are in range (a restored FMU state), else a UVN_NAV_E* code. */
int uvn_nav_validate(const uvn_nav_head *h);
void uvn_nav_counts(const uvn_nav_state *s, int64_t *fixes, int64_t *dropped);

#endif
