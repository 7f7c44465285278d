/* A generic FMI 2.0 layer (Model Exchange and Co-Simulation in one library) over the model API
 * of model.h.  Written for the conformance FMUs of the fleetcert tests.
 *
 * Illegal calls are refused with fmi2Error and a message through the logger (category
 * "logStatusError"); a refused call changes nothing and the instance stays usable.
 */
#include <stdarg.h>
#include <stdlib.h>

#include "model.h"

#define EXPORT __attribute__((visibility("default")))

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum {
    fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated
} fmi2StatusKind;
typedef struct {
    fmi2Boolean newDiscreteStatesNeeded;
    fmi2Boolean terminateSimulation;
    fmi2Boolean nominalsOfContinuousStatesChanged;
    fmi2Boolean valuesOfContinuousStatesChanged;
    fmi2Boolean nextEventTimeDefined;
    fmi2Real nextEventTime;
} fmi2EventInfo;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef enum { M_INSTANTIATED, M_INIT, M_EVENT, M_CONTINUOUS, M_STEP, M_TERMINATED } Mode;
static const char *const MODE_NAMES[] = {"instantiated", "initialization", "event",
                                         "continuous-time", "step", "terminated"};
static const char *const TYPE_NAMES[] = {"Real", "Float32", "Int8", "UInt8", "Int16", "UInt16",
                                         "Integer", "UInt32", "Int64", "UInt64", "Boolean",
                                         "String", "Binary"};

typedef struct {
    Vars v;
    Mode mode;
    int cs; /* Co-Simulation instance, else Model Exchange */
    int dirty;
    double time, t0;
    fmi2CallbackFunctions cb;
    char name[128];
} Instance;

