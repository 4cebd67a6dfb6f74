/*
 * RexROV plant: the FMI-free model core (see model.h and the spec's plant.md).
 *
 * Units: SI throughout (m, rad, s, kg, N); internal time in integer nanoseconds.
 */
#include "model.h"

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "glibc_compat.h"

#define NT       MODEL_N_THRUSTERS
#define PI_VALUE 3.14159265358979323846

static void fail(char *err, size_t len, const char *fmt, ...)
{
    va_list ap;
    if (!err || len == 0) return;
    va_start(ap, fmt);
    vsnprintf(err, len, fmt, ap);
    va_end(ap);
}

/* ------------------------------------------------------------------------------------------
 * Random streams: xoshiro256** 1.0 (Blackman & Vigna 2018) seeded by splitmix64; Gaussian by
 * Marsaglia's polar method. Integer arithmetic is exact on every platform; the Gaussian uses
 * only sqrt (correctly rounded by IEEE 754) and log.
 * ------------------------------------------------------------------------------------------ */
static uint64_t splitmix64(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static void rng_seed(model_rng_t *r, int seed, uint64_t stream)
{
    /* one stream per (seed, stream id): the seed's 32 bits and the id never overlap */
    uint64_t x = ((uint64_t)(uint32_t)seed) | (stream << 32);
    int i;
    for (i = 0; i < 4; i++) r->s[i] = splitmix64(&x);
    r->has_spare = 0;
    r->spare = 0.0;
}

static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

static uint64_t rng_next(model_rng_t *r)
{
    uint64_t *s = r->s;
    const uint64_t result = rotl(s[1] * 5, 7) * 9;
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

/* Standard normal sample. */
static double rng_gauss(model_rng_t *r)
{
    double u, v, s, f;
    if (r->has_spare) {
        r->has_spare = 0;
        return r->spare;
    }
    do {
        u = 2.0 * ((double)(rng_next(r) >> 11) * 0x1.0p-53) - 1.0;
        v = 2.0 * ((double)(rng_next(r) >> 11) * 0x1.0p-53) - 1.0;
        s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    f = sqrt(-2.0 * log(s) / s);
    r->spare = v * f;
    r->has_spare = 1;
    return u * f;
}

enum { STREAM_V = 1, STREAM_BETA = 2, STREAM_ALPHA = 3, STREAM_NOISE = 4 };

/* ------------------------------------------------------------------------------------------
 * small linear algebra (row-major)
 * ------------------------------------------------------------------------------------------ */
static void skew(const double r[3], double S[9])
{
    S[0] = 0.0;
    S[1] = -r[2];
    S[2] = r[1];
    S[3] = r[2];
    S[4] = 0.0;
    S[5] = -r[0];
    S[6] = -r[1];
    S[7] = r[0];
    S[8] = 0.0;
}

static void cross(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* Cholesky test of a symmetric n x n matrix: returns -1 if positive definite, else the index
 * of the failing pivot; *pivot receives that pivot (or the smallest one). tol is relative to
 * the largest diagonal element. */
static int cholesky_check(const double *A, int n, double tol, double *pivot)
{
    double L[64];
    double dmax = 0.0, pmin = INFINITY;
    int i, j, k;
    for (i = 0; i < n; i++) dmax = fmax(dmax, fabs(A[i * n + i]));
    for (j = 0; j < n; j++) {
        double d = A[j * n + j];
        for (k = 0; k < j; k++) d -= L[j * n + k] * L[j * n + k];
        pmin = fmin(pmin, d);
        if (!(d > tol * dmax) || !(dmax > 0.0)) {
            *pivot = d;
            return j;
        }
        L[j * n + j] = sqrt(d);
        for (i = j + 1; i < n; i++) {
            double s = A[i * n + j];
            for (k = 0; k < j; k++) s -= L[i * n + k] * L[j * n + k];
            L[i * n + j] = s / L[j * n + j];
        }
    }
    *pivot = pmin;
    return -1;
}

/* Gauss-Jordan inverse with partial pivoting of a 6x6 matrix; 0 on success. */
static int invert6(const double *A, double *Ainv)
{
    double a[6][12];
    int i, j, k;
    for (i = 0; i < 6; i++)
        for (j = 0; j < 12; j++) a[i][j] = j < 6 ? A[i * 6 + j] : (j - 6 == i ? 1.0 : 0.0);
    for (k = 0; k < 6; k++) {
        int p = k;
        double piv;
        for (i = k + 1; i < 6; i++)
            if (fabs(a[i][k]) > fabs(a[p][k])) p = i;
        if (!(fabs(a[p][k]) > 0.0)) return -1;
        if (p != k)
            for (j = 0; j < 12; j++) {
                double t = a[k][j];
                a[k][j] = a[p][j];
                a[p][j] = t;
            }
        piv = a[k][k];
        for (j = 0; j < 12; j++) a[k][j] /= piv;
        for (i = 0; i < 6; i++) {
            double f;
            if (i == k) continue;
            f = a[i][k];
            if (f != 0.0)
                for (j = 0; j < 12; j++) a[i][j] -= f * a[k][j];
        }
    }
    for (i = 0; i < 6; i++)
        for (j = 0; j < 6; j++) Ainv[i * 6 + j] = a[i][j + 6];
    return 0;
}

/* ------------------------------------------------------------------------------------------
 * kinematics: R(Theta) (Fossen eq. 2.18) and T(Theta) (eq. 2.29), ZYX Euler angles
 * ------------------------------------------------------------------------------------------ */
/* The sines and cosines of the Euler angles (and tan(theta)), computed once per pose: R, T and
 * g(eta) all use them (libm's sin/cos may set errno, so the compiler does not merge the calls). */
typedef model_angles_t angles_t;

static void angles_of(const double *eta, angles_t *a)
{
    a->cph = cos(eta[3]);
    a->sph = sin(eta[3]);
    a->cth = cos(eta[4]);
    a->sth = sin(eta[4]);
    a->cps = cos(eta[5]);
    a->sps = sin(eta[5]);
    a->tth = tan(eta[4]);
}

static void rotation_of(const angles_t *a, double R[9])
{
    const double cph = a->cph, sph = a->sph, cth = a->cth, sth = a->sth, cps = a->cps, sps = a->sps;
    R[0] = cps * cth;
    R[1] = -sps * cph + cps * sth * sph;
    R[2] = sps * sph + cps * cph * sth;
    R[3] = sps * cth;
    R[4] = cps * cph + sph * sth * sps;
    R[5] = -cps * sph + sth * sps * cph;
    R[6] = -sth;
    R[7] = cth * sph;
    R[8] = cth * cph;
}

static void rotation(const double *eta, double R[9])
{
    angles_t a;
    angles_of(eta, &a);
    rotation_of(&a, R);
}

/* eta_dot = J(eta) nu, with the angle rates by T(Theta). */
static void kinematics(const angles_t *a, const double *nu, const double R[9], double *eta_dot)
{
    const double cph = a->cph, sph = a->sph, cth = a->cth, tth = a->tth;
    int i;
    for (i = 0; i < 3; i++) eta_dot[i] = R[3 * i] * nu[0] + R[3 * i + 1] * nu[1] + R[3 * i + 2] * nu[2];
    eta_dot[3] = nu[3] + sph * tth * nu[4] + cph * tth * nu[5];
    eta_dot[4] = cph * nu[4] - sph * nu[5];
    eta_dot[5] = (sph * nu[4] + cph * nu[5]) / cth;
}

/* ------------------------------------------------------------------------------------------
 * parameters
 * ------------------------------------------------------------------------------------------ */
void model_set_defaults(model_t *m)
{
    memset(m, 0, sizeof(*m));
    memcpy(m->par.p, MODEL_REAL_PARAM_DEFAULTS, sizeof(m->par.p));
    memcpy(m->par.pi, MODEL_INT_PARAM_DEFAULTS, sizeof(m->par.pi));
    memcpy(m->par.pb, MODEL_BOOL_PARAM_DEFAULTS, sizeof(m->par.pb));
}

int model_check_real_param(int k, double value, char *err, size_t errlen)
{
    double lo, hi;
    const char *unit;
    if (k < 0 || k >= MODEL_N_REAL_PARAMS) {
        fail(err, errlen, "real parameter index %d is out of range", k);
        return -1;
    }
    lo = MODEL_REAL_PARAM_MIN[k];
    hi = MODEL_REAL_PARAM_MAX[k];
    unit = MODEL_REAL_PARAM_UNITS[k];
    if (!isfinite(value)) {
        fail(err, errlen, "parameter %s = %g is not finite (range [%g, %g] %s)", MODEL_REAL_PARAM_NAMES[k], value, lo,
             hi, unit);
        return -1;
    }
    if (value >= lo && value <= hi) return 0;
    /* say the physical reason first where there is one */
    if (lo > 0.0 && value <= 0.0)
        fail(err, errlen, "parameter %s = %.17g %s must be > 0 (range [%g, %g] %s)", MODEL_REAL_PARAM_NAMES[k], value,
             unit, lo, hi, unit);
    else if (lo == 0.0 && value < 0.0)
        fail(err, errlen, "parameter %s = %.17g %s must be >= 0 (range [%g, %g] %s)", MODEL_REAL_PARAM_NAMES[k], value,
             unit, lo, hi, unit);
    else
        fail(err, errlen, "parameter %s = %.17g %s is outside its range [%g, %g] %s", MODEL_REAL_PARAM_NAMES[k], value,
             unit, lo, hi, unit);
    return -1;
}

int model_check_int_param(int k, int value, char *err, size_t errlen)
{
    if (k < 0 || k >= MODEL_N_INT_PARAMS) {
        fail(err, errlen, "integer parameter index %d is out of range", k);
        return -1;
    }
    if (value < MODEL_INT_PARAM_MIN[k] || value > MODEL_INT_PARAM_MAX[k]) {
        fail(err, errlen, "parameter %s = %d is outside its range [%d, %d]", MODEL_INT_PARAM_NAMES[k], value,
             MODEL_INT_PARAM_MIN[k], MODEL_INT_PARAM_MAX[k]);
        return -1;
    }
    return 0;
}

static int check_pitch(const model_t *m, const double *eta, const char *what, char *err, size_t errlen)
{
    if (!(fabs(cos(eta[4])) >= m->cos_pitch_limit)) {
        fail(err, errlen,
             "%s = %.17g rad (%.6g deg) is within %g deg of +-90 deg, where the Euler-angle "
             "kinematics T(Theta) are singular",
             what, eta[4], eta[4] * 180.0 / PI_VALUE, 90.0 - MODEL_PITCH_LIMIT_DEG);
        return -1;
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------
 * exogenous signals on their own grids
 * ------------------------------------------------------------------------------------------ */
static double knot_angle(const model_t *m, model_rng_t *r)
{ return m->par.p[P_dir_std_deg] * (PI_VALUE / 180.0) * rng_gauss(r); }

/* Bring the current's magnitude to grid index t_ns / h_c and its knots to t_ns / h_dir. */
static void current_advance(const model_t *m, model_dyn_t *d, int64_t t_ns)
{
    const double *p = m->par.p;
    const int64_t k = t_ns / m->hc_ns, j = t_ns / m->hdir_ns;
    while (d->kV < k) { /* eq. 52, Euler on the h_c grid: V_{k+1} = V_k + h_c(-mu_c V_k + w_k) */
        const double w = p[P_w_c_mean] + p[P_w_c_std] * rng_gauss(&d->rng_V);
        d->V += p[P_h_c] * (-p[P_mu_c] * d->V + w);
        d->kV++;
    }
    while (d->jdir < j) {
        d->beta_a = d->beta_b;
        d->alpha_a = d->alpha_b;
        d->beta_b = knot_angle(m, &d->rng_beta);
        d->alpha_b = knot_angle(m, &d->rng_alpha);
        d->jdir++;
    }
}

/* Current velocity (NED, m/s) at time t_ns (may be fractional) inside the current knot span. */
static void current_velocity(const model_t *m, const model_dyn_t *d, double t_ns, double vc[3])
{
    const double frac = (t_ns - (double)d->jdir * (double)m->hdir_ns) / (double)m->hdir_ns;
    const double beta = d->beta_a + frac * (d->beta_b - d->beta_a);
    const double alpha = d->alpha_a + frac * (d->alpha_b - d->alpha_a);
    vc[0] = d->V * cos(alpha) * cos(beta);
    vc[1] = d->V * sin(beta);
    vc[2] = d->V * sin(alpha) * cos(beta);
}

/* Sensor noise filter to grid index t_ns / h_n (D17: two unity-gain first-order sections). */
static void noise_advance(const model_t *m, model_dyn_t *d, int64_t t_ns)
{
    const int64_t k = t_ns / m->hn_ns;
    const double a = m->a_noise, *sd = m->par.p + P_noise_std;
    int i;
    while (d->kn < k) {
        for (i = 0; i < 6; i++) { /* channel by channel, each scaled by its own noise_std */
            const double n = sd[i] * rng_gauss(&d->rng_noise);
            d->y1[i] = a * d->y1[i] + (1.0 - a) * n;
            d->y[i] = a * d->y[i] + (1.0 - a) * d->y1[i];
        }
        d->kn++;
    }
}

/* Deliver every sample of channel c whose delivery time t + latency has come (the newest wins). */
static void sensor_deliver(const model_t *m, model_channel_t *ch, int c, int64_t t_ns)
{
    while (ch->n_pending > 0 && ch->pending[ch->head].t_ns + m->sl_ns[c] <= t_ns) {
        ch->meas = ch->pending[ch->head].value;
        ch->meas_t_ns = ch->pending[ch->head].t_ns;
        ch->head = (ch->head + 1) % MODEL_SENSOR_BUFFER;
        ch->n_pending--;
    }
}

/* Is the sample of channel c taken at t_ns lost in the dropout window? */
static int sensor_dropped(const model_t *m, int c, int64_t t_ns)
{ return m->par.pb[PB_dropout_channel + c] && t_ns >= m->drop_lo_ns && t_ns < m->drop_hi_ns; }

/* Take channel c's sample at t_ns (a multiple of its period): pose + noise, into its ring buffer,
 * unless the dropout window loses it. The buffer cannot overflow: latency <= (BUFFER - 2) periods
 * is checked at initialisation and deliveries happen before each sample. */
static void sensor_sample(const model_t *m, model_dyn_t *d, int c, int64_t t_ns)
{
    model_channel_t *ch = &d->ch[c];
    model_sample_t *s;
    if (m->par.pb[PB_noise_enabled]) noise_advance(m, d, t_ns);
    sensor_deliver(m, ch, c, t_ns);
    ch->ks = t_ns / m->sp_ns[c];
    if (sensor_dropped(m, c, t_ns)) return;
    s = &ch->pending[(ch->head + ch->n_pending) % MODEL_SENSOR_BUFFER];
    s->t_ns = t_ns;
    s->value = d->x[c] + (m->par.pb[PB_noise_enabled] ? d->y[c] : 0.0);
    ch->n_pending++;
    sensor_deliver(m, ch, c, t_ns); /* with no latency it is delivered at once */
}

/* ------------------------------------------------------------------------------------------
 * dynamics
 * ------------------------------------------------------------------------------------------ */
/* C(Mx, v) v for C = [[0, -S(a1)], [-S(a1), -S(a2)]], a = Mx v (plant.md). */
static void coriolis_times(const double *Mx, const double *v, double *out)
{
    double a[6], c[3];
    int i, j;
    for (i = 0; i < 6; i++) {
        a[i] = 0.0;
        for (j = 0; j < 6; j++) a[i] += Mx[i * 6 + j] * v[j];
    }
    cross(a, v + 3, c); /* S(a1) v2 */
    out[0] = -c[0];
    out[1] = -c[1];
    out[2] = -c[2];
    cross(a, v, c); /* S(a1) v1 */
    out[3] = -c[0];
    out[4] = -c[1];
    out[5] = -c[2];
    cross(a + 3, v + 3, c); /* S(a2) v2 */
    out[3] -= c[0];
    out[4] -= c[1];
    out[5] -= c[2];
}

/* Thrust of thruster j that acts on the vehicle: the lag state, or the (saturated) command. */
static double delivered_thrust(const model_t *m, int j, const double *x)
{
    double uc = m->u_cmd[j];
    if (m->par.pb[PB_thruster_lag_enabled]) return x[12 + j];
    if (m->par.pb[PB_thrust_saturation_enabled]) uc = fmax(-m->par.p[P_thrust_max], fmin(m->par.p[P_thrust_max], uc));
    return uc;
}

/* tau = B u of the commanded (saturated) thrust, as rhs sums it: the same at every RK4 stage of a
 * step when the thrusters have no lag (u is held over the step). */
static void held_thrust_force(const model_t *m, double tau[6])
{
    const double *p = m->par.p;
    double u_eff[NT];
    int i, j;
    for (j = 0; j < NT; j++) {
        double uc = m->u_cmd[j];
        if (m->par.pb[PB_thrust_saturation_enabled]) uc = fmax(-p[P_thrust_max], fmin(p[P_thrust_max], uc));
        u_eff[j] = uc;
    }
    for (i = 0; i < 6; i++) {
        double t = 0.0;
        for (j = 0; j < NT; j++) t += p[P_B_tcm + i * NT + j] * u_eff[j];
        tau[i] = t;
    }
}

/* Right-hand side: x_dot for x = [eta, nu, thrust] with the current vc (NED) and commanded u;
 * tau_held: B u from held_thrust_force (no thruster lag), or NULL (computed here); known: the
 * angles of x's pose if they are at hand, or NULL. */
static void rhs(const model_t *m, const double *x, const double vc[3], const double *tau_held, const angles_t *known,
                double *xdot)
{
    const double *p = m->par.p;
    const double *eta = x, *nu = x + 6;
    double R[9], nu_r[6], crb[6], ca[6], f[6], u_eff[NT];
    angles_t a;
    const double Wt = p[P_W], Bf = p[P_buoyancy];
    const double *rg = p + P_r_g, *rb = p + P_r_b;
    double sph, cph, sth, cth;
    int i, j;

    if (known) /* those of this pose, computed with the outputs (model_t.angles) */
        a = *known;
    else
        angles_of(eta, &a);
    sph = a.sph;
    cph = a.cph;
    sth = a.sth;
    cth = a.cth;
    rotation_of(&a, R);
    kinematics(&a, nu, R, xdot); /* eta_dot = J(eta) nu */

    for (i = 0; i < 6; i++) nu_r[i] = nu[i];
    for (i = 0; i < 3; i++) /* nu_r = nu - [R^T v_c; 0] */
        nu_r[i] -= R[i] * vc[0] + R[3 + i] * vc[1] + R[6 + i] * vc[2];

    coriolis_times(m->M_RB, nu, crb);
    coriolis_times(m->M_A_sym, nu_r, ca);

    if (tau_held) {
        for (j = 0; j < NT; j++) xdot[12 + j] = 0.0;
    } else {
        for (j = 0; j < NT; j++) {
            double uc = m->u_cmd[j];
            if (m->par.pb[PB_thrust_saturation_enabled]) uc = fmax(-p[P_thrust_max], fmin(p[P_thrust_max], uc));
            if (m->par.pb[PB_thruster_lag_enabled]) {
                u_eff[j] = x[12 + j];
                xdot[12 + j] = (uc - x[12 + j]) / p[P_thruster_time_constant];
            } else {
                u_eff[j] = uc;
                xdot[12 + j] = 0.0;
            }
        }
    }

    for (i = 0; i < 6; i++) {
        double tau = 0.0;
        if (tau_held)
            tau = tau_held[i];
        else
            for (j = 0; j < NT; j++) tau += p[P_B_tcm + i * NT + j] * u_eff[j];
        f[i] = tau - crb[i] - ca[i] - (p[P_D_lin + i] + p[P_D_quad + i] * fabs(nu_r[i])) * nu_r[i];
    }
    /* restoring forces g(eta), submerged body (Fossen eq. 4.6) */
    f[0] -= (Wt - Bf) * sth;
    f[1] -= -(Wt - Bf) * cth * sph;
    f[2] -= -(Wt - Bf) * cth * cph;
    f[3] -= -(rg[1] * Wt - rb[1] * Bf) * cth * cph + (rg[2] * Wt - rb[2] * Bf) * cth * sph;
    f[4] -= (rg[2] * Wt - rb[2] * Bf) * sth + (rg[0] * Wt - rb[0] * Bf) * cth * cph;
    f[5] -= -(rg[0] * Wt - rb[0] * Bf) * cth * sph - (rg[1] * Wt - rb[1] * Bf) * sth;

    for (i = 0; i < 6; i++) { /* nu_dot = M^-1 f */
        double s = 0.0;
        for (j = 0; j < 6; j++) s += m->Minv[i * 6 + j] * f[j];
        xdot[6 + i] = s;
    }
}

/* The outputs of the state d (m->dyn, or a step's result before it is committed), and the angles'
 * trigonometry; vc_now: the current velocity at d's time if the step computed it with d's current
 * state, else NULL. */
static void compute_outputs_of(model_t *m, const model_dyn_t *d, const double *vc_now)
{
    double R[9];
    int i;
    angles_of(d->x, &m->angles);
    rotation_of(&m->angles, R);
    kinematics(&m->angles, d->x + 6, R, m->eta_dot);
    if (m->par.pb[PB_current_enabled] && vc_now)
        memcpy(m->v_current, vc_now, sizeof(m->v_current));
    else if (m->par.pb[PB_current_enabled])
        current_velocity(m, d, (double)d->t_ns, m->v_current);
    else
        m->v_current[0] = m->v_current[1] = m->v_current[2] = 0.0;
    for (i = 0; i < 6; i++)
        if (m->sp_ns[i] > 0) { /* a sampled channel: its newest delivered sample */
            m->eta_meas[i] = d->ch[i].meas;
            m->eta_meas_time[i] = m->t_start + 1e-9 * (double)d->ch[i].meas_t_ns;
        } else { /* a continuous channel: the noisy pose now */
            m->eta_meas[i] = d->x[i] + (m->par.pb[PB_noise_enabled] ? d->y[i] : 0.0);
            m->eta_meas_time[i] = m->t_start + 1e-9 * (double)d->t_ns;
        }
}

static void compute_outputs(model_t *m) { compute_outputs_of(m, &m->dyn, NULL); }

/* Every output of the state d finite, else err names the first one that is not (0 or -1). */
static int check_outputs_of(const model_t *m, const model_dyn_t *d, char *err, size_t errlen)
{
    int i, bad = 0;
    for (i = 0; i < 6; i++) /* all finite, the common case: one pass without branches */
        bad |= !isfinite(d->x[i]) | !isfinite(m->eta_meas[i]) | !isfinite(m->eta_meas_time[i]) |
               !isfinite(d->x[6 + i]) | !isfinite(m->eta_dot[i]);
    for (i = 0; i < 3; i++) bad |= !isfinite(m->v_current[i]);
    for (i = 0; i < NT; i++) bad |= !isfinite(m->u_applied[i]);
    if (!bad) return 0;
    for (i = 0; i < 6; i++) {
        const char *name = NULL;
        double v = 0.0;
        if (!isfinite(d->x[i])) {
            name = "eta";
            v = d->x[i];
        } else if (!isfinite(m->eta_meas[i])) {
            name = "eta_meas";
            v = m->eta_meas[i];
        } else if (!isfinite(m->eta_meas_time[i])) {
            name = "eta_meas_time";
            v = m->eta_meas_time[i];
        } else if (!isfinite(d->x[6 + i])) {
            name = "nu";
            v = d->x[6 + i];
        } else if (!isfinite(m->eta_dot[i])) {
            name = "eta_dot";
            v = m->eta_dot[i];
        } else if (i < 3 && !isfinite(m->v_current[i])) {
            name = "v_current";
            v = m->v_current[i];
        }
        if (name) {
            fail(err, errlen,
                 "output %s[%d] = %g at t = %.9g s is not finite (check the parameters; "
                 "value not delivered)",
                 name, i + 1, v, m->t_start + 1e-9 * (double)d->t_ns);
            return -1;
        }
    }
    for (i = 0; i < NT; i++)
        if (!isfinite(m->u_applied[i])) {
            fail(err, errlen, "output u_applied[%d] = %g at t = %.9g s is not finite (value not delivered)", i + 1,
                 m->u_applied[i], m->t_start + 1e-9 * (double)d->t_ns);
            return -1;
        }
    return 0;
}

static int check_outputs(const model_t *m, char *err, size_t errlen)
{ return check_outputs_of(m, &m->dyn, err, errlen); }

/* ------------------------------------------------------------------------------------------
 * initialisation
 * ------------------------------------------------------------------------------------------ */
static int64_t to_ns(double seconds) { return (int64_t)llround(seconds * 1e9); }

int model_initialize(model_t *m, double t_start, char *err, size_t errlen)
{
    const double *p = m->par.p;
    double M[36], Msym[36], Ib[9], BBt[36], S[9], pivot, R[9];
    model_dyn_t *d = &m->dyn;
    int i, j, k;

    if (!isfinite(t_start)) {
        fail(err, errlen, "start time = %g is not finite", t_start);
        return -1;
    }
    for (k = 0; k < MODEL_N_REAL_PARAMS; k++)
        if (model_check_real_param(k, p[k], err, errlen)) return -1;
    for (k = 0; k < MODEL_N_INT_PARAMS; k++)
        if (model_check_int_param(k, m->par.pi[k], err, errlen)) return -1;
    for (k = 0; k < MODEL_N_BOOL_PARAMS; k++)
        if (m->par.pb[k] != 0 && m->par.pb[k] != 1) {
            fail(err, errlen, "parameter %s = %d is not a Boolean (0 or 1)", MODEL_BOOL_PARAM_NAMES[k], m->par.pb[k]);
            return -1;
        }
    if (m->par.pb[PB_thruster_lag_enabled] &&
        !(p[P_solver_step] <= MODEL_LAG_STEP_RATIO_MAX * p[P_thruster_time_constant])) {
        fail(err, errlen,
             "parameter thruster_time_constant = %.17g s is too short for solver_step = %.17g s: "
             "RK4 needs solver_step <= %g * thruster_time_constant with the lag on (lower solver_step)",
             p[P_thruster_time_constant], p[P_solver_step], MODEL_LAG_STEP_RATIO_MAX);
        return -1;
    }
    for (i = 0; i < 6; i++) { /* the pose sensor, channel by channel */
        const double sp = p[P_sensor_period + i], sl = p[P_sensor_latency + i];
        if (sp > 0.0 && sp < MODEL_SENSOR_PERIOD_MIN) {
            fail(err, errlen, "parameter sensor_period[%d] = %.17g s must be 0 (no sampling) or >= %g s", i + 1, sp,
                 MODEL_SENSOR_PERIOD_MIN);
            return -1;
        }
        if (sl > 0.0 && sp == 0.0) {
            fail(err, errlen,
                 "parameter sensor_latency[%d] = %.17g s needs sensor_period[%d] > 0 (the latency delays samples)",
                 i + 1, sl, i + 1);
            return -1;
        }
        if (sp > 0.0 && !(sl / sp <= MODEL_SENSOR_BUFFER - 2)) {
            fail(err, errlen,
                 "parameter sensor_latency[%d] = %.17g s is more than %d x sensor_period[%d] = %.17g s (samples in "
                 "flight are buffered, at most %d)",
                 i + 1, sl, MODEL_SENSOR_BUFFER - 2, i + 1, sp, MODEL_SENSOR_BUFFER);
            return -1;
        }
        if (m->par.pb[PB_dropout_channel + i] && p[P_dropout_duration] > 0.0 && sp == 0.0) {
            fail(err, errlen,
                 "parameter dropout_channel[%d] = true needs sensor_period[%d] > 0 (a continuous channel has no "
                 "fixes to lose)",
                 i + 1, i + 1);
            return -1;
        }
    }

    for (i = 0; i < 9; i++) Ib[i] = 0.5 * (p[P_I_b + i] + p[P_I_b + 3 * (i % 3) + i / 3]);
    k = cholesky_check(Ib, 3, 1e-12, &pivot);
    if (k >= 0) {
        fail(err, errlen,
             "parameter I_b (inertia about CG, kg m^2) is not positive definite: "
             "Cholesky pivot %d is %.6g (I_b[1,1] = %.6g, I_b[2,2] = %.6g, I_b[3,3] = %.6g)",
             k + 1, pivot, p[P_I_b], p[P_I_b + 4], p[P_I_b + 8]);
        return -1;
    }
    /* M_RB = [[m I3, -m S(r_g)], [m S(r_g), I_b]] */
    skew(p + P_r_g, S);
    for (i = 0; i < 6; i++)
        for (j = 0; j < 6; j++) {
            double v;
            if (i < 3 && j < 3)
                v = (i == j) ? p[P_m] : 0.0;
            else if (i < 3)
                v = -p[P_m] * S[i * 3 + (j - 3)];
            else if (j < 3)
                v = p[P_m] * S[(i - 3) * 3 + j];
            else
                v = p[P_I_b + (i - 3) * 3 + (j - 3)];
            m->M_RB[i * 6 + j] = v;
            m->M_A_sym[i * 6 + j] = 0.5 * (p[P_M_A + i * 6 + j] + p[P_M_A + j * 6 + i]);
        }
    for (i = 0; i < 36; i++) M[i] = m->M_RB[i] + p[P_M_A + i];
    for (i = 0; i < 6; i++)
        for (j = 0; j < 6; j++) Msym[i * 6 + j] = 0.5 * (M[i * 6 + j] + M[j * 6 + i]);
    k = cholesky_check(Msym, 6, 1e-12, &pivot);
    if (k >= 0) {
        fail(err, errlen,
             "the inertia matrix M = M_RB + M_A is not positive definite: Cholesky "
             "pivot %d is %.6g (M[%d,%d] = %.6g; check m, I_b, r_g and M_A)",
             k + 1, pivot, k + 1, k + 1, M[k * 6 + k]);
        return -1;
    }
    if (invert6(M, m->Minv)) {
        fail(err, errlen, "the inertia matrix M = M_RB + M_A is singular");
        return -1;
    }
    for (i = 0; i < 6; i++)
        for (j = 0; j < 6; j++) {
            double s = 0.0;
            for (k = 0; k < NT; k++) s += p[P_B_tcm + i * NT + k] * p[P_B_tcm + j * NT + k];
            BBt[i * 6 + j] = s;
        }
    k = cholesky_check(BBt, 6, 1e-10, &pivot);
    if (k >= 0) {
        fail(err, errlen,
             "parameter B_tcm (thruster matrix, 6 x %d) does not have full row rank 6: "
             "row %d (B_tcm[%d,1] = %.6g, ...) depends on the rows above it (Cholesky pivot of "
             "B_tcm B_tcm^T = %.6g)",
             NT, k + 1, k + 1, p[P_B_tcm + k * NT], pivot);
        return -1;
    }

    m->cos_pitch_limit = cos(MODEL_PITCH_LIMIT_DEG * PI_VALUE / 180.0);
    if (check_pitch(m, p + P_eta0, "parameter eta0[5] (initial pitch)", err, errlen)) return -1;

    m->t_start = t_start;
    m->solver_ns = to_ns(p[P_solver_step]);
    m->hc_ns = to_ns(p[P_h_c]);
    m->hdir_ns = to_ns(p[P_h_dir]);
    m->hn_ns = to_ns(p[P_h_n]);
    for (i = 0; i < 6; i++) {
        m->sp_ns[i] = to_ns(p[P_sensor_period + i]);
        m->sl_ns[i] = to_ns(p[P_sensor_latency + i]);
    }
    if (p[P_dropout_duration] > 0.0) { /* the window in ns since the start, clamped to the time range */
        const double lo = fmax(-2e9, fmin(2e9, p[P_dropout_start] - t_start));
        m->drop_lo_ns = to_ns(lo);
        m->drop_hi_ns = m->drop_lo_ns + to_ns(p[P_dropout_duration]);
    } else
        m->drop_lo_ns = m->drop_hi_ns = 0;
    m->a_noise = exp(-p[P_h_n] / p[P_tau_n]);

    memset(d, 0, sizeof(*d));
    for (i = 0; i < 6; i++) d->x[i] = p[P_eta0 + i];
    { /* nu(0) = J(eta0)^-1 eta_dot0: R^T for the linear part, T^-1 for the angular part */
        const double *e = p + P_eta0, *ed = p + P_eta_dot0;
        const double cph = cos(e[3]), sph = sin(e[3]), cth = cos(e[4]), sth = sin(e[4]);
        rotation(e, R);
        for (i = 0; i < 3; i++) d->x[6 + i] = R[i] * ed[0] + R[3 + i] * ed[1] + R[6 + i] * ed[2];
        d->x[9] = ed[3] - sth * ed[5];
        d->x[10] = cph * ed[4] + cth * sph * ed[5];
        d->x[11] = -sph * ed[4] + cth * cph * ed[5];
    }
    /* delivered thrust starts at rest (only used with the lag on) */
    rng_seed(&d->rng_V, m->par.pi[PI_seed_current], STREAM_V);
    rng_seed(&d->rng_beta, m->par.pi[PI_seed_current], STREAM_BETA);
    rng_seed(&d->rng_alpha, m->par.pi[PI_seed_current], STREAM_ALPHA);
    rng_seed(&d->rng_noise, m->par.pi[PI_seed_noise], STREAM_NOISE);
    d->V = p[P_V_c0];
    for (i = 0; i < 6; i++)
        d->ch[i].meas = p[P_eta0 + i]; /* a sampled channel shows eta(t0) until its first delivery */
    d->beta_a = knot_angle(m, &d->rng_beta);
    d->alpha_a = knot_angle(m, &d->rng_alpha);
    d->beta_b = knot_angle(m, &d->rng_beta);
    d->alpha_b = knot_angle(m, &d->rng_alpha);
    compute_outputs(m);
    for (i = 0; i < NT; i++) m->u_applied[i] = 0.0; /* nothing delivered before the first step */
    return check_outputs(m, err, errlen);
}

double model_time(const model_t *m) { return m->t_start + 1e-9 * (double)m->dyn.t_ns; }

/* ------------------------------------------------------------------------------------------
 * stepping
 * ------------------------------------------------------------------------------------------ */
static int64_t next_multiple(int64_t t, int64_t h) { return (t / h + 1) * h; }

/* Is any pose channel sampled (sensor_period > 0)? Else a step never touches dyn.ch. */
static int any_sampled(const model_t *m)
{
    int i;
    for (i = 0; i < 6; i++)
        if (m->sp_ns[i] > 0) return 1;
    return 0;
}

int model_step(model_t *m, int64_t h_ns, char *err, size_t errlen)
{
    /* work on a copy, committed only on success: of the sensor channels too if one is sampled */
    const size_t extent = any_sampled(m) ? sizeof(model_dyn_t) : offsetof(model_dyn_t, ch);
    model_dyn_t d;
    int64_t t_end;
    const int current_on = m->par.pb[PB_current_enabled];
    double k1[MODEL_NX], k2[MODEL_NX], k3[MODEL_NX], k4[MODEL_NX], xs[MODEL_NX], tau_held[6];
    double vc1[3] = { 0, 0, 0 }, vc2[3] = { 0, 0, 0 }, vc4[3] = { 0, 0, 0 };
    const double *tau = NULL;     /* B u, held over the step without thruster lag */
    int64_t kV4 = -1, jdir4 = -1; /* the current's grid counters vc4 was computed with */
    int i, first = 1;
    memcpy(&d, &m->dyn, extent);
    t_end = d.t_ns + h_ns;
    if (!m->par.pb[PB_thruster_lag_enabled]) {
        held_thrust_force(m, tau_held);
        tau = tau_held;
    }

    while (d.t_ns < t_end) {
        const int64_t t0 = d.t_ns;
        int64_t t1 = next_multiple(t0, m->solver_ns); /* the absolute solver grid */
        double dt;
        if (current_on) { /* never straddle a jump of V or a kink of the direction */
            const int64_t tc = next_multiple(t0, m->hc_ns), td = next_multiple(t0, m->hdir_ns);
            if (tc < t1) t1 = tc;
            if (td < t1) t1 = td;
        }
        for (i = 0; i < 6; i++) /* a sample is taken exactly at each multiple of a channel's period */
            if (m->sp_ns[i] > 0) {
                const int64_t ts = next_multiple(t0, m->sp_ns[i]);
                if (ts < t1) t1 = ts;
            }
        if (t_end < t1) t1 = t_end;
        dt = 1e-9 * (double)(t1 - t0);
        if (check_pitch(m, d.x, "output eta[5] (pitch theta)", err, errlen)) return -1;
        if (current_on) {
            const int64_t kV0 = d.kV, jdir0 = d.jdir;
            current_advance(m, &d, t0);
            if (first && d.kV == kV0 && d.jdir == jdir0) /* the output v_current is of this time and current */
                memcpy(vc1, m->v_current, sizeof(vc1));
            else
                current_velocity(m, &d, (double)t0, vc1);
            current_velocity(m, &d, 0.5 * ((double)t0 + (double)t1), vc2);
            current_velocity(m, &d, (double)t1, vc4);
            kV4 = d.kV;
            jdir4 = d.jdir;
        }
        /* classical RK4 with the inputs held; the first stage of the step at the outputs' pose */
        rhs(m, d.x, vc1, tau, first ? &m->angles : NULL, k1);
        first = 0;
        for (i = 0; i < MODEL_NX; i++) xs[i] = d.x[i] + 0.5 * dt * k1[i];
        rhs(m, xs, vc2, tau, NULL, k2);
        for (i = 0; i < MODEL_NX; i++) xs[i] = d.x[i] + 0.5 * dt * k2[i];
        rhs(m, xs, vc2, tau, NULL, k3);
        for (i = 0; i < MODEL_NX; i++) xs[i] = d.x[i] + dt * k3[i];
        rhs(m, xs, vc4, tau, NULL, k4);
        for (i = 0; i < MODEL_NX; i++) d.x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        d.t_ns = t1;
        for (i = 0; i < MODEL_NX; i++) /* stop at the first sub-step that leaves the finite numbers */
            if (!isfinite(d.x[i])) {
                fail(err, errlen, "the state is not finite at t = %.9g s: %s%d] = %g (the integration diverged)",
                     m->t_start + 1e-9 * (double)t1,
                     i < 6    ? "eta["
                     : i < 12 ? "nu["
                              : "thrust[",
                     i < 6    ? i + 1
                     : i < 12 ? i - 5
                              : i - 11,
                     d.x[i]);
                return -1;
            }
        for (i = 0; i < 6; i++)
            if (m->sp_ns[i] > 0 && t1 % m->sp_ns[i] == 0) sensor_sample(m, &d, i, t1);
    }
    for (i = 0; i < 6; i++)
        if (m->sp_ns[i] > 0) sensor_deliver(m, &d.ch[i], i, t_end);
    if (check_pitch(m, d.x, "output eta[5] (pitch theta)", err, errlen)) return -1;
    if (current_on) current_advance(m, &d, t_end);
    if (m->par.pb[PB_noise_enabled]) noise_advance(m, &d, t_end);
    { /* commit only if every output is finite (the outputs of d first, the state d after) */
        double eta_dot[6], eta_meas[6], eta_meas_time[6], v_current[3], u_applied[NT];
        const angles_t angles = m->angles;
        memcpy(eta_dot, m->eta_dot, sizeof(eta_dot));
        memcpy(eta_meas, m->eta_meas, sizeof(eta_meas));
        memcpy(eta_meas_time, m->eta_meas_time, sizeof(eta_meas_time));
        memcpy(v_current, m->v_current, sizeof(v_current));
        memcpy(u_applied, m->u_applied, sizeof(u_applied));
        compute_outputs_of(m, &d, current_on && d.kV == kV4 && d.jdir == jdir4 ? vc4 : NULL);
        for (i = 0; i < NT; i++) m->u_applied[i] = delivered_thrust(m, i, d.x);
        if (check_outputs_of(m, &d, err, errlen)) {
            memcpy(m->eta_dot, eta_dot, sizeof(eta_dot));
            memcpy(m->eta_meas, eta_meas, sizeof(eta_meas));
            memcpy(m->eta_meas_time, eta_meas_time, sizeof(eta_meas_time));
            memcpy(m->v_current, v_current, sizeof(v_current));
            memcpy(m->u_applied, u_applied, sizeof(u_applied));
            m->angles = angles;
            return -1;
        }
        memcpy(&m->dyn, &d, extent);
    }
    return 0;
}

double model_substeps(const model_t *m, int64_t h_ns)
{
    const double h = (double)h_ns;
    double n = h / (double)m->solver_ns + 1.0; /* RK4 steps on the solver grid */
    if (m->par.pb[PB_current_enabled])         /* grid points split sub-steps and draw samples */
        n += 2.0 * (h / (double)m->hc_ns + h / (double)m->hdir_ns + 2.0);
    if (m->par.pb[PB_noise_enabled]) n += 6.0 * (h / (double)m->hn_ns + 1.0); /* six draws per sample */
    {
        int i;
        for (i = 0; i < 6; i++) /* sensor samples split steps */
            if (m->sp_ns[i] > 0) n += 2.0 * (h / (double)m->sp_ns[i] + 1.0);
    }
    return n;
}

/* ------------------------------------------------------------------------------------------
 * validation of a state restored from outside
 * ------------------------------------------------------------------------------------------ */
static int rng_valid(const model_rng_t *r)
{
    return (r->s[0] | r->s[1] | r->s[2] | r->s[3]) != 0 && (r->has_spare == 0 || r->has_spare == 1) &&
           isfinite(r->spare);
}

static int all_finite(const double *x, int n)
{
    int i;
    for (i = 0; i < n; i++)
        if (!isfinite(x[i])) return 0;
    return 1;
}

/* Each sampled channel's buffer is exactly the samples taken, not lost and not yet due, and it
 * holds the newest delivered one (see sensor_sample). */
static int sensor_invalid(const model_t *m, char *err, size_t errlen)
{
    const model_dyn_t *d = &m->dyn;
    int c;
    for (c = 0; c < 6; c++) {
        const model_channel_t *ch = &d->ch[c];
        const int64_t sp = m->sp_ns[c], sl = m->sl_ns[c];
        int64_t k, k_first, newest = 0;
        int n = 0;
        if (!isfinite(ch->meas)) {
            fail(err, errlen, "the delivered sample of sensor channel %d is not finite", c + 1);
            return -1;
        }
        if (sp == 0) {
            if (ch->ks != 0 || ch->n_pending != 0 || ch->meas_t_ns != 0) {
                fail(err, errlen, "sensor channel %d has samples (%lld taken, %d pending) without a sensor period",
                     c + 1, (long long)ch->ks, (int)ch->n_pending);
                return -1;
            }
            continue;
        }
        if (ch->ks != d->t_ns / sp || ch->n_pending < 0 || ch->n_pending > MODEL_SENSOR_BUFFER - 1 || ch->head < 0 ||
            ch->head >= MODEL_SENSOR_BUFFER) {
            fail(err, errlen,
                 "sensor channel %d's buffer (sample %lld, %d pending from slot %d) does not match the time %lld ns",
                 c + 1, (long long)ch->ks, (int)ch->n_pending, (int)ch->head, (long long)d->t_ns);
            return -1;
        }
        /* samples k >= 1 taken at k sp <= t: delivered if k sp + sl <= t, else pending */
        k_first = (d->t_ns - sl) / sp + 1;
        if (d->t_ns - sl < 0) k_first = 1;
        if (k_first < 1) k_first = 1;
        for (k = k_first - 1; k >= 1; k--) /* the newest delivered sample not lost */
            if (!sensor_dropped(m, c, k * sp)) {
                newest = k * sp;
                break;
            }
        if (ch->meas_t_ns != newest) {
            fail(err, errlen, "sensor channel %d holds the sample of %lld ns, expected that of %lld ns", c + 1,
                 (long long)ch->meas_t_ns, (long long)newest);
            return -1;
        }
        for (k = k_first; k <= ch->ks; k++) {
            const model_sample_t *s;
            if (sensor_dropped(m, c, k * sp)) continue;
            s = &ch->pending[(ch->head + n) % MODEL_SENSOR_BUFFER];
            if (n >= ch->n_pending || s->t_ns != k * sp || !isfinite(s->value)) {
                fail(err, errlen,
                     "sensor channel %d's buffer: pending sample %d is not sample %lld (taken at %lld ns) or is not "
                     "finite",
                     c + 1, n, (long long)k, (long long)(k * sp));
                return -1;
            }
            n++;
        }
        if (n != ch->n_pending) {
            fail(err, errlen, "sensor channel %d's buffer holds %d samples, expected %d", c + 1, (int)ch->n_pending, n);
            return -1;
        }
    }
    return 0;
}

int model_validate(const model_t *m, int initialized, char *err, size_t errlen)
{
    const model_dyn_t *d = &m->dyn;
    model_t ref;
    int k;
    for (k = 0; k < MODEL_N_REAL_PARAMS; k++)
        if (model_check_real_param(k, m->par.p[k], err, errlen)) return -1;
    for (k = 0; k < MODEL_N_INT_PARAMS; k++)
        if (model_check_int_param(k, m->par.pi[k], err, errlen)) return -1;
    for (k = 0; k < MODEL_N_BOOL_PARAMS; k++)
        if (m->par.pb[k] != 0 && m->par.pb[k] != 1) {
            fail(err, errlen, "parameter %s = %d is not a Boolean", MODEL_BOOL_PARAM_NAMES[k], m->par.pb[k]);
            return -1;
        }
    for (k = 0; k < NT; k++)
        if (!isfinite(m->u_cmd[k])) {
            fail(err, errlen, "input u[%d] = %g is not finite", k + 1, m->u_cmd[k]);
            return -1;
        }
    if (!isfinite(m->t_start)) {
        fail(err, errlen, "start time = %g is not finite", m->t_start);
        return -1;
    }
    if (!initialized) return 0;
    /* the derived constants must be exactly those the parameters give */
    ref = *m;
    if (model_initialize(&ref, m->t_start, err, errlen)) return -1;
    if (ref.solver_ns != m->solver_ns || ref.hc_ns != m->hc_ns || ref.hdir_ns != m->hdir_ns || ref.hn_ns != m->hn_ns ||
        memcmp(ref.sp_ns, m->sp_ns, sizeof(m->sp_ns)) || memcmp(ref.sl_ns, m->sl_ns, sizeof(m->sl_ns)) ||
        ref.drop_lo_ns != m->drop_lo_ns || ref.drop_hi_ns != m->drop_hi_ns ||
        memcmp(ref.M_RB, m->M_RB, sizeof(m->M_RB)) || memcmp(ref.M_A_sym, m->M_A_sym, sizeof(m->M_A_sym)) ||
        memcmp(ref.Minv, m->Minv, sizeof(m->Minv)) || memcmp(&ref.a_noise, &m->a_noise, sizeof(double)) ||
        memcmp(&ref.cos_pitch_limit, &m->cos_pitch_limit, sizeof(double))) {
        fail(err, errlen,
             "derived constants (grids in ns, M^-1, ...) differ from those of its parameters "
             "(solver_ns = %lld, expected %lld)",
             (long long)m->solver_ns, (long long)ref.solver_ns);
        return -1;
    }
    if (d->t_ns < 0 || d->t_ns > MODEL_MAX_TIME_NS) {
        fail(err, errlen, "time since start = %lld ns is outside [0, %lld] ns", (long long)d->t_ns,
             (long long)MODEL_MAX_TIME_NS);
        return -1;
    }
    if (!all_finite(d->x, MODEL_NX) || !isfinite(d->V) || !isfinite(d->beta_a) || !isfinite(d->beta_b) ||
        !isfinite(d->alpha_a) || !isfinite(d->alpha_b) || !all_finite(d->y1, 6) || !all_finite(d->y, 6)) {
        fail(err, errlen, "a state value (pose, velocity, thrust, current or noise filter) is not finite");
        return -1;
    }
    if (check_pitch(m, d->x, "state eta[5] (pitch theta)", err, errlen)) return -1;
    { /* the grid counters follow from the time (see current_advance, noise_advance) */
        const int cur = m->par.pb[PB_current_enabled], noi = m->par.pb[PB_noise_enabled];
        const int64_t kV = cur ? d->t_ns / m->hc_ns : 0, jdir = cur ? d->t_ns / m->hdir_ns : 0;
        const int64_t kn = noi ? d->t_ns / m->hn_ns : 0;
        if (d->kV != kV || d->jdir != jdir || d->kn != kn) {
            fail(err, errlen,
                 "grid counters (current %lld, direction %lld, noise %lld) do not match the time "
                 "%lld ns (expected %lld, %lld, %lld)",
                 (long long)d->kV, (long long)d->jdir, (long long)d->kn, (long long)d->t_ns, (long long)kV,
                 (long long)jdir, (long long)kn);
            return -1;
        }
    }
    if (sensor_invalid(m, err, errlen)) return -1;
    if (!rng_valid(&d->rng_V) || !rng_valid(&d->rng_beta) || !rng_valid(&d->rng_alpha) || !rng_valid(&d->rng_noise)) {
        fail(err, errlen, "a random generator state is degenerate (all zero) or its spare sample is invalid");
        return -1;
    }
    { /* the outputs are those of the state */
        ref = *m;
        compute_outputs(&ref);
        if (check_outputs(&ref, err, errlen)) return -1;
        if (memcmp(ref.eta_dot, m->eta_dot, sizeof(m->eta_dot)) ||
            memcmp(ref.eta_meas, m->eta_meas, sizeof(m->eta_meas)) ||
            memcmp(ref.eta_meas_time, m->eta_meas_time, sizeof(m->eta_meas_time)) ||
            memcmp(ref.v_current, m->v_current, sizeof(m->v_current)) ||
            memcmp(&ref.angles, &m->angles, sizeof(m->angles))) {
            fail(err, errlen, "the outputs (or the trigonometry of the pose) differ from those of the state");
            return -1;
        }
        for (k = 0; k < NT; k++) { /* the delivered thrust: the lag state, or a saturated command */
            const double u = m->u_applied[k];
            const int lag = m->par.pb[PB_thruster_lag_enabled], sat = m->par.pb[PB_thrust_saturation_enabled];
            if ((lag && memcmp(&u, &d->x[12 + k], sizeof(double))) ||
                (!lag && sat && !(fabs(u) <= m->par.p[P_thrust_max]))) {
                fail(err, errlen, "output u_applied[%d] = %g is not a thrust the thrusters can deliver", k + 1, u);
                return -1;
            }
        }
    }
    return 0;
}
