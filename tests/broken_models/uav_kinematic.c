/* A kinematic UAV as an FMI 2.0 Co-Simulation slave, following the fleetcert interface
 * convention (inputs q_cmd, r_cmd, v_cmd; outputs x, y, z, vx, vy, vz, qw, qx, qy, qz, q, r, v),
 * with a compile-time misbehaviour used by the tests of the isolated runner:
 *
 *   -DBEHAVIOUR=0 good       1 segfault in doStep   2 endless loop in doStep
 *               3 NaN output 4 fmi2Discard (terminated)  5 fmi2Error   6 abort()
 *               7 runaway memory in doStep          8 fmi2Fatal
 *
 * The misbehaviour starts at the first doStep whose communication point is >= trigger_time, a
 * parameter (value reference 17, default TRIGGER_TIME), so instances can fail at different times.
 * Calls the standard forbids (any call after fmi2Fatal, a call other than fmi2FreeInstance or
 * fmi2Reset after fmi2Error, a second doStep after a terminating fmi2Discard) abort(), so a
 * master that breaks the rules shows up as a crash in the tests.
 *
 * Dynamics: first-order rate and speed tracking (time constant tau, parameter), attitude
 * quaternion of the velocity frame driven by the body rates (0, q, r), ground velocity
 * v * R e1 and position its integral (forward Euler, internal step <= 1 ms).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef BEHAVIOUR
#define BEHAVIOUR 0
#endif
#ifndef TRIGGER_TIME
#define TRIGGER_TIME 0.5
#endif

#define EXPORT __attribute__((visibility("default")))

#include "fmi2_types.h" /* the FMI 2.0 types */

enum { Q_CMD, R_CMD, V_CMD, X, Y, Z, VX, VY, VZ, QW, QX, QY, QZ, Q, R, V, TAU, TRIGGER, NVARS };

/* the first members of fmi2CallbackFunctions: the logger and, last, the environment */
typedef void (*Logger)(void *env, fmi2String name, fmi2Status status, fmi2String category,
                       fmi2String message, ...);
typedef struct {
    Logger logger;
    void *allocate, *free, *step_finished;
    void *environment;
} Callbacks;

typedef struct {
    double v[NVARS];
    const Callbacks *callbacks;
    char name[64];
    double time;
    int state; /* 0 ok, 1 discarded (terminated), 2 error, 3 fatal */
    double last_successful;
} Model;

static void forbid(Model *m, int allowed_after_error) {
    if (m->state == 3 || (m->state == 2 && !allowed_after_error)) abort();
}

static void outputs(Model *m) {
    double w = m->v[QW], a = m->v[QX], b = m->v[QY], c = m->v[QZ];
    double e1x = w * w + a * a - b * b - c * c, e1y = 2 * (a * b + w * c), e1z = 2 * (a * c - w * b);
    m->v[VX] = m->v[V] * e1x;
    m->v[VY] = m->v[V] * e1y;
    m->v[VZ] = m->v[V] * e1z;
}

