/* What the FMI 2.0 layer (fmi_layer2.c) and the FMI 3.0 layer (fmi_layer3.c) share: the modes
 * and the instance, logging, the lookup of variables, the checks of mode and access, and the
 * functions that are the same in both standards but for the prefix (fmi2 / fmi3) of their names
 * and types.  Included once by each layer (it defines static and exported functions), after:
 *
 *   FMI_NS         the prefix, fmi2 or fmi3: FMI(Status) is fmi2Status or fmi3Status
 *   FMI_MAJOR      2 or 3, for the few differences decided here
 *   FMI_HANDLE     the instance handle type (fmi2Component, fmi3Instance)
 *   Callbacks      a type: what the layer keeps of the callbacks of the environment
 *   FMU_STATE, DESERIALIZE
 *                  FMUstate or FMUState, DeSerialize or Deserialize: words of function names
 *   NX_NAME, NZ_NAME, DERIVATIVES
 *                  the names of the state and event indicator counts in messages, and of the
 *                  function returning the derivatives (GetDerivatives or
 *                  GetContinuousStateDerivatives)
 *
 * and the layer defines emit_log(), which passes a formatted message to the environment's logger.
 * The status enums of both standards have the same values, so FMI(OK) ... FMI(Error) are used
 * for either.
 */
#ifndef CONFORMANCE_LAYER_COMMON_H
#define CONFORMANCE_LAYER_COMMON_H

#include <stdarg.h>
#include <stdlib.h>

#include "model.h"

#define EXPORT __attribute__((visibility("default")))

#define FMI_CAT_(a, b) a##b
#define FMI_CAT(a, b) FMI_CAT_(a, b)
#define FMI(name) FMI_CAT(FMI_NS, name) /* FMI(DoStep): fmi2DoStep or fmi3DoStep */
#define FMI_STR_(x) #x
#define FMI_STR(x) FMI_STR_(x)
#define FN(name) FMI_STR(FMI(name)) /* FN(DoStep): "fmi2DoStep" or "fmi3DoStep" */

/* FMI 2.0 knows no configuration mode; an FMI 2.0 instance never enters it */
typedef enum {
    M_INSTANTIATED, M_CONFIGURATION, M_INIT, M_EVENT, M_CONTINUOUS, M_STEP, M_TERMINATED
} Mode;
static const char *const MODE_NAMES[] = {"instantiated", "configuration", "initialization",
                                         "event", "continuous-time", "step", "terminated"};
#define IN(mode) (1 << (mode))
/* the modes after instantiation and configuration, where the values have been initialized */
#define INITIALIZED (~(IN(M_INSTANTIATED) | IN(M_CONFIGURATION)))

/* the names of the VarType values in the standard's words */
#if FMI_MAJOR == 2
#define NAME_F64 "Real"
#define NAME_I32 "Integer"
#else
#define NAME_F64 "Float64"
#define NAME_I32 "Int32"
#endif
static const char *const TYPE_NAMES[] = {NAME_F64, "Float32", "Int8", "UInt8", "Int16", "UInt16",
                                         NAME_I32, "UInt32", "Int64", "UInt64", "Boolean",
                                         "String", "Binary"};

typedef struct {
    Vars v;
    Mode mode;
    int cs;              /* Co-Simulation instance, else Model Exchange */
    int event_mode_used; /* FMI 3.0 Co-Simulation with event mode (always 0 for FMI 2.0) */
    int dirty;
    double time, t0;
    Callbacks cb;
    char name[128];
} Instance;

static void emit_log(Instance *m, FMI(Status) status, const char *category, const char *text);

