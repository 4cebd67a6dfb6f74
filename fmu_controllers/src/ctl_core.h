/*
 * The generic part of a controller-side model core of the shared FMI layer (fmu_model.h).
 *
 * A controller core is a sampled system: real inputs, real outputs, real, Boolean and String
 * parameters (generated into ctl_vars.h by fmu_controllers/build.py from the Python slave's
 * ports and parameters) and a model part `ctl_model_t` (derived constants and the kernel's
 * state). A String parameter is one of a list of choices (the slave's allowed values that the
 * C FMU can honour): the layer keeps its text, the data keep the index of the choice in spar[],
 * which ctl_prepare reads (the vehicle matrices of `model`, s_ff of `ff_sign`, the `path`). The model file defines ctl_model_t and five hooks, then includes this file:
 *
 *   ctl_check(d, err, n)          parameter ranges (an error naming the parameter and value)
 *   ctl_prepare(d)                derived constants from the checked parameters
 *   ctl_operating_point(d)        the initial operating point: overwrite the inputs the state
 *                                 starts from with their values from the parameters (issue 24)
 *   ctl_start(d, t, err, n)       the kernel's initial state from the inputs at the first
 *                                 communication point (as the Python slave's first update_outputs)
 *   ctl_evaluate(d, t, err, n)    outputs at t from the state and the inputs last set
 *   ctl_advance(d, t, h, err, n)  the state over [t, t + h] with the inputs held
 *
 * Outputs are computed on demand from the inputs last set (so that a master may read an
 * output after setting an input, as the Python slaves' direct feedthrough does), at most once
 * per communication point and input set. Until the first doStep is done, the inputs the state starts
 * from are those of the initial operating point (ctl_operating_point: from the parameters, whatever
 * the host set), so the loop does not depend on what a host passes before its first step (issue 24);
 * the state is initialised from them at the first doStep (ctl_start_for_good). The communication point is t = t_base + k h with the
 * step h = h_ns / 1e9 and k an integer count, the same double a master computes as t0 + k h.
 */
#ifndef CTL_CORE_H
#define CTL_CORE_H

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "fmu_model.h"
#include "ctl_vars.h"

#ifndef CTL_N_STRING_PARAMS
#define CTL_N_STRING_PARAMS 0
#define CTL_VR_STRING_PARAM 4001
#endif

/* The model file may name the first member of ctl_model_t that a step changes (the kernel's state
 * after its parameters): a doStep keeps a copy of that part only, to restore it on failure; or
 * define CTL_ADVANCE_ATOMIC if its ctl_advance leaves the data unchanged when it fails (a kernel
 * that writes its state only on success, a model without state): no copy. */
#ifdef CTL_MUTABLE_FROM
#define CTL_MUTABLE_OFFSET offsetof(ctl_model_t, CTL_MUTABLE_FROM)
#else
#define CTL_MUTABLE_OFFSET 0
#endif

/* Internal steps one doStep may take (RK4 sub-steps of the kernels): about 1 s of CPU. */
#define CTL_MAX_SUBSTEPS 1e6

typedef struct {
    int64_t t_ns;           /* time since the start time, ns */
    int64_t k;              /* steps of h_ns since t_base */
    int64_t h_ns;           /* the step size of those steps, ns (0: none yet) */
    double t_start, t_base; /* s */
    int32_t started;        /* the kernel state was initialised from the inputs */
    int32_t evaluated;      /* out[] are those of the inputs last set, at the current time */
    double in[CTL_N_IN > 0 ? CTL_N_IN : 1];
    double out[CTL_N_OUT];
    double par[CTL_N_REAL_PARAMS];
    int32_t bpar[CTL_N_BOOL_PARAMS > 0 ? CTL_N_BOOL_PARAMS : 1];
    int32_t spar[CTL_N_STRING_PARAMS > 0 ? CTL_N_STRING_PARAMS : 1]; /* the choice index of each String */
    ctl_model_t m;
} ctl_data_t;

/* What a failing call keeps of the model part and restores (fmu_model.h: on failure the data are those of the
 * call's start). Default: the whole of ctl_model_t. A model with a large history (the navigation EKF's ring of
 * nodes) defines CTL_KEPT_T, CTL_KEEP(kept, m) and CTL_RESTORE(m, kept) to keep the part its failing calls change
 * (and CTL_VALIDATE_MODEL with ctl_validate_model, the check of that part in a restored state). */
