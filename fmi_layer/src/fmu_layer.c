/*
 * The shared FMI layer (see fmu_layer.h): one state machine and call-legality table for both
 * FMI versions and every model core.
 *
 * Serialised FMU state (all integers in the host's byte order; the header says which FMU and
 * layout wrote it, so a state of another FMI version, model or build is refused):
 *   offset   0  char[8]   magic "UVCSTATE"
 *            8  uint32    serialisation format (FORMAT_VERSION)
 *           12  uint32    the model core's data layout version (FMU_MODEL.layout_version)
 *           16  uint32    FMI version (2 or 3)
 *           20  uint32    0 (reserved)
 *           24  uint64    payload size in bytes
 *           32  char[32]  model identifier, NUL-padded
 *           64  char[64]  instantiation token, NUL-padded
 *          128  uint64    FNV-1a (64 bit) of bytes [0, 128) followed by the payload
 *          136  payload:  int32 fsm, int32 outputs_valid, double start_time, model data, then
 *                         for each String variable (FMU_MODEL.n_strings, none for the plant)
 *                         uint64 length L <= FMU_MAX_STRING_BYTES, L bytes without NUL, one NUL
 * The checksum catches accidents, not intent: every field is also validated on the way in
 * (FMU_MODEL.validate; each String through FMU_MODEL.set_string, which must accept it and agree
 * with the model data), so a crafted state with a correct checksum is refused too. An FMU state
 * in memory (a snapshot) has the same layout after its fmu_frame_t.
 */
#include "fmu_layer.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#if defined(_MSC_VER)
#include <intrin.h>
#endif

#include "glibc_compat.h"

#define FORMAT_VERSION 3u /* 3: the String section */
#define HEADER_SIZE    136u
#define FRAME_SIZE     16u

static const unsigned char MAGIC[8] = { 'U', 'V', 'C', 'S', 'T', 'A', 'T', 'E' };

/* Which call is legal in which state (FMI 2.0 table 4.2.4 / FMI 3.0 figure 4.2, restricted to
 * the co-simulation subset this layer implements). */
static const int LEGAL[FMU_N_CALLS] = {
    /* SETUP_EXPERIMENT */ FMU_S_INSTANTIATED,
    /* ENTER_INIT       */ FMU_S_INSTANTIATED,
    /* EXIT_INIT        */ FMU_S_INIT,
    /* ENTER_STEP_MODE  */ FMU_S_STEP,
    /* TERMINATE        */ FMU_S_STEP | FMU_S_ERROR,
    /* RESET            */ ~FMU_S_FATAL,
    /* GET              */ FMU_S_INSTANTIATED | FMU_S_INIT | FMU_S_STEP | FMU_S_TERMINATED | FMU_S_ERROR,
    /* SET              */ FMU_S_INSTANTIATED | FMU_S_INIT | FMU_S_STEP,
    /* DO_STEP          */ FMU_S_STEP,
    /* GET_STATE        */ FMU_S_INSTANTIATED | FMU_S_INIT | FMU_S_STEP | FMU_S_TERMINATED,
    /* SET_STATE        */ FMU_S_INSTANTIATED | FMU_S_INIT | FMU_S_STEP | FMU_S_TERMINATED | FMU_S_ERROR,
    /* ANY              */ ~0,
};

#define VALID_STATES (FMU_S_INSTANTIATED | FMU_S_INIT | FMU_S_STEP | FMU_S_TERMINATED | FMU_S_ERROR)

static const char *state_name(const fmu_instance_t *inst, int s)
{
    switch (s) {
    case FMU_S_INSTANTIATED: return "instantiated";
    case FMU_S_INIT: return "initializationMode";
    case FMU_S_STEP: return inst->fmi_version == 2 ? "stepComplete" : "stepMode";
    case FMU_S_TERMINATED: return "terminated";
    case FMU_S_ERROR: return "error";
    default: return "fatal";
    }
}

void fmu_log(fmu_instance_t *inst, int level, const char *category, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    if (!inst || !inst->log) return;
    if (level == FMU_LOG_OK && !inst->logging_on) return; /* keep the hot path silent */
    va_start(ap, fmt);
    vsnprintf(buf, sizeof(buf), fmt, ap);
    va_end(ap);
    inst->log(inst, level, category, buf);
}

static int fail(fmu_instance_t *inst, const char *fn)
{
    fmu_log(inst, FMU_LOG_ERROR, "logStatusError", "%s: %s", fn, inst->err);
    return FMU_ERROR;
}

static int legal(fmu_instance_t *inst, const char *fn, fmu_call_t call)
{
    if (inst->f.fsm & LEGAL[call]) return 1;
    fmu_log(inst, FMU_LOG_ERROR, "logStatusError", "%s: illegal call in state %s", fn, state_name(inst, inst->f.fsm));
    return 0;
}

const char *fmu_model_identifier(int fmi_version)
{ return fmi_version == 2 ? FMU_MODEL.model_identifier_fmi2 : FMU_MODEL.model_identifier_fmi3; }

int fmu_unsupported(fmu_instance_t *inst, const char *fn, const char *why)
{
    if (!inst) return FMU_ERROR;
    fmu_log(inst, FMU_LOG_ERROR, "logStatusError", "%s: not supported by this FMU%s%s", fn, why ? " " : "",
            why ? why : "");
    return FMU_ERROR;
}

/* ---------------------------------------------------------------------------------------- */
/* A copy of the len bytes at s plus a NUL in the instance's memory, or NULL. */
static char *copy_text(fmu_instance_t *inst, const char *s, size_t len)
{
    char *out = (char *)inst->alloc(inst->env, len + 1);
    if (!out) return NULL;
    memcpy(out, s, len);
    out[len] = '\0';
    return out;
}

/* Defaults, start values of the Strings, the machine at instantiated. 0, or -1 (out of memory,
 * or a start value the model refuses: a build error) with inst->err. */
static int reset_model(fmu_instance_t *inst)
{
    size_t i;
    FMU_MODEL.set_defaults(inst->data);
    inst->f.fsm = FMU_S_INSTANTIATED;
    inst->f.outputs_valid = 0;
    inst->f.start_time = 0.0;
    inst->stop_defined = 0;
    inst->stop_time = 0.0;
    inst->err[0] = '\0';
    for (i = 0; i < FMU_MODEL.n_strings; i++) {
        const char *start = FMU_MODEL.string_start(i);
        if (!inst->strings[i] || strcmp(inst->strings[i], start) != 0) {
            char *text = copy_text(inst, start, strlen(start));
            if (!text) {
                snprintf(inst->err, sizeof(inst->err), "out of memory for the start value of String %zu", i);
                return -1;
            }
            if (inst->strings[i]) inst->release(inst->env, inst->strings[i]);
            inst->strings[i] = text;
        }
        if (FMU_MODEL.set_string(inst->data, i, start, inst->err, sizeof(inst->err))) return -1;
    }
    return 0;
}