static void log_status(Instance *m, fmi2Status status, const char *fmt, ...) {
    if (!m->cb.logger) return;
    char text[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    const char *category = status == fmi2Error     ? "logStatusError"
                           : status == fmi2Discard ? "logStatusDiscard"
                           : status == fmi2Warning ? "logStatusWarning"
                                                   : "logAll";
    /* the message is passed preformatted: a logger need not handle the varargs */
    m->cb.logger(m->cb.componentEnvironment, m->name, status, category, text);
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

/* recompute what the outputs and derivatives depend on */
static void refresh(Instance *m) {
    if (!m->dirty) return;
    if (m->mode == M_INSTANTIATED || m->mode == M_INIT) model_initialize(&m->v, m->t0);
    m->v.time = m->time;
    model_update(&m->v, m->time);
    m->dirty = 0;
}

static const char *set_refusal(Instance *m, const VarInfo *vi) {
    Mode mode = m->mode;
    switch (vi->kind) {
    case K_FIXED:
    case K_STRUCTURAL:
        if (mode == M_INSTANTIATED || mode == M_INIT) return NULL;
        return "fixed parameter %s (vr %u) may be set only before or during initialization";
    case K_INPUT_CONTINUOUS:
        if (mode != M_TERMINATED) return NULL;
        return "input %s (vr %u) cannot be set after termination";
    case K_INPUT_DISCRETE:
        if (mode == M_INSTANTIATED || mode == M_INIT || mode == M_EVENT || (m->cs && mode == M_STEP))
            return NULL;
        if (m->cs) return "discrete input %s (vr %u) cannot be set after termination";
        return "discrete input %s (vr %u) may be set only in initialization or event mode";
    case K_OUTPUT:
        return "output %s (vr %u) cannot be set";
    case K_INDEPENDENT:
        return "independent variable %s (vr %u) cannot be set";
    default:
        return "local variable %s (vr %u) cannot be set";
    }
}

/* validate a get (set = 0) or set (set = 1) of nvr variables of type want */
static fmi2Status check_access(Instance *m, const char *fn, const fmi2ValueReference vr[],
                               size_t nvr, VarType want, int set) {
    for (size_t i = 0; i < nvr; i++) {
        const VarInfo *vi = lookup(vr[i]);
        if (!vi) {
            log_status(m, fmi2Error, "%s: unknown value reference %u", fn, vr[i]);
            return fmi2Error;
        }
        if (vi->type != want) {
            log_status(m, fmi2Error, "%s: variable %s (vr %u) is of type %s, not %s", fn,
                       vi->name, vi->vr, TYPE_NAMES[vi->type], TYPE_NAMES[want]);
            return fmi2Error;
        }
        if (set) {
            const char *why = set_refusal(m, vi);
            if (why) {
                char fmt[256];
                snprintf(fmt, sizeof fmt, "%%s: %s (%s mode)", why, MODE_NAMES[m->mode]);
                log_status(m, fmi2Error, fmt, fn, vi->name, vi->vr);
                return fmi2Error;
            }
        }
    }
    return fmi2OK;
}

static fmi2Status check_mode(Instance *m, const char *fn, int allowed) {
    if (allowed & (1 << m->mode)) return fmi2OK;
    log_status(m, fmi2Error, "%s: not allowed in %s mode", fn, MODE_NAMES[m->mode]);
    return fmi2Error;
}
#define IN(mode) (1 << (mode))

/* ---------------------------------------------------------------- common functions */

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                      const fmi2String categories[]) {
    return fmi2OK;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    if (!functions || !name) return NULL;
    if (!guid || strcmp(guid, GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "fmi2Instantiate: wrong GUID");
        return NULL;
    }
    Instance *m = calloc(1, sizeof(Instance));
    if (!m) return NULL;
    m->cb = *functions;
    m->cs = type == fmi2CoSimulation;
    snprintf(m->name, sizeof m->name, "%s", name);
    vars_defaults(&m->v);
    m->mode = M_INSTANTIATED;
    m->dirty = 1;
    return m;
}

EXPORT void fmi2FreeInstance(fmi2Component c) { free(c); }

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stopDef, fmi2Real stop) {
    Instance *m = c;
    if (check_mode(m, "fmi2SetupExperiment", IN(M_INSTANTIATED))) return fmi2Error;
    m->t0 = m->time = start;
    m->dirty = 1;
    return fmi2OK;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *m = c;
    if (check_mode(m, "fmi2EnterInitializationMode", IN(M_INSTANTIATED))) return fmi2Error;
    m->mode = M_INIT;
    m->dirty = 1;
    return fmi2OK;
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *m = c;
    if (check_mode(m, "fmi2ExitInitializationMode", IN(M_INIT))) return fmi2Error;
    const char *problem = model_check(&m->v);
    if (problem) {
        log_status(m, fmi2Error, "fmi2ExitInitializationMode: %s", problem);
        return fmi2Error;
    }
    m->dirty = 1;
    refresh(m);
    m->mode = m->cs ? M_STEP : M_EVENT;
    return fmi2OK;
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *m = c;
    if (check_mode(m, "fmi2Terminate", IN(M_EVENT) | IN(M_CONTINUOUS) | IN(M_STEP)))
        return fmi2Error;
    m->mode = M_TERMINATED;
    return fmi2OK;
}

EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    Instance *m = c;
    memset(&m->v, 0, sizeof m->v);
    vars_defaults(&m->v);
    m->mode = M_INSTANTIATED;
    m->time = m->t0 = 0;
    m->dirty = 1;
    return fmi2OK;
}

/* ---------------------------------------------------------------- get and set */

