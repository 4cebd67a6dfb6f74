/* The compiled kernel of the proposed loop's Python slaves (controllers/native_library.py binds it).
 *
 * The same equations as the reference Python code, written in the same operation order:
 *   observer   controllers/nussbaum_observer.py       paper (7), (9), (10); D1, D2, D3
 *   controller controllers/filtered_backstepping.py   paper (27), (35)-(38), (51); D5-D8
 *              + controllers/region_controller.py     paper (25), (29), (37)  (kind 0)
 *              + controllers/backstepping.py          paper (54), (55), D9    (kind 1)
 *   trajectory controllers/trajectory.py              paper (53) / sums of sinusoids
 * Parameters are validated in Python before they reach these structs; the C code only reports
 * run-time failures through its return value (UVN_OK = 0, else one of the UVN_E* codes).
 * Units are those of the Python slaves (SI: m, rad, s, N).
 */
#ifndef UVCOSIM_NATIVE_H
#define UVCOSIM_NATIVE_H

#define UVN_ABI_VERSION 1
#define UVN_NDOF        6
#define UVN_NTHR        8  /* thrusters: the size of port u (checked in Python against the vehicle) */
#define UVN_NRBF        54 /* RBF neurons (D4) */

#define UVN_OK           0
#define UVN_ENONFINITE   1         /* a result or state became non-finite */
#define UVN_EPITCH       2         /* |cos(pitch)| < 1e-9: J(eta) singular */
#define UVN_ESTEP        3         /* h not positive finite, or over UVN_MAX_SUBSTEPS sub-steps */
#define UVN_MAX_SUBSTEPS 1000000.0 /* = uvcosim.controllers.integration.MAX_SUBSTEPS_PER_STEP */

/* Nussbaum observer (7), (9), (10); all gains per DOF or shared scalars. */
typedef struct {
    double T1[UVN_NDOF], L1[UVN_NDOF], L2[UVN_NDOF];
    double f2_gain[UVN_NDOF]; /* (T1^2 + 1) P1 / P2 (typo 6) */
    double alpha, g1, g2;     /* exponents alpha, obs_gamma1, obs_gamma2 (9) */
    double k0, k1, k2, k3, k4, k5, k6, a1, a2;
    double p0, p_tau;                  /* p(t) = p0 + tanh(t / p_tau), s */
    double substep;                    /* largest RK4 step, s */
    double MinvB[UVN_NDOF * UVN_NTHR]; /* M^-1 B, row-major (D1) */
    int share_W;                       /* D3: add F_hat to the drive */
    int reserved;
} uvn_observer_params;

/* Command-filtered backstepping family (proposed region controller or backstepping (54)). */
typedef struct {
    int kind;         /* 0: region tracking (29), 1: backstepping (54) */
    int uniform_band; /* 1: the same performance function for every DOF */
    double T1[UVN_NDOF], eps1[UVN_NDOF], rho_0[UVN_NDOF], rho_inf[UVN_NDOF], mu_rho[UVN_NDOF];
    double theta, b3, rho_b, Gamma1, beta1, Gamma2, beta2;
    double ff; /* s_ff of D8: +1 corrected, -1 paper */
    double substep;
    double b1, b2;                               /* both laws */
    double l1;                                   /* region (29) */
    double b4, bs_gamma1, bs_gamma2;             /* backstepping (54), (55) */
    double guard;                                /* relative floor of rho - z (spec 6.4) */
    double inv_s2;                               /* 1 / sigma^2 */
    double twice_mu_scaled[UVN_NRBF * UVN_NDOF]; /* 2 mu / sigma^2, row-major (rbf.py) */
    double mu2_scaled[UVN_NRBF];                 /* ||mu||^2 / sigma^2 */
    double BpM[UVN_NTHR * UVN_NDOF];             /* B^+ M, row-major (D1) */
} uvn_controller_params;

/* Controller state layout (doubles). */
#define UVN_CTL_X2C          0
#define UVN_CTL_W            6
#define UVN_CTL_XI           (6 + UVN_NDOF * UVN_NRBF)
#define UVN_CTL_VIOLATIONS   (UVN_CTL_XI + 1)
#define UVN_CTL_LAST_COUNTED (UVN_CTL_XI + 2) /* NaN: none counted yet */
#define UVN_CTL_STATE_SIZE   (UVN_CTL_XI + 3)