#ifdef CTL_KEPT_T
#define CTL_KEEPS_PART /* a doStep keeps that part too, not the part from CTL_MUTABLE_FROM on */
#else
#define CTL_KEPT_T           ctl_model_t
#define CTL_KEEP(kept, m)    ((kept) = (m))
#define CTL_RESTORE(m, kept) ((m) = (kept))
#endif

static int ctl_check(const ctl_data_t *d, char *err, size_t n);
#ifdef CTL_VALIDATE_MODEL
static int ctl_validate_model(const ctl_data_t *d, char *err, size_t n);
#endif
static void ctl_prepare(ctl_data_t *d);
static void ctl_operating_point(ctl_data_t *d);
static int ctl_start(ctl_data_t *d, double t, char *err, size_t n);
static int ctl_evaluate(ctl_data_t *d, double t, char *err, size_t n);
static int ctl_advance(ctl_data_t *d, double t, double h, char *err, size_t n);
/* internal steps of a communication step h (for the step limit) */
static double ctl_substeps(const ctl_data_t *d, double h);

/* The current communication point (s). */
static double ctl_now(const ctl_data_t *d)
{ return d->h_ns ? d->t_base + (double)d->k * ((double)d->h_ns / 1e9) : d->t_base; }

/* ---- parameter checks shared by the models (the messages of controllers/slave_parameters.py) ---- */

/* Parameter `name` (count values from index `at`) in (low, high) or [low, high]; NAN: no bound. */
static inline int ctl_require_range(const ctl_data_t *d, const char *name, int at, int count, double low, double high,
                                    int low_inclusive, int high_inclusive, const char *source, char *err, size_t n)
{
    int i;
    for (i = 0; i < count; i++) {
        double x = d->par[at + i];
        int ok = isfinite(x) && (isnan(low) || (low_inclusive ? x >= low : x > low)) &&
                 (isnan(high) || (high_inclusive ? x <= high : x < high));
        if (!ok) {
            char range[96], where[48];
            if (!isnan(low) && !isnan(high))
                snprintf(range, sizeof(range), "in %s%g, %g%s", low_inclusive ? "[" : "(", low, high,
                         high_inclusive ? "]" : ")");
            else if (!isnan(low))
                snprintf(range, sizeof(range), "%s %g", low_inclusive ? ">=" : ">", low);
            else
                snprintf(range, sizeof(range), "%s %g", high_inclusive ? "<=" : "<", high);
            if (count > 1)
                snprintf(where, sizeof(where), "[%d] (DOF %d)", i + 1, i + 1);
            else
                where[0] = '\0';
            snprintf(err, n, "parameter '%s%s' = %.17g must be %s (%s)", name, where, x, range, source);
            return -1;
        }
    }
    return 0;
}

/* ---- the fmu_model_t functions ---- */

static void ctl_defaults(void *data)
{
    ctl_data_t *d = (ctl_data_t *)data;
    memset(d, 0, sizeof(*d));
    memcpy(d->par, CTL_REAL_PARAM_DEFAULTS, sizeof(d->par));
#if CTL_N_BOOL_PARAMS > 0
    memcpy(d->bpar, CTL_BOOL_PARAM_DEFAULTS, sizeof(d->bpar));
#endif
#if CTL_N_IN > 0
    memcpy(d->in, CTL_INPUT_STARTS, sizeof(d->in));
#endif
}

static int ctl_initialize(void *data, double t_start, char *err, size_t n)
{
    ctl_data_t *d = (ctl_data_t *)data;
    if (ctl_check(d, err, n)) return -1;
    d->t_ns = 0;
    d->k = 0;
    d->h_ns = 0;
    d->t_start = d->t_base = t_start;
    d->started = d->evaluated = 0;
    memset(d->out, 0, sizeof(d->out));
    memset(&d->m, 0, sizeof(d->m));
    ctl_prepare(d);
    return 0;
}

/* The state is initialised for good at the first doStep, from the inputs of the initial operating
 * point (the parameters' values of the inputs the state starts from, whatever a master set before;
 * the other inputs are the master's) held over the first step. Outputs read before it come from a
 * provisional start at the same point. */
static int ctl_start_for_good(ctl_data_t *d, char *err, size_t n)
{
    const double t = ctl_now(d);
    ctl_operating_point(d);
    if (ctl_start(d, t, err, n) || ctl_evaluate(d, t, err, n)) return -1; /* evaluate: its counters count t0 */
    d->started = 1;
    d->evaluated = 1;
    return 0;
}