#define GET_SET(Name, CType, TT)                                                                \
    EXPORT fmi2Status fmi2Get##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, \
                                    CType value[]) {                                            \
        Instance *m = c;                                                                        \
        if (check_access(m, "fmi2Get" #Name, vr, nvr, TT, 0)) return fmi2Error;                 \
        refresh(m);                                                                             \
        for (size_t i = 0; i < nvr; i++) memcpy(&value[i], ptr(m, lookup(vr[i])), sizeof(CType)); \
        return fmi2OK;                                                                          \
    }                                                                                           \
    EXPORT fmi2Status fmi2Set##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, \
                                    const CType value[]) {                                      \
        Instance *m = c;                                                                        \
        if (check_access(m, "fmi2Set" #Name, vr, nvr, TT, 1)) return fmi2Error;                 \
        for (size_t i = 0; i < nvr; i++) memcpy(ptr(m, lookup(vr[i])), &value[i], sizeof(CType)); \
        m->dirty = 1;                                                                           \
        return fmi2OK;                                                                          \
    }

GET_SET(Real, fmi2Real, T_F64)
GET_SET(Integer, fmi2Integer, T_I32)
GET_SET(Boolean, fmi2Boolean, T_BOOL)

EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                fmi2String value[]) {
    Instance *m = c;
    if (check_access(m, "fmi2GetString", vr, nvr, T_STR, 0)) return fmi2Error;
    refresh(m);
    for (size_t i = 0; i < nvr; i++) value[i] = ptr(m, lookup(vr[i]));
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                const fmi2String value[]) {
    Instance *m = c;
    if (check_access(m, "fmi2SetString", vr, nvr, T_STR, 1)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (!value[i] || strlen(value[i]) >= STR_CAPACITY) {
            log_status(m, fmi2Error, "fmi2SetString: value of %s (vr %u) is NULL or longer than %d bytes",
                       lookup(vr[i])->name, vr[i], STR_CAPACITY - 1);
            return fmi2Error;
        }
    }
    for (size_t i = 0; i < nvr; i++) strcpy(ptr(m, lookup(vr[i])), value[i]);
    m->dirty = 1;
    return fmi2OK;
}

/* ---------------------------------------------------------------- not supported */

static fmi2Status unsupported(fmi2Component c, const char *fn) {
    log_status(c, fmi2Error, "%s: not supported by this FMU", fn);
    return fmi2Error;
}
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    return unsupported(c, "fmi2GetFMUstate");
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    return unsupported(c, "fmi2SetFMUstate");
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    return unsupported(c, "fmi2FreeFMUstate");
}
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    return unsupported(c, "fmi2SerializedFMUstateSize");
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    return unsupported(c, "fmi2SerializeFMUstate");
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                          fmi2FMUstate *s) {
    return unsupported(c, "fmi2DeSerializeFMUstate");
}
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                               size_t nu, const fmi2ValueReference k[], size_t nk,
                                               const fmi2Real dk[], fmi2Real du[]) {
    return unsupported(c, "fmi2GetDirectionalDerivative");
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                              size_t n, const fmi2Integer order[],
                                              const fmi2Real v[]) {
    return unsupported(c, "fmi2SetRealInputDerivatives");
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                               size_t n, const fmi2Integer order[], fmi2Real v[]) {
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

/* ---------------------------------------------------------------- Model Exchange */

static fmi2Status check_me(Instance *m, const char *fn, int allowed) {
    if (m->cs) {
        log_status(m, fmi2Error, "%s: a Model Exchange function, called on a Co-Simulation instance",
                   fn);
        return fmi2Error;
    }
    return check_mode(m, fn, allowed);
}

static fmi2Status check_count(Instance *m, const char *fn, const char *what, size_t n, size_t want) {
    if (n == want) return fmi2OK;
    log_status(m, fmi2Error, "%s: %s = %zu, but the model has %zu", fn, what, n, want);
    return fmi2Error;
}

EXPORT fmi2Status fmi2EnterEventMode(fmi2Component c) {
    Instance *m = c;
    if (check_me(m, "fmi2EnterEventMode", IN(M_EVENT) | IN(M_CONTINUOUS))) return fmi2Error;
    m->mode = M_EVENT;
    return fmi2OK;
}

EXPORT fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    Instance *m = c;
    if (check_me(m, "fmi2NewDiscreteStates", IN(M_EVENT))) return fmi2Error;
    refresh(m);
    int changed = 0;
    double next = 0;
    int defined = model_event_update(&m->v, m->time, &changed, &next);
    m->dirty = 1;
    info->newDiscreteStatesNeeded = 0;
    info->terminateSimulation = 0;
    info->nominalsOfContinuousStatesChanged = 0;
    info->valuesOfContinuousStatesChanged = changed;
    info->nextEventTimeDefined = defined;
    info->nextEventTime = defined ? next : 0;
    return fmi2OK;
}

