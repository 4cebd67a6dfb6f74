/*
 * Shared part of the FMI layers (see fmu_common.h): variables by value reference, FMU states.
 */
#include "fmu_common.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

void fmu_log(fmu_instance_t *inst, int level, const char *category, const char *fmt, ...)
{
    char buf[MODEL_ERR_LEN + 256];
    va_list ap;
    if (!inst || !inst->log) return;
    if (level == FMU_LOG_OK && !inst->logging_on) return;  /* keep the hot path silent */
    va_start(ap, fmt);
    vsnprintf(buf, sizeof(buf), fmt, ap);
    va_end(ap);
    inst->log(inst, level, category, buf);
}

void fmu_init_instance(fmu_instance_t *inst, const char *name)
{
    model_set_defaults(&inst->s.model);
    inst->s.fsm = 0;
    inst->s.outputs_valid = 0;
    inst->start_time = 0.0;
    snprintf(inst->name, sizeof(inst->name), "%s", name ? name : "");
    inst->err[0] = '\0';
}

/* ---------------------------------------------------------------------------------------- */
int fmu_class_real(unsigned vr)
{
    if (vr == VR_TIME) return VAR_TIME;
    if (vr >= VR_U && vr < VR_U + MODEL_N_THRUSTERS) return VAR_INPUT;
    if ((vr >= VR_ETA && vr < VR_ETA + 6) || (vr >= VR_ETA_MEAS && vr < VR_ETA_MEAS + 6) ||
        (vr >= VR_NU && vr < VR_NU + 6) || (vr >= VR_ETA_DOT && vr < VR_ETA_DOT + 6) ||
        (vr >= VR_V_CURRENT && vr < VR_V_CURRENT + 3))
        return VAR_OUTPUT;
    if (vr >= VR_REAL_PARAM && vr < VR_REAL_PARAM + MODEL_N_REAL_PARAMS) return VAR_PARAMETER;
    return VAR_UNKNOWN;
}

int fmu_class_int(unsigned vr)
{
    return (vr >= VR_INT_PARAM && vr < VR_INT_PARAM + MODEL_N_INT_PARAMS) ? VAR_PARAMETER : VAR_UNKNOWN;
}

int fmu_class_bool(unsigned vr)
{
    return (vr >= VR_BOOL_PARAM && vr < VR_BOOL_PARAM + MODEL_N_BOOL_PARAMS) ? VAR_PARAMETER : VAR_UNKNOWN;
}

int fmu_get_real(fmu_instance_t *inst, unsigned vr, double *value)
{
    const model_t *m = &inst->s.model;
    if (vr == VR_TIME) *value = model_time(m);
    else if (vr >= VR_U && vr < VR_U + MODEL_N_THRUSTERS) *value = m->u_cmd[vr - VR_U];
    else if (vr >= VR_ETA && vr < VR_ETA + 6) *value = m->dyn.x[vr - VR_ETA];
    else if (vr >= VR_ETA_MEAS && vr < VR_ETA_MEAS + 6) *value = m->eta_meas[vr - VR_ETA_MEAS];
    else if (vr >= VR_NU && vr < VR_NU + 6) *value = m->dyn.x[6 + vr - VR_NU];
    else if (vr >= VR_ETA_DOT && vr < VR_ETA_DOT + 6) *value = m->eta_dot[vr - VR_ETA_DOT];
    else if (vr >= VR_V_CURRENT && vr < VR_V_CURRENT + 3) *value = m->v_current[vr - VR_V_CURRENT];
    else if (vr >= VR_REAL_PARAM && vr < VR_REAL_PARAM + MODEL_N_REAL_PARAMS) *value = m->par.p[vr - VR_REAL_PARAM];
    else {
        snprintf(inst->err, sizeof(inst->err), "value reference %u is not a Real variable of this FMU", vr);
        return -1;
    }
    return 0;
}

int fmu_set_real(fmu_instance_t *inst, unsigned vr, double value)
{
    model_t *m = &inst->s.model;
    if (vr >= VR_U && vr < VR_U + MODEL_N_THRUSTERS) {
        if (!isfinite(value)) {
            snprintf(inst->err, sizeof(inst->err), "input u[%u] (thrust, N) = %g is not finite; value rejected",
                     vr - VR_U + 1, value);
            return -1;
        }
        m->u_cmd[vr - VR_U] = value;
        return 0;
    }
    if (vr >= VR_REAL_PARAM && vr < VR_REAL_PARAM + MODEL_N_REAL_PARAMS) {
        if (model_check_real_param((int)(vr - VR_REAL_PARAM), value, inst->err, sizeof(inst->err)))
            return -1;
        m->par.p[vr - VR_REAL_PARAM] = value;
        inst->s.outputs_valid = 0;
        return 0;
    }
    if (fmu_class_real(vr) == VAR_OUTPUT || vr == VR_TIME)
        snprintf(inst->err, sizeof(inst->err), "value reference %u is an output (or time) and cannot be set", vr);
    else
        snprintf(inst->err, sizeof(inst->err), "value reference %u is not a Real variable of this FMU", vr);
    return -1;
}

