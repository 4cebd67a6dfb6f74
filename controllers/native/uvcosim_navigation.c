/*
 * The coupled navigation EKF (controllers/navigation_ekf.py, docstring; issue 27 item 3), wholly in C: the model
 * (the rates of [eta, nu, v_c, d], Fossen 2011 eq. 2.40 for J; docs/plant.md), the mean's propagation over
 * communication steps (Heun on eta and nu, the noise states' exact transition), the forward-difference Jacobian,
 * the covariance on its grid of nodes (the third-order Taylor series of Van Loan's exponential), each channel's
 * fixes at their own sample times (sequential scalar updates) and the re-run from the node a late fix describes.
 * The same equations, in the same order, as the Python (numpy) implementation of that module, which stays the
 * reference; uvcosim_navigation.h says how the state is laid out.
 */
#include "uvcosim_navigation.h"

#include <math.h>
#include <string.h>

#define NX     UVN_NAV_NX
#define NAV_N1 18
#define NAV_N  24

int uvn_nav_model_size(void) { return UVN_NAV_MODEL_SIZE; }
long uvn_nav_params_size(void) { return (long)sizeof(uvn_nav_params); }
long uvn_nav_state_size(void) { return (long)sizeof(uvn_nav_state); }
long uvn_nav_head_size(void) { return (long)sizeof(uvn_nav_head); }

/* C(Mx, v) v with C = [[0, -S(a1)], [-S(a1), -S(a2)]], a = Mx v */
static void coriolis_times(const double *Mx, const double *v, double *out)
{
    double a[6];
    int i, j;
    for (i = 0; i < 6; i++) {
        a[i] = 0.0;
        for (j = 0; j < 6; j++) a[i] += Mx[i * 6 + j] * v[j];
    }
    out[0] = a[2] * v[4] - a[1] * v[5];
    out[1] = a[0] * v[5] - a[2] * v[3];
    out[2] = a[1] * v[3] - a[0] * v[4];
    out[3] = a[2] * v[1] - a[1] * v[2] + a[5] * v[4] - a[4] * v[5];
    out[4] = a[0] * v[2] - a[2] * v[0] + a[3] * v[5] - a[5] * v[3];
    out[5] = a[1] * v[0] - a[0] * v[1] + a[4] * v[3] - a[3] * v[4];
}

/* -1 if the pitch is within 1e-9 of cos = 0 (J singular) */
int uvn_nav_rates(const double *model, const double *x18, const double *Bu, double *out)
{
    const double *Minv = model, *MRB = model + 36, *MA = model + 72, *Dl = model + 108, *Dq = model + 114;
    const double W = model[120], Bf = model[121], *rg = model + 122, *rb = model + 125;
    const double *eta = x18, *nu = x18 + 6, *vc = x18 + 12, *d = x18 + 15;
    const double cf = cos(eta[3]), sf = sin(eta[3]), ct = cos(eta[4]), st = sin(eta[4]);
    const double cp = cos(eta[5]), sp = sin(eta[5]);
    double R[9], nu_r[6], crb[6], ca[6], f[6], dn[6];
    int i, j;
    if (fabs(ct) < 1e-9) return -1;
    R[0] = cp * ct;
    R[1] = -sp * cf + cp * st * sf;
    R[2] = sp * sf + cp * cf * st;
    R[3] = sp * ct;
    R[4] = cp * cf + sf * st * sp;
    R[5] = -cp * sf + st * sp * cf;
    R[6] = -st;
    R[7] = ct * sf;
    R[8] = ct * cf;
    for (i = 0; i < 6; i++) nu_r[i] = nu[i];
    for (i = 0; i < 3; i++) nu_r[i] -= R[i] * vc[0] + R[3 + i] * vc[1] + R[6 + i] * vc[2]; /* R^T v_c */
    coriolis_times(MRB, nu, crb);
    coriolis_times(MA, nu_r, ca);
    for (i = 0; i < 6; i++) f[i] = Bu[i] - crb[i] - ca[i] - (Dl[i] + Dq[i] * fabs(nu_r[i])) * nu_r[i];
    f[0] -= (W - Bf) * st;
    f[1] -= -(W - Bf) * ct * sf;
    f[2] -= -(W - Bf) * ct * cf;
    f[3] -= -(rg[1] * W - rb[1] * Bf) * ct * cf + (rg[2] * W - rb[2] * Bf) * ct * sf;
    f[4] -= (rg[2] * W - rb[2] * Bf) * st + (rg[0] * W - rb[0] * Bf) * ct * cf;
    f[5] -= -(rg[0] * W - rb[0] * Bf) * ct * sf - (rg[1] * W - rb[1] * Bf) * st;
    /* eta_dot = J(eta) nu */
    for (i = 0; i < 3; i++) out[i] = R[3 * i] * nu[0] + R[3 * i + 1] * nu[1] + R[3 * i + 2] * nu[2];
    out[3] = nu[3] + (sf * nu[4] + cf * nu[5]) * st / ct;
    out[4] = cf * nu[4] - sf * nu[5];
    out[5] = (sf * nu[4] + cf * nu[5]) / ct;
    /* nu_dot = M^-1 f + J^-1 [0, 0, 0, d] (the angular part of J^-1: T^-1) */
    for (i = 0; i < 6; i++) {
        double s = 0.0;
        for (j = 0; j < 6; j++) s += Minv[i * 6 + j] * f[j];
        dn[i] = s;
    }
    dn[3] += d[0] - st * d[2];
    dn[4] += cf * d[1] + ct * sf * d[2];
    dn[5] += -sf * d[1] + ct * cf * d[2];
    for (i = 0; i < 6; i++) out[6 + i] = dn[i];
    for (i = 12; i < 18; i++) out[i] = 0.0;
    return 0;
}

