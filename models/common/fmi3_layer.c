/*
 * FMI 3.0 interface (Model Exchange and Co-Simulation) over the model contract in fmu_model.h.
 * All variables are scalar Float64; the layer keeps the mode, checks value references,
 * causality and finiteness of what is set, and reports misuse as fmi3Error with a logged message.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FMU_LAYER_TABLES
#include "fmi3Functions.h"
#include "fmu_model.h"

typedef enum { MODE_INSTANTIATED, MODE_INIT, MODE_EVENT, MODE_CONT, MODE_STEP, MODE_TERMINATED,
               MODE_ERROR } Mode;

typedef enum { KIND_ME, KIND_CS } Kind;

typedef struct {
    ModelData m;
    Mode mode;
    Kind kind;
    int dirty;
    int logging;
    char *name;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
} Instance;

static void log_msg(Instance *c, fmi3Status status, const char *fmt, ...) {
    char buf[MODEL_MESSAGE_SIZE];
    va_list ap;
    if (c == NULL || c->logger == NULL) return;
    if (status < fmi3Error && !c->logging) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof(buf), fmt, ap);
    va_end(ap);
    c->logger(c->env, status, status >= fmi3Error ? "logStatusError" : "logEvents", buf);
}

static fmi3Status fail(Instance *c, const char *fmt, const char *arg) {
    log_msg(c, fmi3Error, fmt, arg);
    return fmi3Error;
}

#define CHECK_INSTANCE(c, fn)                        \
    if ((c) == NULL) return fmi3Error;               \
    if ((c)->mode == MODE_ERROR) return fail((c), "%s: the instance is in error state", fn)

static void refresh(Instance *c) {
    if (!c->dirty) return;
    if (c->mode == MODE_INSTANTIATED || c->mode == MODE_INIT) model_initialize(&c->m);
    model_evaluate(&c->m);
    c->dirty = 0;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    Instance *c = (Instance *)instance;
    (void)nCategories;
    (void)categories;
    CHECK_INSTANCE(c, "fmi3SetDebugLogging");
    c->logging = loggingOn ? 1 : 0;
    return fmi3OK;
}

static Instance *instantiate(fmi3String instanceName, fmi3String token, fmi3Boolean loggingOn,
                             fmi3InstanceEnvironment env, fmi3LogMessageCallback logger,
                             Kind kind) {
    Instance *c = (Instance *)calloc(1, sizeof(Instance));
    int i;
    if (c == NULL) return NULL;
    c->env = env;
    c->logger = logger;
    c->logging = loggingOn ? 1 : 0;
    if (instanceName == NULL) instanceName = "";
    c->name = (char *)malloc(strlen(instanceName) + 1);
    if (c->name == NULL) {
        free(c);
        return NULL;
    }
    strcpy(c->name, instanceName);
    if (token == NULL || strcmp(token, INSTANTIATION_TOKEN) != 0) {
        log_msg(c, fmi3Error, "instantiate: instantiationToken \"%s\" does not match %s of %s",
                token ? token : "(null)", INSTANTIATION_TOKEN, MODEL_NAME);
        free(c->name);
        free(c);
        return NULL;
    }
    c->kind = kind;
    for (i = 0; i < N_VARS; i++) c->m.v[i] = START_VALUES[i];
    c->mode = MODE_INSTANTIATED;
    c->dirty = 1;
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath;
    (void)visible;
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, KIND_ME);
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance *c;
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    c = instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage,
                    KIND_CS);
    if (c != NULL && eventModeUsed) {
        log_msg(c, fmi3Error, "fmi3InstantiateCoSimulation: eventModeUsed is not supported "
                "(hasEventMode=false)");
        free(c->name);
        free(c);
        return NULL;
    }
    return c;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage != NULL)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: Scheduled Execution is not provided");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    if (c == NULL) return;
    free(c->name);
    free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Instance *c = (Instance *)instance;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    CHECK_INSTANCE(c, "fmi3EnterInitializationMode");
    if (c->mode != MODE_INSTANTIATED)
        return fail(c, "%s: only allowed after instantiation", "fmi3EnterInitializationMode");
    if (!isfinite(startTime))
        return fail(c, "%s: startTime is not finite", "fmi3EnterInitializationMode");
    c->m.v[VR_time] = startTime;
    c->mode = MODE_INIT;
    c->dirty = 1;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    char msg[MODEL_MESSAGE_SIZE];
    CHECK_INSTANCE(c, "fmi3ExitInitializationMode");
    if (c->mode != MODE_INIT)
        return fail(c, "%s: only allowed in initialization mode", "fmi3ExitInitializationMode");
    if (model_check_parameters(&c->m, msg, sizeof(msg)) != 0) {
        c->mode = MODE_ERROR;
        return fail(c, "fmi3ExitInitializationMode: %s", msg);
    }
    model_initialize(&c->m);
    model_evaluate(&c->m);
    c->dirty = 0;
    c->mode = c->kind == KIND_ME ? MODE_EVENT : MODE_STEP;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    CHECK_INSTANCE(c, "fmi3EnterEventMode");
    if (c->kind != KIND_ME) return fail(c, "%s: only for Model Exchange", "fmi3EnterEventMode");
    c->mode = MODE_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    if (c == NULL) return fmi3Error;
    c->mode = MODE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    int i;
    if (c == NULL) return fmi3Error;
    for (i = 0; i < N_VARS; i++) c->m.v[i] = START_VALUES[i];
    memset(c->m.work, 0, sizeof(c->m.work));
    c->mode = MODE_INSTANTIATED;
    c->dirty = 1;
    return fmi3OK;
}

static fmi3Status check_vrs(Instance *c, const fmi3ValueReference vr[], size_t nvr,
                            size_t nValues, const char *fn) {
    size_t i;
    if (nvr > 0 && vr == NULL) return fail(c, "%s: valueReferences is NULL", fn);
    if (nValues != nvr) return fail(c, "%s: nValues must equal nValueReferences (scalars)", fn);
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VARS) {
            log_msg(c, fmi3Error, "%s: unknown value reference %u", fn, (unsigned)vr[i]);
            return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    size_t i;
    CHECK_INSTANCE(c, "fmi3GetFloat64");
    if (check_vrs(c, valueReferences, nValueReferences, nValues, "fmi3GetFloat64") != fmi3OK)
        return fmi3Error;
    if (nValues > 0 && values == NULL) return fail(c, "%s: values is NULL", "fmi3GetFloat64");
    refresh(c);
    for (i = 0; i < nValueReferences; i++) values[i] = c->m.v[valueReferences[i]];
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    size_t i;
    CHECK_INSTANCE(c, "fmi3SetFloat64");
    if (check_vrs(c, valueReferences, nValueReferences, nValues, "fmi3SetFloat64") != fmi3OK)
        return fmi3Error;
    if (nValues > 0 && values == NULL) return fail(c, "%s: values is NULL", "fmi3SetFloat64");
    for (i = 0; i < nValueReferences; i++) {
        unsigned int vr = valueReferences[i];
        const char *name = VAR_NAMES[vr];
        if (VAR_CAUSALITY[vr] == 'p') {
            if (c->mode != MODE_INSTANTIATED && c->mode != MODE_INIT) {
                log_msg(c, fmi3Error,
                        "fmi3SetFloat64: parameter %s is fixed and cannot be set after "
                        "initialization", name);
                return fmi3Error;
            }
        } else if (VAR_CAUSALITY[vr] != 'u') {
            return fail(c, "fmi3SetFloat64: %s is not an input or parameter and cannot be set",
                        name);
        }
        if (!isfinite(values[i])) {
            log_msg(c, fmi3Error, "fmi3SetFloat64: %s = %g, but a finite value is expected", name,
                    values[i]);
            return fmi3Error;
        }
    }
    for (i = 0; i < nValueReferences; i++) c->m.v[valueReferences[i]] = values[i];
    c->dirty = 1;
    return fmi3OK;
}

/* The models have Float64 variables only: every other type accessor accepts an empty list. */
#define NO_VARIABLES(fn, T)                                                                    \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference valueReferences[],           \
                  size_t nValueReferences, T values[], size_t nValues) {                       \
        Instance *c = (Instance *)instance;                                                    \
        (void)valueReferences;                                                                 \
        (void)values;                                                                          \
        (void)nValues;                                                                         \
        CHECK_INSTANCE(c, #fn);                                                                \
        if (nValueReferences > 0) return fail(c, "%s: the model has no such variables", #fn); \
        return fmi3OK;                                                                         \
    }

NO_VARIABLES(fmi3GetFloat32, fmi3Float32)
NO_VARIABLES(fmi3GetInt8, fmi3Int8)
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8)
NO_VARIABLES(fmi3GetInt16, fmi3Int16)
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16)
NO_VARIABLES(fmi3GetInt32, fmi3Int32)
NO_VARIABLES(fmi3GetUInt32, fmi3UInt32)
NO_VARIABLES(fmi3GetInt64, fmi3Int64)
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64)
NO_VARIABLES(fmi3GetBoolean, fmi3Boolean)
NO_VARIABLES(fmi3GetString, fmi3String)
NO_VARIABLES(fmi3SetFloat32, const fmi3Float32)
NO_VARIABLES(fmi3SetInt8, const fmi3Int8)
NO_VARIABLES(fmi3SetUInt8, const fmi3UInt8)
NO_VARIABLES(fmi3SetInt16, const fmi3Int16)
NO_VARIABLES(fmi3SetUInt16, const fmi3UInt16)
NO_VARIABLES(fmi3SetInt32, const fmi3Int32)
NO_VARIABLES(fmi3SetUInt32, const fmi3UInt32)
NO_VARIABLES(fmi3SetInt64, const fmi3Int64)
NO_VARIABLES(fmi3SetUInt64, const fmi3UInt64)
NO_VARIABLES(fmi3SetBoolean, const fmi3Boolean)
NO_VARIABLES(fmi3SetString, const fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues) {
    Instance *c = (Instance *)instance;
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    CHECK_INSTANCE(c, "fmi3GetBinary");
    if (nValueReferences > 0) return fail(c, "%s: the model has no such variables", "fmi3GetBinary");
    return fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    CHECK_INSTANCE(c, "fmi3SetBinary");
    if (nValueReferences > 0) return fail(c, "%s: the model has no such variables", "fmi3SetBinary");
    return fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
    Instance *c = (Instance *)instance;
    (void)valueReferences;
    (void)values;
    CHECK_INSTANCE(c, "fmi3GetClock");
    if (nValueReferences > 0) return fail(c, "%s: the model has no clocks", "fmi3GetClock");
    return fmi3OK;
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
    Instance *c = (Instance *)instance;
    (void)valueReferences;
    (void)values;
    CHECK_INSTANCE(c, "fmi3SetClock");
    if (nValueReferences > 0) return fail(c, "%s: the model has no clocks", "fmi3SetClock");
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference;
    (void)nDependencies;
    return fail((Instance *)instance, "%s: dependencies are not provided",
                "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return fail((Instance *)instance, "%s: dependencies are not provided",
                "fmi3GetVariableDependencies");
}

