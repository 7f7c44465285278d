/* A generic FMI 3.0 layer (Model Exchange and Co-Simulation in one library; Scheduled Execution
 * only refused) over the model API of model.h.  Written for the conformance FMUs of the
 * fleetcert tests.
 *
 * Illegal calls are refused with fmi3Error and a message through logMessage (category
 * "logStatusError"); a refused call changes nothing and the instance stays usable.  A get or set
 * of an array variable transfers all its elements: nValues must be the sum of the element counts
 * of the requested variables.
 */
#include <stdarg.h>
#include <stdbool.h>
#include <stdlib.h>

#include "model.h"

#define EXPORT __attribute__((visibility("default")))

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

typedef enum { M_INSTANTIATED, M_CONFIGURATION, M_INIT, M_EVENT, M_CONTINUOUS, M_STEP,
               M_TERMINATED } Mode;
static const char *const MODE_NAMES[] = {"instantiated", "configuration", "initialization",
                                         "event", "continuous-time", "step", "terminated"};
static const char *const TYPE_NAMES[] = {"Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16",
                                         "Int32", "UInt32", "Int64", "UInt64", "Boolean",
                                         "String", "Binary"};

typedef struct {
    Vars v;
    Mode mode;
    int cs; /* Co-Simulation instance, else Model Exchange */
    int event_mode_used;
    int dirty;
    double time, t0;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    char name[128];
} Instance;

static void log_status(Instance *m, fmi3Status status, const char *fmt, ...) {
    if (!m->log) return;
    char text[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    const char *category = status == fmi3Error     ? "logStatusError"
                           : status == fmi3Discard ? "logStatusDiscard"
                           : status == fmi3Warning ? "logStatusWarning"
                                                   : "logAll";
    m->log(m->env, status, category, text);
}

__attribute__((weak)) const char *model_check(const Vars *v) {
    (void)v;
    return NULL;
}

static const VarInfo *lookup(uint32_t vr) {
    for (size_t i = 0; i < NVARS; i++)
        if (VARS[i].vr == vr) return &VARS[i];
    return NULL;
}

static void *ptr(Instance *m, const VarInfo *vi) { return (char *)&m->v + vi->offset; }

static void refresh(Instance *m) {
    if (!m->dirty) return;
    if (m->mode == M_INSTANTIATED || m->mode == M_CONFIGURATION || m->mode == M_INIT)
        model_initialize(&m->v, m->t0);
    m->v.time = m->time;
    model_update(&m->v, m->time);
    m->dirty = 0;
}

static const char *set_refusal(Instance *m, const VarInfo *vi) {
    Mode mode = m->mode;
    switch (vi->kind) {
    case K_STRUCTURAL:
        if (mode == M_CONFIGURATION) return NULL;
        return "structural parameter %s (vr %u) may be set only in configuration mode";
    case K_FIXED:
        if (mode == M_INSTANTIATED || mode == M_INIT) return NULL;
        return "fixed parameter %s (vr %u) may be set only before or during initialization";
    case K_INPUT_CONTINUOUS:
        if (mode != M_TERMINATED && mode != M_CONFIGURATION) return NULL;
        return "input %s (vr %u) cannot be set in this mode";
    case K_INPUT_DISCRETE:
        if (mode == M_INSTANTIATED || mode == M_INIT || mode == M_EVENT || (m->cs && mode == M_STEP))
            return NULL;
        if (m->cs) return "discrete input %s (vr %u) cannot be set in this mode";
        return "discrete input %s (vr %u) may be set only in initialization or event mode";
    case K_OUTPUT:
        return "output %s (vr %u) cannot be set";
    case K_INDEPENDENT:
        return "independent variable %s (vr %u) cannot be set";
    default:
        return "local variable %s (vr %u) cannot be set";
    }
}

/* validate a get (set = 0) or set (set = 1) of nvr variables of type want, nValues elements */
static fmi3Status check_access(Instance *m, const char *fn, const fmi3ValueReference vr[],
                               size_t nvr, VarType want, size_t nValues, int set) {
    size_t total = 0;
    for (size_t i = 0; i < nvr; i++) {
        const VarInfo *vi = lookup(vr[i]);
        if (!vi) {
            log_status(m, fmi3Error, "%s: unknown value reference %u", fn, vr[i]);
            return fmi3Error;
        }
        if (vi->type != want) {
            log_status(m, fmi3Error, "%s: variable %s (vr %u) is of type %s, not %s", fn,
                       vi->name, vi->vr, TYPE_NAMES[vi->type], TYPE_NAMES[want]);
            return fmi3Error;
        }
        if (set) {
            const char *why = set_refusal(m, vi);
            if (why) {
                char fmt[256];
                snprintf(fmt, sizeof fmt, "%%s: %s (%s mode)", why, MODE_NAMES[m->mode]);
                log_status(m, fmi3Error, fmt, fn, vi->name, vi->vr);
                return fmi3Error;
            }
        }
        total += vi->count;
    }
    if (total != nValues) {
        log_status(m, fmi3Error,
                   "%s: nValues = %zu does not match the %zu values of the %zu requested variables",
                   fn, nValues, total, nvr);
        return fmi3Error;
    }
    return fmi3OK;
}

static fmi3Status check_mode(Instance *m, const char *fn, int allowed) {
    if (allowed & (1 << m->mode)) return fmi3OK;
    log_status(m, fmi3Error, "%s: not allowed in %s mode", fn, MODE_NAMES[m->mode]);
    return fmi3Error;
}
#define IN(mode) (1 << (mode))

/* ---------------------------------------------------------------- common functions */

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }
EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n,
                                      const fmi3String categories[]) {
    return fmi3OK;
}

