/* Decay: der(x) = -k*x + u, x(t0) = x0; CS advances exactly with u held over the step. */
#include "model.h"

void model_initialize(Vars *v, double t0) { v->x = v->x0; }

const char *model_check(const Vars *v) {
    static char text[96];
    if (!(v->k >= 0)) {
        snprintf(text, sizeof text, "decay rate k = %g must be >= 0", v->k);
        return text;
    }
    return NULL;
}

void model_update(Vars *v, double t) { v->der_x = -v->k * v->x + v->u; }

void model_event_indicators(const Vars *v, double t, double z[]) {}

int model_event_update(Vars *v, double t, int *states_changed, double *next_time) { return 0; }

void model_advance(Vars *v, double t, double h) {
    if (v->k == 0) {
        v->x += v->u * h;
    } else {
        double xe = v->u / v->k; /* equilibrium */
        v->x = xe + (v->x - xe) * exp(-v->k * h);
    }
}