int fmu_layer_init(fmu_instance_t *inst, int fmi_version, const char *name, int logging_on)
{
    inst->fmi_version = fmi_version;
    inst->logging_on = logging_on ? 1 : 0;
    snprintf(inst->name, sizeof(inst->name), "%s", name ? name : "");
    inst->get_runs.n = 0;
    inst->data = inst->alloc(inst->env, FMU_MODEL.data_size);
    if (!inst->data) return -1;
    if (FMU_MODEL.n_strings) {
        inst->strings = (char **)inst->alloc(inst->env, FMU_MODEL.n_strings * sizeof(char *));
        if (!inst->strings) {
            fmu_layer_free(inst);
            return -1;
        }
        memset(inst->strings, 0, FMU_MODEL.n_strings * sizeof(char *));
    }
    if (reset_model(inst)) {
        fmu_log(inst, FMU_LOG_ERROR, "logStatusError", "instantiation: %s", inst->err);
        fmu_layer_free(inst);
        return -1;
    }
    return 0;
}

void fmu_layer_free(fmu_instance_t *inst)
{
    size_t i;
    for (i = 0; i < inst->n_states; i++) inst->release(inst->env, inst->states[i].snapshot);
    if (inst->states) inst->release(inst->env, inst->states);
    inst->states = NULL;
    inst->n_states = inst->cap_states = 0;
    if (inst->strings) {
        for (i = 0; i < FMU_MODEL.n_strings; i++)
            if (inst->strings[i]) inst->release(inst->env, inst->strings[i]);
        inst->release(inst->env, inst->strings);
    }
    inst->strings = NULL;
    if (inst->data) inst->release(inst->env, inst->data);
    inst->data = NULL;
}

int fmu_set_debug_logging(fmu_instance_t *inst, const char *fn, int on, size_t n, const char *const categories[])
{
    size_t i;
    for (i = 0; i < n; i++) {
        const char *cat = categories ? categories[i] : NULL;
        if (!cat || (strcmp(cat, "logStatusError") && strcmp(cat, "logStatusWarning") && strcmp(cat, "logEvents"))) {
            fmu_log(inst, FMU_LOG_ERROR, "logStatusError",
                    "%s: categories[%zu] = \"%s\" is not a log category of this FMU "
                    "(logStatusError, logStatusWarning, logEvents)",
                    fn, i, cat ? cat : "(null)");
            return FMU_ERROR;
        }
    }
    inst->logging_on = on ? 1 : 0;
    return FMU_OK;
}

/* ---------------------------------------------------------------------------------------- */
int fmu_setup_experiment(fmu_instance_t *inst, const char *fn, double start, int stop_defined, double stop)
{
    if (!legal(inst, fn, FMU_CALL_SETUP_EXPERIMENT)) return FMU_ERROR;
    if (!isfinite(start)) {
        snprintf(inst->err, sizeof(inst->err), "startTime = %g is not finite", start);
        return fail(inst, fn);
    }
    if (stop_defined && !(isfinite(stop) && stop >= start)) {
        snprintf(inst->err, sizeof(inst->err), "stopTime = %g is before startTime = %g (or not finite)", stop, start);
        return fail(inst, fn);
    }
    if (stop_defined && (stop - start) * 1e9 > (double)FMU_MAX_TIME_NS) {
        snprintf(inst->err, sizeof(inst->err), "stopTime - startTime = %g s exceeds the FMU's time range of %g s",
                 stop - start, 1e-9 * (double)FMU_MAX_TIME_NS);
        return fail(inst, fn);
    }
    inst->f.start_time = start;
    inst->stop_defined = stop_defined ? 1 : 0;
    inst->stop_time = stop_defined ? stop : 0.0;
    return FMU_OK;
}

int fmu_enter_init(fmu_instance_t *inst, const char *fn)
{
    if (!legal(inst, fn, FMU_CALL_ENTER_INIT)) return FMU_ERROR;
    inst->f.fsm = FMU_S_INIT;
    inst->f.outputs_valid = 0;
    return FMU_OK;
}

/* Initial state and outputs from the parameters (in initialisation mode on demand). */
static int initialize(fmu_instance_t *inst, const char *fn)
{
    if (FMU_MODEL.initialize(inst->data, inst->f.start_time, inst->err, sizeof(inst->err))) {
        inst->f.fsm = FMU_S_ERROR;
        inst->f.outputs_valid = 0;
        return fail(inst, fn);
    }
    inst->f.outputs_valid = 1;
    return FMU_OK;
}

int fmu_exit_init(fmu_instance_t *inst, const char *fn)
{
    if (!legal(inst, fn, FMU_CALL_EXIT_INIT)) return FMU_ERROR;
    if (!inst->f.outputs_valid && initialize(inst, fn) != FMU_OK) return FMU_ERROR;
    inst->f.fsm = FMU_S_STEP;
    fmu_log(inst, FMU_LOG_OK, "logEvents", "%s: initialised at t = %.17g s", fn, inst->f.start_time);
    return FMU_OK;
}

int fmu_enter_step_mode(fmu_instance_t *inst, const char *fn)
{ return legal(inst, fn, FMU_CALL_ENTER_STEP_MODE) ? FMU_OK : FMU_ERROR; /* no event mode: already there */ }

int fmu_terminate(fmu_instance_t *inst, const char *fn)
{
    if (!legal(inst, fn, FMU_CALL_TERMINATE)) return FMU_ERROR;
    inst->f.fsm = FMU_S_TERMINATED;
    return FMU_OK;
}

int fmu_reset(fmu_instance_t *inst, const char *fn)
{
    if (!legal(inst, fn, FMU_CALL_RESET)) return FMU_ERROR;
    if (reset_model(inst)) { /* handed-out FMU states stay valid */
        inst->f.fsm = FMU_S_FATAL;
        return fail(inst, fn);
    }
    return FMU_OK;
}