int fmu_get_int(fmu_instance_t *inst, unsigned vr, int *value)
{
    if (fmu_class_int(vr) != VAR_PARAMETER) {
        snprintf(inst->err, sizeof(inst->err), "value reference %u is not an Integer variable of this FMU", vr);
        return -1;
    }
    *value = inst->s.model.par.pi[vr - VR_INT_PARAM];
    return 0;
}

int fmu_set_int(fmu_instance_t *inst, unsigned vr, int value)
{
    if (fmu_class_int(vr) != VAR_PARAMETER) {
        snprintf(inst->err, sizeof(inst->err), "value reference %u is not an Integer variable of this FMU", vr);
        return -1;
    }
    inst->s.model.par.pi[vr - VR_INT_PARAM] = value;
    inst->s.outputs_valid = 0;
    return 0;
}

int fmu_get_bool(fmu_instance_t *inst, unsigned vr, int *value)
{
    if (fmu_class_bool(vr) != VAR_PARAMETER) {
        snprintf(inst->err, sizeof(inst->err), "value reference %u is not a Boolean variable of this FMU", vr);
        return -1;
    }
    *value = inst->s.model.par.pb[vr - VR_BOOL_PARAM];
    return 0;
}

int fmu_set_bool(fmu_instance_t *inst, unsigned vr, int value)
{
    if (fmu_class_bool(vr) != VAR_PARAMETER) {
        snprintf(inst->err, sizeof(inst->err), "value reference %u is not a Boolean variable of this FMU", vr);
        return -1;
    }
    inst->s.model.par.pb[vr - VR_BOOL_PARAM] = value ? 1 : 0;
    inst->s.outputs_valid = 0;
    return 0;
}

/* ---------------------------------------------------------------------------------------- */
int fmu_check_step(fmu_instance_t *inst, double t, double h, int64_t *h_ns)
{
    const double now = model_time(&inst->s.model);
    double n;
    if (!isfinite(t)) {
        snprintf(inst->err, sizeof(inst->err), "communication point currentCommunicationPoint = %g is not finite", t);
        return -1;
    }
    if (!(h > 0.0) || !isfinite(h)) {
        snprintf(inst->err, sizeof(inst->err), "communication step size = %g s must be finite and > 0", h);
        return -1;
    }
    /* the master computes t = k*h from an integer k: allow only rounding differences */
    if (fabs(t - now) > 1e-9 * fmax(1.0, fabs(t))) {
        snprintf(inst->err, sizeof(inst->err),
                 "communication point currentCommunicationPoint = %.17g s does not match the FMU's "
                 "time %.17g s", t, now);
        return -1;
    }
    n = floor(h * 1e9 + 0.5);
    if (n < 1.0 || n > 1e15) {
        snprintf(inst->err, sizeof(inst->err),
                 "communication step size = %g s is outside [1e-9, 1e6] s (the FMU counts time in ns)", h);
        return -1;
    }
    *h_ns = (int64_t)n;
    return 0;
}

/* ---------------------------------------------------------------------------------------- */
static int owned_index(const fmu_instance_t *inst, const void *state)
{
    size_t i;
    for (i = 0; i < inst->n_owned; i++)
        if (inst->owned[i] == state) return (int)i;
    return -1;
}

static int register_state(fmu_instance_t *inst, void *state)
{
    if (inst->n_owned == inst->cap_owned) {
        const size_t cap = inst->cap_owned ? 2 * inst->cap_owned : 8;
        void **grown = (void **)inst->alloc(inst->env, cap * sizeof(void *));
        if (!grown) return -1;
        if (inst->n_owned) memcpy(grown, inst->owned, inst->n_owned * sizeof(void *));
        if (inst->owned) inst->release(inst->env, inst->owned);
        inst->owned = grown;
        inst->cap_owned = cap;
    }
    inst->owned[inst->n_owned++] = state;
    return 0;
}

int fmu_get_state(fmu_instance_t *inst, void **state)
{
    fmu_snapshot_t *snap;
    if (!state) {
        snprintf(inst->err, sizeof(inst->err), "FMUstate argument is NULL");
        return -1;
    }
    if (*state) {
        if (owned_index(inst, *state) < 0) {
            snprintf(inst->err, sizeof(inst->err),
                     "FMUstate %p was not handed out by this instance (or was freed); not used", *state);
            return -1;
        }
        memcpy(*state, &inst->s, sizeof(inst->s));
        return 0;
    }
    snap = (fmu_snapshot_t *)inst->alloc(inst->env, sizeof(*snap));
    if (!snap) {
        snprintf(inst->err, sizeof(inst->err), "out of memory for an FMU state (%zu bytes)", sizeof(*snap));
        return -1;
    }
    memcpy(snap, &inst->s, sizeof(*snap));
    if (register_state(inst, snap)) {
        inst->release(inst->env, snap);
        snprintf(inst->err, sizeof(inst->err), "out of memory for the FMU state registry");
        return -1;
    }
    *state = snap;
    return 0;
}

