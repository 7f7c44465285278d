/* A generic FMI 3.0 layer (Model Exchange and Co-Simulation in one library; Scheduled Execution
 * only refused) over the model API of model.h.  Written for the conformance FMUs of the
 * fleetcert tests.
 *
 * Illegal calls are refused with fmi3Error and a message through logMessage (category
 * "logStatusError"); a refused call changes nothing and the instance stays usable.  A get or set
 * of an array variable transfers all its elements: nValues must be the sum of the element counts
 * of the requested variables.
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef void *fmi3FMUState;
typedef uint32_t fmi3ValueReference;
typedef float fmi3Float32;
typedef double fmi3Float64;
typedef int8_t fmi3Int8;
typedef uint8_t fmi3UInt8;
typedef int16_t fmi3Int16;
typedef uint16_t fmi3UInt16;
typedef int32_t fmi3Int32;
typedef uint32_t fmi3UInt32;
typedef int64_t fmi3Int64;
typedef uint64_t fmi3UInt64;
typedef bool fmi3Boolean;
typedef char fmi3Char;
typedef const fmi3Char *fmi3String;
typedef uint8_t fmi3Byte;
typedef const fmi3Byte *fmi3Binary;
typedef bool fmi3Clock;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef enum { fmi3Independent, fmi3Constant, fmi3Fixed, fmi3Tunable, fmi3Discrete,
               fmi3Dependent } fmi3DependencyKind;
typedef enum { fmi3IntervalNotYetKnown, fmi3IntervalUnchanged, fmi3IntervalChanged } fmi3IntervalQualifier;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean,
                                               fmi3Boolean *, fmi3Float64 *);
typedef void (*fmi3ClockUpdateCallback)(fmi3InstanceEnvironment);
typedef void (*fmi3LockPreemptionCallback)(void);
typedef void (*fmi3UnlockPreemptionCallback)(void);

/* the parameters of layer_common.h (see there) */
#define FMI_NS fmi3
#define FMI_MAJOR 3
#define FMI_HANDLE fmi3Instance
#define NX_NAME "nContinuousStates"
#define NZ_NAME "nEventIndicators"
#define FMU_STATE FMUState
#define DESERIALIZE Deserialize
#define DERIVATIVES GetContinuousStateDerivatives
typedef struct {
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Callbacks;

#include "layer_common.h"

static void emit_log(Instance *m, fmi3Status status, const char *category, const char *text) {
    if (m->cb.log) m->cb.log(m->cb.env, status, category, text);
}

/* validate a get (set = 0) or set (set = 1) of nvr variables of type want, nValues elements */
static fmi3Status check_access(Instance *m, const char *fn, const fmi3ValueReference vr[],
                               size_t nvr, VarType want, size_t nValues, int set) {
    if (check_vars(m, fn, vr, nvr, want, set)) return fmi3Error;
    size_t total = 0;
    for (size_t i = 0; i < nvr; i++) total += lookup(vr[i])->count;
    if (total != nValues) {
        log_status(m, fmi3Error,
                   "%s: nValues = %zu does not match the %zu values of the %zu requested variables",
                   fn, nValues, total, nvr);
        return fmi3Error;
    }
    return fmi3OK;
}

/* ---------------------------------------------------------------- common functions */

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }

static Instance *instantiate(fmi3String name, fmi3String token, fmi3InstanceEnvironment env,
                             fmi3LogMessageCallback log, int cs) {
    if (!name) return NULL;
    if (!token || strcmp(token, GUID) != 0) {
        if (log) log(env, fmi3Error, "logStatusError", "fmi3Instantiate: wrong instantiationToken");
        return NULL;
    }
    Callbacks cb = {env, log};
    return new_instance(name, cs, &cb);
}

EXPORT fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token,
                                                 fmi3String resources, fmi3Boolean visible,
                                                 fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                                 fmi3LogMessageCallback log) {
    return instantiate(name, token, env, log, 0);
}

