/*
 * FMI 3.0 co-simulation layer over the RexROV model core (model identifier RexROV_fmi3).
 *
 * State machine (FMI 3.0 standard, section 4.2, without event mode or configuration mode):
 *   instantiated --EnterInitializationMode--> initializationMode --ExitInitializationMode-->
 *   stepMode --DoStep--> stepMode | error;  Terminate --> terminated;
 *   Reset (from any state but fatal) --> instantiated;  FreeInstance from any state.
 * Illegal calls return fmi3Error and change nothing; rejected values are not stored; a failed
 * step keeps the state of the step's start and moves to the error state (fmi3SetFMUState or
 * fmi3Reset recover). Same variables and value references as the FMI 2.0 build, plus time = 0.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <stdlib.h>

#include "fmi3Functions.h"
#include "fmu_common.h"

enum {
    S_INSTANTIATED = 1 << 0,
    S_INIT = 1 << 1,
    S_STEP_MODE = 1 << 2,
    S_TERMINATED = 1 << 3,
    S_ERROR = 1 << 4,
    S_FATAL = 1 << 5
};

static const char *state_name(int s)
{
    switch (s) {
    case S_INSTANTIATED: return "instantiated";
    case S_INIT: return "initializationMode";
    case S_STEP_MODE: return "stepMode";
    case S_TERMINATED: return "terminated";
    case S_ERROR: return "error";
    default: return "fatal";
    }
}

static int valid_fsm(int s)
{
    return s == S_INSTANTIATED || s == S_INIT || s == S_STEP_MODE || s == S_TERMINATED || s == S_ERROR;
}

typedef struct {
    fmu_instance_t base;   /* first member */
    fmi3LogMessageCallback log_message;
} fmi3_instance_t;

static void log_fmi3(fmu_instance_t *inst, int level, const char *category, const char *message)
{
    fmi3_instance_t *c = (fmi3_instance_t *)inst;
    if (c->log_message)
        c->log_message(inst->importer_env,
                       level == FMU_LOG_ERROR ? fmi3Error : level == FMU_LOG_WARNING ? fmi3Warning : fmi3OK,
                       category, message);
}

/* FMI 3.0 has no memory callbacks: the FMU uses the C heap. */
static void *alloc3(void *env, size_t size) { (void)env; return calloc(1, size); }
static void free3(void *env, void *ptr) { (void)env; free(ptr); }

static int legal(fmi3_instance_t *c, const char *fn, int allowed)
{
    if (c->base.s.fsm & allowed) return 1;
    fmu_log(&c->base, FMU_LOG_ERROR, "logStatusError", "%s: illegal call in state %s", fn,
            state_name(c->base.s.fsm));
    return 0;
}

static fmi3Status error(fmi3_instance_t *c, const char *fn)
{
    fmu_log(&c->base, FMU_LOG_ERROR, "logStatusError", "%s: %s", fn, c->base.err);
    return fmi3Error;
}

#define CHECK_INSTANCE(c)  do { if (!(c)) return fmi3Error; } while (0)
#define GET_STATES (S_INSTANTIATED | S_INIT | S_STEP_MODE | S_TERMINATED | S_ERROR)

static fmi3Status unsupported(fmi3Instance instance, const char *fn)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    CHECK_INSTANCE(c);
    fmu_log(&c->base, FMU_LOG_ERROR, "logStatusError", "%s: not supported by this FMU", fn);
    return fmi3Error;
}

