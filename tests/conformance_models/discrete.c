/* Discrete: der(x) = k*level with the discrete inputs k and level, x(t0) = 0, k_seen = k. */
#include "model.h"

void model_initialize(Vars *v, double t0) { v->x = 0.0; }

void model_update(Vars *v, double t) {
    v->der_x = v->k * v->level;
    v->k_seen = v->k;
}

void model_event_indicators(const Vars *v, double t, double z[]) {}

int model_event_update(Vars *v, double t, int *states_changed, double *next_time) { return 0; }

void model_advance(Vars *v, double t, double h) { v->x += v->k * v->level * h; }