/* ---------------------------------------------------------------------------------------- */
static int check_arrays(fmu_instance_t *inst, const char *fn, size_t n, const void *vr, const void *v)
{
    if (n > 0 && (!vr || !v)) {
        fmu_log(inst, FMU_LOG_ERROR, "logStatusError", "%s: value references or values are NULL with n = %zu", fn, n);
        return 0;
    }
    return 1;
}

/* Outputs (and FMI 3's time) readable now? In initialisation mode they are computed on demand. */
static int outputs_ready_of(fmu_instance_t *inst, const char *fn, int cls, unsigned vr)
{
    if (cls != FMU_VAR_OUTPUT) return 1;
    if (inst->f.fsm == FMU_S_INSTANTIATED) {
        snprintf(inst->err, sizeof(inst->err),
                 "output (value reference %u) is not available before "
                 "fmi%dEnterInitializationMode",
                 vr, inst->fmi_version);
        fail(inst, fn);
        return 0;
    }
    if (!inst->f.outputs_valid) {
        if (inst->f.fsm == FMU_S_INIT) return initialize(inst, fn) == FMU_OK;
        snprintf(inst->err, sizeof(inst->err),
                 "output (value reference %u) is not available: the initialisation "
                 "failed",
                 vr);
        fail(inst, fn);
        return 0;
    }
    return 1;
}

static int outputs_ready(fmu_instance_t *inst, const char *fn, int type, unsigned vr)
{ return outputs_ready_of(inst, fn, FMU_MODEL.var_class(type, vr), vr); }

/* outputs_ready_of without a call in the common case (not an output, or outputs computed). */
#define OUTPUTS_READY(inst, fn, cls, vr)                                                         \
    ((cls) != FMU_VAR_OUTPUT || ((inst)->f.outputs_valid && (inst)->f.fsm != FMU_S_INSTANTIATED) \
         ? 1                                                                                     \
         : outputs_ready_of(inst, fn, cls, vr))

/* A parameter may be set only before ExitInitializationMode; time and outputs never. */
static int settable(fmu_instance_t *inst, const char *fn, int type, unsigned vr)
{
    char name[96];
    const int cls = FMU_MODEL.var_class(type, vr);
    if (cls == FMU_VAR_PARAMETER && inst->f.fsm == FMU_S_STEP) {
        snprintf(inst->err, sizeof(inst->err),
                 "parameter %s (value reference %u) is fixed: set it before "
                 "fmi%dExitInitializationMode",
                 FMU_MODEL.var_name(type, vr, name, sizeof(name)), vr, inst->fmi_version);
        fail(inst, fn);
        return 0;
    }
    if (cls == FMU_VAR_OUTPUT || cls == FMU_VAR_TIME) {
        snprintf(inst->err, sizeof(inst->err), "value reference %u is an output (or time) and cannot be set", vr);
        fail(inst, fn);
        return 0;
    }
    return 1;
}

static int is_time(const fmu_instance_t *inst, int type, unsigned vr)
{ return type == FMU_TYPE_REAL && FMU_MODEL.var_class(type, vr) == FMU_VAR_TIME && inst->fmi_version == 3; }

/* The length of the run vr[0], vr[0] + 1, ... at the start of vr (at most n): what the model core
 * may copy at once (FMU_MODEL.get_real_block, set_real_block). */
static size_t run_length(const unsigned vr[], size_t n)
{
    size_t k = 1;
    while (k < n && vr[k] == vr[0] + (unsigned)k) k++;
    return k;
}

/* The runs of vr[0 .. n-1] (run_length; each of length 1 without a block function of the core)
 * with the class of each run's first value reference, from the cache if vr is the array it holds,
 * else computed and kept; NULL if the array is too long or has too many runs to be kept. */
static const fmu_runs_t *runs_of(fmu_runs_t *c, const unsigned vr[], size_t n, int blocks)
{
    size_t i = 0;
    if (n == 0 || n > FMU_RUNS_MAX_VRS) return NULL;
    if (c->n == n && memcmp(c->vr, vr, n * sizeof(unsigned)) == 0) return c;
    c->n = 0;
    c->n_runs = 0;
    while (i < n) {
        const size_t len = blocks ? run_length(vr + i, n - i) : 1;
        if (c->n_runs == FMU_RUNS_MAX) return NULL;
        c->len[c->n_runs] = (uint32_t)len;
        c->cls[c->n_runs] = FMU_MODEL.var_class(FMU_TYPE_REAL, vr[i]);
        c->n_runs++;
        i += len;
    }
    memcpy(c->vr, vr, n * sizeof(unsigned));
    c->n = n;
    return c;
}

/* One Real variable, as get_real of the model core (time, outputs on demand, the classes). */
static int get_one_real(fmu_instance_t *inst, const char *fn, unsigned vr, double *v)
{
    if (is_time(inst, FMU_TYPE_REAL, vr)) {
        *v = fmu_time(inst);
        return 1;
    }
    if (!outputs_ready(inst, fn, FMU_TYPE_REAL, vr)) return 0;
    if (FMU_MODEL.var_class(FMU_TYPE_REAL, vr) == FMU_VAR_TIME) { /* FMI 2.0 declares no time */
        snprintf(inst->err, sizeof(inst->err), "value reference %u is not a Real variable of this FMU", vr);
        fail(inst, fn);
        return 0;
    }
    if (FMU_MODEL.get_real(inst->data, vr, v, inst->err, sizeof(inst->err))) {
        fail(inst, fn);
        return 0;
    }
    return 1;
}

/* Each run of consecutive value references is copied by the model core at once where it can (one
 * class check for the run), else variable by variable: the same values, errors at the same place. */
int fmu_get_real(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, double v[])
{
    size_t i = 0, k, r = 0;
    const fmu_runs_t *runs;
    if (!legal(inst, fn, FMU_CALL_GET) || !check_arrays(inst, fn, n, vr, v)) return FMU_ERROR;
    runs = runs_of(&inst->get_runs, vr, n, FMU_MODEL.get_real_block != NULL);
    while (i < n) {
        const size_t len = runs ? runs->len[r] : FMU_MODEL.get_real_block ? run_length(vr + i, n - i) : 1;
        r++;
        if (len > 1) {
            const int cls = runs ? runs->cls[r - 1] : FMU_MODEL.var_class(FMU_TYPE_REAL, vr[i]);
            if (cls == FMU_VAR_INPUT || cls == FMU_VAR_OUTPUT || cls == FMU_VAR_PARAMETER) {
                int done;
                if (!OUTPUTS_READY(inst, fn, cls, vr[i])) return FMU_ERROR;
                done = FMU_MODEL.get_real_block(inst->data, vr[i], len, v + i, inst->err, sizeof(inst->err));
                if (done < 0) return fail(inst, fn);
                if (done) {
                    i += len;
                    continue;
                }
            }
        }
        for (k = i; k < i + len; k++)
            if (!get_one_real(inst, fn, vr[k], &v[k])) return FMU_ERROR;
        i += len;
    }
    return FMU_OK;
}