static void integrate(Model *m, double dt) {
    int n = (int)ceil(dt / 1e-3 - 1e-9);
    if (n < 1) n = 1;
    double h = dt / n, tau = m->v[TAU];
    for (int k = 0; k < n; k++) {
        double q = m->v[Q], r = m->v[R];
        double w = m->v[QW], a = m->v[QX], b = m->v[QY], c = m->v[QZ];
        /* qdot = 1/2 q (x) (0, p=0, q, r) */
        double dw = 0.5 * (-b * q - c * r), da = 0.5 * (w * 0 + b * r - c * q);
        double db = 0.5 * (w * q - a * r), dc = 0.5 * (w * r + a * q);
        outputs(m);
        m->v[X] += h * m->v[VX];
        m->v[Y] += h * m->v[VY];
        m->v[Z] += h * m->v[VZ];
        w += h * dw; a += h * da; b += h * db; c += h * dc;
        double nrm = sqrt(w * w + a * a + b * b + c * c);
        m->v[QW] = w / nrm; m->v[QX] = a / nrm; m->v[QY] = b / nrm; m->v[QZ] = c / nrm;
        m->v[Q] += h * (m->v[Q_CMD] - q) / tau;
        m->v[R] += h * (m->v[R_CMD] - r) / tau;
        m->v[V] += h * (m->v[V_CMD] - m->v[V]) / tau;
    }
    outputs(m);
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    return fmi2OK;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources, const void *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    if (type != fmi2CoSimulation) return NULL;
    Model *m = calloc(1, sizeof(Model));
    if (!m) return NULL;
    m->v[QW] = 1.0;
    m->v[V] = 20.0;
    m->v[V_CMD] = 20.0;
    m->v[TAU] = 0.5;
    m->v[TRIGGER] = TRIGGER_TIME;
    m->callbacks = functions;
    snprintf(m->name, sizeof m->name, "%s", name);
    outputs(m);
    /* noise on the standard streams must not disturb the master */
    printf("uav_kinematic: instantiated %s\n", name);
    fflush(stdout);
    return m;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Model *m = c;
    if (m->state == 3) abort();
    free(m);
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stopDef, fmi2Real stop) {
    Model *m = c;
    forbid(m, 0);
    m->time = start;
    m->last_successful = start;
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { forbid(c, 0); return fmi2OK; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Model *m = c;
    forbid(m, 0);
    if (!(m->v[TAU] > 0)) return fmi2Error;
    outputs(m);
    return fmi2OK;
}
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { forbid(c, 0); return fmi2OK; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    Model *m = c;
    if (m->state == 3) abort();
    memset(m, 0, sizeof(Model));
    m->v[QW] = 1.0; m->v[V] = 20.0; m->v[V_CMD] = 20.0; m->v[TAU] = 0.5;
    m->v[TRIGGER] = TRIGGER_TIME;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Model *m = c;
    forbid(m, 0);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= NVARS) return fmi2Error;
        value[i] = m->v[vr[i]];
#if BEHAVIOUR == 3
        if (vr[i] == Y && m->time >= m->v[TRIGGER]) value[i] = NAN;
#endif
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Model *m = c;
    forbid(m, 0);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] != Q_CMD && vr[i] != R_CMD && vr[i] != V_CMD && vr[i] != TAU && vr[i] != TRIGGER)
            return fmi2Error;
        m->v[vr[i]] = value[i];
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real dt, fmi2Boolean noSetPrior) {
    Model *m = c;
    forbid(m, 0);
    if (m->state == 1) abort(); /* a master must not retry after a terminating discard */
    if (t >= m->v[TRIGGER]) {
#if BEHAVIOUR == 1
        volatile double *p = NULL;
        *p = 1.0;
#elif BEHAVIOUR == 2
        for (volatile unsigned long k = 0;; k++) {
        }
#elif BEHAVIOUR == 4
        m->state = 1;
        m->last_successful = t;
        return fmi2Discard;
#elif BEHAVIOUR == 5
        m->state = 2;
        if (m->callbacks && m->callbacks->logger) {
            char text[96]; /* formatted here: a logger need not format the varargs */
            snprintf(text, sizeof text, "DoStep refused: the model fails from t = %g s", t);
            m->callbacks->logger(m->callbacks->environment, m->name, fmi2Error,
                                 "logStatusError", text);
        }
        return fmi2Error;
#elif BEHAVIOUR == 6
        fprintf(stderr, "uav_kinematic: internal consistency check failed\n");
        abort();
#elif BEHAVIOUR == 7
        for (;;) {
            size_t n = 64u << 20;
            char *p = malloc(n);
            memset(p, 1, n); /* unchecked, as in careless code: NULL ends in SIGSEGV */
        }
#elif BEHAVIOUR == 8
        m->state = 3;
        return fmi2Fatal;
#endif
    }
    integrate(m, dt);
    m->time = t + dt;
    m->last_successful = m->time;
    return fmi2OK;
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }

EXPORT fmi2Status fmi2GetStatus(fmi2Component c, fmi2StatusKind s, fmi2Status *value) {
    forbid(c, 1);
    if (s != fmi2DoStepStatus) return fmi2Discard;
    *value = ((Model *)c)->state == 1 ? fmi2Discard : fmi2OK;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, fmi2StatusKind s, fmi2Real *value) {
    forbid(c, 1);
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = ((Model *)c)->last_successful;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, fmi2StatusKind s, fmi2Integer *value) {
    return fmi2Discard;
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, fmi2StatusKind s, fmi2Boolean *value) {
    forbid(c, 1);
    if (s != fmi2Terminated) return fmi2Discard;
    *value = ((Model *)c)->state == 1;
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, fmi2StatusKind s, fmi2String *value) {
    return fmi2Discard;
}

/* Not supported by this model: report an error as the standard allows. */
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { return fmi2Error; }
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { return fmi2Error; }
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                               const fmi2ValueReference k[], size_t nk,
                                               const fmi2Real dk[], fmi2Real du[]) { return fmi2Error; }
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer order[], const fmi2Real v[]) { return fmi2Error; }
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer order[], fmi2Real v[]) { return fmi2Error; }
