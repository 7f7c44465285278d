/* Events: a bouncing ball (state event z = h) with a clock of time events (ticks at
 * t0 + 0.25*n, n >= 1).
 *
 * Parameters g, e, h0; states h (h(t0) = h0) and v (v(t0) = 0).  At a bounce (h reaches 0 with
 * v < 0): v := -e*v, bounces += 1; when the speed after a bounce is below REST_SPEED the ball
 * rests (h = v = 0, derivatives 0, event indicator 1: no more zero crossings).
 * CS advances exactly: ballistic arcs, bounces and ticks inside the step.
 */
#include "model.h"

#define TICK 0.25
#define REST_SPEED 0.5
#define BOUNCE_TOLERANCE 1e-9 /* m: a root located by the integrator may be that far above 0 */

void model_initialize(Vars *v, double t0) {
    v->h = v->h0;
    v->v = 0.0;
    v->bounces = 0;
    v->ticks = 0;
    v->resting = 0;
    v->t0 = t0;
}

void model_update(Vars *v, double t) {
    if (v->resting) {
        v->der_h = 0.0;
        v->der_v = 0.0;
        v->z = 1.0;
    } else {
        v->der_h = v->v;
        v->der_v = -v->g;
        v->z = v->h;
    }
}

void model_event_indicators(const Vars *v, double t, double z[]) { z[0] = v->z; }

static void bounce(Vars *v) {
    v->h = 0.0;
    v->v = -v->e * v->v;
    v->bounces += 1;
    if (v->v < REST_SPEED) {
        v->v = 0.0;
        v->resting = 1;
    }
}

/* time of the n-th tick */
static double tick_time(const Vars *v, int n) { return v->t0 + TICK * n; }

int model_event_update(Vars *v, double t, int *states_changed, double *next_time) {
    *states_changed = 0;
    if (!v->resting && v->h <= BOUNCE_TOLERANCE && v->v < 0) {
        bounce(v);
        *states_changed = 1;
    }
    while (t >= tick_time(v, v->ticks + 1) - 1e-10 * fmax(1.0, fabs(t))) v->ticks += 1;
    *next_time = tick_time(v, v->ticks + 1);
    model_update(v, t);
    return 1;
}

void model_advance(Vars *v, double t, double h) {
    double end = t + h, now = t;
    while (!v->resting) {
        /* time to the impact: h + v*s - g/2 s^2 = 0 */
        double s = (v->v + sqrt(v->v * v->v + 2 * v->g * v->h)) / v->g;
        if (now + s > end) break;
        v->v -= v->g * s;
        now += s;
        bounce(v);
    }
    if (!v->resting) {
        double s = end - now;
        v->h += v->v * s - 0.5 * v->g * s * s;
        v->v -= v->g * s;
    }
    while (end >= tick_time(v, v->ticks + 1) - 1e-10 * fmax(1.0, fabs(end))) v->ticks += 1;
}