static Instance *instantiate(fmi3String name, fmi3String token, fmi3InstanceEnvironment env,
                             fmi3LogMessageCallback log, int cs) {
    if (!name) return NULL;
    if (!token || strcmp(token, GUID) != 0) {
        if (log) log(env, fmi3Error, "logStatusError", "fmi3Instantiate: wrong instantiationToken");
        return NULL;
    }
    Instance *m = calloc(1, sizeof(Instance));
    if (!m) return NULL;
    m->env = env;
    m->log = log;
    m->cs = cs;
    snprintf(m->name, sizeof m->name, "%s", name);
    vars_defaults(&m->v);
    m->mode = M_INSTANTIATED;
    m->dirty = 1;
    return m;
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

EXPORT void fmi3FreeInstance(fmi3Instance c) { free(c); }

EXPORT fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    Instance *m = c;
    if (check_mode(m, "fmi3EnterConfigurationMode", IN(M_INSTANTIATED))) return fmi3Error;
    m->mode = M_CONFIGURATION;
    return fmi3OK;
}

EXPORT fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    Instance *m = c;
    if (check_mode(m, "fmi3ExitConfigurationMode", IN(M_CONFIGURATION))) return fmi3Error;
    m->mode = M_INSTANTIATED;
    m->dirty = 1;
    return fmi3OK;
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

EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Instance *m = c;
    if (check_mode(m, "fmi3ExitInitializationMode", IN(M_INIT))) return fmi3Error;
    const char *problem = model_check(&m->v);
    if (problem) {
        log_status(m, fmi3Error, "fmi3ExitInitializationMode: %s", problem);
        return fmi3Error;
    }
    m->dirty = 1;
    refresh(m);
    m->mode = (m->cs && !m->event_mode_used) ? M_STEP : M_EVENT;
    return fmi3OK;
}

EXPORT fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    Instance *m = c;
    int allowed = m->cs ? IN(M_STEP) | IN(M_EVENT) : IN(M_EVENT) | IN(M_CONTINUOUS);
    if (check_mode(m, "fmi3EnterEventMode", allowed)) return fmi3Error;
    m->mode = M_EVENT;
    return fmi3OK;
}

EXPORT fmi3Status fmi3Terminate(fmi3Instance c) {
    Instance *m = c;
    if (check_mode(m, "fmi3Terminate", IN(M_EVENT) | IN(M_CONTINUOUS) | IN(M_STEP)))
        return fmi3Error;
    m->mode = M_TERMINATED;
    return fmi3OK;
}

EXPORT fmi3Status fmi3Reset(fmi3Instance c) {
    Instance *m = c;
    memset(&m->v, 0, sizeof m->v);
    vars_defaults(&m->v);
    m->mode = M_INSTANTIATED;
    m->time = m->t0 = 0;
    m->dirty = 1;
    return fmi3OK;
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

EXPORT fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                 fmi3Boolean values[], size_t nValues) {
    Instance *m = c;
    if (check_access(m, "fmi3GetBoolean", vr, nvr, T_BOOL, nValues, 0)) return fmi3Error;
    refresh(m);
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        const VarInfo *vi = lookup(vr[i]);
        const Bool *p = ptr(m, vi);
        for (size_t j = 0; j < vi->count; j++) values[k++] = p[j] != 0;
    }
    return fmi3OK;
}

EXPORT fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                 const fmi3Boolean values[], size_t nValues) {
    Instance *m = c;
    if (check_access(m, "fmi3SetBoolean", vr, nvr, T_BOOL, nValues, 1)) return fmi3Error;
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        const VarInfo *vi = lookup(vr[i]);
        Bool *p = ptr(m, vi);
        for (size_t j = 0; j < vi->count; j++) p[j] = values[k++] ? 1 : 0;
    }
    m->dirty = 1;
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                fmi3String values[], size_t nValues) {
    Instance *m = c;
    if (check_access(m, "fmi3GetString", vr, nvr, T_STR, nValues, 0)) return fmi3Error;
    refresh(m);
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        const VarInfo *vi = lookup(vr[i]);
        Str *p = ptr(m, vi);
        for (size_t j = 0; j < vi->count; j++) values[k++] = p[j];
    }
    return fmi3OK;
}