/* FMU state: a copy of the instance data (model variables, cache, mode). */
typedef struct {
    ModelData m;
    Mode mode;
    int dirty;
} Snapshot;

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    Instance *c = (Instance *)instance;
    Snapshot *s;
    CHECK_INSTANCE(c, "fmi3GetFMUState");
    if (FMUState == NULL) return fail(c, "%s: FMUState is NULL", "fmi3GetFMUState");
    s = (Snapshot *)*FMUState;
    if (s == NULL) {
        s = (Snapshot *)calloc(1, sizeof(Snapshot));
        if (s == NULL) return fail(c, "%s: out of memory", "fmi3GetFMUState");
    }
    s->m = c->m;
    s->mode = c->mode;
    s->dirty = c->dirty;
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    Instance *c = (Instance *)instance;
    const Snapshot *s = (const Snapshot *)FMUState;
    CHECK_INSTANCE(c, "fmi3SetFMUState");
    if (s == NULL) return fail(c, "%s: FMUState is NULL", "fmi3SetFMUState");
    c->m = s->m;
    c->mode = s->mode;
    c->dirty = s->dirty;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    if (instance == NULL) return fmi3Error;
    if (FMUState != NULL && *FMUState != NULL) {
        free(*FMUState);
        *FMUState = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                      size_t *size) {
    Instance *c = (Instance *)instance;
    (void)FMUState;
    CHECK_INSTANCE(c, "fmi3SerializedFMUStateSize");
    if (size == NULL) return fail(c, "%s: size is NULL", "fmi3SerializedFMUStateSize");
    *size = sizeof(Snapshot);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    Instance *c = (Instance *)instance;
    CHECK_INSTANCE(c, "fmi3SerializeFMUState");
    if (FMUState == NULL || serializedState == NULL || size < sizeof(Snapshot))
        return fail(c, "%s: state, buffer or size is invalid", "fmi3SerializeFMUState");
    memcpy(serializedState, FMUState, sizeof(Snapshot));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    Instance *c = (Instance *)instance;
    Snapshot *s;
    CHECK_INSTANCE(c, "fmi3DeserializeFMUState");
    if (serializedState == NULL || FMUState == NULL || size != sizeof(Snapshot))
        return fail(c, "%s: buffer, size or state is invalid", "fmi3DeserializeFMUState");
    s = (Snapshot *)*FMUState;
    if (s == NULL) {
        s = (Snapshot *)calloc(1, sizeof(Snapshot));
        if (s == NULL) return fail(c, "%s: out of memory", "fmi3DeserializeFMUState");
    }
    memcpy(s, serializedState, sizeof(Snapshot));
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return fail((Instance *)instance, "%s: not provided (providesDirectionalDerivatives=false)",
                "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return fail((Instance *)instance, "%s: not provided (providesAdjointDerivatives=false)",
                "fmi3GetAdjointDerivative");
}