/* n steps of h with Bu[k*6 .. k*6+5] held over step k: Heun on eta, nu; v_c, d constant; noise exact */
int uvn_nav_propagate(const double *model, double *x, const double *Bu, int n, double h, double a)
{
    const double decay = exp(-a * h);
    double k1[18], k2[18], xp[18];
    int k, i;
    for (k = 0; k < n; k++) {
        const double *bu = Bu + 6 * k;
        if (uvn_nav_rates(model, x, bu, k1)) return -1;
        for (i = 0; i < 18; i++) xp[i] = x[i] + h * k1[i];
        if (uvn_nav_rates(model, xp, bu, k2)) return -1;
        for (i = 0; i < 12; i++) x[i] += 0.5 * h * (k1[i] + k2[i]);
        for (i = 0; i < 6; i++) {
            const double n1 = x[NAV_N1 + i], nn = x[NAV_N + i];
            x[NAV_N1 + i] = decay * n1;
            x[NAV_N + i] = decay * (nn + a * h * n1);
        }
        if (fabs(cos(x[4])) < 1e-9) return -1;
    }
    return 0;
}

/* F[0:18, 0:18] (row-major, 18 x 18) by forward differences, step 1e-6 max(1, |x_i|) */
int uvn_nav_jacobian(const double *model, const double *x, const double *Bu, double *F)
{
    double x18[18], f0[18], f1[18];
    int i, r;
    memcpy(x18, x, sizeof(x18));
    if (uvn_nav_rates(model, x18, Bu, f0)) return -1;
    for (i = 0; i < 18; i++) {
        const double e = 1e-6 * fmax(1.0, fabs(x18[i]));
        x18[i] += e;
        if (uvn_nav_rates(model, x18, Bu, f1)) return -1;
        for (r = 0; r < 18; r++) F[r * 18 + i] = (f1[r] - f0[r]) / e;
        x18[i] = x[i];
    }
    return 0;
}

/* ---- the filter ---- */