/* Controller inputs: eta_meas, x1_hat, x2_hat, x_d, x_d_dot (6 each, contiguous). */
#define UVN_CTL_IN_SIZE 30
/* Controller outputs: u (8), F_hat, e1, rho_minus_z (6 each), W_hat_norm, Xi_hat,
 * barrier_violations, max_phi (1 each). */
#define UVN_CTL_OUT_SIZE 30

/* Observer state: per DOF [x1_hat, x2_hat, q1, q2] (24). Inputs eta_meas (6), u (8), F_hat (6).
 * Outputs x1_hat, x2_hat, eta_dot_hat, nu_hat, xi_1, xi_2, delta_1 (6 each). */
#define UVN_OBS_STATE_SIZE 24
#define UVN_OBS_IN_SIZE    20
#define UVN_OBS_OUT_SIZE   42

int uvn_abi_version(void);
int uvn_sizeof_observer_params(void);
int uvn_sizeof_controller_params(void);

/* The advance functions write `state` only when they return UVN_OK (a failed step leaves it as it
 * was: the FMU cores need no copy to restore it). */
int uvn_observer_initialize(const uvn_observer_params *p, double *state, const double *in);
int uvn_observer_evaluate(const uvn_observer_params *p, const double *state, const double *in, double *out);
int uvn_observer_advance(const uvn_observer_params *p, double *state, const double *in, double t, double h);

int uvn_controller_initialize(const uvn_controller_params *p, double *state, const double *in, double t);
int uvn_controller_evaluate(const uvn_controller_params *p, double *state, const double *in, double *out, double t);
int uvn_controller_advance(const uvn_controller_params *p, double *state, const double *in, double t, double h);

/* What an evaluation at t computes that the step from t needs again with the same inputs: Phi
 * (35), alpha_c(t), what each DOF holds over the step (prepare_dof) and tanh(e2 / rho_b).
 * uvn_controller_evaluate_keep is uvn_controller_evaluate that also fills `kept` (when it
 * returns UVN_OK); uvn_controller_advance_kept is uvn_controller_advance that
 * takes them from `kept` instead of computing them again (NULL: it computes them). The caller
 * passes `kept` only for the same params, inputs and t: the results are then bit for bit those
 * of uvn_controller_evaluate and uvn_controller_advance. */
typedef struct {
    double phi[UVN_NRBF];
    double alpha[UVN_NDOF];
    /* tanh(e2 / rho_b) of (37) at t, e2 = x2_hat - x2c, and the x2c it is of: the step's first RK4
     * stage uses it again if the state x2c is still that (bit for bit) */
    double tanh_e2[UVN_NDOF], x2c[UVN_NDOF];
    double held[UVN_NDOF * 5]; /* what each DOF keeps while the inputs are held (prepare_dof) */
} uvn_controller_kept;

int uvn_controller_evaluate_keep(const uvn_controller_params *p, double *state, const double *in, double *out, double t,
                                 uvn_controller_kept *kept);
int uvn_controller_advance_kept(const uvn_controller_params *p, double *state, const double *in, double t, double h,
                                const uvn_controller_kept *kept);

/* The same for the observer: cos and sin of the measured angles eta_meas[3..5], which
 * uvn_observer_evaluate needs for J^-1 and uvn_observer_advance for J. */
typedef struct {
    double cf, sf, ct, st, cp, sp;
} uvn_observer_kept;

int uvn_observer_evaluate_keep(const uvn_observer_params *p, const double *state, const double *in, double *out,
                               uvn_observer_kept *kept);
int uvn_observer_advance_kept(const uvn_observer_params *p, double *state, const double *in, double t, double h,
                              const uvn_observer_kept *kept);

/* x_d = offset + sum_k amp sin(omega t + phase), x_d_dot = sum_k amp_omega cos(...);
 * arrays 6 x n_terms row-major; out = [x_d (6), x_d_dot (6)]. */
void uvn_trajectory_evaluate(const double *offset, const double *amp, const double *omega, const double *phase,
                             const double *amp_omega, int n_terms, double t, double *out);

#endif
