/* A generic FMI 2.0 layer (Model Exchange and Co-Simulation in one library) over the model API
 * of model.h.  Written for the conformance FMUs of the fleetcert tests.
 *
 * Illegal calls are refused with fmi2Error and a message through the logger (category
 * "logStatusError"); a refused call changes nothing and the instance stays usable.  What this
 * layer shares with the FMI 3.0 layer (modes, checks, logging, the functions alike in both
 * standards) is in layer_common.h.
 */
#include "fmi2_types.h" /* tests/broken_models */

/* the parameters of layer_common.h (see there) */
#define FMI_NS fmi2
#define FMI_MAJOR 2
#define FMI_HANDLE fmi2Component
#define NX_NAME "nx"
#define NZ_NAME "ni"
#define FMU_STATE FMUstate
#define DESERIALIZE DeSerialize
#define DERIVATIVES GetDerivatives
typedef fmi2CallbackFunctions Callbacks;

#include "layer_common.h"

static void emit_log(Instance *m, fmi2Status status, const char *category, const char *text) {
    if (m->cb.logger) m->cb.logger(m->cb.componentEnvironment, m->name, status, category, text);
}

/* ---------------------------------------------------------------- common functions */

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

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
    return new_instance(name, type == fmi2CoSimulation, functions);
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stopDef, fmi2Real stop) {
    Instance *m = c;
    if (check_mode(m, "fmi2SetupExperiment", IN(M_INSTANTIATED))) return fmi2Error;
    m->t0 = m->time = start;
    m->dirty = 1;
    return fmi2OK;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return change_mode(c, "fmi2EnterInitializationMode", IN(M_INSTANTIATED), M_INIT, 1);
}

/* ---------------------------------------------------------------- get and set */

#define GET_SET(Name, CType, TT)                                                                \
    EXPORT fmi2Status fmi2Get##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, \
                                    CType value[]) {                                            \
        Instance *m = c;                                                                        \
        if (check_vars(m, "fmi2Get" #Name, vr, nvr, TT, 0)) return fmi2Error;                   \
        refresh(m);                                                                             \
        for (size_t i = 0; i < nvr; i++) memcpy(&value[i], ptr(m, lookup(vr[i])), sizeof(CType)); \
        return fmi2OK;                                                                          \
    }                                                                                           \
    EXPORT fmi2Status fmi2Set##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, \
                                    const CType value[]) {                                      \
        Instance *m = c;                                                                        \
        if (check_vars(m, "fmi2Set" #Name, vr, nvr, TT, 1)) return fmi2Error;                   \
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
    if (check_vars(m, "fmi2GetString", vr, nvr, T_STR, 0)) return fmi2Error;
    refresh(m);
    for (size_t i = 0; i < nvr; i++) value[i] = ptr(m, lookup(vr[i]));
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                const fmi2String value[]) {
    Instance *m = c;
    if (check_vars(m, "fmi2SetString", vr, nvr, T_STR, 1)) return fmi2Error;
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

UNSUPPORTED(fmi2GetDirectionalDerivative, const fmi2ValueReference u[], size_t nu,
            const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[])
UNSUPPORTED(fmi2SetRealInputDerivatives, const fmi2ValueReference vr[], size_t n,
            const fmi2Integer order[], const fmi2Real v[])
UNSUPPORTED(fmi2GetRealOutputDerivatives, const fmi2ValueReference vr[], size_t n,
            const fmi2Integer order[], fmi2Real v[])

/* ---------------------------------------------------------------- Model Exchange */

EXPORT fmi2Status fmi2EnterEventMode(fmi2Component c) {
    Instance *m = c;
    if (check_me(m, "fmi2EnterEventMode", IN(M_EVENT) | IN(M_CONTINUOUS))) return fmi2Error;
    m->mode = M_EVENT;
    return fmi2OK;
}

EXPORT fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    Instance *m = c;
    if (check_me(m, "fmi2NewDiscreteStates", IN(M_EVENT))) return fmi2Error;
    int changed;
    double next;
    int defined = update_discrete_states(m, &changed, &next);
    info->newDiscreteStatesNeeded = 0;
    info->terminateSimulation = 0;
    info->nominalsOfContinuousStatesChanged = 0;
    info->valuesOfContinuousStatesChanged = changed;
    info->nextEventTimeDefined = defined;
    info->nextEventTime = defined ? next : 0;
    return fmi2OK;
}

/* ---------------------------------------------------------------- Co-Simulation */

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    return do_step(c, t, h);
}

UNSUPPORTED(fmi2CancelStep)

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