static int ctl_ensure_evaluated(ctl_data_t *d, char *err, size_t n)
{
    if (d->evaluated) return 0;
    if (!d->started) { /* provisional: the outputs of a start at the operating point, state untouched */
        const double t = ctl_now(d);
        int failed;
        CTL_KEPT_T kept;
        CTL_KEEP(kept, d->m);
        ctl_operating_point(d);
        failed = ctl_start(d, t, err, n) || ctl_evaluate(d, t, err, n);
        CTL_RESTORE(d->m, kept);
        if (failed) return -1;
    } else if (ctl_evaluate(d, ctl_now(d), err, n)) {
        return -1;
    }
    d->evaluated = 1;
    return 0;
}

static int ctl_check_step(const void *data, int64_t h_ns, char *err, size_t n)
{
    const ctl_data_t *d = (const ctl_data_t *)data;
    const double count = ctl_substeps(d, (double)h_ns / 1e9);
    if (count > CTL_MAX_SUBSTEPS) {
        snprintf(err, n,
                 "communication step size = %.9g s would take %.3g internal RK4 sub-steps, more than the "
                 "limit of %g per doStep; use a shorter communication step or a larger parameter 'substep'",
                 1e-9 * (double)h_ns, count, CTL_MAX_SUBSTEPS);
        return -1;
    }
    return 0;
}