int fmu_set_real(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, const double v[])
{
    size_t i = 0, k;
    if (!legal(inst, fn, FMU_CALL_SET) || !check_arrays(inst, fn, n, vr, v)) return FMU_ERROR;
    while (i < n) {
        const size_t len = FMU_MODEL.set_real_block ? run_length(vr + i, n - i) : 1;
        if (len > 1 && FMU_MODEL.var_class(FMU_TYPE_REAL, vr[i]) == FMU_VAR_INPUT) { /* settable in every mode */
            const int done = FMU_MODEL.set_real_block(inst->data, vr[i], len, v + i, inst->err, sizeof(inst->err));
            if (done < 0) return fail(inst, fn);
            if (done) {
                i += len;
                continue;
            }
        }
        for (k = i; k < i + len; k++) {
            const int cls = FMU_MODEL.var_class(FMU_TYPE_REAL, vr[k]);
            if (!settable(inst, fn, FMU_TYPE_REAL, vr[k])) return FMU_ERROR;
            if (FMU_MODEL.set_real(inst->data, vr[k], v[k], inst->err, sizeof(inst->err))) return fail(inst, fn);
            if (cls == FMU_VAR_PARAMETER) inst->f.outputs_valid = 0;
        }
        i += len;
    }
    return FMU_OK;
}

int fmu_get_int(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, int32_t v[])
{
    size_t i;
    if (!legal(inst, fn, FMU_CALL_GET) || !check_arrays(inst, fn, n, vr, v)) return FMU_ERROR;
    for (i = 0; i < n; i++) {
        if (!outputs_ready(inst, fn, FMU_TYPE_INT, vr[i])) return FMU_ERROR;
        if (FMU_MODEL.get_int(inst->data, vr[i], &v[i], inst->err, sizeof(inst->err))) return fail(inst, fn);
    }
    return FMU_OK;
}

int fmu_set_int(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, const int32_t v[])
{
    size_t i;
    if (!legal(inst, fn, FMU_CALL_SET) || !check_arrays(inst, fn, n, vr, v)) return FMU_ERROR;
    for (i = 0; i < n; i++) {
        const int cls = FMU_MODEL.var_class(FMU_TYPE_INT, vr[i]);
        if (!settable(inst, fn, FMU_TYPE_INT, vr[i])) return FMU_ERROR;
        if (FMU_MODEL.set_int(inst->data, vr[i], v[i], inst->err, sizeof(inst->err))) return fail(inst, fn);
        if (cls == FMU_VAR_PARAMETER) inst->f.outputs_valid = 0;
    }
    return FMU_OK;
}

int fmu_get_bool(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, int v[])
{
    size_t i;
    if (!legal(inst, fn, FMU_CALL_GET) || !check_arrays(inst, fn, n, vr, v)) return FMU_ERROR;
    for (i = 0; i < n; i++) {
        if (!outputs_ready(inst, fn, FMU_TYPE_BOOL, vr[i])) return FMU_ERROR;
        if (FMU_MODEL.get_bool(inst->data, vr[i], &v[i], inst->err, sizeof(inst->err))) return fail(inst, fn);
    }
    return FMU_OK;
}

int fmu_set_bool(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, const int v[])
{
    size_t i;
    if (!legal(inst, fn, FMU_CALL_SET) || !check_arrays(inst, fn, n, vr, v)) return FMU_ERROR;
    for (i = 0; i < n; i++) {
        const int cls = FMU_MODEL.var_class(FMU_TYPE_BOOL, vr[i]);
        if (!settable(inst, fn, FMU_TYPE_BOOL, vr[i])) return FMU_ERROR;
        if (FMU_MODEL.set_bool(inst->data, vr[i], v[i] ? 1 : 0, inst->err, sizeof(inst->err))) return fail(inst, fn);
        if (cls == FMU_VAR_PARAMETER) inst->f.outputs_valid = 0;
    }
    return FMU_OK;
}

/* The index of String value reference vr, or -1 with inst->err. */
static long string_index(fmu_instance_t *inst, unsigned vr)
{
    const int k = FMU_MODEL.n_strings && FMU_MODEL.string_index ? FMU_MODEL.string_index(vr) : -1;
    if (k < 0 || (size_t)k >= FMU_MODEL.n_strings) {
        snprintf(inst->err, sizeof(inst->err), "value reference %u is not a String variable of this FMU", vr);
        return -1;
    }
    return k;
}

int fmu_get_string(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, const char *v[])
{
    size_t i;
    if (!legal(inst, fn, FMU_CALL_GET) || !check_arrays(inst, fn, n, vr, v)) return FMU_ERROR;
    for (i = 0; i < n; i++) {
        const long k = string_index(inst, vr[i]);
        if (k < 0) return fail(inst, fn);
        v[i] = inst->strings[k];
    }
    return FMU_OK;
}

/* Length of s if it is at most FMU_MAX_STRING_BYTES bytes, else FMU_MAX_STRING_BYTES + 1 (never
 * reads past the limit, so an unterminated buffer of the host is not run through to its end). */
static size_t bounded_length(const char *s)
{
    size_t len = 0;
    while (len <= FMU_MAX_STRING_BYTES && s[len]) len++;
    return len;
}