static void log_status(Instance *m, FMI(Status) status, const char *fmt, ...) {
    char text[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    const char *category = status == FMI(Error)     ? "logStatusError"
                           : status == FMI(Discard) ? "logStatusDiscard"
                           : status == FMI(Warning) ? "logStatusWarning"
                                                    : "logAll";
    /* the message is passed preformatted: a logger need not handle the varargs */
    emit_log(m, status, category, text);
}

__attribute__((weak)) const char *model_check(const Vars *v) {
    (void)v;
    return NULL;
}

/* a new instance in instantiated mode with the start values, or NULL without memory */
static Instance *new_instance(const char *name, int cs, const Callbacks *cb) {
    Instance *m = calloc(1, sizeof(Instance));
    if (!m) return NULL;
    m->cb = *cb;
    m->cs = cs;
    snprintf(m->name, sizeof m->name, "%s", name);
    vars_defaults(&m->v);
    m->mode = M_INSTANTIATED;
    m->dirty = 1;
    return m;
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
    if (m->mode == M_INSTANTIATED || m->mode == M_CONFIGURATION || m->mode == M_INIT)
        model_initialize(&m->v, m->t0);
    m->v.time = m->time;
    model_update(&m->v, m->time);
    m->dirty = 0;
}

/* why variable vi cannot be set in the current mode (a format taking its name and vr), or NULL */
static const char *set_refusal(Instance *m, const VarInfo *vi) {
#if FMI_MAJOR == 2
    static const char *const input_refused = "input %s (vr %u) cannot be set after termination";
    static const char *const cs_discrete_refused =
        "discrete input %s (vr %u) cannot be set after termination";
#else
    static const char *const input_refused = "input %s (vr %u) cannot be set in this mode";
    static const char *const cs_discrete_refused =
        "discrete input %s (vr %u) cannot be set in this mode";
#endif
    Mode mode = m->mode;
    switch (vi->kind) {
    case K_STRUCTURAL:
#if FMI_MAJOR == 3
        if (mode == M_CONFIGURATION) return NULL;
        return "structural parameter %s (vr %u) may be set only in configuration mode";
#endif
        /* FMI 2.0: a structural parameter is a fixed one */
    case K_FIXED:
        if (mode == M_INSTANTIATED || mode == M_INIT) return NULL;
        return "fixed parameter %s (vr %u) may be set only before or during initialization";
    case K_INPUT_CONTINUOUS:
        if (mode != M_TERMINATED && mode != M_CONFIGURATION) return NULL;
        return input_refused;
    case K_INPUT_DISCRETE:
        if (mode == M_INSTANTIATED || mode == M_INIT || mode == M_EVENT ||
            (m->cs && mode == M_STEP))
            return NULL;
        if (m->cs) return cs_discrete_refused;
        return "discrete input %s (vr %u) may be set only in initialization or event mode";
    case K_OUTPUT:
        return "output %s (vr %u) cannot be set";
    case K_INDEPENDENT:
        return "independent variable %s (vr %u) cannot be set";
    default:
        return "local variable %s (vr %u) cannot be set";
    }
}

/* validate a get (set = 0) or set (set = 1) of the nvr variables vr[] of type want */
static FMI(Status) check_vars(Instance *m, const char *fn, const FMI(ValueReference) vr[],
                              size_t nvr, VarType want, int set) {
    for (size_t i = 0; i < nvr; i++) {
        const VarInfo *vi = lookup(vr[i]);
        if (!vi) {
            log_status(m, FMI(Error), "%s: unknown value reference %u", fn, vr[i]);
            return FMI(Error);
        }
        if (vi->type != want) {
            log_status(m, FMI(Error), "%s: variable %s (vr %u) is of type %s, not %s", fn,
                       vi->name, vi->vr, TYPE_NAMES[vi->type], TYPE_NAMES[want]);
            return FMI(Error);
        }
        if (set) {
            const char *why = set_refusal(m, vi);
            if (why) {
                char fmt[256];
                snprintf(fmt, sizeof fmt, "%%s: %s (%s mode)", why, MODE_NAMES[m->mode]);
                log_status(m, FMI(Error), fmt, fn, vi->name, vi->vr);
                return FMI(Error);
            }
        }
    }
    return FMI(OK);
}

/* allowed: the modes the call is allowed in, IN(mode) | ... */
static FMI(Status) check_mode(Instance *m, const char *fn, int allowed) {
    if (allowed & IN(m->mode)) return FMI(OK);
    log_status(m, FMI(Error), "%s: not allowed in %s mode", fn, MODE_NAMES[m->mode]);
    return FMI(Error);
}

/* a change of mode to `to`, refused outside the allowed modes; a mode change with dirty set
 * makes the next read recompute the values */
static FMI(Status) change_mode(Instance *m, const char *fn, int allowed, Mode to, int dirty) {
    if (check_mode(m, fn, allowed)) return FMI(Error);
    m->mode = to;
    if (dirty) m->dirty = 1;
    return FMI(OK);
}

/* a Model Exchange function: refused on a Co-Simulation instance and outside the allowed modes */
static FMI(Status) check_me(Instance *m, const char *fn, int allowed) {
    if (m->cs) {
        log_status(m, FMI(Error),
                   "%s: a Model Exchange function, called on a Co-Simulation instance", fn);
        return FMI(Error);
    }
    return check_mode(m, fn, allowed);
}

/* the length n of a vector argument (named what) must be the model's want */
static FMI(Status) check_count(Instance *m, const char *fn, const char *what, size_t n,
                               size_t want) {
    if (n == want) return FMI(OK);
    log_status(m, FMI(Error), "%s: %s = %zu, but the model has %zu", fn, what, n, want);
    return FMI(Error);
}

static FMI(Status) unsupported(FMI_HANDLE c, const char *fn) {
    log_status(c, FMI(Error), "%s: not supported by this FMU", fn);
    return FMI(Error);
}
/* an exported function fn (with the arguments after the instance) that only refuses */
#define UNSUPPORTED(fn, ...) \
    EXPORT FMI(Status) fn(FMI_HANDLE c, ##__VA_ARGS__) { return unsupported(c, FMI_STR(fn)); }

/* the FMU state functions, fmi2GetFMUstate ... fmi2DeSerializeFMUstate and fmi3GetFMUState ...
 * fmi3DeserializeFMUState (FMU_STATE and DESERIALIZE spell the words of the standard) */
#define STATE_FN(verb, ...) FMI(FMI_CAT(FMI_CAT(verb, FMU_STATE), __VA_ARGS__))
UNSUPPORTED(STATE_FN(Get, ), FMI(FMU_STATE) *s)
UNSUPPORTED(STATE_FN(Set, ), FMI(FMU_STATE) s)
UNSUPPORTED(STATE_FN(Free, ), FMI(FMU_STATE) *s)
UNSUPPORTED(STATE_FN(Serialized, Size), FMI(FMU_STATE) s, size_t *size)
UNSUPPORTED(STATE_FN(Serialize, ), FMI(FMU_STATE) s, FMI(Byte) state[], size_t size)
UNSUPPORTED(STATE_FN(DESERIALIZE, ), const FMI(Byte) state[], size_t size, FMI(FMU_STATE) *s)

/* the event iteration of fmi2NewDiscreteStates / fmi3UpdateDiscreteStates: whether the next
 * event time *next is defined; *changed when the continuous states were changed */
static int update_discrete_states(Instance *m, int *changed, double *next) {
    refresh(m);
    *changed = 0;
    *next = 0;
    int defined = model_event_update(&m->v, m->time, changed, next);
    m->dirty = 1;
    return defined;
}

/* the Co-Simulation step from t to t + h, after the checks of fmi2DoStep / fmi3DoStep */
static FMI(Status) do_step(Instance *m, double t, double h) {
    if (!m->cs) {
        log_status(m, FMI(Error),
                   FN(DoStep) ": a Co-Simulation function, called on a Model Exchange instance");
        return FMI(Error);
    }
    if (check_mode(m, FN(DoStep), IN(M_STEP))) return FMI(Error);
    if (!(h >= 0)) {
        log_status(m, FMI(Error), FN(DoStep) ": negative communicationStepSize %.17g", h);
        return FMI(Error);
    }
    if (fabs(t - m->time) > 1e-9 * fmax(1.0, fabs(t))) {
        log_status(m, FMI(Error),
                   FN(DoStep) ": currentCommunicationPoint %.17g is not the time of the FMU %.17g",
                   t, m->time);
        return FMI(Error);
    }
    refresh(m);
    model_advance(&m->v, t, h);
    m->time = t + h;
    m->dirty = 1;
    return FMI(OK);
}

/* ---------------------------------------------------------------- functions of both standards */

EXPORT FMI(Status) FMI(SetDebugLogging)(FMI_HANDLE c, FMI(Boolean) on, size_t n,
                                        const FMI(String) categories[]) {
    return FMI(OK);
}

EXPORT void FMI(FreeInstance)(FMI_HANDLE c) { free(c); }

EXPORT FMI(Status) FMI(ExitInitializationMode)(FMI_HANDLE c) {
    Instance *m = c;
    if (check_mode(m, FN(ExitInitializationMode), IN(M_INIT))) return FMI(Error);
    const char *problem = model_check(&m->v);
    if (problem) {
        log_status(m, FMI(Error), FN(ExitInitializationMode) ": %s", problem);
        return FMI(Error);
    }
    m->dirty = 1;
    refresh(m);
    m->mode = (m->cs && !m->event_mode_used) ? M_STEP : M_EVENT;
    return FMI(OK);
}

EXPORT FMI(Status) FMI(Terminate)(FMI_HANDLE c) {
    int allowed = IN(M_EVENT) | IN(M_CONTINUOUS) | IN(M_STEP);
    return change_mode(c, FN(Terminate), allowed, M_TERMINATED, 0);
}

EXPORT FMI(Status) FMI(Reset)(FMI_HANDLE c) {
    Instance *m = c;
    memset(&m->v, 0, sizeof m->v);
    vars_defaults(&m->v);
    m->mode = M_INSTANTIATED;
    m->time = m->t0 = 0;
    m->dirty = 1;
    return FMI(OK);
}

/* ---------------------------------------------------------------- Model Exchange */

EXPORT FMI(Status) FMI(EnterContinuousTimeMode)(FMI_HANDLE c) {
    Instance *m = c;
    if (check_me(m, FN(EnterContinuousTimeMode), IN(M_EVENT))) return FMI(Error);
    m->mode = M_CONTINUOUS;
    return FMI(OK);
}

EXPORT FMI(Status) FMI(CompletedIntegratorStep)(FMI_HANDLE c, FMI(Boolean) noSetPrior,
                                                FMI(Boolean) *enterEventMode,
                                                FMI(Boolean) *terminateSimulation) {
    Instance *m = c;
    if (check_me(m, FN(CompletedIntegratorStep), IN(M_CONTINUOUS))) return FMI(Error);
    *enterEventMode = 0;
    *terminateSimulation = 0;
    return FMI(OK);
}

EXPORT FMI(Status) FMI(SetTime)(FMI_HANDLE c, double time) {
    Instance *m = c;
    if (check_me(m, FN(SetTime), IN(M_EVENT) | IN(M_CONTINUOUS))) return FMI(Error);
    m->time = time;
    m->dirty = 1;
    return FMI(OK);
}

EXPORT FMI(Status) FMI(SetContinuousStates)(FMI_HANDLE c, const double x[], size_t nx) {
    Instance *m = c;
    if (check_me(m, FN(SetContinuousStates), IN(M_EVENT) | IN(M_CONTINUOUS))) return FMI(Error);
    if (check_count(m, FN(SetContinuousStates), NX_NAME, nx, NX)) return FMI(Error);
    vars_set_x(&m->v, x);
    m->dirty = 1;
    return FMI(OK);
}

/* a Model Exchange function returning the vector out[n] of a model with `want` elements (named
 * what in messages): the checks, then the statement fill, after the values were refreshed */
#define ME_VECTOR_GETTER(Name, what, want, fill)                                         \
    EXPORT FMI(Status) FMI(Name)(FMI_HANDLE c, double out[], size_t n) {                 \
        Instance *m = c;                                                                 \
        if (check_me(m, FN(Name), INITIALIZED)) return FMI(Error);                       \
        if (check_count(m, FN(Name), what, n, want)) return FMI(Error);                  \
        refresh(m);                                                                      \
        fill;                                                                            \
        return FMI(OK);                                                                  \
    }

ME_VECTOR_GETTER(DERIVATIVES, NX_NAME, NX, vars_get_dx(&m->v, out))
ME_VECTOR_GETTER(GetEventIndicators, NZ_NAME, NZ, model_event_indicators(&m->v, m->time, out))
ME_VECTOR_GETTER(GetContinuousStates, NX_NAME, NX, vars_get_x(&m->v, out))

EXPORT FMI(Status) FMI(GetNominalsOfContinuousStates)(FMI_HANDLE c, double x[], size_t nx) {
    Instance *m = c;
    if (check_me(m, FN(GetNominalsOfContinuousStates), ~0)) return FMI(Error);
    if (check_count(m, FN(GetNominalsOfContinuousStates), NX_NAME, nx, NX)) return FMI(Error);
    for (size_t i = 0; i < nx; i++) x[i] = 1.0;
    return FMI(OK);
}

#endif