EXPORT fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    Instance *m = c;
    if (check_me(m, "fmi2EnterContinuousTimeMode", IN(M_EVENT))) return fmi2Error;
    m->mode = M_CONTINUOUS;
    return fmi2OK;
}

EXPORT fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetPrior,
                                              fmi2Boolean *enterEventMode,
                                              fmi2Boolean *terminateSimulation) {
    Instance *m = c;
    if (check_me(m, "fmi2CompletedIntegratorStep", IN(M_CONTINUOUS))) return fmi2Error;
    *enterEventMode = 0;
    *terminateSimulation = 0;
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    Instance *m = c;
    if (check_me(m, "fmi2SetTime", IN(M_EVENT) | IN(M_CONTINUOUS))) return fmi2Error;
    m->time = time;
    m->dirty = 1;
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Instance *m = c;
    if (check_me(m, "fmi2SetContinuousStates", IN(M_EVENT) | IN(M_CONTINUOUS))) return fmi2Error;
    if (check_count(m, "fmi2SetContinuousStates", "nx", nx, NX)) return fmi2Error;
    vars_set_x(&m->v, x);
    m->dirty = 1;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Instance *m = c;
    if (check_me(m, "fmi2GetDerivatives", ~IN(M_INSTANTIATED))) return fmi2Error;
    if (check_count(m, "fmi2GetDerivatives", "nx", nx, NX)) return fmi2Error;
    refresh(m);
    vars_get_dx(&m->v, dx);
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    Instance *m = c;
    if (check_me(m, "fmi2GetEventIndicators", ~IN(M_INSTANTIATED))) return fmi2Error;
    if (check_count(m, "fmi2GetEventIndicators", "ni", nz, NZ)) return fmi2Error;
    refresh(m);
    model_event_indicators(&m->v, m->time, z);
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Instance *m = c;
    if (check_me(m, "fmi2GetContinuousStates", ~IN(M_INSTANTIATED))) return fmi2Error;
    if (check_count(m, "fmi2GetContinuousStates", "nx", nx, NX)) return fmi2Error;
    refresh(m);
    vars_get_x(&m->v, x);
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Instance *m = c;
    if (check_me(m, "fmi2GetNominalsOfContinuousStates", ~0)) return fmi2Error;
    if (check_count(m, "fmi2GetNominalsOfContinuousStates", "nx", nx, NX)) return fmi2Error;
    for (size_t i = 0; i < nx; i++) x[i] = 1.0;
    return fmi2OK;
}

/* ---------------------------------------------------------------- Co-Simulation */

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *m = c;
    if (!m->cs) {
        log_status(m, fmi2Error, "fmi2DoStep: a Co-Simulation function, called on a Model Exchange instance");
        return fmi2Error;
    }
    if (check_mode(m, "fmi2DoStep", IN(M_STEP))) return fmi2Error;
    if (!(h >= 0)) {
        log_status(m, fmi2Error, "fmi2DoStep: negative communicationStepSize %.17g", h);
        return fmi2Error;
    }
    if (fabs(t - m->time) > 1e-9 * fmax(1.0, fabs(t))) {
        log_status(m, fmi2Error,
                   "fmi2DoStep: currentCommunicationPoint %.17g is not the time of the FMU %.17g",
                   t, m->time);
        return fmi2Error;
    }
    refresh(m);
    model_advance(&m->v, t, h);
    m->time = t + h;
    m->dirty = 1;
    return fmi2OK;
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

EXPORT fmi2Status fmi2GetStatus(fmi2Component c, fmi2StatusKind s, fmi2Status *value) {
    *value = fmi2OK;
    return s == fmi2DoStepStatus ? fmi2OK : fmi2Discard;
}
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, fmi2StatusKind s, fmi2Real *value) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = ((Instance *)c)->time;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, fmi2StatusKind s, fmi2Integer *value) {
    return fmi2Discard;
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, fmi2StatusKind s, fmi2Boolean *value) {
    if (s != fmi2Terminated) return fmi2Discard;
    *value = 0;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, fmi2StatusKind s, fmi2String *value) {
    return fmi2Discard;
}