int fmu_set_string(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, const char *const v[])
{
    size_t i;
    char buf[96];
    if (!legal(inst, fn, FMU_CALL_SET) || !check_arrays(inst, fn, n, vr, v)) return FMU_ERROR;
    for (i = 0; i < n; i++) {
        const long k = string_index(inst, vr[i]);
        const char *name;
        size_t len;
        char *text;
        if (k < 0) return fail(inst, fn);
        name = FMU_MODEL.var_name(FMU_TYPE_STRING, vr[i], buf, sizeof(buf));
        if (inst->f.fsm == FMU_S_STEP) {
            snprintf(inst->err, sizeof(inst->err),
                     "parameter %s (value reference %u) is fixed: set it before fmi%dExitInitializationMode", name,
                     vr[i], inst->fmi_version);
            return fail(inst, fn);
        }
        if (!v[i]) {
            snprintf(inst->err, sizeof(inst->err), "parameter %s (value reference %u): the value is a NULL pointer",
                     name, vr[i]);
            return fail(inst, fn);
        }
        len = bounded_length(v[i]);
        if (len > FMU_MAX_STRING_BYTES) {
            snprintf(inst->err, sizeof(inst->err),
                     "parameter %s = \"%.40s...\" is longer than the limit of %zu bytes for a String value", name, v[i],
                     FMU_MAX_STRING_BYTES);
            return fail(inst, fn);
        }
        text = copy_text(inst, v[i], len); /* the host's buffer may go away after the call */
        if (!text) {
            snprintf(inst->err, sizeof(inst->err), "out of memory for parameter %s (%zu bytes)", name, len + 1);
            return fail(inst, fn);
        }
        if (FMU_MODEL.set_string(inst->data, (size_t)k, text, inst->err, sizeof(inst->err))) {
            inst->release(inst->env, text);
            return fail(inst, fn);
        }
        inst->release(inst->env, inst->strings[k]);
        inst->strings[k] = text;
        inst->f.outputs_valid = 0;
    }
    return FMU_OK;
}

/* ---------------------------------------------------------------------------------------- */
double fmu_time(const fmu_instance_t *inst)
{ return inst->f.start_time + 1e-9 * (double)FMU_MODEL.time_ns(inst->data); }

int fmu_do_step(fmu_instance_t *inst, const char *fn, double t, double h)
{
    const double now = fmu_time(inst);
    const int64_t t_ns = FMU_MODEL.time_ns(inst->data);
    double n;
    int64_t h_ns;
    if (!legal(inst, fn, FMU_CALL_DO_STEP)) return FMU_ERROR;
    if (!isfinite(t)) {
        snprintf(inst->err, sizeof(inst->err), "communication point currentCommunicationPoint = %g is not finite", t);
        return fail(inst, fn);
    }
    if (!(h > 0.0) || !isfinite(h)) {
        snprintf(inst->err, sizeof(inst->err), "communication step size = %g s must be finite and > 0", h);
        return fail(inst, fn);
    }
    /* the master computes t = k*h from an integer k: allow only rounding differences */
    if (fabs(t - now) > 1e-9 * fmax(1.0, fabs(t))) {
        snprintf(inst->err, sizeof(inst->err),
                 "communication point currentCommunicationPoint = %.17g s does not "
                 "match the FMU's time %.17g s",
                 t, now);
        return fail(inst, fn);
    }
    n = floor(h * 1e9 + 0.5);
    if (n < 1.0 || n > 1e15) {
        snprintf(inst->err, sizeof(inst->err),
                 "communication step size = %g s is outside [1e-9, 1e6] s (the FMU "
                 "counts time in ns)",
                 h);
        return fail(inst, fn);
    }
    h_ns = (int64_t)n;
    if (t_ns > FMU_MAX_TIME_NS - h_ns) {
        snprintf(inst->err, sizeof(inst->err),
                 "a step from t = %.17g s by %g s would pass the FMU's time range "
                 "of %g s after the start time",
                 now, h, 1e-9 * (double)FMU_MAX_TIME_NS);
        return fail(inst, fn);
    }
    if (inst->stop_defined) {
        /* the end of the step in ns since the start, against the stop time with the same rounding slack */
        const double end = inst->f.start_time + 1e-9 * (double)(t_ns + h_ns);
        if (end - inst->stop_time > 1e-9 * fmax(1.0, fabs(inst->stop_time))) {
            snprintf(inst->err, sizeof(inst->err),
                     "a step from t = %.17g s by %.17g s would end at %.17g s, after "
                     "the stop time %.17g s given to %s",
                     now, h, end, inst->stop_time,
                     inst->fmi_version == 2 ? "fmi2SetupExperiment" : "fmi3EnterInitializationMode");
            return fail(inst, fn);
        }
    }
    if (FMU_MODEL.check_step(inst->data, h_ns, inst->err, sizeof(inst->err))) return fail(inst, fn);
    if (FMU_MODEL.step(inst->data, h_ns, inst->err, sizeof(inst->err))) {
        inst->f.fsm = FMU_S_ERROR; /* the data are still those of the step's start */
        return fail(inst, fn);
    }
    return FMU_OK;
}

/* ---------------------------------------------------------------------------------------- *
 * FMU states: the importer holds a handle from a process-wide counter, scrambled by an odd
 * multiplier (a bijection, so handles never repeat until the counter wraps); the instance maps
 * handles to its snapshots. A freed handle is gone from the table for good, even when the
 * allocator hands the same address to the next snapshot.
 * ---------------------------------------------------------------------------------------- */
static uintptr_t new_handle(void)
{
    uintptr_t k;
#if defined(__GNUC__) || defined(__clang__)
    static uintptr_t counter = 0;
    k = __atomic_add_fetch(&counter, 1, __ATOMIC_RELAXED);
#elif defined(_MSC_VER) && defined(_WIN64)
    static volatile __int64 counter = 0;
    k = (uintptr_t)_InterlockedIncrement64(&counter);
#elif defined(_MSC_VER)
    static volatile long counter = 0;
    k = (uintptr_t)_InterlockedIncrement(&counter);
#else
    static uintptr_t counter = 0; /* no atomics known: handles of concurrent instances may repeat */
    k = ++counter;
#endif
    return (uintptr_t)(k * (uintptr_t)0x9E3779B97F4A7C15ULL);
}

/* Bytes of a snapshot of the instance as it is now. */
static size_t snapshot_size(const fmu_instance_t *inst)
{
    size_t i, size = sizeof(fmu_frame_t) + FMU_MODEL.data_size;
    for (i = 0; i < FMU_MODEL.n_strings; i++) size += 8 + strlen(inst->strings[i]) + 1;
    return size;
}

static long find_state(const fmu_instance_t *inst, const void *state)
{
    size_t i;
    const uintptr_t h = (uintptr_t)state;
    if (!h) return -1;
    for (i = 0; i < inst->n_states; i++)
        if (inst->states[i].handle == h) return (long)i;
    return -1;
}

