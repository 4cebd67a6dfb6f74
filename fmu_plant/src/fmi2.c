/*
 * FMI 2.0 co-simulation layer over the RexROV model core.
 *
 * State machine (FMI 2.0 standard, section 4.2.4):
 *   instantiated --EnterInitializationMode--> initializationMode --ExitInitializationMode-->
 *   stepComplete --DoStep--> stepComplete | error;  Terminate --> terminated;
 *   Reset (from any state but fatal) --> instantiated;  FreeInstance from any state.
 * A call made in a state where it is not allowed returns fmi2Error and changes nothing.
 * A rejected value (NaN thrust, negative mass, ...) returns fmi2Error and is not stored.
 * A failed step (pitch singularity, non-finite state) leaves the state at the start of the
 * step and moves to the error state: fmi2SetFMUstate or fmi2Reset recover from it.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_common.h"

enum {
    S_INSTANTIATED = 1 << 0,
    S_INIT = 1 << 1,
    S_STEP_COMPLETE = 1 << 2,
    S_TERMINATED = 1 << 3,
    S_ERROR = 1 << 4,
    S_FATAL = 1 << 5
};

static const char *state_name(int s)
{
    switch (s) {
    case S_INSTANTIATED: return "instantiated";
    case S_INIT: return "initializationMode";
    case S_STEP_COMPLETE: return "stepComplete";
    case S_TERMINATED: return "terminated";
    case S_ERROR: return "error";
    default: return "fatal";
    }
}

static int valid_fsm(int s)
{
    return s == S_INSTANTIATED || s == S_INIT || s == S_STEP_COMPLETE || s == S_TERMINATED || s == S_ERROR;
}

typedef struct {
    fmu_instance_t base;   /* first member: the fmi2Component points at it */
    fmi2CallbackFunctions cb;
} fmi2_instance_t;

static void log_fmi2(fmu_instance_t *inst, int level, const char *category, const char *message)
{
    fmi2_instance_t *c = (fmi2_instance_t *)inst;
    if (c->cb.logger)
        c->cb.logger(c->cb.componentEnvironment, inst->name,
                     level == FMU_LOG_ERROR ? fmi2Error : level == FMU_LOG_WARNING ? fmi2Warning : fmi2OK,
                     category, "%s", message);
}

static void *alloc2(void *env, size_t size)
{
    fmi2_instance_t *c = (fmi2_instance_t *)env;
    return c->cb.allocateMemory(1, size);
}

static void free2(void *env, void *ptr)
{
    fmi2_instance_t *c = (fmi2_instance_t *)env;
    c->cb.freeMemory(ptr);
}

/* The call is legal in `allowed` states? Else log and return 0. */
static int legal(fmi2_instance_t *c, const char *fn, int allowed)
{
    if (c->base.s.fsm & allowed) return 1;
    fmu_log(&c->base, FMU_LOG_ERROR, "logStatusError", "%s: illegal call in state %s", fn,
            state_name(c->base.s.fsm));
    return 0;
}

static fmi2Status error(fmi2_instance_t *c, const char *fn)
{
    fmu_log(&c->base, FMU_LOG_ERROR, "logStatusError", "%s: %s", fn, c->base.err);
    return fmi2Error;
}

#define CHECK_COMPONENT(c)  do { if (!(c)) return fmi2Error; } while (0)

