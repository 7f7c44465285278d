/*
 * FMI 2.0 interface (Model Exchange and Co-Simulation) over the model contract in fmu_model.h.
 * All variables are fmi2Real; the layer keeps the mode, checks value references, causality and
 * finiteness of what is set, and reports misuse as fmi2Error with a logged message.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FMU_LAYER_TABLES
#include "fmi2Functions.h"
#include "fmu_model.h"

typedef enum { MODE_INSTANTIATED, MODE_INIT, MODE_EVENT, MODE_CONT, MODE_STEP, MODE_TERMINATED,
               MODE_ERROR } Mode;

typedef struct {
    ModelData m;
    Mode mode;
    fmi2Type type;
    int dirty;
    int logging;
    char *name;
    fmi2CallbackFunctions cb;
} Instance;

/* The logger's message is itself a printf format: pass the formatted text with '%' doubled,
 * so importers that ignore the variadic arguments still show the complete message. */
static void log_msg(Instance *c, fmi2Status status, const char *fmt, ...) {
    char buf[MODEL_MESSAGE_SIZE], out[2 * MODEL_MESSAGE_SIZE];
    size_t i, j = 0;
    va_list ap;
    if (c == NULL || c->cb.logger == NULL) return;
    if (status < fmi2Error && !c->logging) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof(buf), fmt, ap);
    va_end(ap);
    for (i = 0; buf[i] != '\0' && j + 2 < sizeof(out); i++) {
        if (buf[i] == '%') out[j++] = '%';
        out[j++] = buf[i];
    }
    out[j] = '\0';
    c->cb.logger(c->cb.componentEnvironment, c->name, status,
                 status >= fmi2Error ? "logStatusError" : "logEvents", out);
}

static fmi2Status fail(Instance *c, const char *fmt, const char *arg) {
    log_msg(c, fmi2Error, fmt, arg);
    return fmi2Error;
}

#define CHECK_INSTANCE(c, fn)                        \
    if ((c) == NULL) return fmi2Error;               \
    if ((c)->mode == MODE_ERROR) return fail((c), "%s: the instance is in error state", fn)

static void refresh(Instance *c) {
    if (!c->dirty) return;
    if (c->mode == MODE_INSTANTIATED || c->mode == MODE_INIT) model_initialize(&c->m);
    model_evaluate(&c->m);
    c->dirty = 0;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *c = (Instance *)comp;
    (void)nCategories;
    (void)categories;
    CHECK_INSTANCE(c, "fmi2SetDebugLogging");
    c->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    Instance *c;
    int i;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL)
        return NULL;
    c = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (c == NULL) return NULL;
    memset(c, 0, sizeof(Instance));
    c->cb = *functions;
    c->logging = loggingOn ? 1 : 0;
    if (instanceName == NULL) instanceName = "";
    c->name = (char *)functions->allocateMemory(strlen(instanceName) + 1, 1);
    if (c->name == NULL) {
        functions->freeMemory(c);
        return NULL;
    }
    strcpy(c->name, instanceName);
    if (fmuGUID == NULL || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        log_msg(c, fmi2Error, "fmi2Instantiate: GUID \"%s\" does not match %s of model %s",
                fmuGUID ? fmuGUID : "(null)", INSTANTIATION_TOKEN, MODEL_NAME);
        functions->freeMemory(c->name);
        functions->freeMemory(c);
        return NULL;
    }
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        log_msg(c, fmi2Error, "fmi2Instantiate: unknown fmuType %d", (int)fmuType);
        functions->freeMemory(c->name);
        functions->freeMemory(c);
        return NULL;
    }
    c->type = fmuType;
    for (i = 0; i < N_VARS; i++) c->m.v[i] = START_VALUES[i];
    c->mode = MODE_INSTANTIATED;
    c->dirty = 1;
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    fmi2CallbackFreeMemory freeMemory;
    if (c == NULL) return;
    freeMemory = c->cb.freeMemory;
    freeMemory(c->name);
    freeMemory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *c = (Instance *)comp;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    CHECK_INSTANCE(c, "fmi2SetupExperiment");
    if (c->mode != MODE_INSTANTIATED)
        return fail(c, "%s: only allowed before initialization", "fmi2SetupExperiment");
    if (!isfinite(startTime)) return fail(c, "%s: startTime is not finite", "fmi2SetupExperiment");
    c->m.v[VR_time] = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    CHECK_INSTANCE(c, "fmi2EnterInitializationMode");
    if (c->mode != MODE_INSTANTIATED)
        return fail(c, "%s: only allowed after fmi2Instantiate", "fmi2EnterInitializationMode");
    c->mode = MODE_INIT;
    c->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    char msg[MODEL_MESSAGE_SIZE];
    CHECK_INSTANCE(c, "fmi2ExitInitializationMode");
    if (c->mode != MODE_INIT)
        return fail(c, "%s: only allowed in initialization mode", "fmi2ExitInitializationMode");
    if (model_check_parameters(&c->m, msg, sizeof(msg)) != 0) {
        c->mode = MODE_ERROR;
        return fail(c, "fmi2ExitInitializationMode: %s", msg);
    }
    model_initialize(&c->m);
    model_evaluate(&c->m);
    c->dirty = 0;
    c->mode = c->type == fmi2ModelExchange ? MODE_EVENT : MODE_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (c == NULL) return fmi2Error;
    c->mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    int i;
    if (c == NULL) return fmi2Error;
    for (i = 0; i < N_VARS; i++) c->m.v[i] = START_VALUES[i];
    memset(c->m.work, 0, sizeof(c->m.work));
    c->mode = MODE_INSTANTIATED;
    c->dirty = 1;
    return fmi2OK;
}