EXPORT fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference required[], size_t nRequired, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance *m = instantiate(name, token, env, log, 1);
    if (m) m->event_mode_used = eventModeUsed;
    return m;
}

EXPORT fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
    fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lock,
    fmi3UnlockPreemptionCallback unlock) {
    if (log) log(env, fmi3Error, "logStatusError",
                 "fmi3InstantiateScheduledExecution: Scheduled Execution is not supported");
    return NULL;
}

EXPORT fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    return change_mode(c, "fmi3EnterConfigurationMode", IN(M_INSTANTIATED), M_CONFIGURATION, 0);
}

EXPORT fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    return change_mode(c, "fmi3ExitConfigurationMode", IN(M_CONFIGURATION), M_INSTANTIATED, 1);
}

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDef, fmi3Float64 tol,
                                              fmi3Float64 start, fmi3Boolean stopDef,
                                              fmi3Float64 stop) {
    Instance *m = c;
    if (check_mode(m, "fmi3EnterInitializationMode", IN(M_INSTANTIATED))) return fmi3Error;
    m->t0 = m->time = start;
    m->mode = M_INIT;
    m->dirty = 1;
    return fmi3OK;
}

EXPORT fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    Instance *m = c;
    int allowed = m->cs ? IN(M_STEP) | IN(M_EVENT) : IN(M_EVENT) | IN(M_CONTINUOUS);
    return change_mode(m, "fmi3EnterEventMode", allowed, M_EVENT, 0);
}

/* ---------------------------------------------------------------- get and set */

