/* Compiled kernel of the observer, controller and trajectory slaves (see uvcosim_native.h).
 *
 * Every expression follows the Python reference line by line, in the same operation order, so
 * that the two backends agree to round-off: the remaining differences come from numpy's own
 * exp/sin/cos and BLAS summation order (the C code sums left to right), not from the algebra.
 * Built with -ffp-contract=off: no fused multiply-add, as in Python.
 */
#include "uvcosim_native.h"

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define NDOF UVN_NDOF
#define NTHR UVN_NTHR
#define NRBF UVN_NRBF

int uvn_abi_version(void) { return UVN_ABI_VERSION; }
int uvn_sizeof_observer_params(void) { return (int)sizeof(uvn_observer_params); }
int uvn_sizeof_controller_params(void) { return (int)sizeof(uvn_controller_params); }

static double sign_of(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

/* The cheaper powers below change results by at most 2.3e-16 relative per call, but the closed loop
 * amplifies that to 1e-2 within seconds (as it does a one-ulp change of the start pose), so records,
 * metrics.json and the evaluations in docs would no longer be reproduced bit for bit: they are opt-in,
 * -DUVCOSIM_CHEAP_POWERS (docs/component_set.md, "Powers"). */
#ifdef UVCOSIM_CHEAP_POWERS
/* x^(1/3) as pow(x, 1.0 / 3.0) for x in [2^-1000, 2^1000] (pow itself elsewhere): the cube root
 * of x = f 2^e (f in [1, 2)) is 2^k cbrt(m) with e = 3k + rem, m = f 2^rem in [1, 8); cbrt(m) from
 * a quadratic in f (relative error 1.3e-3), one Halley and one Newton step; then the factor
 * x^-delta = 1 - delta ln x of the exponent's rounding (1.0 / 3.0 = 1/3 - delta, delta =
 * 2^-54 / 3), with ln x = e ln 2 + (f - 1) to within 0.31 (a relative error under 6e-18). */
static double root3(double x)
{
    static const double two_rem[3] = { 1.0, 2.0, 4.0 }, cbrt_2_rem[3] = { 1.0, 1.2599210498948732, 1.5874010519681994 };
    uint64_t bits, biased, kb, rem;
    double f, m, r, r3, s, scale;
    if (!(x >= 0x1p-1000 && x <= 0x1p1000)) return pow(x, 1.0 / 3.0);
    memcpy(&bits, &x, sizeof(bits));
    biased = bits >> 52; /* e + 1023, in [23, 2023] here */
    bits = (bits & 0x000fffffffffffffULL) | 0x3ff0000000000000ULL;
    memcpy(&f, &bits, sizeof(f));
    kb = (biased + 2046) / 3; /* e + 3069 = 3 (k + 1023) + rem */
    rem = biased + 2046 - 3 * kb;
    m = f * two_rem[rem];
    r = (0.6263612094449078 + f * (0.4335581666053478 - f * 0.05863581082810847)) * cbrt_2_rem[rem];
    r3 = r * r * r;
    r = r * (r3 + 2.0 * m) / (2.0 * r3 + m); /* Halley: relative error ~1e-9 */
    r = r - (r - m / (r * r)) * (1.0 / 3.0); /* Newton: to the last bit or so */
    bits = kb << 52;                         /* 2^k */
    memcpy(&scale, &bits, sizeof(scale));
    s = r * scale;
    return s - s * ((0x1p-54 / 3.0) * ((double)((int64_t)biased - 1023) * 0.6931471805599453 + (f - 1.0)));
}

/* pow(x, y) of x >= 0 (a magnitude) where a cheaper expression is as good: y = 0.5 is sqrt(x)
 * (correctly rounded; glibc's pow(x, 0.5) differs from it by 1 ulp in about 1 input in 1,200),
 * y = 1.5 is x sqrt(x) and y = 3 is x x x (two roundings) where the result is a normal number,
 * y = 1.0 / 3.0 is root3; every other case is pow itself. Within 2.3e-16 of pow, relative
 * (docs/component_set.md, "Powers"; tests/test_kernel_powers.py bounds it over random and edge inputs). */
static inline double power(double x, double y)
{
    if (y == 0.5) return sqrt(x);
    if (y == 1.0 / 3.0) return root3(x);
    if (y == 1.5 && x >= 1e-200 && x <= 1e200) return x * sqrt(x);
    if (y == 3.0 && x >= 1e-100 && x <= 1e100) return x * x * x;
    return pow(x, y);
}
#else
static inline double power(double x, double y) { return pow(x, y); }
#endif

/* x^3 of any sign, as pow(x, 3.0) within 2.3e-16 relative (see power). */
static inline double cube(double x) { return x < 0.0 ? -power(-x, 3.0) : power(x, 3.0); }

/* n = ceil(h / substep) equal sub-steps, as uvcosim.controllers.integration.substeps; 0 if h or substep
 * is bad or n would exceed UVN_MAX_SUBSTEPS (checked as a double, before the int conversion). */
static int substep_count(double h, double substep, double *hs)
{
    if (!(h > 0.0 && isfinite(h) && substep > 0.0 && isfinite(substep))) return 0;
    double n = ceil(h / substep * (1.0 - 1e-9));
    if (!(n <= UVN_MAX_SUBSTEPS)) return 0;
    if (n < 1.0) n = 1.0;
    *hs = h / n;
    return (int)n;
}

/* cos and sin of the Euler angles eta[3..5] (phi, theta, psi). */
static void trig_of(const double *eta, uvn_observer_kept *a)
{
    a->cf = cos(eta[3]);
    a->sf = sin(eta[3]);
    a->ct = cos(eta[4]);
    a->st = sin(eta[4]);
    a->cp = cos(eta[5]);
    a->sp = sin(eta[5]);
}

/* J(eta)^-1 vec (eta frame -> body frame), vehicle.J_inv_apply, from the angles' cos and sin. */
static int j_inv_apply_trig(const uvn_observer_kept *g, const double *vec, double *out)
{
    double cf = g->cf, sf = g->sf, ct = g->ct, st = g->st, cp = g->cp, sp = g->sp;
    double a = vec[0], b = vec[1], c = vec[2], p = vec[3], q = vec[4], r = vec[5];
    if (fabs(ct) < 1e-9) return UVN_EPITCH;
    out[0] = cp * ct * a + sp * ct * b - st * c;
    out[1] = (-sp * cf + cp * st * sf) * a + (cp * cf + sf * st * sp) * b + ct * sf * c;
    out[2] = (sp * sf + cp * cf * st) * a + (-cp * sf + st * sp * cf) * b + ct * cf * c;
    out[3] = p - st * r;
    out[4] = cf * q + ct * sf * r;
    out[5] = -sf * q + ct * cf * r;
    return UVN_OK;
}

static int j_inv_apply(const double *eta, const double *vec, double *out)
{
    uvn_observer_kept g;
    trig_of(eta, &g);
    return j_inv_apply_trig(&g, vec, out);
}

/* J(eta) vec (body frame -> eta frame), vehicle.J_apply, from the angles' cos and sin. */
static int j_apply_trig(const uvn_observer_kept *g, const double *vec, double *out)
{
    double ct = g->ct;
    if (fabs(ct) < 1e-9) return UVN_EPITCH;
    double cf = g->cf, sf = g->sf, st = g->st, cp = g->cp, sp = g->sp;
    double a = vec[0], b = vec[1], c = vec[2], p = vec[3], q = vec[4], r = vec[5];
    out[0] = cp * ct * a + (-sp * cf + cp * st * sf) * b + (sp * sf + cp * cf * st) * c;
    out[1] = sp * ct * a + (cp * cf + sf * st * sp) * b + (-cp * sf + st * sp * cf) * c;
    out[2] = -st * a + ct * sf * b + ct * cf * c;
    out[3] = p + (sf * q + cf * r) * st / ct;
    out[4] = cf * q - sf * r;
    out[5] = (sf * q + cf * r) / ct;
    return UVN_OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Nussbaum observer (7), (9), (10)                                                           */
/* ------------------------------------------------------------------------------------------ */

/* d/dt (x1_hat, x2_hat, q1, q2) of DOF i, nussbaum_observer.observer_dof_rates. */
static inline void observer_dof_rates(const uvn_observer_params *P, int i, const double *y, double x1m, double drive,
                                      double pt, double *rate)
{
    double T1 = P->T1[i], L1 = P->L1[i], L2 = P->L2[i], f2_gain = P->f2_gain[i];
    double x1h = y[0], x2h = y[1], q1 = y[2], q2 = y[3];
    double d1 = x1m - x1h;
    double mag = fabs(d1);
    double sgn = sign_of(d1);
    double sig_alpha = sgn * power(mag, P->alpha);
    double xi1 = P->k4 * q1;
    double xi2 = P->k6 * (d1 + q2);
    double f1 = (P->k0 * q1 + P->k1 * sgn * power(mag, P->g1) + P->k2 * d1 + P->k3 * sgn * power(mag, P->g2) -
                 pt * (P->a1 * xi1 * xi1 * cos(xi1) - 1.0));
    double f2 = f2_gain * sig_alpha + P->k5 * sgn - pt * (P->a2 * xi2 * xi2 * cos(xi2) - 1.0);
    rate[0] = T1 * x1h + x2h + L1 * d1 + f1;
    rate[1] = drive + L2 * d1 + f2 - T1 * T1 * x1h - T1 * x2h;
    rate[2] = sig_alpha;
    rate[3] = (L1 - T1) * d1 + f1;
}

int uvn_observer_initialize(const uvn_observer_params *p, double *state, const double *in)
{
    for (int i = 0; i < NDOF; i++) { /* D2 */
        double m = in[i];
        state[4 * i] = m;
        state[4 * i + 1] = -p->T1[i] * m;
        state[4 * i + 2] = 0.0;
        state[4 * i + 3] = 0.0;
    }
    return UVN_OK;
}

int uvn_observer_evaluate(const uvn_observer_params *p, const double *state, const double *in, double *out)
{ return uvn_observer_evaluate_keep(p, state, in, out, NULL); }

int uvn_observer_evaluate_keep(const uvn_observer_params *p, const double *state, const double *in, double *out,
                               uvn_observer_kept *kept)
{
    const double *x1m = in;
    double eta_dot_hat[NDOF];
    uvn_observer_kept g;
    for (int i = 0; i < NDOF; i++) {
        double x1h = state[4 * i], x2h = state[4 * i + 1], q1 = state[4 * i + 2], q2 = state[4 * i + 3];
        out[i] = x1h;
        out[6 + i] = x2h;
        eta_dot_hat[i] = x2h + p->T1[i] * x1h;
        out[12 + i] = eta_dot_hat[i];
        out[24 + i] = p->k4 * q1;
        double d1 = x1m[i] - x1h;
        out[36 + i] = d1;
        out[30 + i] = p->k6 * (d1 + q2);
    }
    trig_of(x1m, &g);
    if (kept) *kept = g;
    return j_inv_apply_trig(&g, eta_dot_hat, out + 18);
}

int uvn_observer_advance(const uvn_observer_params *p, double *state, const double *in, double t, double h)
{ return uvn_observer_advance_kept(p, state, in, t, h, NULL); }

int uvn_observer_advance_kept(const uvn_observer_params *p, double *state, const double *in, double t, double h,
                              const uvn_observer_kept *kept)
{
    const double *x1m = in, *u = in + NDOF, *F_hat = in + NDOF + NTHR;
    double body[NDOF], drive[NDOF], hs = 0.0, next[UVN_OBS_STATE_SIZE];
    uvn_observer_kept g;
    int n = substep_count(h, p->substep, &hs);
    if (n == 0) return UVN_ESTEP;
    for (int r = 0; r < NDOF; r++) { /* M^-1 B u, then J: E(eta_meas) u held over the step (D1) */
        double s = 0.0;
        for (int j = 0; j < NTHR; j++) s += p->MinvB[r * NTHR + j] * u[j];
        body[r] = s;
    }
    if (kept)
        g = *kept;
    else
        trig_of(x1m, &g);
    if (j_apply_trig(&g, body, drive) != UVN_OK) return UVN_EPITCH;
    if (p->share_W)
        for (int i = 0; i < NDOF; i++) drive[i] += F_hat[i];
    double ha = 0.5 * hs, w = hs / 6.0;
    for (int j = 0; j < UVN_OBS_STATE_SIZE; j++) next[j] = state[j]; /* state is written only on success */
    for (int k = 0; k < n; k++) {
        double ts = t + k * hs;
        /* p(t) at the RK4 stage points: the only time-varying quantity inside the step */
        double p_start = p->p0 + tanh(ts / p->p_tau);
        double p_mid = p->p0 + tanh((ts + 0.5 * hs) / p->p_tau);
        double p_end = p->p0 + tanh((ts + hs) / p->p_tau);
        for (int i = 0; i < NDOF; i++) {
            double *y = next + 4 * i, r1[4], r2[4], r3[4], r4[4], ys[4];
            observer_dof_rates(p, i, y, x1m[i], drive[i], p_start, r1);
            for (int c = 0; c < 4; c++) ys[c] = y[c] + ha * r1[c];
            observer_dof_rates(p, i, ys, x1m[i], drive[i], p_mid, r2);
            for (int c = 0; c < 4; c++) ys[c] = y[c] + ha * r2[c];
            observer_dof_rates(p, i, ys, x1m[i], drive[i], p_mid, r3);
            for (int c = 0; c < 4; c++) ys[c] = y[c] + hs * r3[c];
            observer_dof_rates(p, i, ys, x1m[i], drive[i], p_end, r4);
            for (int c = 0; c < 4; c++) y[c] = y[c] + w * (r1[c] + 2.0 * (r2[c] + r3[c]) + r4[c]);
        }
    }
    for (int j = 0; j < UVN_OBS_STATE_SIZE; j++)
        if (!isfinite(next[j])) return UVN_ENONFINITE;
    for (int j = 0; j < UVN_OBS_STATE_SIZE; j++) state[j] = next[j];
    return UVN_OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Command-filtered backstepping family (27), (35)-(38), (51); region (29) or backstepping (54) */
/* ------------------------------------------------------------------------------------------ */

/* What DOF i keeps while eta_meas, x_d, x_d_dot are held (prepare_dof of either law). */
typedef struct {
    double H1s, H2s, z, base; /* region: H1 sign(e1), H2 sign(e1), z = H3, x_d_dot - T1 eta_meas */
    double alpha;             /* backstepping: alpha_c of (54) */
} held_dof;
typedef char held_fits_kept[sizeof(held_dof) * NDOF == sizeof(((uvn_controller_kept *)0)->held) ? 1 : -1];

static void prepare_dof(const uvn_controller_params *p, int i, double e1, double x1m, double xdd, held_dof *held)
{
    if (p->kind == 0) { /* region_controller.prepare_dof (25) */
        double eps1 = p->eps1[i];
        held->base = xdd - p->T1[i] * x1m;
        if (fabs(e1) <= eps1) {
            held->H1s = held->H2s = held->z = 0.0;
            return;
        }
        double sgn = e1 > 0.0 ? 1.0 : -1.0;
        double excess = fabs(e1) - eps1;
        held->H1s = excess * sgn;
        held->H2s = 0.5 * excess * excess * sgn;
        held->z = excess * excess * excess / 6.0;
    } else { /* backstepping.prepare_dof (54) */
        double sgn = sign_of(e1);
        held->alpha = -p->T1[i] * x1m + xdd - p->b1 * e1 - p->b2 * sgn * power(fabs(e1), p->bs_gamma1);
        double excess = fabs(e1) - p->eps1[i];
        if (0.0 > excess) /* max(excess, 0.0) */
            excess = 0.0;
        held->z = cube(excess) / 6.0;
    }
}

/* rho(t), rho_dot(t) of (51), z-domain, DOF i (D7): filtered_backstepping.performance_function. */
static void performance_function(const uvn_controller_params *p, int i, double t, double *rho, double *rho_dot)
{
    double decay = (p->rho_0[i] - p->rho_inf[i]) * exp(-p->mu_rho[i] * t);
    double base = decay + p->rho_inf[i] - p->eps1[i];
    *rho = cube(base) / 6.0;
    *rho_dot = -0.5 * p->mu_rho[i] * decay * base * base;
}

/* alpha_c, C and the unguarded margin rho - z of one DOF (alpha_dof of either law). */
static double alpha_dof(const uvn_controller_params *p, const held_dof *held, double rho, double rho_dot, double *C,
                        double *margin)
{
    if (p->kind != 0) {
        *C = 0.0;
        *margin = rho - held->z; /* diagnostic only: (54) has no barrier */
        return held->alpha;
    }
    *margin = rho - held->z;
    if (held->z == 0.0) { /* dead zone |e1| <= eps1: no position feedback (spec 6.4) */
        *C = 0.0;
        return held->base;
    }
    double g = *margin;
    if (p->guard * rho > g) /* barrier guard (6.4): max(margin, GUARD * rho) */
        g = p->guard * rho;
    double Cv = held->H2s / g;
    *C = Cv;
    return held->base - (p->b1 - rho_dot / rho) * held->H1s / 3.0 -
           p->b2 * held->H1s * power(held->z / g, p->l1) / 3.0 - Cv;
}

/* alpha_c (and C, margin if non-NULL) of all DOFs at time t. */
static void alpha_all(const uvn_controller_params *p, const held_dof *held, double t, double *alpha, double *C,
                      double *margin)
{
    double rho = 0.0, rho_dot = 0.0, c_dummy, m_dummy;
    if (p->uniform_band) performance_function(p, 0, t, &rho, &rho_dot);
    for (int i = 0; i < NDOF; i++) {
        if (!p->uniform_band) performance_function(p, i, t, &rho, &rho_dot);
        alpha[i] = alpha_dof(p, &held[i], rho, rho_dot, C ? &C[i] : &c_dummy, margin ? &margin[i] : &m_dummy);
    }
}

static void prepare_all(const uvn_controller_params *p, const double *in, held_dof *held)
{
    const double *x1m = in, *x_d = in + 18, *x_d_dot = in + 24;
    for (int i = 0; i < NDOF; i++) prepare_dof(p, i, x1m[i] - x_d[i], x1m[i], x_d_dot[i], &held[i]);
}

/* Phi(x2_hat + T1 x1_hat) (35) in the expanded form of rbf.RBFNetwork.phi. */
static void rbf_phi(const uvn_controller_params *p, const double *in, double *phi)
{
    const double *x1h = in + 6, *x2h = in + 12;
    double v[NDOF], vv = 0.0;
    for (int i = 0; i < NDOF; i++) {
        v[i] = x2h[i] + p->T1[i] * x1h[i];
        vv += v[i] * v[i];
    }
    double v2 = vv * p->inv_s2;
    for (int j = 0; j < NRBF; j++) {
        double s = 0.0;
        for (int i = 0; i < NDOF; i++) s += p->twice_mu_scaled[j * NDOF + i] * v[i];
        s -= p->mu2_scaled[j];
        s -= v2;
        if (s > 0.0) /* ||v - mu||^2 >= 0: clip round-off of the expanded form */
            s = 0.0;
        phi[j] = exp(s);
    }
}

int uvn_controller_initialize(const uvn_controller_params *p, double *state, const double *in, double t)
{
    held_dof held[NDOF];
    prepare_all(p, in, held);
    alpha_all(p, held, t, state + UVN_CTL_X2C, NULL, NULL); /* D5: x2c(0) = alpha_c(0) */
    for (int i = 0; i < NDOF; i++)
        if (!isfinite(state[UVN_CTL_X2C + i])) return UVN_ENONFINITE;
    return UVN_OK;
}

int uvn_controller_evaluate(const uvn_controller_params *p, double *state, const double *in, double *out, double t)
{ return uvn_controller_evaluate_keep(p, state, in, out, t, NULL); }

int uvn_controller_evaluate_keep(const uvn_controller_params *p, double *state, const double *in, double *out, double t,
                                 uvn_controller_kept *kept)
{
    const double *x1m = in, *x2h = in + 12, *x_d = in + 18;
    const double *x2c = state + UVN_CTL_X2C, *W = state + UVN_CTL_W;
    double Xi = state[UVN_CTL_XI];
    held_dof held[NDOF];
    double alpha[NDOF], C[NDOF], margin[NDOF], phi[NRBF], F_hat[NDOF], v[NDOF], w[NDOF], th[NDOF];
    double ww = 0.0;
    prepare_all(p, in, held);
    alpha_all(p, held, t, alpha, C, margin);
    rbf_phi(p, in, phi);
    for (int i = 0; i < NDOF; i++) { /* F_hat = W Phi, and ||W||^2 in index order in the same pass */
        double s = 0.0;
        for (int j = 0; j < NRBF; j++) {
            double wij = W[i * NRBF + j];
            s += wij * phi[j];
            ww += wij * wij;
        }
        F_hat[i] = s;
    }
    double ff_over_theta = p->ff / p->theta; /* s_ff dx2c/dt, D8 */
    for (int i = 0; i < NDOF; i++) {
        double T1 = p->T1[i], e2 = x2h[i] - x2c[i];
        double extra = 0.0; /* (55)'s -b4 sig(e2, gamma2), D9; none in (37) */
        if (p->kind != 0) extra = -p->b4 * sign_of(e2) * power(fabs(e2), p->bs_gamma2);
        th[i] = tanh(e2 / p->rho_b);
        v[i] = T1 * T1 * x1m[i] + T1 * x2h[i] + ff_over_theta * (alpha[i] - x2c[i]) - F_hat[i] - C[i] - p->b3 * e2 -
               Xi * th[i] + extra;
    }
    if (j_inv_apply(x1m, v, w) != UVN_OK) return UVN_EPITCH;
    double usum = 0.0;
    for (int r = 0; r < NTHR; r++) { /* u = B^+ M J^-1 v (37), D1 */
        double s = 0.0;
        for (int j = 0; j < NDOF; j++) s += p->BpM[r * NDOF + j] * w[j];
        out[r] = s;
        usum += s;
    }
    if (!isfinite(usum)) return UVN_ENONFINITE;
    double min_margin = margin[0], max_phi = phi[0];
    for (int i = 0; i < NDOF; i++) {
        out[8 + i] = F_hat[i];
        out[14 + i] = x1m[i] - x_d[i];
        out[20 + i] = margin[i];
        if (margin[i] < min_margin) min_margin = margin[i];
    }
    /* count a communication point once even if it is evaluated twice (t != last counted t) */
    if (min_margin <= 0.0 && !(t == state[UVN_CTL_LAST_COUNTED])) {
        state[UVN_CTL_VIOLATIONS] += 1.0;
        state[UVN_CTL_LAST_COUNTED] = t;
    }
    for (int j = 1; j < NRBF; j++)
        if (phi[j] > max_phi) max_phi = phi[j];
    out[26] = sqrt(ww);
    out[27] = Xi;
    out[28] = state[UVN_CTL_VIOLATIONS];
    out[29] = max_phi;
    if (kept) {
        for (int j = 0; j < NRBF; j++) kept->phi[j] = phi[j];
        for (int i = 0; i < NDOF; i++) {
            kept->alpha[i] = alpha[i];
            kept->tanh_e2[i] = th[i];
            kept->x2c[i] = x2c[i];
        }
        memcpy(kept->held, held, sizeof(kept->held));
    }
    return UVN_OK;
}

/* RK4 step of dy/dt = a(t) - rate*y with a at the four stages, integration.rk4_decay_step. */
static double rk4_decay_step(double y, double rate, double a1, double a2, double a3, double a4, double h)
{
    double k1 = a1 - rate * y;
    double k2 = a2 - rate * (y + 0.5 * h * k1);
    double k3 = a3 - rate * (y + 0.5 * h * k2);
    double k4 = a4 - rate * (y + h * k3);
    return y + h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4);
}

int uvn_controller_advance(const uvn_controller_params *p, double *state, const double *in, double t, double h)
{ return uvn_controller_advance_kept(p, state, in, t, h, NULL); }

int uvn_controller_advance_kept(const uvn_controller_params *p, double *state, const double *in, double t, double h,
                                const uvn_controller_kept *kept)
{
    const double *x2h = in + 12;
    double *W = state + UVN_CTL_W;
    double x2c[NDOF], hs = 0.0; /* the state is written only on success */
    int n = substep_count(h, p->substep, &hs);
    if (n == 0) return UVN_ESTEP;
    held_dof held[NDOF];
    double phi[NRBF], a_start[NDOF], a_mid[NDOF], a_end[NDOF], g[NDOF] = { 0.0 };
    if (kept) { /* the evaluation at t with these inputs computed them */
        memcpy(held, kept->held, sizeof(kept->held));
        for (int j = 0; j < NRBF; j++) phi[j] = kept->phi[j];
        for (int i = 0; i < NDOF; i++) a_end[i] = kept->alpha[i];
    } else {
        prepare_all(p, in, held);
        rbf_phi(p, in, phi); /* constant over the step: its inputs are held */
        alpha_all(p, held, t, a_end, NULL, NULL);
    }
    double inv_theta = 1.0 / p->theta, half = 0.5 * hs;
    double x = -p->beta1 * hs; /* rbf.rk4_linear_factors: RK4 of dc/dt = -beta1 c */
    double decay_factor = 1.0 + x * (1.0 + x * (0.5 + x * (1.0 / 6.0 + x / 24.0)));
    double c = 1.0, Xi = state[UVN_CTL_XI];
    for (int i = 0; i < NDOF; i++) x2c[i] = state[UVN_CTL_X2C + i];
    /* the evaluation's tanh(e2 / rho_b) for the first stage, if x2c is still the one it is of */
    const double *th1 = kept && memcmp(kept->x2c, x2c, sizeof(kept->x2c)) == 0 ? kept->tanh_e2 : NULL;
    for (int k = 0; k < n; k++) {
        double ts = t + k * hs;
        for (int i = 0; i < NDOF; i++) a_start[i] = a_end[i];
        alpha_all(p, held, ts + half, a_mid, NULL, NULL);
        alpha_all(p, held, ts + hs, a_end, NULL, NULL);
        double r1 = 0.0, r2 = 0.0, r3 = 0.0, r4 = 0.0; /* stages of sum e2 tanh(e2/rho_b), for Xi_hat */
        for (int i = 0; i < NDOF; i++) {
            double x2c_i = x2c[i], x2h_i = x2h[i];
            /* RK4 stages of dx2c/dt = (alpha_c(t) - x2c)/theta (27); e2 = x2_hat - x2c at each stage */
            double k1 = (a_start[i] - x2c_i) * inv_theta;
            double y2 = x2c_i + half * k1;
            double k2 = (a_mid[i] - y2) * inv_theta;
            double y3 = x2c_i + half * k2;
            double k3 = (a_mid[i] - y3) * inv_theta;
            double y4 = x2c_i + hs * k3;
            double k4 = (a_end[i] - y4) * inv_theta;
            x2c[i] = x2c_i + hs / 6.0 * (k1 + 2.0 * (k2 + k3) + k4);
            double e1s = x2h_i - x2c_i, e2s = x2h_i - y2, e3s = x2h_i - y3, e4s = x2h_i - y4;
            g[i] =
                rk4_decay_step(g[i], p->beta1, p->Gamma1 * e1s, p->Gamma1 * e2s, p->Gamma1 * e3s, p->Gamma1 * e4s, hs);
            r1 += e1s * (k == 0 && th1 ? th1[i] : tanh(e1s / p->rho_b));
            r2 += e2s * tanh(e2s / p->rho_b);
            r3 += e3s * tanh(e3s / p->rho_b);
            r4 += e4s * tanh(e4s / p->rho_b);
        }
        Xi = rk4_decay_step(Xi, p->beta2, p->Gamma2 * r1, p->Gamma2 * r2, p->Gamma2 * r3, p->Gamma2 * r4, hs);
        c *= decay_factor;
    }
    if (!isfinite(Xi)) return UVN_ENONFINITE;
    for (int i = 0; i < NDOF; i++)
        if (!isfinite(x2c[i])) return UVN_ENONFINITE;
    /* (38) exactly: W_hat = c W_hat(t) + g Phi^T (family module docstring) */
    for (int i = 0; i < NDOF; i++)
        for (int j = 0; j < NRBF; j++) {
            double scaled = W[i * NRBF + j] * c;
            W[i * NRBF + j] = scaled + g[i] * phi[j];
        }
    for (int i = 0; i < NDOF; i++) state[UVN_CTL_X2C + i] = x2c[i];
    state[UVN_CTL_XI] = Xi;
    return UVN_OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Reference trajectory                                                                        */
/* ------------------------------------------------------------------------------------------ */
void uvn_trajectory_evaluate(const double *offset, const double *amp, const double *omega, const double *phase,
                             const double *amp_omega, int n_terms, double t, double *out)
{
    for (int i = 0; i < NDOF; i++) {
        double s = 0.0, sd = 0.0;
        for (int k = 0; k < n_terms; k++) {
            double arg = omega[i * n_terms + k] * t + phase[i * n_terms + k];
            /* sin(+-0) = +-0 and cos(+-0) = 1 exactly: an axis without this term (omega = phase = 0) */
            double sin_arg = arg, cos_arg = 1.0;
            if (arg != 0.0) {
                sin_arg = sin(arg);
                cos_arg = cos(arg);
            }
            double term = amp[i * n_terms + k] * sin_arg, dterm = amp_omega[i * n_terms + k] * cos_arg;
            s = k == 0 ? term : s + term; /* numpy's sum starts from the first term, not from 0 */
            sd = k == 0 ? dterm : sd + dterm;
        }
        out[i] = offset[i] + s;
        out[6 + i] = sd;
    }
}
