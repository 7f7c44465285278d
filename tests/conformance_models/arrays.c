/* Arrays: y[i] = gain[i]*u[i] (n = 3), s = sum(y), M = [[t, 1], [2, 3]] (row-major),
 * iy = [1, 2], der(xs) = -xs with xs(t0) = (1, 2). The same code serves the FMI 3.0 arrays and
 * the scalarized FMI 2.0 variables. */
#include "model.h"

void model_initialize(Vars *v, double t0) {
    v->xs[0] = 1.0;
    v->xs[1] = 2.0;
}

void model_update(Vars *v, double t) {
    v->s = 0;
    for (int i = 0; i < 3; i++) {
        v->y[i] = v->gain[i] * v->u[i];
        v->s += v->y[i];
    }
    v->M[0] = t;
    v->M[1] = 1.0;
    v->M[2] = 2.0;
    v->M[3] = 3.0;
    v->iy[0] = 1;
    v->iy[1] = 2;
    for (int i = 0; i < 2; i++) v->der_xs[i] = -v->xs[i];
}

void model_event_indicators(const Vars *v, double t, double z[]) {}

int model_event_update(Vars *v, double t, int *states_changed, double *next_time) { return 0; }

void model_advance(Vars *v, double t, double h) {
    double f = exp(-h);
    for (int i = 0; i < 2; i++) v->xs[i] *= f;
}