/* ---------------------------------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    size_t i;
    CHECK_COMPONENT(c);
    for (i = 0; i < nCategories; i++) {
        const char *cat = categories ? categories[i] : NULL;
        if (!cat || (strcmp(cat, "logStatusError") && strcmp(cat, "logStatusWarning") && strcmp(cat, "logEvents"))) {
            fmu_log(&c->base, FMU_LOG_ERROR, "logStatusError",
                    "fmi2SetDebugLogging: categories[%zu] = \"%s\" is not a log category of this FMU "
                    "(logStatusError, logStatusWarning, logEvents)", i, cat ? cat : "(null)");
            return fmi2Error;
        }
    }
    c->base.logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    fmi2_instance_t *c;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "", fmi2Error,
                              "logStatusError", "fmi2Instantiate: allocateMemory and freeMemory callbacks are required");
        return NULL;
    }
#define INST_ERROR(...) do { if (functions->logger) functions->logger(functions->componentEnvironment, \
        instanceName ? instanceName : "", fmi2Error, "logStatusError", __VA_ARGS__); return NULL; } while (0)
    if (!instanceName || !instanceName[0]) INST_ERROR("fmi2Instantiate: instanceName is missing or empty");
    if (fmuType != fmi2CoSimulation)
        INST_ERROR("fmi2Instantiate: fmuType = %d: this FMU supports co-simulation (fmi2CoSimulation = 1) only", (int)fmuType);
    if (!fmuGUID || strcmp(fmuGUID, MODEL_INSTANTIATION_TOKEN))
        INST_ERROR("fmi2Instantiate: fmuGUID = %s does not match this binary's %s (model description and "
                   "binary are from different builds)", fmuGUID ? fmuGUID : "(null)", MODEL_INSTANTIATION_TOKEN);
#undef INST_ERROR
    c = (fmi2_instance_t *)functions->allocateMemory(1, sizeof(*c));
    if (!c) return NULL;
    memset(c, 0, sizeof(*c));
    c->cb = *functions;
    c->base.log = log_fmi2;
    c->base.alloc = alloc2;
    c->base.release = free2;
    c->base.env = c;
    c->base.logging_on = loggingOn ? 1 : 0;
    fmu_init_instance(&c->base, instanceName);
    c->base.s.fsm = S_INSTANTIATED;
    fmu_log(&c->base, FMU_LOG_OK, "logEvents", "fmi2Instantiate: instance %s created", instanceName);
    return c;
}

void fmi2FreeInstance(fmi2Component comp)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    fmi2CallbackFreeMemory release;
    if (!c) return;
    fmu_free_all_states(&c->base);
    release = c->cb.freeMemory;
    release(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    (void)toleranceDefined; (void)tolerance;
    CHECK_COMPONENT(c);
    if (!legal(c, "fmi2SetupExperiment", S_INSTANTIATED)) return fmi2Error;
    if (!isfinite(startTime)) {
        snprintf(c->base.err, sizeof(c->base.err), "startTime = %g is not finite", startTime);
        return error(c, "fmi2SetupExperiment");
    }
    if (stopTimeDefined && !(stopTime >= startTime)) {
        snprintf(c->base.err, sizeof(c->base.err), "stopTime = %g is before startTime = %g", stopTime, startTime);
        return error(c, "fmi2SetupExperiment");
    }
    c->base.start_time = startTime;
    c->base.s.model.t_start = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    CHECK_COMPONENT(c);
    if (!legal(c, "fmi2EnterInitializationMode", S_INSTANTIATED)) return fmi2Error;
    c->base.s.fsm = S_INIT;
    c->base.s.outputs_valid = 0;
    return fmi2OK;
}

/* Initial state and outputs from the parameters; in initialisation mode on demand. */
static fmi2Status initialize(fmi2_instance_t *c, const char *fn)
{
    if (model_initialize(&c->base.s.model, c->base.start_time, c->base.err, sizeof(c->base.err))) {
        c->base.s.fsm = S_ERROR;
        return error(c, fn);
    }
    c->base.s.outputs_valid = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    CHECK_COMPONENT(c);
    if (!legal(c, "fmi2ExitInitializationMode", S_INIT)) return fmi2Error;
    if (initialize(c, "fmi2ExitInitializationMode") != fmi2OK) return fmi2Error;
    c->base.s.fsm = S_STEP_COMPLETE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    CHECK_COMPONENT(c);
    if (!legal(c, "fmi2Terminate", S_STEP_COMPLETE | S_ERROR)) return fmi2Error;
    c->base.s.fsm = S_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    CHECK_COMPONENT(c);
    if (!legal(c, "fmi2Reset", ~S_FATAL)) return fmi2Error;
    fmu_init_instance(&c->base, c->base.name);   /* handed-out FMU states stay valid */
    c->base.s.fsm = S_INSTANTIATED;
    return fmi2OK;
}