static int ctl_step(void *data, int64_t h_ns, char *err, size_t n)
{
    ctl_data_t *d = (ctl_data_t *)data;
    double t;
    if (!d->started) {
        CTL_KEPT_T kept;
        CTL_KEEP(kept, d->m);
        if (ctl_start_for_good(d, err, n)) {
            CTL_RESTORE(d->m, kept);
            d->started = 0;
            d->evaluated = 0;
            return -1;
        }
    }
    if (h_ns != d->h_ns) { /* a new step size: count from here */
        d->t_base = ctl_now(d);
        d->k = 0;
        d->h_ns = h_ns;
    }
    t = ctl_now(d);
#ifdef CTL_ADVANCE_ATOMIC
    if (ctl_advance(d, t, (double)h_ns / 1e9, err, n)) return -1;
#else
    {
#ifdef CTL_KEEPS_PART
        /* on failure the data are those of the step's start (fmu_model.h): the model's own kept part */
        CTL_KEPT_T before;
        CTL_KEEP(before, d->m);
        if (ctl_advance(d, t, (double)h_ns / 1e9, err, n)) {
            CTL_RESTORE(d->m, before);
#else
        /* on failure the data are those of the step's start (fmu_model.h): what an advance may
         * change is kept, from CTL_MUTABLE_FROM on (the parameters before it a step never writes) */
        unsigned char before[sizeof(ctl_model_t) - CTL_MUTABLE_OFFSET];
        unsigned char *mutable_part = (unsigned char *)&d->m + CTL_MUTABLE_OFFSET;
        memcpy(before, mutable_part, sizeof(before));
        if (ctl_advance(d, t, (double)h_ns / 1e9, err, n)) {
            memcpy(mutable_part, before, sizeof(before));
#endif
            return -1;
        }
    }
#endif
    d->k += 1;
    d->t_ns += h_ns;
    d->evaluated = 0;
    return 0;
}

static int64_t ctl_time_ns(const void *data) { return ((const ctl_data_t *)data)->t_ns; }

static int ctl_in(unsigned vr, unsigned base, unsigned count) { return vr >= base && vr < base + count; }

static int ctl_var_class(int type, unsigned vr)
{
    if (type == FMU_TYPE_REAL) {
        if (vr == CTL_VR_TIME) return FMU_VAR_TIME;
        if (ctl_in(vr, CTL_VR_IN, CTL_N_IN)) return FMU_VAR_INPUT;
        if (ctl_in(vr, CTL_VR_OUT, CTL_N_OUT)) return FMU_VAR_OUTPUT;
        if (ctl_in(vr, CTL_VR_REAL_PARAM, CTL_N_REAL_PARAMS)) return FMU_VAR_PARAMETER;
    } else if (type == FMU_TYPE_BOOL) {
        if (ctl_in(vr, CTL_VR_BOOL_PARAM, CTL_N_BOOL_PARAMS)) return FMU_VAR_PARAMETER;
    } else if (type == FMU_TYPE_STRING) {
        if (ctl_in(vr, CTL_VR_STRING_PARAM, CTL_N_STRING_PARAMS)) return FMU_VAR_PARAMETER;
    }
    return FMU_VAR_UNKNOWN;
}

static const char *ctl_var_name(int type, unsigned vr, char *buf, size_t n)
{
    if (type == FMU_TYPE_REAL && ctl_in(vr, CTL_VR_REAL_PARAM, CTL_N_REAL_PARAMS))
        return CTL_REAL_PARAM_NAMES[vr - CTL_VR_REAL_PARAM];
#if CTL_N_IN > 0
    if (type == FMU_TYPE_REAL && ctl_in(vr, CTL_VR_IN, CTL_N_IN)) return CTL_INPUT_NAMES[vr - CTL_VR_IN];
#endif
    if (type == FMU_TYPE_REAL && ctl_in(vr, CTL_VR_OUT, CTL_N_OUT)) return CTL_OUTPUT_NAMES[vr - CTL_VR_OUT];
#if CTL_N_BOOL_PARAMS > 0
    if (type == FMU_TYPE_BOOL && ctl_in(vr, CTL_VR_BOOL_PARAM, CTL_N_BOOL_PARAMS))
        return CTL_BOOL_PARAM_NAMES[vr - CTL_VR_BOOL_PARAM];
#endif
#if CTL_N_STRING_PARAMS > 0
    if (type == FMU_TYPE_STRING && ctl_in(vr, CTL_VR_STRING_PARAM, CTL_N_STRING_PARAMS))
        return CTL_STRING_PARAM_NAMES[vr - CTL_VR_STRING_PARAM];
#endif
    snprintf(buf, n, "(value reference %u)", vr);
    return buf;
}

static int ctl_not_a(const char *kind, unsigned vr, char *err, size_t n)
{
    snprintf(err, n, "value reference %u is not %s variable of this FMU", vr, kind);
    return -1;
}

static int ctl_get_real(const void *data, unsigned vr, double *value, char *err, size_t n)
{
    const ctl_data_t *d = (const ctl_data_t *)data;
    if (ctl_in(vr, CTL_VR_OUT, CTL_N_OUT)) {
        /* outputs are computed on demand from the inputs last set: the layer's get is const,
         * the evaluation is a cache fill (the outputs of the current point and inputs) */
        if (ctl_ensure_evaluated((ctl_data_t *)data, err, n)) return -1;
        *value = d->out[vr - CTL_VR_OUT];
    } else if (ctl_in(vr, CTL_VR_IN, CTL_N_IN))
        *value = d->in[vr - CTL_VR_IN];
    else if (ctl_in(vr, CTL_VR_REAL_PARAM, CTL_N_REAL_PARAMS))
        *value = d->par[vr - CTL_VR_REAL_PARAM];
    else
        return ctl_not_a("a Real", vr, err, n);
    return 0;
}

static int ctl_set_real(void *data, unsigned vr, double value, char *err, size_t n)
{
    ctl_data_t *d = (ctl_data_t *)data;
    char buf[64];
    if (ctl_in(vr, CTL_VR_IN, CTL_N_IN)) {
        if (!isfinite(value)) {
            snprintf(err, n, "input %s = %g is not finite; value rejected",
                     ctl_var_name(FMU_TYPE_REAL, vr, buf, sizeof(buf)), value);
            return -1;
        }
        if (d->in[vr - CTL_VR_IN] != value) d->evaluated = 0;
        d->in[vr - CTL_VR_IN] = value;
        return 0;
    }
    if (ctl_in(vr, CTL_VR_REAL_PARAM, CTL_N_REAL_PARAMS)) {
        if (!isfinite(value)) {
            snprintf(err, n, "parameter %s = %g is not finite; value rejected",
                     ctl_var_name(FMU_TYPE_REAL, vr, buf, sizeof(buf)), value);
            return -1;
        }
        d->par[vr - CTL_VR_REAL_PARAM] = value;
        return 0;
    }
    return ctl_not_a("a Real", vr, err, n);
}

/* A run vr .. vr + count - 1 inside [base, base + size)? */
static int ctl_run(unsigned vr, size_t count, unsigned base, unsigned size)
{ return vr >= base && vr - base < size && count <= size - (vr - base); }

static int ctl_get_real_block(const void *data, unsigned vr, size_t count, double *v, char *err, size_t n)
{
    const ctl_data_t *d = (const ctl_data_t *)data;
    const double *src;
    if (ctl_run(vr, count, CTL_VR_OUT, CTL_N_OUT)) {
        if (ctl_ensure_evaluated((ctl_data_t *)data, err, n)) return -1; /* as ctl_get_real */
        src = d->out + (vr - CTL_VR_OUT);
    } else if (CTL_N_IN > 0 && ctl_run(vr, count, CTL_VR_IN, CTL_N_IN))
        src = d->in + (vr - CTL_VR_IN);
    else if (ctl_run(vr, count, CTL_VR_REAL_PARAM, CTL_N_REAL_PARAMS))
        src = d->par + (vr - CTL_VR_REAL_PARAM);
    else
        return 0;
    memcpy(v, src, count * sizeof(double));
    return 1;
}

static int ctl_set_real_block(void *data, unsigned vr, size_t count, const double *v, char *err, size_t n)
{
    ctl_data_t *d = (ctl_data_t *)data;
    size_t i;
    if (!(CTL_N_IN > 0 && ctl_run(vr, count, CTL_VR_IN, CTL_N_IN))) return 0;
    for (i = 0; i < count; i++) { /* as ctl_set_real, value by value */
        const size_t k = vr - CTL_VR_IN + i;
        if (!isfinite(v[i])) {
            char buf[64];
            snprintf(err, n, "input %s = %g is not finite; value rejected",
                     ctl_var_name(FMU_TYPE_REAL, (unsigned)(CTL_VR_IN + k), buf, sizeof(buf)), v[i]);
            return -1;
        }
        if (d->in[k] != v[i]) d->evaluated = 0;
        d->in[k] = v[i];
    }
    return 1;
}

static int ctl_get_int(const void *data, unsigned vr, int32_t *value, char *err, size_t n)
{
    (void)data;
    (void)value;
    return ctl_not_a("an Integer", vr, err, n);
}

static int ctl_set_int(void *data, unsigned vr, int32_t value, char *err, size_t n)
{
    (void)data;
    (void)value;
    return ctl_not_a("an Integer", vr, err, n);
}

static int ctl_get_bool(const void *data, unsigned vr, int *value, char *err, size_t n)
{
    if (!ctl_in(vr, CTL_VR_BOOL_PARAM, CTL_N_BOOL_PARAMS)) return ctl_not_a("a Boolean", vr, err, n);
    *value = ((const ctl_data_t *)data)->bpar[vr - CTL_VR_BOOL_PARAM];
    return 0;
}

static int ctl_set_bool(void *data, unsigned vr, int value, char *err, size_t n)
{
    if (!ctl_in(vr, CTL_VR_BOOL_PARAM, CTL_N_BOOL_PARAMS)) return ctl_not_a("a Boolean", vr, err, n);
    ((ctl_data_t *)data)->bpar[vr - CTL_VR_BOOL_PARAM] = value ? 1 : 0;
    return 0;
}

/* ---- String parameters (fmu_model.h): the layer keeps the text, spar[] the choice ---- */

#if CTL_N_STRING_PARAMS > 0
static int ctl_string_index(unsigned vr)
{ return ctl_in(vr, CTL_VR_STRING_PARAM, CTL_N_STRING_PARAMS) ? (int)(vr - CTL_VR_STRING_PARAM) : -1; }

static const char *ctl_string_start(size_t index) { return CTL_STRING_PARAM_STARTS[index]; }

static int ctl_n_choices(size_t index)
{
    int k = 0;
    while (CTL_STRING_CHOICES[index][k]) k++;
    return k;
}

/* The choices of String `index` as text: 'a', 'b' (at most n bytes). */
static void ctl_choices_text(size_t index, char *buf, size_t n)
{
    int k;
    size_t used = 0;
    buf[0] = '\0';
    for (k = 0; CTL_STRING_CHOICES[index][k] && used < n; k++) {
        int w = snprintf(buf + used, n - used, "%s'%s'", k ? ", " : "", CTL_STRING_CHOICES[index][k]);
        if (w < 0) break;
        used += (size_t)w;
    }
}

/* The Python slave's checks (backends.choose_kernel, trajectory, filtered_backstepping, ...): a value
 * the slave refuses is refused with the slave's allowed values; a value the slave accepts but this
 * FMU cannot honour is refused saying why. The value is shown cut at 80 bytes, with its length. */
static int ctl_set_string(void *data, size_t index, const char *value, char *err, size_t n)
{
    ctl_data_t *d = (ctl_data_t *)data;
    const char *name = CTL_STRING_PARAM_NAMES[index];
    const size_t len = strlen(value);
    char shown[128], choices[256];
    int k;
    for (k = 0; CTL_STRING_CHOICES[index][k]; k++)
        if (strcmp(value, CTL_STRING_CHOICES[index][k]) == 0) {
            d->spar[index] = k;
            return 0;
        }
    if (len > 80)
        snprintf(shown, sizeof(shown), "'%.80s...' (%zu bytes)", value, len);
    else
        snprintf(shown, sizeof(shown), "'%s'", value);
    ctl_choices_text(index, choices, sizeof(choices));
    if (CTL_STRING_PYTHON_CHOICES[index] && CTL_STRING_REFUSED[index][0] == '\0')
        snprintf(err, n, "parameter '%s' = %s: expected one of %s", name, shown, CTL_STRING_PYTHON_CHOICES[index]);
    else if (CTL_STRING_PYTHON_CHOICES[index])
        snprintf(err, n, "parameter '%s' = %s: expected one of %s, and of these this FMU honours only %s: %s", name,
                 shown, CTL_STRING_PYTHON_CHOICES[index], choices, CTL_STRING_REFUSED[index]);
    else
        snprintf(err, n, "parameter '%s' = %s is refused by this FMU, which honours only %s: %s", name, shown, choices,
                 CTL_STRING_REFUSED[index]);
    return -1;
}
#define CTL_STRING_FUNCTIONS ctl_string_index, ctl_string_start, ctl_set_string
#else
#define CTL_STRING_FUNCTIONS NULL, NULL, NULL
#endif

/* A restored state: the layer's fields, the parameters and every stored number are sane. */
static int ctl_validate(const void *data, int initialized, char *err, size_t n)
{
    const ctl_data_t *d = (const ctl_data_t *)data;
    size_t i;
    if (d->t_ns < 0 || d->t_ns > FMU_MAX_TIME_NS || d->k < 0 || d->h_ns < 0 || (d->started != 0 && d->started != 1) ||
        (d->evaluated != 0 && d->evaluated != 1) || !isfinite(d->t_start) || !isfinite(d->t_base)) {
        snprintf(err, n, "the FMU state's time fields are out of range (t_ns = %lld, k = %lld)", (long long)d->t_ns,
                 (long long)d->k);
        return -1;
    }
#if CTL_N_IN > 0
    for (i = 0; i < (size_t)CTL_N_IN; i++)
        if (!isfinite(d->in[i])) {
            snprintf(err, n, "the FMU state's input %s is not finite", CTL_INPUT_NAMES[i]);
            return -1;
        }
#endif
#if CTL_N_BOOL_PARAMS > 0
    for (i = 0; i < (size_t)CTL_N_BOOL_PARAMS; i++)
        if (d->bpar[i] != 0 && d->bpar[i] != 1) {
            snprintf(err, n, "the FMU state's Boolean parameter %zu is neither 0 nor 1", i + 1);
            return -1;
        }
#endif
#if CTL_N_STRING_PARAMS > 0
    for (i = 0; i < (size_t)CTL_N_STRING_PARAMS; i++)
        if (d->spar[i] < 0 || d->spar[i] >= ctl_n_choices(i)) {
            snprintf(err, n, "the FMU state's choice %d of String parameter %s is out of range", (int)d->spar[i],
                     CTL_STRING_PARAM_NAMES[i]);
            return -1;
        }
#endif
    (void)i;
    if (initialized && ctl_check(d, err, n)) return -1;
#ifdef CTL_VALIDATE_MODEL
    if (ctl_validate_model(d, err, n)) return -1;
#endif
    return 0;
}

const fmu_model_t FMU_MODEL = {
    CTL_MODEL_IDENTIFIER_FMI2,
    CTL_MODEL_IDENTIFIER_FMI3,
    CTL_INSTANTIATION_TOKEN,
    CTL_LAYOUT_VERSION,
    sizeof(ctl_data_t),
    ctl_defaults,
    ctl_initialize,
    ctl_check_step,
    ctl_step,
    ctl_time_ns,
    ctl_var_class,
    ctl_var_name,
    ctl_get_real,
    ctl_set_real,
    ctl_get_int,
    ctl_set_int,
    ctl_get_bool,
    ctl_set_bool,
    ctl_validate,
    CTL_N_STRING_PARAMS,
    CTL_STRING_FUNCTIONS,
    ctl_get_real_block,
    ctl_set_real_block,
};

#endif