EXPORT fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3String values[], size_t nValues) {
    Instance *m = c;
    if (check_access(m, "fmi3SetString", vr, nvr, T_STR, nValues, 1)) return fmi3Error;
    for (size_t k = 0; k < nValues; k++) {
        if (!values[k] || strlen(values[k]) >= STR_CAPACITY) {
            log_status(m, fmi3Error, "fmi3SetString: value %zu is NULL or longer than %d bytes", k,
                       STR_CAPACITY - 1);
            return fmi3Error;
        }
    }
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        const VarInfo *vi = lookup(vr[i]);
        Str *p = ptr(m, vi);
        for (size_t j = 0; j < vi->count; j++) strcpy(p[j], values[k++]);
    }
    m->dirty = 1;
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    Instance *m = c;
    if (check_access(m, "fmi3GetBinary", vr, nvr, T_BIN, nValues, 0)) return fmi3Error;
    refresh(m);
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        const VarInfo *vi = lookup(vr[i]);
        Bin *p = ptr(m, vi);
        for (size_t j = 0; j < vi->count; j++, k++) {
            valueSizes[k] = p[j].size;
            values[k] = p[j].data;
        }
    }
    return fmi3OK;
}

EXPORT fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const size_t valueSizes[], const fmi3Binary values[],
                                size_t nValues) {
    Instance *m = c;
    if (check_access(m, "fmi3SetBinary", vr, nvr, T_BIN, nValues, 1)) return fmi3Error;
    for (size_t k = 0; k < nValues; k++) {
        if (valueSizes[k] > STR_CAPACITY || (valueSizes[k] && !values[k])) {
            log_status(m, fmi3Error, "fmi3SetBinary: value %zu is NULL or longer than %d bytes", k,
                       STR_CAPACITY);
            return fmi3Error;
        }
    }
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        const VarInfo *vi = lookup(vr[i]);
        Bin *p = ptr(m, vi);
        for (size_t j = 0; j < vi->count; j++, k++) {
            p[j].size = valueSizes[k];
            if (valueSizes[k]) memcpy(p[j].data, values[k], valueSizes[k]);
        }
    }
    m->dirty = 1;
    return fmi3OK;
}

/* ---------------------------------------------------------------- not supported */

static fmi3Status unsupported(fmi3Instance c, const char *fn) {
    log_status(c, fmi3Error, "%s: not supported by this FMU", fn);
    return fmi3Error;
}
#define UNSUPPORTED(fn, ...) \
    EXPORT fmi3Status fn(fmi3Instance c, __VA_ARGS__) { return unsupported(c, #fn); }

UNSUPPORTED(fmi3GetClock, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
UNSUPPORTED(fmi3SetClock, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
UNSUPPORTED(fmi3GetNumberOfVariableDependencies, fmi3ValueReference vr, size_t *n)
UNSUPPORTED(fmi3GetVariableDependencies, fmi3ValueReference dependent, size_t elementIndices[],
            fmi3ValueReference independents[], size_t independentIndices[],
            fmi3DependencyKind kinds[], size_t n)
UNSUPPORTED(fmi3GetFMUState, fmi3FMUState *s)
UNSUPPORTED(fmi3SetFMUState, fmi3FMUState s)
UNSUPPORTED(fmi3FreeFMUState, fmi3FMUState *s)
UNSUPPORTED(fmi3SerializedFMUStateSize, fmi3FMUState s, size_t *size)
UNSUPPORTED(fmi3SerializeFMUState, fmi3FMUState s, fmi3Byte state[], size_t size)
UNSUPPORTED(fmi3DeserializeFMUState, const fmi3Byte state[], size_t size, fmi3FMUState *s)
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
    refresh(m);
    int changed = 0;
    double next = 0;
    int defined = model_event_update(&m->v, m->time, &changed, &next);
    m->dirty = 1;
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = false;
    if (terminateSimulation) *terminateSimulation = false;
    if (nominalsChanged) *nominalsChanged = false;
    if (valuesChanged) *valuesChanged = changed != 0;
    if (nextEventTimeDefined) *nextEventTimeDefined = defined != 0;
    if (nextEventTime) *nextEventTime = defined ? next : 0;
    return fmi3OK;
}

/* ---------------------------------------------------------------- Model Exchange */

static fmi3Status check_me(Instance *m, const char *fn, int allowed) {
    if (m->cs) {
        log_status(m, fmi3Error, "%s: a Model Exchange function, called on a Co-Simulation instance",
                   fn);
        return fmi3Error;
    }
    return check_mode(m, fn, allowed);
}

static fmi3Status check_count(Instance *m, const char *fn, const char *what, size_t n, size_t want) {
    if (n == want) return fmi3OK;
    log_status(m, fmi3Error, "%s: %s = %zu, but the model has %zu", fn, what, n, want);
    return fmi3Error;
}

EXPORT fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    Instance *m = c;
    if (check_me(m, "fmi3EnterContinuousTimeMode", IN(M_EVENT))) return fmi3Error;
    m->mode = M_CONTINUOUS;
    return fmi3OK;
}

EXPORT fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetPrior,
                                              fmi3Boolean *enterEventMode,
                                              fmi3Boolean *terminateSimulation) {
    Instance *m = c;
    if (check_me(m, "fmi3CompletedIntegratorStep", IN(M_CONTINUOUS))) return fmi3Error;
    *enterEventMode = false;
    *terminateSimulation = false;
    return fmi3OK;
}

EXPORT fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    Instance *m = c;
    if (check_me(m, "fmi3SetTime", IN(M_EVENT) | IN(M_CONTINUOUS))) return fmi3Error;
    m->time = time;
    m->dirty = 1;
    return fmi3OK;
}