/* A new snapshot of the instance (*size bytes), or NULL with inst->err. */
static unsigned char *snapshot_take(fmu_instance_t *inst, size_t *size)
{
    size_t i, off;
    unsigned char *snap;
    *size = snapshot_size(inst);
    snap = (unsigned char *)inst->alloc(inst->env, *size);
    if (!snap) {
        snprintf(inst->err, sizeof(inst->err), "out of memory for an FMU state (%zu bytes)", *size);
        return NULL;
    }
    memcpy(snap, &inst->f, sizeof(fmu_frame_t));
    memcpy(snap + sizeof(fmu_frame_t), inst->data, FMU_MODEL.data_size);
    off = sizeof(fmu_frame_t) + FMU_MODEL.data_size;
    for (i = 0; i < FMU_MODEL.n_strings; i++) {
        const uint64_t len = (uint64_t)strlen(inst->strings[i]);
        memcpy(snap + off, &len, 8);
        memcpy(snap + off + 8, inst->strings[i], (size_t)len + 1);
        off += 8 + (size_t)len + 1;
    }
    return snap;
}

/* The instance as in the snapshot (one we wrote or parse_state checked), or -1 with inst->err
 * (out of memory; the instance unchanged). */
static int snapshot_restore(fmu_instance_t *inst, const unsigned char *snap)
{
    size_t i, off = sizeof(fmu_frame_t) + FMU_MODEL.data_size;
    char **texts = NULL;
    if (FMU_MODEL.n_strings) { /* copy every String first: all or nothing */
        texts = (char **)inst->alloc(inst->env, FMU_MODEL.n_strings * sizeof(char *));
        if (!texts) {
            snprintf(inst->err, sizeof(inst->err), "out of memory restoring an FMU state");
            return -1;
        }
        for (i = 0; i < FMU_MODEL.n_strings; i++) {
            uint64_t len;
            memcpy(&len, snap + off, 8);
            texts[i] = copy_text(inst, (const char *)snap + off + 8, (size_t)len);
            if (!texts[i]) {
                while (i-- > 0) inst->release(inst->env, texts[i]);
                inst->release(inst->env, texts);
                snprintf(inst->err, sizeof(inst->err), "out of memory restoring an FMU state");
                return -1;
            }
            off += 8 + (size_t)len + 1;
        }
    }
    memcpy(&inst->f, snap, sizeof(fmu_frame_t));
    memcpy(inst->data, snap + sizeof(fmu_frame_t), FMU_MODEL.data_size);
    for (i = 0; i < FMU_MODEL.n_strings; i++) {
        inst->release(inst->env, inst->strings[i]);
        inst->strings[i] = texts[i];
    }
    if (texts) inst->release(inst->env, texts);
    return 0;
}

/* Register snap (size bytes) under a new handle in *state, or FMU_ERROR with inst->err (snap
 * is then not taken: the caller frees it). */
static int new_state(fmu_instance_t *inst, void **state, unsigned char *snap, size_t size)
{
    if (inst->n_states == inst->cap_states) {
        const size_t cap = inst->cap_states ? 2 * inst->cap_states : 8;
        fmu_state_entry_t *grown = (fmu_state_entry_t *)inst->alloc(inst->env, cap * sizeof(*grown));
        if (!grown) {
            snprintf(inst->err, sizeof(inst->err), "out of memory for the FMU state table");
            return FMU_ERROR;
        }
        if (inst->n_states) memcpy(grown, inst->states, inst->n_states * sizeof(*grown));
        if (inst->states) inst->release(inst->env, inst->states);
        inst->states = grown;
        inst->cap_states = cap;
    }
    inst->states[inst->n_states].handle = new_handle();
    inst->states[inst->n_states].snapshot = snap;
    inst->states[inst->n_states].size = size;
    *state = (void *)inst->states[inst->n_states].handle;
    inst->n_states++;
    return FMU_OK;
}

/* Entry k holds snap (size bytes) from now on; its old snapshot is freed. */
static void replace_snapshot(fmu_instance_t *inst, long k, unsigned char *snap, size_t size)
{
    inst->release(inst->env, inst->states[k].snapshot);
    inst->states[k].snapshot = snap;
    inst->states[k].size = size;
}

int fmu_get_state(fmu_instance_t *inst, const char *fn, void **state)
{
    long k;
    unsigned char *snap;
    size_t size;
    int status = FMU_OK;
    if (!legal(inst, fn, FMU_CALL_GET_STATE)) return FMU_ERROR;
    if (!state) {
        snprintf(inst->err, sizeof(inst->err), "FMUstate argument is NULL");
        return fail(inst, fn);
    }
    k = find_state(inst, *state);
    if (k >= 0) { /* one of ours: overwrite it (its handle stays) */
        snap = snapshot_take(inst, &size);
        if (!snap) return fail(inst, fn);
        replace_snapshot(inst, k, snap, size);
        return FMU_OK;
    }
    if (*state) { /* not ours (an importer's uninitialised variable, a freed handle): never used */
        fmu_log(inst, FMU_LOG_WARNING, "logStatusWarning",
                "%s: *FMUstate = %p was not handed out by this "
                "instance (or was freed); it is neither read nor freed, and a new FMU state is returned",
                fn, *state);
        status = FMU_WARNING;
    }
    snap = snapshot_take(inst, &size);
    if (!snap) return fail(inst, fn);
    if (new_state(inst, state, snap, size) != FMU_OK) {
        inst->release(inst->env, snap);
        return fail(inst, fn);
    }
    return status;
}

int fmu_set_state(fmu_instance_t *inst, const char *fn, const void *state)
{
    const long k = find_state(inst, state);
    if (!legal(inst, fn, FMU_CALL_SET_STATE)) return FMU_ERROR;
    if (k < 0) {
        snprintf(inst->err, sizeof(inst->err),
                 "FMUstate %p was not handed out by this instance (or was freed); "
                 "not used",
                 state);
        return fail(inst, fn);
    }
    if (snapshot_restore(inst, (const unsigned char *)inst->states[k].snapshot)) return fail(inst, fn);
    return FMU_OK;
}

int fmu_free_state(fmu_instance_t *inst, const char *fn, void **state)
{
    long k;
    if (!state || !*state) return FMU_OK; /* freeing NULL is a no-op, as the standard says */
    k = find_state(inst, *state);
    if (k < 0) {
        snprintf(inst->err, sizeof(inst->err),
                 "FMUstate %p was not handed out by this instance (or was already "
                 "freed); not freed",
                 *state);
        return fail(inst, fn);
    }
    inst->release(inst->env, inst->states[k].snapshot);
    inst->states[k] = inst->states[--inst->n_states];
    *state = NULL;
    return FMU_OK;
}

/* Bytes of the serialised form of a snapshot of snap_size bytes. */
static size_t serialized_size(size_t snap_size) { return HEADER_SIZE + FRAME_SIZE + (snap_size - sizeof(fmu_frame_t)); }