static fmi2Status check_vrs(Instance *c, const fmi2ValueReference vr[], size_t nvr,
                            const char *fn) {
    size_t i;
    char buf[64];
    if (nvr > 0 && vr == NULL) return fail(c, "%s: vr is NULL", fn);
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VARS) {
            snprintf(buf, sizeof(buf), "%u", (unsigned)vr[i]);
            log_msg(c, fmi2Error, "%s: unknown value reference %s", fn, buf);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    CHECK_INSTANCE(c, "fmi2GetReal");
    if (check_vrs(c, vr, nvr, "fmi2GetReal") != fmi2OK) return fmi2Error;
    if (nvr > 0 && value == NULL) return fail(c, "%s: value is NULL", "fmi2GetReal");
    refresh(c);
    for (i = 0; i < nvr; i++) value[i] = c->m.v[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    CHECK_INSTANCE(c, "fmi2SetReal");
    if (check_vrs(c, vr, nvr, "fmi2SetReal") != fmi2OK) return fmi2Error;
    if (nvr > 0 && value == NULL) return fail(c, "%s: value is NULL", "fmi2SetReal");
    for (i = 0; i < nvr; i++) {
        char causality = VAR_CAUSALITY[vr[i]];
        const char *name = VAR_NAMES[vr[i]];
        if (causality == 'p') {
            if (c->mode != MODE_INSTANTIATED && c->mode != MODE_INIT) {
                log_msg(c, fmi2Error,
                        "fmi2SetReal: parameter %s is fixed and cannot be set after "
                        "initialization", name);
                return fmi2Error;
            }
        } else if (causality != 'u') {
            return fail(c, "fmi2SetReal: %s is not an input or parameter and cannot be set", name);
        }
        if (!isfinite(value[i])) {
            log_msg(c, fmi2Error, "fmi2SetReal: %s = %g, but a finite value is expected", name,
                    value[i]);
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; i++) c->m.v[vr[i]] = value[i];
    c->dirty = 1;
    return fmi2OK;
}

static fmi2Status no_variables(Instance *c, size_t nvr, const char *fn) {
    CHECK_INSTANCE(c, fn);
    if (nvr > 0) return fail(c, "%s: the model has no variables of this type", fn);
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    (void)vr;
    (void)value;
    return no_variables((Instance *)comp, nvr, "fmi2GetInteger");
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return no_variables((Instance *)comp, nvr, "fmi2GetBoolean");
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr;
    (void)value;
    return no_variables((Instance *)comp, nvr, "fmi2GetString");
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    (void)vr;
    (void)value;
    return no_variables((Instance *)comp, nvr, "fmi2SetInteger");
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return no_variables((Instance *)comp, nvr, "fmi2SetBoolean");
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr;
    (void)value;
    return no_variables((Instance *)comp, nvr, "fmi2SetString");
}

/* FMU state: a copy of the instance data (model variables, cache, mode). */
typedef struct {
    ModelData m;
    Mode mode;
    int dirty;
} Snapshot;

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    Instance *c = (Instance *)comp;
    Snapshot *s;
    CHECK_INSTANCE(c, "fmi2GetFMUstate");
    if (state == NULL) return fail(c, "%s: state is NULL", "fmi2GetFMUstate");
    s = (Snapshot *)*state;
    if (s == NULL) {
        s = (Snapshot *)c->cb.allocateMemory(1, sizeof(Snapshot));
        if (s == NULL) return fail(c, "%s: out of memory", "fmi2GetFMUstate");
    }
    s->m = c->m;
    s->mode = c->mode;
    s->dirty = c->dirty;
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state) {
    Instance *c = (Instance *)comp;
    const Snapshot *s = (const Snapshot *)state;
    CHECK_INSTANCE(c, "fmi2SetFMUstate");
    if (s == NULL) return fail(c, "%s: state is NULL", "fmi2SetFMUstate");
    c->m = s->m;
    c->mode = s->mode;
    c->dirty = s->dirty;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    Instance *c = (Instance *)comp;
    if (c == NULL) return fmi2Error;
    if (state != NULL && *state != NULL) {
        c->cb.freeMemory(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size) {
    Instance *c = (Instance *)comp;
    (void)state;
    CHECK_INSTANCE(c, "fmi2SerializedFMUstateSize");
    if (size == NULL) return fail(c, "%s: size is NULL", "fmi2SerializedFMUstateSize");
    *size = sizeof(Snapshot);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte serialized[],
                                 size_t size) {
    Instance *c = (Instance *)comp;
    CHECK_INSTANCE(c, "fmi2SerializeFMUstate");
    if (state == NULL || serialized == NULL || size < sizeof(Snapshot))
        return fail(c, "%s: state, buffer or size is invalid", "fmi2SerializeFMUstate");
    memcpy(serialized, state, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serialized[], size_t size,
                                   fmi2FMUstate *state) {
    Instance *c = (Instance *)comp;
    Snapshot *s;
    CHECK_INSTANCE(c, "fmi2DeSerializeFMUstate");
    if (serialized == NULL || state == NULL || size != sizeof(Snapshot))
        return fail(c, "%s: buffer, size or state is invalid", "fmi2DeSerializeFMUstate");
    s = (Snapshot *)*state;
    if (s == NULL) {
        s = (Snapshot *)c->cb.allocateMemory(1, sizeof(Snapshot));
        if (s == NULL) return fail(c, "%s: out of memory", "fmi2DeSerializeFMUstate");
    }
    memcpy(s, serialized, sizeof(Snapshot));
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown;
    (void)nUnknown;
    (void)vKnown;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return fail((Instance *)comp, "%s: not provided (providesDirectionalDerivative=false)",
                "fmi2GetDirectionalDerivative");
}

/* ---- Model Exchange ---- */

#define CHECK_ME(c, fn)                                                    \
    CHECK_INSTANCE(c, fn);                                                 \
    if ((c)->type != fmi2ModelExchange)                                    \
        return fail((c), "%s: only for Model Exchange instances", fn)

fmi2Status fmi2EnterEventMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    CHECK_ME(c, "fmi2EnterEventMode");
    c->mode = MODE_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info) {
    Instance *c = (Instance *)comp;
    CHECK_ME(c, "fmi2NewDiscreteStates");
    if (info == NULL) return fail(c, "%s: eventInfo is NULL", "fmi2NewDiscreteStates");
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    CHECK_ME(c, "fmi2EnterContinuousTimeMode");
    c->mode = MODE_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    Instance *c = (Instance *)comp;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_ME(c, "fmi2CompletedIntegratorStep");
    if (enterEventMode) *enterEventMode = fmi2False;
    if (terminateSimulation) *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time) {
    Instance *c = (Instance *)comp;
    CHECK_ME(c, "fmi2SetTime");
    if (!isfinite(time)) return fail(c, "%s: time is not finite", "fmi2SetTime");
    c->m.v[VR_time] = time;
    c->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx) {
    Instance *c = (Instance *)comp;
    size_t i;
    CHECK_ME(c, "fmi2SetContinuousStates");
    if (nx != N_STATES || (nx > 0 && x == NULL))
        return fail(c, "%s: wrong number of states or NULL pointer", "fmi2SetContinuousStates");
    for (i = 0; i < nx; i++) {
        if (!isfinite(x[i])) {
            log_msg(c, fmi2Error, "fmi2SetContinuousStates: state %s = %g is not finite",
                    VAR_NAMES[STATE_VRS[i]], x[i]);
            return fmi2Error;
        }
    }
    for (i = 0; i < nx; i++) c->m.v[STATE_VRS[i]] = x[i];
    c->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx) {
    Instance *c = (Instance *)comp;
    size_t i;
    CHECK_ME(c, "fmi2GetDerivatives");
    if (nx != N_STATES || (nx > 0 && derivatives == NULL))
        return fail(c, "%s: wrong number of states or NULL pointer", "fmi2GetDerivatives");
    refresh(c);
    for (i = 0; i < nx; i++) derivatives[i] = c->m.v[DERIV_VRS[i]];
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[], size_t ni) {
    Instance *c = (Instance *)comp;
    (void)eventIndicators;
    CHECK_ME(c, "fmi2GetEventIndicators");
    if (ni != 0) return fail(c, "%s: the model has no event indicators", "fmi2GetEventIndicators");
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx) {
    Instance *c = (Instance *)comp;
    size_t i;
    CHECK_ME(c, "fmi2GetContinuousStates");
    if (nx != N_STATES || (nx > 0 && x == NULL))
        return fail(c, "%s: wrong number of states or NULL pointer", "fmi2GetContinuousStates");
    refresh(c);
    for (i = 0; i < nx; i++) x[i] = c->m.v[STATE_VRS[i]];
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[],
                                             size_t nx) {
    Instance *c = (Instance *)comp;
    size_t i;
    CHECK_ME(c, "fmi2GetNominalsOfContinuousStates");
    if (nx != N_STATES || (nx > 0 && x_nominal == NULL))
        return fail(c, "%s: wrong number of states or NULL pointer",
                    "fmi2GetNominalsOfContinuousStates");
    for (i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}

/* ---- Co-Simulation ---- */

#define CHECK_CS(c, fn)                                                    \
    CHECK_INSTANCE(c, fn);                                                 \
    if ((c)->type != fmi2CoSimulation)                                     \
        return fail((c), "%s: only for Co-Simulation instances", fn)

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fail((Instance *)comp, "%s: not supported (canInterpolateInputs=false)",
                "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fail((Instance *)comp, "%s: not supported (maxOutputDerivativeOrder=0)",
                "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = (Instance *)comp;
    char msg[MODEL_MESSAGE_SIZE];
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_CS(c, "fmi2DoStep");
    if (c->mode != MODE_STEP) return fail(c, "%s: only allowed after initialization", "fmi2DoStep");
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize) ||
        !isfinite(currentCommunicationPoint)) {
        log_msg(c, fmi2Error, "fmi2DoStep: communicationStepSize = %g, but a finite h > 0 is "
                "expected", communicationStepSize);
        return fmi2Error;
    }
    c->m.v[VR_time] = currentCommunicationPoint;
    if (model_do_step(&c->m, communicationStepSize, msg, sizeof(msg)) != 0) {
        c->mode = MODE_ERROR;
        log_msg(c, fmi2Error, "fmi2DoStep at t = %g: %s", currentCommunicationPoint, msg);
        return fmi2Error;
    }
    c->m.v[VR_time] = currentCommunicationPoint + communicationStepSize;
    model_evaluate(&c->m);
    c->dirty = 0;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    return fail((Instance *)comp, "%s: steps complete synchronously; nothing to cancel",
                "fmi2CancelStep");
}

static fmi2Status no_status(fmi2Component comp, const char *fn) {
    return fail((Instance *)comp, "%s: no asynchronous step status (fmi2DoStep never pending)",
                fn);
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return no_status(comp, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    Instance *c = (Instance *)comp;
    CHECK_CS(c, "fmi2GetRealStatus");
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = c->m.v[VR_time];
        return fmi2OK;
    }
    return no_status(comp, "fmi2GetRealStatus");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return no_status(comp, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s;
    (void)value;
    return no_status(comp, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return no_status(comp, "fmi2GetStringStatus");
}