#define GET_SET(Name, CType, TT)                                                                \
    EXPORT fmi3Status fmi3Get##Name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,  \
                                    CType values[], size_t nValues) {                           \
        Instance *m = c;                                                                        \
        if (check_access(m, "fmi3Get" #Name, vr, nvr, TT, nValues, 0)) return fmi3Error;        \
        refresh(m);                                                                             \
        size_t k = 0;                                                                           \
        for (size_t i = 0; i < nvr; i++) {                                                      \
            const VarInfo *vi = lookup(vr[i]);                                                  \
            memcpy(&values[k], ptr(m, vi), vi->count * sizeof(CType));                          \
            k += vi->count;                                                                     \
        }                                                                                       \
        return fmi3OK;                                                                          \
    }                                                                                           \
    EXPORT fmi3Status fmi3Set##Name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,  \
                                    const CType values[], size_t nValues) {                     \
        Instance *m = c;                                                                        \
        if (check_access(m, "fmi3Set" #Name, vr, nvr, TT, nValues, 1)) return fmi3Error;        \
        size_t k = 0;                                                                           \
        for (size_t i = 0; i < nvr; i++) {                                                      \
            const VarInfo *vi = lookup(vr[i]);                                                  \
            if (vi->kind == K_STRUCTURAL && !model_check_structural(vi->vr, &values[k])) {       \
                log_status(m, fmi3Error, "fmi3Set" #Name ": value of structural parameter %s "  \
                           "(vr %u) not supported by this model", vi->name, vi->vr);            \
                return fmi3Error;                                                               \
            }                                                                                   \
            k += vi->count;                                                                     \
        }                                                                                       \
        k = 0;                                                                                  \
        for (size_t i = 0; i < nvr; i++) {                                                      \
            const VarInfo *vi = lookup(vr[i]);                                                  \
            memcpy(ptr(m, vi), &values[k], vi->count * sizeof(CType));                          \
            k += vi->count;                                                                     \
        }                                                                                       \
        m->dirty = 1;                                                                           \
        return fmi3OK;                                                                          \
    }

GET_SET(Float64, fmi3Float64, T_F64)
GET_SET(Float32, fmi3Float32, T_F32)
GET_SET(Int8, fmi3Int8, T_I8)
GET_SET(UInt8, fmi3UInt8, T_U8)
GET_SET(Int16, fmi3Int16, T_I16)
GET_SET(UInt16, fmi3UInt16, T_U16)
GET_SET(Int32, fmi3Int32, T_I32)
GET_SET(UInt32, fmi3UInt32, T_U32)
GET_SET(Int64, fmi3Int64, T_I64)
GET_SET(UInt64, fmi3UInt64, T_U64)

/* Boolean, String and Binary variables are transferred element by element (their storage is not
 * the FMI type): a loop over the elements of the requested variables vr[], with k counting the
 * elements of all, and p pointing to the storage (of type Storage) of the current one */
#define FOR_ELEMENTS(Storage)                                                                   \
    for (size_t i = 0, k = 0; i < nvr; i++)                                                     \
        for (Storage *p = ptr(m, lookup(vr[i])), *end = p + lookup(vr[i])->count; p < end;      \
             p++, k++)

/* fmi3Get<Name> with the value arguments ...: the statement get for each element */
#define GETTER(Name, TT, Storage, get, ...)                                                     \
    EXPORT fmi3Status fmi3Get##Name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,  \
                                    __VA_ARGS__, size_t nValues) {                              \
        Instance *m = c;                                                                        \
        if (check_access(m, "fmi3Get" #Name, vr, nvr, TT, nValues, 0)) return fmi3Error;        \
        refresh(m);                                                                             \
        FOR_ELEMENTS(Storage) get;                                                              \
        return fmi3OK;                                                                          \
    }

/* fmi3Set<Name> with the value arguments ...: refused when the condition invalid holds for a
 * value k (NULL or longer than limit bytes), else the statement set for each element */
#define SETTER(Name, TT, Storage, invalid, limit, set, ...)                                     \
    EXPORT fmi3Status fmi3Set##Name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,  \
                                    __VA_ARGS__, size_t nValues) {                              \
        Instance *m = c;                                                                        \
        if (check_access(m, "fmi3Set" #Name, vr, nvr, TT, nValues, 1)) return fmi3Error;        \
        for (size_t k = 0; k < nValues; k++) {                                                  \
            if (invalid) {                                                                      \
                log_status(m, fmi3Error,                                                        \
                           "fmi3Set" #Name ": value %zu is NULL or longer than %d bytes", k,    \
                           limit);                                                              \
                return fmi3Error;                                                               \
            }                                                                                   \
        }                                                                                       \
        FOR_ELEMENTS(Storage) set;                                                              \
        m->dirty = 1;                                                                           \
        return fmi3OK;                                                                          \
    }

GETTER(Boolean, T_BOOL, Bool, values[k] = *p != 0, fmi3Boolean values[])
SETTER(Boolean, T_BOOL, Bool, 0, 0, *p = values[k] ? 1 : 0, const fmi3Boolean values[])

GETTER(String, T_STR, Str, values[k] = *p, fmi3String values[])
SETTER(String, T_STR, Str, !values[k] || strlen(values[k]) >= STR_CAPACITY, STR_CAPACITY - 1,
       strcpy(*p, values[k]), const fmi3String values[])

GETTER(Binary, T_BIN, Bin, { valueSizes[k] = p->size; values[k] = p->data; },
       size_t valueSizes[], fmi3Binary values[])
SETTER(Binary, T_BIN, Bin, valueSizes[k] > STR_CAPACITY || (valueSizes[k] && !values[k]),
       STR_CAPACITY, {
           p->size = valueSizes[k];
           if (valueSizes[k]) memcpy(p->data, values[k], valueSizes[k]);
       },
       const size_t valueSizes[], const fmi3Binary values[])

/* ---------------------------------------------------------------- not supported */

UNSUPPORTED(fmi3GetClock, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
UNSUPPORTED(fmi3SetClock, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
UNSUPPORTED(fmi3GetNumberOfVariableDependencies, fmi3ValueReference vr, size_t *n)
UNSUPPORTED(fmi3GetVariableDependencies, fmi3ValueReference dependent, size_t elementIndices[],
            fmi3ValueReference independents[], size_t independentIndices[],
            fmi3DependencyKind kinds[], size_t n)
UNSUPPORTED(fmi3GetDirectionalDerivative, const fmi3ValueReference unknowns[], size_t nu,
            const fmi3ValueReference knowns[], size_t nk, const fmi3Float64 seed[], size_t ns,
            fmi3Float64 sensitivity[], size_t nsens)
UNSUPPORTED(fmi3GetAdjointDerivative, const fmi3ValueReference unknowns[], size_t nu,
            const fmi3ValueReference knowns[], size_t nk, const fmi3Float64 seed[], size_t ns,
            fmi3Float64 sensitivity[], size_t nsens)
UNSUPPORTED(fmi3GetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr,
            fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
UNSUPPORTED(fmi3GetIntervalFraction, const fmi3ValueReference vr[], size_t nvr,
            fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
UNSUPPORTED(fmi3GetShiftDecimal, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
UNSUPPORTED(fmi3GetShiftFraction, const fmi3ValueReference vr[], size_t nvr,
            fmi3UInt64 counters[], fmi3UInt64 resolutions[])
UNSUPPORTED(fmi3SetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr,
            const fmi3Float64 intervals[])
UNSUPPORTED(fmi3SetIntervalFraction, const fmi3ValueReference vr[], size_t nvr,
            const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
UNSUPPORTED(fmi3SetShiftDecimal, const fmi3ValueReference vr[], size_t nvr,
            const fmi3Float64 shifts[])
UNSUPPORTED(fmi3SetShiftFraction, const fmi3ValueReference vr[], size_t nvr,
            const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
UNSUPPORTED(fmi3GetOutputDerivatives, const fmi3ValueReference vr[], size_t nvr,
            const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
UNSUPPORTED(fmi3ActivateModelPartition, fmi3ValueReference clock, fmi3Float64 activationTime)

EXPORT fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { return fmi3OK; }

/* ---------------------------------------------------------------- events (ME, CS event mode) */

EXPORT fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                           fmi3Boolean *terminateSimulation,
                                           fmi3Boolean *nominalsChanged,
                                           fmi3Boolean *valuesChanged,
                                           fmi3Boolean *nextEventTimeDefined,
                                           fmi3Float64 *nextEventTime) {
    Instance *m = c;
    if (check_mode(m, "fmi3UpdateDiscreteStates", IN(M_EVENT))) return fmi3Error;
    int changed;
    double next;
    int defined = update_discrete_states(m, &changed, &next);
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = false;
    if (terminateSimulation) *terminateSimulation = false;
    if (nominalsChanged) *nominalsChanged = false;
    if (valuesChanged) *valuesChanged = changed != 0;
    if (nextEventTimeDefined) *nextEventTimeDefined = defined != 0;
    if (nextEventTime) *nextEventTime = defined ? next : 0;
    return fmi3OK;
}

/* ---------------------------------------------------------------- Model Exchange */
/* (the functions alike in FMI 2.0 are in layer_common.h) */

EXPORT fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) {
    *n = NZ;
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) {
    *n = NX;
    return fmi3OK;
}

/* ---------------------------------------------------------------- Co-Simulation */

EXPORT fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    Instance *m = c;
    if (!m->cs) return unsupported(c, "fmi3EnterStepMode (Model Exchange instance)");
    return change_mode(m, "fmi3EnterStepMode", IN(M_EVENT), M_STEP, 0);
}

EXPORT fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior,
                             fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                             fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *m = c;
    if (do_step(m, t, h)) return fmi3Error;
    if (eventHandlingNeeded) *eventHandlingNeeded = false;
    if (terminateSimulation) *terminateSimulation = false;
    if (earlyReturn) *earlyReturn = false;
    if (lastSuccessfulTime) *lastSuccessfulTime = m->time;
    return fmi3OK;
}