/* ---------------------------------------------------------------------------------------- */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    size_t i;
    CHECK_INSTANCE(c);
    for (i = 0; i < nCategories; i++) {
        const char *cat = categories ? categories[i] : NULL;
        if (!cat || (strcmp(cat, "logStatusError") && strcmp(cat, "logStatusWarning") && strcmp(cat, "logEvents"))) {
            fmu_log(&c->base, FMU_LOG_ERROR, "logStatusError",
                    "fmi3SetDebugLogging: categories[%zu] = \"%s\" is not a log category of this FMU", i,
                    cat ? cat : "(null)");
            return fmi3Error;
        }
    }
    c->base.logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: this FMU supports co-simulation only");
    (void)instanceName;
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU supports co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    fmi3_instance_t *c;
    char msg[400];
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    msg[0] = '\0';
    if (!instanceName || !instanceName[0])
        snprintf(msg, sizeof(msg), "fmi3InstantiateCoSimulation: instanceName is missing or empty");
    else if (!instantiationToken || strcmp(instantiationToken, MODEL_INSTANTIATION_TOKEN))
        snprintf(msg, sizeof(msg), "fmi3InstantiateCoSimulation: instantiationToken = %s does not match this "
                 "binary's %s", instantiationToken ? instantiationToken : "(null)", MODEL_INSTANTIATION_TOKEN);
    else if (eventModeUsed)
        snprintf(msg, sizeof(msg), "fmi3InstantiateCoSimulation: eventModeUsed = true, but this FMU has no event mode");
    if (msg[0]) {
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", msg);
        return NULL;
    }
    c = (fmi3_instance_t *)calloc(1, sizeof(*c));
    if (!c) return NULL;
    c->log_message = logMessage;
    c->base.log = log_fmi3;
    c->base.alloc = alloc3;
    c->base.release = free3;
    c->base.env = c;
    c->base.importer_env = instanceEnvironment;
    c->base.logging_on = loggingOn ? 1 : 0;
    fmu_init_instance(&c->base, instanceName);
    c->base.s.fsm = S_INSTANTIATED;
    return c;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    if (!c) return;
    fmu_free_all_states(&c->base);
    free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    (void)toleranceDefined; (void)tolerance;
    CHECK_INSTANCE(c);
    if (!legal(c, "fmi3EnterInitializationMode", S_INSTANTIATED)) return fmi3Error;
    if (!isfinite(startTime)) {
        snprintf(c->base.err, sizeof(c->base.err), "startTime = %g is not finite", startTime);
        return error(c, "fmi3EnterInitializationMode");
    }
    if (stopTimeDefined && !(stopTime >= startTime)) {
        snprintf(c->base.err, sizeof(c->base.err), "stopTime = %g is before startTime = %g", stopTime, startTime);
        return error(c, "fmi3EnterInitializationMode");
    }
    c->base.start_time = startTime;
    c->base.s.model.t_start = startTime;
    c->base.s.fsm = S_INIT;
    c->base.s.outputs_valid = 0;
    return fmi3OK;
}

static fmi3Status initialize(fmi3_instance_t *c, const char *fn)
{
    if (model_initialize(&c->base.s.model, c->base.start_time, c->base.err, sizeof(c->base.err))) {
        c->base.s.fsm = S_ERROR;
        return error(c, fn);
    }
    c->base.s.outputs_valid = 1;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    CHECK_INSTANCE(c);
    if (!legal(c, "fmi3ExitInitializationMode", S_INIT)) return fmi3Error;
    if (initialize(c, "fmi3ExitInitializationMode") != fmi3OK) return fmi3Error;
    c->base.s.fsm = S_STEP_MODE;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    CHECK_INSTANCE(c);
    if (!legal(c, "fmi3EnterStepMode", S_STEP_MODE)) return fmi3Error;  /* no event mode: already there */
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    CHECK_INSTANCE(c);
    if (!legal(c, "fmi3Terminate", S_STEP_MODE | S_ERROR)) return fmi3Error;
    c->base.s.fsm = S_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    CHECK_INSTANCE(c);
    if (!legal(c, "fmi3Reset", ~S_FATAL)) return fmi3Error;
    fmu_init_instance(&c->base, c->base.name);
    c->base.s.fsm = S_INSTANTIATED;
    return fmi3OK;
}