/* ---------------------------------------------------------------------------------------- */
#define GET_STATES (S_INSTANTIATED | S_INIT | S_STEP_COMPLETE | S_TERMINATED | S_ERROR)

static int check_arrays(fmi2_instance_t *c, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                        const void *value)
{
    if (nvr > 0 && (!vr || !value)) {
        fmu_log(&c->base, FMU_LOG_ERROR, "logStatusError", "%s: vr or value is NULL with nvr = %zu", fn, nvr);
        return 0;
    }
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    size_t i;
    CHECK_COMPONENT(c);
    if (!legal(c, "fmi2GetReal", GET_STATES) || !check_arrays(c, "fmi2GetReal", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const int cls = fmu_class_real(vr[i]);
        if (cls == VAR_OUTPUT || cls == VAR_TIME) {
            if (c->base.s.fsm == S_INSTANTIATED) {
                snprintf(c->base.err, sizeof(c->base.err), "output (value reference %u) is not available before "
                         "fmi2EnterInitializationMode", vr[i]);
                return error(c, "fmi2GetReal");
            }
            if (c->base.s.fsm == S_INIT && !c->base.s.outputs_valid &&
                initialize(c, "fmi2GetReal") != fmi2OK)
                return fmi2Error;
        }
        if (cls == VAR_TIME || fmu_get_real(&c->base, vr[i], &value[i])) {
            if (cls == VAR_TIME)
                snprintf(c->base.err, sizeof(c->base.err), "value reference %u is not a Real variable of this FMU", vr[i]);
            return error(c, "fmi2GetReal");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    size_t i;
    CHECK_COMPONENT(c);
    if (!legal(c, "fmi2GetInteger", GET_STATES) || !check_arrays(c, "fmi2GetInteger", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        int v;
        if (fmu_get_int(&c->base, vr[i], &v)) return error(c, "fmi2GetInteger");
        value[i] = v;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    size_t i;
    CHECK_COMPONENT(c);
    if (!legal(c, "fmi2GetBoolean", GET_STATES) || !check_arrays(c, "fmi2GetBoolean", vr, nvr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        int v;
        if (fmu_get_bool(&c->base, vr[i], &v)) return error(c, "fmi2GetBoolean");
        value[i] = v ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    CHECK_COMPONENT(c);
    (void)value;
    if (!legal(c, "fmi2GetString", GET_STATES)) return fmi2Error;
    if (nvr > 0) {
        snprintf(c->base.err, sizeof(c->base.err), "value reference %u: this FMU has no String variables", vr ? vr[0] : 0u);
        return error(c, "fmi2GetString");
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    size_t i;
    CHECK_COMPONENT(c);
    if (!legal(c, "fmi2SetReal", S_INSTANTIATED | S_INIT | S_STEP_COMPLETE) ||
        !check_arrays(c, "fmi2SetReal", vr, nvr, value))
        return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (c->base.s.fsm == S_STEP_COMPLETE && fmu_class_real(vr[i]) == VAR_PARAMETER) {
            snprintf(c->base.err, sizeof(c->base.err), "parameter %s (value reference %u) is fixed: set it before "
                     "fmi2ExitInitializationMode", MODEL_REAL_PARAM_NAMES[vr[i] - VR_REAL_PARAM], vr[i]);
            return error(c, "fmi2SetReal");
        }
        if (fmu_set_real(&c->base, vr[i], value[i])) return error(c, "fmi2SetReal");
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    size_t i;
    CHECK_COMPONENT(c);
    if (!legal(c, "fmi2SetInteger", S_INSTANTIATED | S_INIT) || !check_arrays(c, "fmi2SetInteger", vr, nvr, value))
        return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (fmu_set_int(&c->base, vr[i], value[i])) return error(c, "fmi2SetInteger");
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    size_t i;
    CHECK_COMPONENT(c);
    if (!legal(c, "fmi2SetBoolean", S_INSTANTIATED | S_INIT) || !check_arrays(c, "fmi2SetBoolean", vr, nvr, value))
        return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (fmu_set_bool(&c->base, vr[i], value[i])) return error(c, "fmi2SetBoolean");
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    CHECK_COMPONENT(c);
    (void)value;
    if (!legal(c, "fmi2SetString", S_INSTANTIATED | S_INIT | S_STEP_COMPLETE)) return fmi2Error;
    if (nvr > 0) {
        snprintf(c->base.err, sizeof(c->base.err), "value reference %u: this FMU has no String variables", vr ? vr[0] : 0u);
        return error(c, "fmi2SetString");
    }
    return fmi2OK;
}

/* ---------------------------------------------------------------------------------------- */
#define STATE_STATES (S_INSTANTIATED | S_INIT | S_STEP_COMPLETE | S_TERMINATED | S_ERROR)

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    CHECK_COMPONENT(c);
    if (!legal(c, "fmi2GetFMUstate", STATE_STATES & ~S_ERROR)) return fmi2Error;
    if (fmu_get_state(&c->base, (void **)FMUstate)) return error(c, "fmi2GetFMUstate");
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    CHECK_COMPONENT(c);
    if (!legal(c, "fmi2SetFMUstate", STATE_STATES)) return fmi2Error;
    if (fmu_set_state(&c->base, FMUstate)) return error(c, "fmi2SetFMUstate");
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    CHECK_COMPONENT(c);
    if (fmu_free_state(&c->base, (void **)FMUstate)) return error(c, "fmi2FreeFMUstate");
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    CHECK_COMPONENT(c);
    (void)FMUstate;
    if (!size) {
        snprintf(c->base.err, sizeof(c->base.err), "size is NULL");
        return error(c, "fmi2SerializedFMUstateSize");
    }
    *size = fmu_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    CHECK_COMPONENT(c);
    if (fmu_serialize(&c->base, FMUstate, (unsigned char *)serializedState, size)) return error(c, "fmi2SerializeFMUstate");
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    CHECK_COMPONENT(c);
    if (!FMUstate) {
        snprintf(c->base.err, sizeof(c->base.err), "FMUstate argument is NULL");
        return error(c, "fmi2DeSerializeFMUstate");
    }
    if (fmu_deserialize(&c->base, (const unsigned char *)serializedState, size, (void **)FMUstate, valid_fsm))
        return error(c, "fmi2DeSerializeFMUstate");
    return fmi2OK;
}

/* ---------------------------------------------------------------------------------------- */
static fmi2Status unsupported(fmi2Component comp, const char *fn)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    CHECK_COMPONENT(c);
    fmu_log(&c->base, FMU_LOG_ERROR, "logStatusError", "%s: not supported by this FMU", fn);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives (canInterpolateInputs = false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder = 0)");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    int64_t h_ns;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_COMPONENT(c);
    if (!legal(c, "fmi2DoStep", S_STEP_COMPLETE)) return fmi2Error;
    if (fmu_check_step(&c->base, currentCommunicationPoint, communicationStepSize, &h_ns))
        return error(c, "fmi2DoStep");
    if (model_step(&c->base.s.model, h_ns, c->base.err, sizeof(c->base.err))) {
        c->base.s.fsm = S_ERROR;  /* the state is still that of the step's start */
        return error(c, "fmi2DoStep");
    }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep (doStep is synchronous)"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return unsupported(c, "fmi2GetStatus (doStep is synchronous)");
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    CHECK_COMPONENT(c);
    if (s == fmi2LastSuccessfulTime && value) {
        *value = model_time(&c->base.s.model);
        return fmi2OK;
    }
    return unsupported(comp, "fmi2GetRealStatus (only fmi2LastSuccessfulTime)");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value)
{
    fmi2_instance_t *c = (fmi2_instance_t *)comp;
    CHECK_COMPONENT(c);
    if (s == fmi2Terminated && value) {
        *value = fmi2False;  /* the plant never asks to stop */
        return fmi2OK;
    }
    return unsupported(comp, "fmi2GetBooleanStatus (only fmi2Terminated)");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}