int fmu_serialized_size(fmu_instance_t *inst, const char *fn, const void *state, size_t *size)
{
    const long k = find_state(inst, state);
    if (k < 0) {
        snprintf(inst->err, sizeof(inst->err), "FMUstate %p was not handed out by this instance (or was freed)", state);
        return fail(inst, fn);
    }
    if (!size) {
        snprintf(inst->err, sizeof(inst->err), "size is NULL");
        return fail(inst, fn);
    }
    *size = serialized_size(inst->states[k].size);
    return FMU_OK;
}

static uint64_t fnv1a(uint64_t h, const unsigned char *p, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        h ^= p[i];
        h *= 0x100000001b3ULL;
    }
    return h;
}

static uint64_t checksum(const unsigned char *buf, size_t size)
{
    const uint64_t h = fnv1a(0xcbf29ce484222325ULL, buf, 128);
    return fnv1a(h, buf + HEADER_SIZE, size - HEADER_SIZE);
}

static void put_u32(unsigned char *p, uint32_t v) { memcpy(p, &v, 4); }
static void put_u64(unsigned char *p, uint64_t v) { memcpy(p, &v, 8); }
static uint32_t get_u32(const unsigned char *p)
{
    uint32_t v;
    memcpy(&v, p, 4);
    return v;
}
static uint64_t get_u64(const unsigned char *p)
{
    uint64_t v;
    memcpy(&v, p, 8);
    return v;
}

static void put_text(unsigned char *p, size_t n, const char *s)
{
    const size_t len = strlen(s);
    memset(p, 0, n);
    memcpy(p, s, len < n - 1 ? len : n - 1);
}

int fmu_serialize(fmu_instance_t *inst, const char *fn, const void *state, unsigned char *buf, size_t size)
{
    const long k = find_state(inst, state);
    const unsigned char *snap;
    fmu_frame_t frame;
    size_t need, rest;
    if (k < 0) {
        snprintf(inst->err, sizeof(inst->err), "FMUstate %p was not handed out by this instance; not serialised",
                 state);
        return fail(inst, fn);
    }
    need = serialized_size(inst->states[k].size);
    rest = inst->states[k].size - sizeof(fmu_frame_t); /* model data and Strings */
    if (!buf || size < need) {
        snprintf(inst->err, sizeof(inst->err), "serialisation buffer size = %zu bytes is smaller than %zu", size, need);
        return fail(inst, fn);
    }
    snap = (const unsigned char *)inst->states[k].snapshot;
    memcpy(&frame, snap, sizeof(frame));
    memset(buf, 0, HEADER_SIZE + FRAME_SIZE);
    memcpy(buf, MAGIC, 8);
    put_u32(buf + 8, FORMAT_VERSION);
    put_u32(buf + 12, FMU_MODEL.layout_version);
    put_u32(buf + 16, (uint32_t)inst->fmi_version);
    put_u64(buf + 24, FRAME_SIZE + rest);
    put_text(buf + 32, 32, fmu_model_identifier(inst->fmi_version));
    put_text(buf + 64, 64, FMU_MODEL.instantiation_token);
    put_u32(buf + HEADER_SIZE, (uint32_t)frame.fsm);
    put_u32(buf + HEADER_SIZE + 4, (uint32_t)frame.outputs_valid);
    memcpy(buf + HEADER_SIZE + 8, &frame.start_time, 8);
    memcpy(buf + HEADER_SIZE + FRAME_SIZE, snap + sizeof(fmu_frame_t), rest);
    put_u64(buf + 128, checksum(buf, need));
    return FMU_OK;
}

/* The String section of a serialised state from offset off: each length, its bytes without a NUL
 * and the NUL, the last one ending the buffer. 0, or -1 with inst->err. */
static int parse_strings(fmu_instance_t *inst, const unsigned char *buf, size_t size, size_t off)
{
    size_t i;
    for (i = 0; i < FMU_MODEL.n_strings; i++) {
        uint64_t len;
        if (size - off < 8) {
            snprintf(inst->err, sizeof(inst->err), "serialised FMU state ends inside String %zu of %zu", i + 1,
                     FMU_MODEL.n_strings);
            return -1;
        }
        len = get_u64(buf + off);
        if (len > FMU_MAX_STRING_BYTES || size - off - 8 < (size_t)len + 1) {
            snprintf(inst->err, sizeof(inst->err),
                     "serialised FMU state has String %zu of length %llu bytes: over the limit of %zu or past "
                     "the end of the state",
                     i + 1, (unsigned long long)len, FMU_MAX_STRING_BYTES);
            return -1;
        }
        if (memchr(buf + off + 8, '\0', (size_t)len) != NULL || buf[off + 8 + (size_t)len] != '\0') {
            snprintf(inst->err, sizeof(inst->err),
                     "serialised FMU state has String %zu with a NUL inside or none at its end", i + 1);
            return -1;
        }
        off += 8 + (size_t)len + 1;
    }
    if (off != size) {
        snprintf(inst->err, sizeof(inst->err), "serialised FMU state has %zu bytes after its last String", size - off);
        return -1;
    }
    return 0;
}

/* Each String of a snapshot accepted by the model and agreeing with the snapshot's model data. */
static int check_strings(fmu_instance_t *inst, const unsigned char *snap)
{
    size_t i, off = sizeof(fmu_frame_t) + FMU_MODEL.data_size;
    const unsigned char *data = snap + sizeof(fmu_frame_t);
    unsigned char *scratch;
    int status = 0;
    if (!FMU_MODEL.n_strings) return 0;
    scratch = (unsigned char *)inst->alloc(inst->env, FMU_MODEL.data_size);
    if (!scratch) {
        snprintf(inst->err, sizeof(inst->err), "out of memory checking an FMU state");
        return -1;
    }
    memcpy(scratch, data, FMU_MODEL.data_size);
    for (i = 0; i < FMU_MODEL.n_strings && !status; i++) {
        uint64_t len;
        const char *text = (const char *)snap + off + 8;
        memcpy(&len, snap + off, 8);
        if (FMU_MODEL.set_string(scratch, i, text, inst->err, sizeof(inst->err))) {
            status = -1;
        } else if (memcmp(scratch, data, FMU_MODEL.data_size) != 0) {
            snprintf(inst->err, sizeof(inst->err),
                     "String parameter %zu of %zu = \"%.60s\" disagrees with the model data", i + 1,
                     FMU_MODEL.n_strings, text);
            status = -1;
        }
        off += 8 + (size_t)len + 1;
    }
    inst->release(inst->env, scratch);
    return status;
}