int fmu_set_state(fmu_instance_t *inst, const void *state)
{
    if (!state || owned_index(inst, state) < 0) {
        snprintf(inst->err, sizeof(inst->err),
                 "FMUstate %p was not handed out by this instance (or was freed); not used", state);
        return -1;
    }
    memcpy(&inst->s, state, sizeof(inst->s));
    return 0;
}

int fmu_free_state(fmu_instance_t *inst, void **state)
{
    int k;
    if (!state || !*state) return 0;  /* freeing NULL is a no-op, as the standard says */
    k = owned_index(inst, *state);
    if (k < 0) {
        snprintf(inst->err, sizeof(inst->err),
                 "FMUstate %p was not handed out by this instance (or was already freed); not freed", *state);
        return -1;
    }
    inst->release(inst->env, *state);
    inst->owned[k] = inst->owned[--inst->n_owned];
    *state = NULL;
    return 0;
}

void fmu_free_all_states(fmu_instance_t *inst)
{
    size_t i;
    for (i = 0; i < inst->n_owned; i++) inst->release(inst->env, inst->owned[i]);
    if (inst->owned) inst->release(inst->env, inst->owned);
    inst->owned = NULL;
    inst->n_owned = inst->cap_owned = 0;
}

/* Serialised layout: 8-byte magic, uint64 payload size, uint64 FNV-1a of the payload, payload. */
static const unsigned char MAGIC[8] = {'R', 'E', 'X', 'R', 'O', 'V', 'S', '1'};
#define HEADER_SIZE 24

static uint64_t fnv1a(const unsigned char *p, size_t n)
{
    uint64_t h = 0xcbf29ce484222325ULL;
    size_t i;
    for (i = 0; i < n; i++) {
        h ^= p[i];
        h *= 0x100000001b3ULL;
    }
    return h;
}

size_t fmu_serialized_size(void) { return HEADER_SIZE + sizeof(fmu_snapshot_t); }

int fmu_serialize(fmu_instance_t *inst, const void *state, unsigned char *buf, size_t size)
{
    uint64_t n = sizeof(fmu_snapshot_t), h;
    if (!state || owned_index(inst, state) < 0) {
        snprintf(inst->err, sizeof(inst->err), "FMUstate %p was not handed out by this instance; not serialised", state);
        return -1;
    }
    if (!buf || size < fmu_serialized_size()) {
        snprintf(inst->err, sizeof(inst->err), "serialisation buffer size = %zu bytes is smaller than %zu",
                 size, fmu_serialized_size());
        return -1;
    }
    h = fnv1a((const unsigned char *)state, sizeof(fmu_snapshot_t));
    memcpy(buf, MAGIC, 8);
    memcpy(buf + 8, &n, 8);
    memcpy(buf + 16, &h, 8);
    memcpy(buf + HEADER_SIZE, state, sizeof(fmu_snapshot_t));
    return 0;
}

int fmu_deserialize(fmu_instance_t *inst, const unsigned char *buf, size_t size, void **state,
                    int (*valid_fsm)(int fsm))
{
    uint64_t n, h;
    fmu_snapshot_t snap;
    if (!buf || !state || size != fmu_serialized_size()) {
        snprintf(inst->err, sizeof(inst->err), "serialised FMU state size = %zu bytes, expected %zu (not a state of this FMU build)",
                 size, fmu_serialized_size());
        return -1;
    }
    memcpy(&n, buf + 8, 8);
    memcpy(&h, buf + 16, 8);
    if (memcmp(buf, MAGIC, 8) != 0 || n != sizeof(fmu_snapshot_t) ||
        h != fnv1a(buf + HEADER_SIZE, sizeof(fmu_snapshot_t))) {
        snprintf(inst->err, sizeof(inst->err), "serialised FMU state is corrupt (magic, size or checksum differ)");
        return -1;
    }
    memcpy(&snap, buf + HEADER_SIZE, sizeof(snap));
    if (!valid_fsm(snap.fsm)) {
        snprintf(inst->err, sizeof(inst->err), "serialised FMU state has an invalid machine state %d", snap.fsm);
        return -1;
    }
    if (*state && owned_index(inst, *state) < 0) {
        snprintf(inst->err, sizeof(inst->err), "FMUstate %p was not handed out by this instance; not overwritten", *state);
        return -1;
    }
    if (!*state) {
        void *fresh = NULL;
        if (fmu_get_state(inst, &fresh)) return -1;
        *state = fresh;
    }
    memcpy(*state, &snap, sizeof(snap));
    return 0;
}