/* ---------------------------------------------------------------------------------------- */
static int check_arrays(fmi3_instance_t *c, const char *fn, const fmi3ValueReference vr[], size_t nvr,
                        const void *values, size_t nValues)
{
    if (nvr > 0 && (!vr || !values)) {
        fmu_log(&c->base, FMU_LOG_ERROR, "logStatusError", "%s: valueReferences or values is NULL with "
                "nValueReferences = %zu", fn, nvr);
        return 0;
    }
    if (nValues != nvr) {  /* every variable is a scalar */
        fmu_log(&c->base, FMU_LOG_ERROR, "logStatusError", "%s: nValues = %zu differs from "
                "nValueReferences = %zu (all variables are scalars)", fn, nValues, nvr);
        return 0;
    }
    return 1;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    size_t i;
    CHECK_INSTANCE(c);
    if (!legal(c, "fmi3GetFloat64", GET_STATES) || !check_arrays(c, "fmi3GetFloat64", vr, nvr, values, nValues))
        return fmi3Error;
    for (i = 0; i < nvr; i++) {
        const int cls = fmu_class_real(vr[i]);
        if (cls == VAR_OUTPUT && c->base.s.fsm == S_INSTANTIATED) {
            snprintf(c->base.err, sizeof(c->base.err), "output (value reference %u) is not available before "
                     "fmi3EnterInitializationMode", vr[i]);
            return error(c, "fmi3GetFloat64");
        }
        if (cls == VAR_OUTPUT && c->base.s.fsm == S_INIT && !c->base.s.outputs_valid &&
            initialize(c, "fmi3GetFloat64") != fmi3OK)
            return fmi3Error;
        if (fmu_get_real(&c->base, vr[i], &values[i])) return error(c, "fmi3GetFloat64");
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    size_t i;
    CHECK_INSTANCE(c);
    if (!legal(c, "fmi3SetFloat64", S_INSTANTIATED | S_INIT | S_STEP_MODE) ||
        !check_arrays(c, "fmi3SetFloat64", vr, nvr, values, nValues))
        return fmi3Error;
    for (i = 0; i < nvr; i++) {
        if (c->base.s.fsm == S_STEP_MODE && fmu_class_real(vr[i]) == VAR_PARAMETER) {
            snprintf(c->base.err, sizeof(c->base.err), "parameter %s (value reference %u) is fixed: set it before "
                     "fmi3ExitInitializationMode", MODEL_REAL_PARAM_NAMES[vr[i] - VR_REAL_PARAM], vr[i]);
            return error(c, "fmi3SetFloat64");
        }
        if (fmu_set_real(&c->base, vr[i], values[i])) return error(c, "fmi3SetFloat64");
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    size_t i;
    CHECK_INSTANCE(c);
    if (!legal(c, "fmi3GetInt32", GET_STATES) || !check_arrays(c, "fmi3GetInt32", vr, nvr, values, nValues))
        return fmi3Error;
    for (i = 0; i < nvr; i++) {
        int v;
        if (fmu_get_int(&c->base, vr[i], &v)) return error(c, "fmi3GetInt32");
        values[i] = v;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    size_t i;
    CHECK_INSTANCE(c);
    if (!legal(c, "fmi3SetInt32", S_INSTANTIATED | S_INIT) || !check_arrays(c, "fmi3SetInt32", vr, nvr, values, nValues))
        return fmi3Error;
    for (i = 0; i < nvr; i++)
        if (fmu_set_int(&c->base, vr[i], values[i])) return error(c, "fmi3SetInt32");
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    size_t i;
    CHECK_INSTANCE(c);
    if (!legal(c, "fmi3GetBoolean", GET_STATES) || !check_arrays(c, "fmi3GetBoolean", vr, nvr, values, nValues))
        return fmi3Error;
    for (i = 0; i < nvr; i++) {
        int v;
        if (fmu_get_bool(&c->base, vr[i], &v)) return error(c, "fmi3GetBoolean");
        values[i] = v ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    size_t i;
    CHECK_INSTANCE(c);
    if (!legal(c, "fmi3SetBoolean", S_INSTANTIATED | S_INIT) ||
        !check_arrays(c, "fmi3SetBoolean", vr, nvr, values, nValues))
        return fmi3Error;
    for (i = 0; i < nvr; i++)
        if (fmu_set_bool(&c->base, vr[i], values[i])) return error(c, "fmi3SetBoolean");
    return fmi3OK;
}

/* Types this FMU has no variables of: any value reference is an error. */
#define NO_VARIABLES_OF_TYPE(GetName, SetName, Type)                                                        \
    fmi3Status GetName(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, Type values[],     \
                       size_t nValues)                                                                      \
    {                                                                                                       \
        (void)vr; (void)values; (void)nValues;                                                              \
        if (nvr == 0) return instance ? fmi3OK : fmi3Error;                                                 \
        return unsupported(instance, #GetName " (this FMU has no variables of this type)");                \
    }                                                                                                       \
    fmi3Status SetName(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const Type values[], \
                       size_t nValues)                                                                      \
    {                                                                                                       \
        (void)vr; (void)values; (void)nValues;                                                              \
        if (nvr == 0) return instance ? fmi3OK : fmi3Error;                                                 \
        return unsupported(instance, #SetName " (this FMU has no variables of this type)");                \
    }

NO_VARIABLES_OF_TYPE(fmi3GetFloat32, fmi3SetFloat32, fmi3Float32)
NO_VARIABLES_OF_TYPE(fmi3GetInt8, fmi3SetInt8, fmi3Int8)
NO_VARIABLES_OF_TYPE(fmi3GetUInt8, fmi3SetUInt8, fmi3UInt8)
NO_VARIABLES_OF_TYPE(fmi3GetInt16, fmi3SetInt16, fmi3Int16)
NO_VARIABLES_OF_TYPE(fmi3GetUInt16, fmi3SetUInt16, fmi3UInt16)
NO_VARIABLES_OF_TYPE(fmi3GetUInt32, fmi3SetUInt32, fmi3UInt32)
NO_VARIABLES_OF_TYPE(fmi3GetInt64, fmi3SetInt64, fmi3Int64)
NO_VARIABLES_OF_TYPE(fmi3GetUInt64, fmi3SetUInt64, fmi3UInt64)
NO_VARIABLES_OF_TYPE(fmi3GetString, fmi3SetString, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues)
{
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    if (nvr == 0) return instance ? fmi3OK : fmi3Error;
    return unsupported(instance, "fmi3GetBinary (no Binary variables)");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    if (nvr == 0) return instance ? fmi3OK : fmi3Error;
    return unsupported(instance, "fmi3SetBinary (no Binary variables)");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
{
    (void)vr; (void)nvr; (void)values;
    return unsupported(instance, "fmi3GetClock (no clocks)");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
{
    (void)vr; (void)nvr; (void)values;
    return unsupported(instance, "fmi3SetClock (no clocks)");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference; (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies (see ModelStructure)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return unsupported(instance, "fmi3GetVariableDependencies (see ModelStructure)");
}

/* ---------------------------------------------------------------------------------------- */
#define STATE_STATES (S_INSTANTIATED | S_INIT | S_STEP_MODE | S_TERMINATED | S_ERROR)

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    CHECK_INSTANCE(c);
    if (!legal(c, "fmi3GetFMUState", STATE_STATES & ~S_ERROR)) return fmi3Error;
    if (fmu_get_state(&c->base, (void **)FMUState)) return error(c, "fmi3GetFMUState");
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    CHECK_INSTANCE(c);
    if (!legal(c, "fmi3SetFMUState", STATE_STATES)) return fmi3Error;
    if (fmu_set_state(&c->base, FMUState)) return error(c, "fmi3SetFMUState");
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    CHECK_INSTANCE(c);
    if (fmu_free_state(&c->base, (void **)FMUState)) return error(c, "fmi3FreeFMUState");
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    CHECK_INSTANCE(c);
    (void)FMUState;
    if (!size) {
        snprintf(c->base.err, sizeof(c->base.err), "size is NULL");
        return error(c, "fmi3SerializedFMUStateSize");
    }
    *size = fmu_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    CHECK_INSTANCE(c);
    if (fmu_serialize(&c->base, FMUState, (unsigned char *)serializedState, size)) return error(c, "fmi3SerializeFMUState");
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    CHECK_INSTANCE(c);
    if (!FMUState) {
        snprintf(c->base.err, sizeof(c->base.err), "FMUState argument is NULL");
        return error(c, "fmi3DeserializeFMUState");
    }
    if (fmu_deserialize(&c->base, (const unsigned char *)serializedState, size, (void **)FMUState, valid_fsm))
        return error(c, "fmi3DeserializeFMUState");
    return fmi3OK;
}

/* ---------------------------------------------------------------------------------------- */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    fmi3_instance_t *c = (fmi3_instance_t *)instance;
    int64_t h_ns;
    fmi3Status status = fmi3OK;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_INSTANCE(c);
    if (!legal(c, "fmi3DoStep", S_STEP_MODE)) return fmi3Error;
    if (fmu_check_step(&c->base, currentCommunicationPoint, communicationStepSize, &h_ns)) {
        status = error(c, "fmi3DoStep");
    } else if (model_step(&c->base.s.model, h_ns, c->base.err, sizeof(c->base.err))) {
        c->base.s.fsm = S_ERROR;
        status = error(c, "fmi3DoStep");
    }
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = model_time(&c->base.s.model);
    return status;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return unsupported(instance, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { return unsupported(instance, "fmi3ExitConfigurationMode"); }
fmi3Status fmi3EnterEventMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterEventMode (no event mode)"); }
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { return unsupported(instance, "fmi3EvaluateDiscreteStates"); }
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterContinuousTimeMode"); }

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return unsupported(instance, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{
    (void)vr; (void)nvr; (void)intervals;
    return unsupported(instance, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return unsupported(instance, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetShiftFraction");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    return unsupported(instance, "fmi3UpdateDiscreteStates");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return unsupported(instance, "fmi3CompletedIntegratorStep (co-simulation only)");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return unsupported(instance, "fmi3SetTime (co-simulation only)");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return unsupported(instance, "fmi3SetContinuousStates (co-simulation only)");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates)
{
    (void)derivatives; (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStateDerivatives (co-simulation only)");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators; (void)nEventIndicators;
    return unsupported(instance, "fmi3GetEventIndicators (co-simulation only)");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStates (co-simulation only)");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{
    (void)nominals; (void)nContinuousStates;
    return unsupported(instance, "fmi3GetNominalsOfContinuousStates (co-simulation only)");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return unsupported(instance, "fmi3GetNumberOfEventIndicators (co-simulation only)");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return unsupported(instance, "fmi3GetNumberOfContinuousStates (co-simulation only)");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    return unsupported(instance, "fmi3ActivateModelPartition (no scheduled execution)");
}