/* Check the header and every field; on success *out is a new snapshot (*out_size bytes). */
static int parse_state(fmu_instance_t *inst, const unsigned char *buf, size_t size, unsigned char **out,
                       size_t *out_size)
{
    char text[65];
    fmu_frame_t frame;
    const char *ident = fmu_model_identifier(inst->fmi_version);
    const size_t fixed = HEADER_SIZE + FRAME_SIZE + FMU_MODEL.data_size; /* without the Strings */
    unsigned char *snap;
    int initialized;
    if (!buf || size < fixed || (FMU_MODEL.n_strings == 0 && size != fixed)) {
        snprintf(inst->err, sizeof(inst->err),
                 "serialised FMU state size = %zu bytes, expected %s%zu (not a state of "
                 "this FMU build)",
                 size, FMU_MODEL.n_strings ? "at least " : "", fixed);
        return -1;
    }
    if (memcmp(buf, MAGIC, 8) != 0 || get_u32(buf + 8) != FORMAT_VERSION) {
        snprintf(inst->err, sizeof(inst->err),
                 "serialised FMU state is corrupt or of another format (magic or "
                 "format version %u differ, expected %u)",
                 get_u32(buf + 8), FORMAT_VERSION);
        return -1;
    }
    if (get_u64(buf + 128) != checksum(buf, size)) {
        snprintf(inst->err, sizeof(inst->err), "serialised FMU state is corrupt (checksum differs)");
        return -1;
    }
    if (get_u32(buf + 16) != (uint32_t)inst->fmi_version) {
        snprintf(inst->err, sizeof(inst->err),
                 "serialised FMU state was written by an FMI %u.0 FMU; this is the "
                 "FMI %d.0 FMU %s",
                 get_u32(buf + 16), inst->fmi_version, ident);
        return -1;
    }
    memcpy(text, buf + 32, 32);
    text[32] = '\0';
    if (memchr(buf + 32, '\0', 32) == NULL || strcmp(text, ident) != 0) {
        snprintf(inst->err, sizeof(inst->err), "serialised FMU state belongs to model %.32s, not to %s", text, ident);
        return -1;
    }
    memcpy(text, buf + 64, 64);
    text[64] = '\0';
    if (memchr(buf + 64, '\0', 64) == NULL || strcmp(text, FMU_MODEL.instantiation_token) != 0) {
        snprintf(inst->err, sizeof(inst->err),
                 "serialised FMU state has instantiation token %.64s, this build %s "
                 "(another build of the FMU)",
                 text, FMU_MODEL.instantiation_token);
        return -1;
    }
    if (get_u32(buf + 12) != FMU_MODEL.layout_version || get_u64(buf + 24) != (uint64_t)(size - HEADER_SIZE) ||
        get_u32(buf + 20) != 0) {
        snprintf(inst->err, sizeof(inst->err),
                 "serialised FMU state has data layout %u and a payload size field of %llu bytes; this build "
                 "has layout %u, and the state has %zu bytes after its header",
                 get_u32(buf + 12), (unsigned long long)get_u64(buf + 24), FMU_MODEL.layout_version,
                 (size_t)(size - HEADER_SIZE));
        return -1;
    }
    frame.fsm = (int32_t)get_u32(buf + HEADER_SIZE);
    frame.outputs_valid = (int32_t)get_u32(buf + HEADER_SIZE + 4);
    memcpy(&frame.start_time, buf + HEADER_SIZE + 8, 8);
    if (!(frame.fsm & VALID_STATES) || (frame.fsm & (frame.fsm - 1)) != 0) {
        snprintf(inst->err, sizeof(inst->err), "serialised FMU state has an invalid machine state %d", (int)frame.fsm);
        return -1;
    }
    if ((frame.outputs_valid != 0 && frame.outputs_valid != 1) ||
        ((frame.fsm == FMU_S_STEP || frame.fsm == FMU_S_TERMINATED) && !frame.outputs_valid)) {
        snprintf(inst->err, sizeof(inst->err), "serialised FMU state has outputs_valid = %d in state %s",
                 (int)frame.outputs_valid, state_name(inst, frame.fsm));
        return -1;
    }
    if (!isfinite(frame.start_time)) {
        snprintf(inst->err, sizeof(inst->err), "serialised FMU state has start time %g", frame.start_time);
        return -1;
    }
    if (parse_strings(inst, buf, size, fixed)) return -1;
    *out_size = sizeof(frame) + (size - HEADER_SIZE - FRAME_SIZE);
    snap = (unsigned char *)inst->alloc(inst->env, *out_size);
    if (!snap) {
        snprintf(inst->err, sizeof(inst->err), "out of memory for an FMU state (%zu bytes)", *out_size);
        return -1;
    }
    memcpy(snap, &frame, sizeof(frame));
    memcpy(snap + sizeof(frame), buf + HEADER_SIZE + FRAME_SIZE, size - HEADER_SIZE - FRAME_SIZE);
    initialized = frame.outputs_valid;
    if (check_strings(inst, snap) ||
        FMU_MODEL.validate(snap + sizeof(frame), initialized, inst->err, sizeof(inst->err))) {
        char why[sizeof(inst->err)];
        memcpy(why, inst->err, sizeof(why));
        snprintf(inst->err, sizeof(inst->err), "serialised FMU state refused: %.600s", why);
        inst->release(inst->env, snap);
        return -1;
    }
    *out = snap;
    return 0;
}

int fmu_deserialize(fmu_instance_t *inst, const char *fn, const unsigned char *buf, size_t size, void **state)
{
    unsigned char *snap;
    size_t snap_size;
    long k = -1;
    if (!state) {
        snprintf(inst->err, sizeof(inst->err), "FMUstate argument is NULL");
        return fail(inst, fn);
    }
    if (*state) {
        k = find_state(inst, *state);
        if (k < 0) {
            snprintf(inst->err, sizeof(inst->err), "FMUstate %p was not handed out by this instance; not overwritten",
                     *state);
            return fail(inst, fn);
        }
    }
    if (parse_state(inst, buf, size, &snap, &snap_size)) return fail(inst, fn);
    if (k >= 0) {
        replace_snapshot(inst, k, snap, snap_size);
    } else if (new_state(inst, state, snap, snap_size) != FMU_OK) {
        inst->release(inst->env, snap);
        return fail(inst, fn);
    }
    return FMU_OK;
}