static fmi3Status no_structural(fmi3Instance instance, const char *fn) {
    return fail((Instance *)instance, "%s: the model has no structural parameters", fn);
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return no_structural(instance, "fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return no_structural(instance, "fmi3ExitConfigurationMode");
}

static fmi3Status no_clocks(fmi3Instance instance, const char *fn) {
    return fail((Instance *)instance, "%s: the model has no clocks", fn);
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)vr;
    (void)nvr;
    (void)intervals;
    (void)qualifiers;
    return no_clocks(instance, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return no_clocks(instance, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)vr;
    (void)nvr;
    (void)shifts;
    return no_clocks(instance, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    return no_clocks(instance, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, const fmi3Float64 intervals[]) {
    (void)vr;
    (void)nvr;
    (void)intervals;
    return no_clocks(instance, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    return no_clocks(instance, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr;
    (void)nvr;
    (void)shifts;
    return no_clocks(instance, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    return no_clocks(instance, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    CHECK_INSTANCE(c, "fmi3EvaluateDiscreteStates");
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    Instance *c = (Instance *)instance;
    CHECK_INSTANCE(c, "fmi3UpdateDiscreteStates");
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

/* ---- Model Exchange ---- */

#define CHECK_ME(c, fn)                                                    \
    CHECK_INSTANCE(c, fn);                                                 \
    if ((c)->kind != KIND_ME) return fail((c), "%s: only for Model Exchange instances", fn)

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    CHECK_ME(c, "fmi3EnterContinuousTimeMode");
    c->mode = MODE_CONT;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    Instance *c = (Instance *)instance;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_ME(c, "fmi3CompletedIntegratorStep");
    if (enterEventMode) *enterEventMode = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    Instance *c = (Instance *)instance;
    CHECK_ME(c, "fmi3SetTime");
    if (!isfinite(time)) return fail(c, "%s: time is not finite", "fmi3SetTime");
    c->m.v[VR_time] = time;
    c->dirty = 1;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    Instance *c = (Instance *)instance;
    size_t i;
    CHECK_ME(c, "fmi3SetContinuousStates");
    if (nContinuousStates != N_STATES || (N_STATES > 0 && continuousStates == NULL))
        return fail(c, "%s: wrong number of states or NULL pointer", "fmi3SetContinuousStates");
    for (i = 0; i < nContinuousStates; i++) {
        if (!isfinite(continuousStates[i])) {
            log_msg(c, fmi3Error, "fmi3SetContinuousStates: state %s = %g is not finite",
                    VAR_NAMES[STATE_VRS[i]], continuousStates[i]);
            return fmi3Error;
        }
    }
    for (i = 0; i < nContinuousStates; i++) c->m.v[STATE_VRS[i]] = continuousStates[i];
    c->dirty = 1;
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    Instance *c = (Instance *)instance;
    size_t i;
    CHECK_ME(c, "fmi3GetContinuousStateDerivatives");
    if (nContinuousStates != N_STATES || (N_STATES > 0 && derivatives == NULL))
        return fail(c, "%s: wrong number of states or NULL pointer",
                    "fmi3GetContinuousStateDerivatives");
    refresh(c);
    for (i = 0; i < nContinuousStates; i++) derivatives[i] = c->m.v[DERIV_VRS[i]];
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    Instance *c = (Instance *)instance;
    (void)eventIndicators;
    CHECK_ME(c, "fmi3GetEventIndicators");
    if (nEventIndicators != 0)
        return fail(c, "%s: the model has no event indicators", "fmi3GetEventIndicators");
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    Instance *c = (Instance *)instance;
    size_t i;
    CHECK_ME(c, "fmi3GetContinuousStates");
    if (nContinuousStates != N_STATES || (N_STATES > 0 && continuousStates == NULL))
        return fail(c, "%s: wrong number of states or NULL pointer", "fmi3GetContinuousStates");
    refresh(c);
    for (i = 0; i < nContinuousStates; i++) continuousStates[i] = c->m.v[STATE_VRS[i]];
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    Instance *c = (Instance *)instance;
    size_t i;
    CHECK_ME(c, "fmi3GetNominalsOfContinuousStates");
    if (nContinuousStates != N_STATES || (N_STATES > 0 && nominals == NULL))
        return fail(c, "%s: wrong number of states or NULL pointer",
                    "fmi3GetNominalsOfContinuousStates");
    for (i = 0; i < nContinuousStates; i++) nominals[i] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    Instance *c = (Instance *)instance;
    CHECK_INSTANCE(c, "fmi3GetNumberOfEventIndicators");
    if (nEventIndicators == NULL)
        return fail(c, "%s: pointer is NULL", "fmi3GetNumberOfEventIndicators");
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    Instance *c = (Instance *)instance;
    CHECK_INSTANCE(c, "fmi3GetNumberOfContinuousStates");
    if (nContinuousStates == NULL)
        return fail(c, "%s: pointer is NULL", "fmi3GetNumberOfContinuousStates");
    *nContinuousStates = N_STATES;
    return fmi3OK;
}

/* ---- Co-Simulation ---- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    CHECK_INSTANCE(c, "fmi3EnterStepMode");
    if (c->kind != KIND_CS) return fail(c, "%s: only for Co-Simulation", "fmi3EnterStepMode");
    c->mode = MODE_STEP;
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)vr;
    (void)nvr;
    (void)orders;
    (void)values;
    (void)nValues;
    return fail((Instance *)instance, "%s: not provided (maxOutputDerivativeOrder=0)",
                "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *c = (Instance *)instance;
    char msg[MODEL_MESSAGE_SIZE];
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_INSTANCE(c, "fmi3DoStep");
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = c->m.v[VR_time];
    if (c->kind != KIND_CS || c->mode != MODE_STEP)
        return fail(c, "%s: only allowed in Co-Simulation step mode", "fmi3DoStep");
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize) ||
        !isfinite(currentCommunicationPoint)) {
        log_msg(c, fmi3Error, "fmi3DoStep: communicationStepSize = %g, but a finite h > 0 is "
                "expected", communicationStepSize);
        return fmi3Error;
    }
    c->m.v[VR_time] = currentCommunicationPoint;
    if (model_do_step(&c->m, communicationStepSize, msg, sizeof(msg)) != 0) {
        c->mode = MODE_ERROR;
        log_msg(c, fmi3Error, "fmi3DoStep at t = %g: %s", currentCommunicationPoint, msg);
        return fmi3Error;
    }
    c->m.v[VR_time] = currentCommunicationPoint + communicationStepSize;
    model_evaluate(&c->m);
    c->dirty = 0;
    if (lastSuccessfulTime) *lastSuccessfulTime = c->m.v[VR_time];
    return fmi3OK;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    return fail((Instance *)instance, "%s: Scheduled Execution is not provided",
                "fmi3ActivateModelPartition");
}