void uvn_nav_prepare(uvn_nav_params *p, const double *raw)
{
    const double *r = raw;
    int c;
    memcpy(p->model, r, sizeof(p->model));
    r += UVN_NAV_MODEL_SIZE;
    memcpy(p->B, r, sizeof(p->B));
    r += 48;
    memcpy(p->T1, r, sizeof(p->T1));
    memcpy(p->noise_rms, r + 6, sizeof(p->noise_rms));
    memcpy(p->fix_noise, r + 12, sizeof(p->fix_noise));
    memcpy(p->accel_noise, r + 18, sizeof(p->accel_noise));
    r += 24;
    p->noise_tau = r[0];
    p->current_walk = r[1];
    p->bias_walk = r[2];
    p->min_fix_interval = r[3];
    p->cov_period = r[4];
    p->history = r[5];
    p->correction_time = r[6];
    p->initial_velocity_std = r[7];
    p->initial_current_std = r[8];
    p->a = 1.0 / p->noise_tau;
    memset(p->Qc, 0, sizeof(p->Qc));
    for (c = 0; c < 6; c++) {
        /* n1_dot = (w_n - n1) / tau, n_dot = (n1 - n) / tau: for w_n of intensity s the stationary covariance of
         * (n1, n) solves A P + P A^T + diag(s a^2, 0) = 0, A = [[-a, 0], [a, -a]]: P = s [[a/2, a/4], [a/4, a/4]] */
        const double a = p->a;
        p->s_n[c] = p->noise_rms[c] * p->noise_rms[c] / (a / 4.0);
        p->Pn[c][0] = p->s_n[c] * (a / 2.0);
        p->Pn[c][1] = p->Pn[c][2] = p->Pn[c][3] = p->s_n[c] * (a / 4.0);
        p->Qc[6 + c] = p->accel_noise[c] * p->accel_noise[c];
        p->Qc[NAV_N1 + c] = p->s_n[c] * a * a;
        p->R[c] = p->fix_noise[c] * p->fix_noise[c];
    }
    for (c = 0; c < 3; c++) {
        p->Qc[12 + c] = p->current_walk * p->current_walk;
        p->Qc[15 + c] = p->bias_walk * p->bias_walk;
    }
}

/* J(eta) v (Fossen 2011 eq. 2.40) */
static int j_apply(const double *eta, const double *v, double *out)
{
    const double cf = cos(eta[3]), sf = sin(eta[3]), ct = cos(eta[4]), st = sin(eta[4]);
    const double cp = cos(eta[5]), sp = sin(eta[5]);
    if (fabs(ct) < 1e-9) return UVN_NAV_EPITCH;
    out[0] = cp * ct * v[0] + (-sp * cf + cp * st * sf) * v[1] + (sp * sf + cp * cf * st) * v[2];
    out[1] = sp * ct * v[0] + (cp * cf + sf * st * sp) * v[1] + (-cp * sf + st * sp * cf) * v[2];
    out[2] = -st * v[0] + ct * sf * v[1] + ct * cf * v[2];
    out[3] = v[3] + (sf * v[4] + cf * v[5]) * st / ct;
    out[4] = cf * v[4] - sf * v[5];
    out[5] = (sf * v[4] + cf * v[5]) / ct;
    return 0;
}

/* J(eta)^-1 v */
static int j_inv_apply(const double *eta, const double *v, double *out)
{
    const double cf = cos(eta[3]), sf = sin(eta[3]), ct = cos(eta[4]), st = sin(eta[4]);
    const double cp = cos(eta[5]), sp = sin(eta[5]);
    if (fabs(ct) < 1e-9) return UVN_NAV_EPITCH;
    out[0] = cp * ct * v[0] + sp * ct * v[1] - st * v[2];
    out[1] = (-sp * cf + cp * st * sf) * v[0] + (cp * cf + sf * st * sp) * v[1] + ct * sf * v[2];
    out[2] = (sp * sf + cp * cf * st) * v[0] + (-cp * sf + st * sp * cf) * v[1] + ct * cf * v[2];
    out[3] = v[3] - st * v[5];
    out[4] = cf * v[4] + ct * sf * v[5];
    out[5] = -sf * v[4] + ct * cf * v[5];
    return 0;
}

/* C = A B (n x n, row-major) */
static void matmul(int n, const double *A, const double *B, double *C)
{
    int i, j, k;
    for (i = 0; i < n; i++) {
        double *row = C + i * n;
        for (j = 0; j < n; j++) row[j] = 0.0;
        for (k = 0; k < n; k++) {
            const double aik = A[i * n + k];
            const double *b = B + k * n;
            for (j = 0; j < n; j++) row[j] += aik * b[j];
        }
    }
}

/* (Phi, Qd) of x_dot = F x + w, E[w w^T] = diag(q) delta, over T: Phi = I + F T + (F T)^2/2 + (F T)^3/6,
 * Qd = Qc T + (F Qc + Qc F^T) T^2/2 + (F^2 Qc + 2 F Qc F^T + Qc F^T^2) T^3/6, symmetrised (navigation_ekf.discretise) */
