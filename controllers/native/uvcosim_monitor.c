/* The run monitor's checks at one communication point, in C (study/monitor.py binds it; issue 14, point 2).
 *
 * The same checks, in the same operation order, as the reference Python kernel of study/monitor.py
 * (MonitorPythonKernel), so that both count the same points and find the same worst ratio bit for
 * bit: the band b_i(t) = (rho_0 - rho_inf)_i exp(-mu_i t) + rho_inf_i of eq. (51), the true error
 * ratio |eta_i - x_d,i| / b_i(t), the thrust against its rating, the observer's and adaptation's
 * states against their bounds, and non-finite inputs. C only counts; the first occurrence of each
 * kind (its axis, value and warning) is worked out in Python from the returned bit mask.
 *
 * params (doubles): a[6] = rho_0 - rho_inf, mu[6], rho_inf[6], thrust_max [N], xi_max, adaptation_max [m/s^2]
 * state (doubles): counts of the four kinds (UVM_TRUE_ERROR .. UVM_NON_FINITE), worst ratio, its time [s]
 *                  and axis (0-5; -1: none yet), the last evaluated time [s], 1 if there is one
 * in (doubles): eta[6], x_d[6], u[8], xi_1[6], xi_2[6], W_hat_norm, Xi_hat (the monitor's inputs in order)
 * out (doubles): the four counts, then the worst ratio (the monitor's outputs in order)
 */
#include <math.h>

#define UVM_ABI_VERSION 1
#define UVM_NDOF        6
#define UVM_NTHR        8
#define UVM_NIN         (4 * UVM_NDOF + UVM_NTHR + 2)

/* kinds: the bit (1 << kind) in the mask uvm_monitor_evaluate returns, and the index of its count */
#define UVM_TRUE_ERROR  0
#define UVM_THRUST      1
#define UVM_STATE_BOUND 2
#define UVM_NON_FINITE  3

#define UVM_P_A          0
#define UVM_P_MU         6
#define UVM_P_RHO_INF    12
#define UVM_P_THRUST_MAX 18
#define UVM_P_XI_MAX     19
#define UVM_P_ADAPT_MAX  20
#define UVM_PARAMS       21

#define UVM_S_WORST      4
#define UVM_S_WORST_TIME 5
#define UVM_S_WORST_AXIS 6
#define UVM_S_LAST_T     7
#define UVM_S_HAS_LAST   8
#define UVM_STATE        9

int uvm_abi_version(void) { return UVM_ABI_VERSION; }
int uvm_monitor_params_size(void) { return UVM_PARAMS; }
int uvm_monitor_state_size(void) { return UVM_STATE; }

/* max |x_j| as Python's max(map(abs, x)) finds it: the first value, replaced only by a strictly larger one */
static double max_abs(const double *x, int n)
{
    double m = fabs(x[0]);
    for (int j = 1; j < n; j++)
        if (fabs(x[j]) > m) m = fabs(x[j]);
    return m;
}

static void write_outputs(const double *state, double *out)
{
    for (int k = 0; k < 4; k++) out[k] = state[k];
    out[4] = state[UVM_S_WORST];
}

int uvm_monitor_initialize(const double *params, double *state, const double *in)
{
    (void)params;
    (void)in;
    for (int k = 0; k < UVM_STATE; k++) state[k] = 0.0;
    state[UVM_S_WORST_AXIS] = -1.0;
    return 0;
}

/* The monitor has no dynamics: nothing to advance (bound for the kernel seam's symmetry, never needed per step). */
int uvm_monitor_advance(const double *params, double *state, const double *in)
{
    (void)params;
    (void)state;
    (void)in;
    return 0;
}

/* The checks at t; returns the kinds flagged at this point as bits (0: none, or t evaluated already). */
int uvm_monitor_evaluate(const double *params, double *state, const double *in, double *out, double t)
{
    if (state[UVM_S_HAS_LAST] != 0.0 && t == state[UVM_S_LAST_T]) { /* evaluated again at the same point */
        write_outputs(state, out);
        return 0;
    }
    state[UVM_S_HAS_LAST] = 1.0;
    state[UVM_S_LAST_T] = t;
    const double *eta = in, *x_d = in + UVM_NDOF, *u = in + 2 * UVM_NDOF;
    const double *xi_1 = u + UVM_NTHR, *xi_2 = xi_1 + UVM_NDOF, *w_hat = xi_2 + UVM_NDOF, *xi_hat = w_hat + 1;
    int mask = 0;
    for (int k = 0; k < UVM_NIN; k++)
        if (!isfinite(in[k])) {
            mask |= 1 << UVM_NON_FINITE;
            break;
        }
    double worst = -1.0;
    int axis = 0;
    for (int i = 0; i < UVM_NDOF; i++) {
        double b = params[UVM_P_A + i] * exp(-params[UVM_P_MU + i] * t) + params[UVM_P_RHO_INF + i];
        double r = fabs(eta[i] - x_d[i]) / b;
        if (r > worst) {
            worst = r;
            axis = i;
        }
    }
    if (isfinite(worst)) {
        if (worst > state[UVM_S_WORST]) {
            state[UVM_S_WORST] = worst;
            state[UVM_S_WORST_TIME] = t;
            state[UVM_S_WORST_AXIS] = axis;
        }
        if (worst >= 1.0) mask |= 1 << UVM_TRUE_ERROR;
    }
    if (max_abs(u, UVM_NTHR) > params[UVM_P_THRUST_MAX]) mask |= 1 << UVM_THRUST;
    double xi_max = params[UVM_P_XI_MAX], adapt_max = params[UVM_P_ADAPT_MAX];
    if (max_abs(xi_1, UVM_NDOF) > xi_max || max_abs(xi_2, UVM_NDOF) > xi_max || fabs(*w_hat) > adapt_max ||
        fabs(*xi_hat) > adapt_max)
        mask |= 1 << UVM_STATE_BOUND;
    for (int k = 0; k < 4; k++)
        if (mask & (1 << k)) state[k] += 1.0;
    write_outputs(state, out);
    return mask;
}