EXPORT fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx) {
    Instance *m = c;
    if (check_me(m, "fmi3SetContinuousStates", IN(M_EVENT) | IN(M_CONTINUOUS))) return fmi3Error;
    if (check_count(m, "fmi3SetContinuousStates", "nContinuousStates", nx, NX)) return fmi3Error;
    vars_set_x(&m->v, x);
    m->dirty = 1;
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx) {
    Instance *m = c;
    if (check_me(m, "fmi3GetContinuousStateDerivatives", ~(IN(M_INSTANTIATED) | IN(M_CONFIGURATION))))
        return fmi3Error;
    if (check_count(m, "fmi3GetContinuousStateDerivatives", "nContinuousStates", nx, NX))
        return fmi3Error;
    refresh(m);
    vars_get_dx(&m->v, dx);
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz) {
    Instance *m = c;
    if (check_me(m, "fmi3GetEventIndicators", ~(IN(M_INSTANTIATED) | IN(M_CONFIGURATION))))
        return fmi3Error;
    if (check_count(m, "fmi3GetEventIndicators", "nEventIndicators", nz, NZ)) return fmi3Error;
    refresh(m);
    model_event_indicators(&m->v, m->time, z);
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    Instance *m = c;
    if (check_me(m, "fmi3GetContinuousStates", ~(IN(M_INSTANTIATED) | IN(M_CONFIGURATION))))
        return fmi3Error;
    if (check_count(m, "fmi3GetContinuousStates", "nContinuousStates", nx, NX)) return fmi3Error;
    refresh(m);
    vars_get_x(&m->v, x);
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    Instance *m = c;
    if (check_me(m, "fmi3GetNominalsOfContinuousStates", ~0)) return fmi3Error;
    if (check_count(m, "fmi3GetNominalsOfContinuousStates", "nContinuousStates", nx, NX))
        return fmi3Error;
    for (size_t i = 0; i < nx; i++) x[i] = 1.0;
    return fmi3OK;
}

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
    if (check_mode(m, "fmi3EnterStepMode", IN(M_EVENT))) return fmi3Error;
    m->mode = M_STEP;
    return fmi3OK;
}

EXPORT fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior,
                             fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                             fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *m = c;
    if (!m->cs) {
        log_status(m, fmi3Error, "fmi3DoStep: a Co-Simulation function, called on a Model Exchange instance");
        return fmi3Error;
    }
    if (check_mode(m, "fmi3DoStep", IN(M_STEP))) return fmi3Error;
    if (!(h >= 0)) {
        log_status(m, fmi3Error, "fmi3DoStep: negative communicationStepSize %.17g", h);
        return fmi3Error;
    }
    if (fabs(t - m->time) > 1e-9 * fmax(1.0, fabs(t))) {
        log_status(m, fmi3Error,
                   "fmi3DoStep: currentCommunicationPoint %.17g is not the time of the FMU %.17g",
                   t, m->time);
        return fmi3Error;
    }
    refresh(m);
    model_advance(&m->v, t, h);
    m->time = t + h;
    m->dirty = 1;
    if (eventHandlingNeeded) *eventHandlingNeeded = false;
    if (terminateSimulation) *terminateSimulation = false;
    if (earlyReturn) *earlyReturn = false;
    if (lastSuccessfulTime) *lastSuccessfulTime = m->time;
    return fmi3OK;
}