static void discretise(int n, const double *F, const double *q, double T, double *Phi, double *Qd)
{
    double FT[324], FT2[324], FT3[324], FQ[324] = { 0 }, FFQ[324],
                                        FQFt[324]; /* FQ zeroed: gcc -O1 cannot see n * n <= 324 */
    int i, j, k;
    for (i = 0; i < n * n; i++) FT[i] = F[i] * T;
    matmul(n, FT, FT, FT2);
    matmul(n, FT2, FT, FT3);
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++)
            Phi[i * n + j] = ((i == j ? 1.0 : 0.0) + FT[i * n + j]) + 0.5 * FT2[i * n + j] + FT3[i * n + j] / 6.0;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) FQ[i * n + j] = F[i * n + j] * q[j];
    matmul(n, F, FQ, FFQ);
    for (i = 0; i < n; i++) /* FQ F^T */
        for (j = 0; j < n; j++) {
            double s = 0.0;
            for (k = 0; k < n; k++) s += FQ[i * n + k] * F[j * n + k];
            FQFt[i * n + j] = s;
        }
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            const double qc = i == j ? q[i] * T : 0.0;
            Qd[i * n + j] = qc + (FQ[i * n + j] + FQ[j * n + i]) * (T * T / 2.0) +
                            (FFQ[i * n + j] + 2.0 * FQFt[i * n + j] + FFQ[j * n + i]) * (T * T * T / 6.0);
        }
    for (i = 0; i < n; i++)
        for (j = i + 1; j < n; j++) Qd[i * n + j] = Qd[j * n + i] = 0.5 * (Qd[i * n + j] + Qd[j * n + i]);
}

/* P <- Phi P Phi^T + Qd with Phi = diag(A (18 x 18), Nn (12 x 12)), Qd = diag(QA, Qn) */
static void cov_step(const double *A, const double *QA, const double *Nn, const double *Qn, double *P)
{
    double T[NX * NX];
    int i, j, k;
    for (i = 0; i < NX; i++) {
        const int lo = i < 18 ? 0 : 18, m = i < 18 ? 18 : 12;
        const double *row = i < 18 ? A + i * 18 : Nn + (i - 18) * 12;
        for (j = 0; j < NX; j++) {
            double s = 0.0;
            for (k = 0; k < m; k++) s += row[k] * P[(lo + k) * NX + j];
            T[i * NX + j] = s;
        }
    }
    for (i = 0; i < NX; i++)
        for (j = 0; j < NX; j++) {
            const int lo = j < 18 ? 0 : 18, m = j < 18 ? 18 : 12;
            const double *row = j < 18 ? A + j * 18 : Nn + (j - 18) * 12;
            double s = 0.0;
            for (k = 0; k < m; k++) s += T[i * NX + lo + k] * row[k];
            if (i < 18 && j < 18)
                s += QA[i * 18 + j];
            else if (i >= 18 && j >= 18)
                s += Qn[(i - 18) * 12 + j - 18];
            P[i * NX + j] = s;
        }
}

static void symmetrise(double *P)
{
    int i, j;
    for (i = 0; i < NX; i++)
        for (j = i + 1; j < NX; j++) P[i * NX + j] = P[j * NX + i] = 0.5 * (P[i * NX + j] + P[j * NX + i]);
}

/* scalar update with channel c's fix y = eta_c + n_c + r_c */
static void update(const uvn_nav_params *p, double *x, double *P, int c, double y)
{
    double PH[NX], K[NX], S, r;
    int i, j;
    for (i = 0; i < NX; i++) PH[i] = P[i * NX + c] + P[i * NX + NAV_N + c];
    S = PH[c] + PH[NAV_N + c] + p->R[c];
    for (i = 0; i < NX; i++) K[i] = PH[i] / S;
    r = y - x[c] - x[NAV_N + c];
    for (i = 0; i < NX; i++) x[i] = x[i] + K[i] * r;
    for (i = 0; i < NX; i++)
        for (j = 0; j < NX; j++) P[i * NX + j] = P[i * NX + j] - K[i] * PH[j];
    symmetrise(P);
}

