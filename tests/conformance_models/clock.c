/* Clock: der(x) = 1, x(t0) = t0 (the start time of the experiment), y = 2*x. */
#include "model.h"

void model_initialize(Vars *v, double t0) { v->x = t0; }

void model_update(Vars *v, double t) {
    v->der_x = 1.0;
    v->y = 2.0 * v->x;
}

void model_event_indicators(const Vars *v, double t, double z[]) {}

int model_event_update(Vars *v, double t, int *states_changed, double *next_time) { return 0; }

void model_advance(Vars *v, double t, double h) { v->x = t + h; }