static int all_finite(const double *v, int n)
{
    int i;
    for (i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

int uvn_nav_init(const uvn_nav_params *p, uvn_nav_state *st, const double *y, const double *yt, double t)
{
    uvn_nav_head *h = &st->head;
    int c, i;
    if (!all_finite(y, 6) || !all_finite(yt, 6) || !isfinite(t)) return UVN_NAV_EINPUT;
    memset(h, 0, sizeof(*h));
    memcpy(h->y, y, sizeof(h->y));
    memcpy(h->yt, yt, sizeof(h->yt));
    memcpy(h->x, y, 6 * sizeof(double));
    for (c = 0; c < 6; c++) {
        const double *Pn = p->Pn[c];
        double *P = h->P;
        P[c * NX + c] = Pn[3] + p->R[c]; /* eta = y - n - r */
        P[c * NX + NAV_N + c] = P[(NAV_N + c) * NX + c] = -Pn[3];
        P[c * NX + NAV_N1 + c] = P[(NAV_N1 + c) * NX + c] = -Pn[1];
        P[(NAV_N1 + c) * NX + NAV_N1 + c] = Pn[0];
        P[(NAV_N1 + c) * NX + NAV_N + c] = Pn[1];
        P[(NAV_N + c) * NX + NAV_N1 + c] = Pn[2];
        P[(NAV_N + c) * NX + NAV_N + c] = Pn[3];
        P[(6 + c) * NX + 6 + c] = p->initial_velocity_std * p->initial_velocity_std;
    }
    for (i = 0; i < 3; i++) {
        h->P[(12 + i) * NX + 12 + i] = p->initial_current_std * p->initial_current_std;
        h->P[(15 + i) * NX + 15 + i] = 1e-4;
    }
    h->t0 = t;
    memcpy(h->last_fix_t, yt, sizeof(h->last_fix_t));
    for (i = 0; i < UVN_NAV_MAX_NODES; i++) h->fix_node[i] = -1;
    return 0;
}

void uvn_nav_set_meas(uvn_nav_state *st, const double *y, const double *yt)
{
    memcpy(st->head.y, y, sizeof(st->head.y));
    memcpy(st->head.yt, yt, sizeof(st->head.yt));
    st->head.fresh = 1;
}

/* the a-priori mean and covariance of node j: read the current copy, write the other and select it */
static const double *xp_read(const uvn_nav_state *st, int64_t j)
{ return st->ring.xp[j % st->head.nodes][st->head.sel[j % st->head.nodes]]; }
static const double *pp_read(const uvn_nav_state *st, int64_t j)
{ return st->ring.Pp[j % st->head.nodes][st->head.sel[j % st->head.nodes]]; }
static void node_write(uvn_nav_state *st, int64_t j, const double *x, const double *P)
{
    const int slot = (int)(j % st->head.nodes), other = st->head.sel[slot] ^ 1;
    memcpy(st->ring.xp[slot][other], x, NX * sizeof(double));
    memcpy(st->ring.Pp[slot][other], P, NX * NX * sizeof(double));
    st->head.sel[slot] = (uint8_t)other;
}

/* from node j0's a-priori state forward to now, applying every stored fix */
static int rerun(const uvn_nav_params *p, uvn_nav_state *st, int64_t j0)
{
    uvn_nav_head *hd = &st->head;
    const int64_t N = hd->N, nodes = hd->nodes, jn = hd->k / N;
    double x[NX], P[NX * NX];
    int64_t j;
    memcpy(x, xp_read(st, j0), sizeof(x));
    memcpy(P, pp_read(st, j0), sizeof(P));
    for (j = j0; j <= jn; j++) {
        const int slot = (int)(j % nodes);
        const int64_t last = j == jn ? hd->k : (j + 1) * N;
        int f;
        if (j > j0) node_write(st, j, x, P);
        if (hd->fix_node[slot] == j)
            for (f = 0; f < hd->fix_count[slot]; f++)
                update(p, x, P, st->ring.fix_ch[slot][f], st->ring.fix_y[slot][f]);
        if (last > j * N) {
            const int64_t m0 = (j * N) % (nodes * N);
            if (uvn_nav_propagate(p->model, x, st->ring.Bu[m0], (int)(last - j * N), hd->h, p->a))
                return UVN_NAV_EPITCH;
        }
        if (j < jn) cov_step(st->ring.Phi[slot], st->ring.Qd[slot], hd->Phi_n, hd->Qd_n, P);
    }
    memcpy(hd->x, x, sizeof(x));
    symmetrise(P);
    memcpy(hd->P, P, sizeof(P));
    return 0;
}

/* the new fixes: channels whose sample time moved on */
static int take_fixes(const uvn_nav_params *p, uvn_nav_state *st, double t)
{
    uvn_nav_head *hd = &st->head;
    const double h = hd->grid ? hd->h : 0.0;
    const int64_t jn = hd->grid ? hd->k / hd->N : 0;
    int64_t node[6], oldest, j0 = -1;
    int ch[6], count = 0, c, i;
    double val[6];
    for (c = 0; c < 6; c++) {
        const double ts = hd->yt[c];
        if (ts > hd->last_fix_t[c] + p->min_fix_interval - 0.5 * h && ts <= t + 0.5 * h) {
            int64_t j = 0;
            hd->last_fix_t[c] = ts;
            if (hd->grid) {
                j = (int64_t)nearbyint((ts - hd->t0) / hd->Dt); /* round half to even, as Python's round */
                if (j > jn) j = jn;
            }
            node[count] = j;
            ch[count] = c;
            val[count] = hd->y[c];
            count++;
        }
    }
    if (!count) return 0;
    if (!hd->grid) { /* before the first step: the fixes describe t0 */
        for (i = 0; i < count; i++) {
            update(p, hd->x, hd->P, ch[i], val[i]);
            hd->fixes++;
        }
        return 0;
    }
    oldest = jn - hd->nodes + 2;
    if (oldest < 0) oldest = 0;
    for (i = 0; i < count; i++) {
        const int slot = (int)(node[i] % hd->nodes);
        if (node[i] < oldest) {
            hd->dropped++;
            continue;
        }
        if (hd->fix_node[slot] != node[i]) {
            hd->fix_node[slot] = node[i];
            hd->fix_count[slot] = 0;
        }
        if (hd->fix_count[slot] >= UVN_NAV_MAX_NODE_FIXES) return UVN_NAV_EFIXES;
        st->ring.fix_ch[slot][hd->fix_count[slot]] = ch[i];
        st->ring.fix_y[slot][hd->fix_count[slot]] = val[i];
        hd->fix_count[slot]++;
        hd->fixes++;
        if (j0 < 0 || node[i] < j0) j0 = node[i];
    }
    if (j0 >= 0) {
        double eta0[6], rate0[6], rate1[6];
        int status;
        memcpy(eta0, hd->x, sizeof(eta0));
        if (j_apply(hd->x, hd->x + 6, rate0)) return UVN_NAV_EPITCH;
        if ((status = rerun(p, st, j0))) return status;
        if (p->correction_time > 0) {
            if (j_apply(hd->x, hd->x + 6, rate1)) return UVN_NAV_EPITCH;
            for (i = 0; i < 6; i++) {
                hd->off_eta[i] += eta0[i] - hd->x[i];
                hd->off_rate[i] += rate0[i] - rate1[i];
            }
        }
    }
    return 0;
}

int uvn_nav_evaluate(const uvn_nav_params *p, uvn_nav_state *st, double t, double *out)
{
    uvn_nav_head *hd = &st->head;
    double eta[6], rate[6];
    int i, status;
    if (hd->fresh) {
        hd->fresh = 0;
        if ((status = take_fixes(p, st, t))) return status;
    }
    if (j_apply(hd->x, hd->x + 6, rate)) return UVN_NAV_EPITCH;
    for (i = 0; i < 6; i++) {
        eta[i] = hd->x[i] + hd->off_eta[i];
        rate[i] += hd->off_rate[i];
        out[i] = eta[i];
        out[6 + i] = rate[i] - p->T1[i] * eta[i];
        out[12 + i] = rate[i];
        out[30 + i] = hd->x[NAV_N + i];
        out[36 + i] = sqrt(fmax(hd->P[i * NX + i], 0.0));
    }
    if (j_inv_apply(eta, rate, out + 18)) return UVN_NAV_EPITCH;
    for (i = 0; i < 3; i++) {
        out[24 + i] = hd->x[12 + i];
        out[27 + i] = hd->x[15 + i];
    }
    return 0;
}

static int setup_grid(const uvn_nav_params *p, uvn_nav_state *st, double h)
{
    uvn_nav_head *hd = &st->head;
    const double n_per = p->cov_period / h;
    double F[144], q[12];
    int i;
    hd->N = (int32_t)nearbyint(n_per);
    if (hd->N < 1 || fabs(n_per - hd->N) > 1e-6) return UVN_NAV_EGRID;
    hd->h = h;
    hd->Dt = hd->N * h;
    {
        const double nodes = ceil(p->history / hd->Dt) + 2;
        if (nodes > UVN_NAV_MAX_NODES || nodes * hd->N > UVN_NAV_MAX_STEPS) return UVN_NAV_EHISTORY;
        hd->nodes = (int32_t)nodes;
    }
    memset(F, 0, sizeof(F));
    for (i = 0; i < 6; i++) {
        F[i * 12 + i] = -p->a;
        F[(6 + i) * 12 + i] = p->a;
        F[(6 + i) * 12 + 6 + i] = -p->a;
    }
    for (i = 0; i < 12; i++) q[i] = p->Qc[NAV_N1 + i];
    discretise(12, F, q, hd->Dt, hd->Phi_n, hd->Qd_n);
    for (i = 0; i < UVN_NAV_MAX_NODES; i++) {
        hd->fix_node[i] = -1;
        hd->fix_count[i] = 0;
        hd->sel[i] = 0;
    }
    node_write(st, 0, hd->x, hd->P);
    hd->phi_ready = -1;
    hd->grid = 1;
    return 0;
}

int uvn_nav_advance(const uvn_nav_params *p, uvn_nav_state *st, double t, double h, const double *u)
{
    uvn_nav_head *hd = &st->head;
    int64_t j;
    int i, jj, status;
    if (!all_finite(u, 8)) return UVN_NAV_EINPUT;
    if (hd->fresh) {
        hd->fresh = 0;
        if ((status = take_fixes(p, st, t))) return status;
    }
    if (!hd->grid) {
        if ((status = setup_grid(p, st, h))) return status;
    } else if (fabs(h - hd->h) > 1e-12 * fmax(1.0, h)) {
        return UVN_NAV_ESTEP;
    }
    j = hd->k / hd->N;
    for (i = 0; i < 6; i++) {
        double s = 0.0;
        for (jj = 0; jj < 8; jj++) s += p->B[i * 8 + jj] * u[jj];
        hd->bu_now[i] = s;
    }
    if (hd->k % hd->N == 0 && hd->phi_ready < j) { /* leaving node j: linearise at the estimate */
        const int slot = (int)(j % hd->nodes);
        double F[324];
        if (uvn_nav_jacobian(p->model, hd->x, hd->bu_now, F)) return UVN_NAV_EPITCH;
        discretise(18, F, p->Qc, hd->Dt, st->ring.Phi[slot], st->ring.Qd[slot]);
        hd->phi_ready = j;
    }
    memcpy(st->ring.Bu[hd->k % ((int64_t)hd->nodes * hd->N)], hd->bu_now, sizeof(hd->bu_now));
    if (uvn_nav_propagate(p->model, hd->x, hd->bu_now, 1, h, p->a)) return UVN_NAV_EPITCH;
    hd->k++;
    if (hd->k % hd->N == 0) { /* arriving at node j + 1: its a-priori covariance */
        const int slot = (int)(j % hd->nodes);
        cov_step(st->ring.Phi[slot], st->ring.Qd[slot], hd->Phi_n, hd->Qd_n, hd->P);
        symmetrise(hd->P);
        node_write(st, j + 1, hd->x, hd->P);
    }
    if (p->correction_time > 0) {
        const double decay = exp(-h / p->correction_time);
        for (i = 0; i < 6; i++) {
            hd->off_eta[i] *= decay;
            hd->off_rate[i] *= decay;
        }
    }
    (void)t;
    if (!all_finite(hd->x, NX)) return UVN_NAV_ENONFINITE;
    return 0;
}

int uvn_nav_validate(const uvn_nav_head *h)
{
    int i;
    if (h->grid != 0 && h->grid != 1) return UVN_NAV_EHISTORY;
    if (h->fresh != 0 && h->fresh != 1) return UVN_NAV_EINPUT;
    if (h->k < 0 || h->fixes < 0 || h->dropped < 0) return UVN_NAV_EHISTORY;
    if (h->grid) {
        if (h->N < 1 || h->nodes < 2 || h->nodes > UVN_NAV_MAX_NODES || (int64_t)h->nodes * h->N > UVN_NAV_MAX_STEPS ||
            !(h->h > 0) || !(h->Dt > 0))
            return UVN_NAV_EHISTORY;
        if (h->phi_ready < -1 || h->phi_ready > h->k / h->N) return UVN_NAV_EHISTORY;
    }
    for (i = 0; i < UVN_NAV_MAX_NODES; i++)
        if (h->sel[i] > 1 || h->fix_count[i] < 0 || h->fix_count[i] > UVN_NAV_MAX_NODE_FIXES) return UVN_NAV_EHISTORY;
    return 0;
}

void uvn_nav_counts(const uvn_nav_state *s, int64_t *fixes, int64_t *dropped)
{
    *fixes = s->head.fixes;
    *dropped = s->head.dropped;
}
