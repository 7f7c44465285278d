/* Second-order inner-loop channels with command saturation; see autopilot_core.h. */
#include <math.h>
#include <stdio.h>

#include "autopilot_core.h"

static const char *const CHANNEL_NAMES[AP_CHANNELS] = {"p", "q", "r", "v"};

int ap_check(const ApLayout *L, const double *v, char *msg, size_t len) {
    int k;
    for (k = 0; k < AP_CHANNELS; k++) {
        double wn = v[L->ch[k].wn], zeta = v[L->ch[k].zeta];
        if (!(wn > 0.0)) {
            snprintf(msg, len, "parameter wn_%s = %g rad/s, but a natural frequency > 0 is "
                     "expected", CHANNEL_NAMES[k], wn);
            return 1;
        }
        if (!(zeta > 0.0)) {
            snprintf(msg, len, "parameter zeta_%s = %g, but a damping ratio > 0 is expected",
                     CHANNEL_NAMES[k], zeta);
            return 1;
        }
    }
    if (!(v[L->p_max] > 0.0) || !(v[L->q_max] > 0.0) || !(v[L->r_max] > 0.0)) {
        snprintf(msg, len, "rate limits p_max = %g, q_max = %g, r_max = %g rad/s, but all must "
                 "be > 0", v[L->p_max], v[L->q_max], v[L->r_max]);
        return 1;
    }
    if (!(v[L->v_min] > 0.0) || !(v[L->v_min] < v[L->v_max])) {
        snprintf(msg, len, "speed limits v_min = %g, v_max = %g m/s, but 0 < v_min < v_max is "
                 "expected", v[L->v_min], v[L->v_max]);
        return 1;
    }
    return 0;
}

void ap_saturate(const ApLayout *L, double *v) {
    v[L->ch[0].sat] = uav_clamp(v[L->ch[0].cmd], -v[L->p_max], v[L->p_max]);
    v[L->ch[1].sat] = uav_clamp(v[L->ch[1].cmd], -v[L->q_max], v[L->q_max]);
    v[L->ch[2].sat] = uav_clamp(v[L->ch[2].cmd], -v[L->r_max], v[L->r_max]);
    v[L->ch[3].sat] = uav_clamp(v[L->ch[3].cmd], v[L->v_min], v[L->v_max]);
}

void ap_initialize(const ApLayout *L, double *v) {
    int k;
    for (k = 0; k < AP_CHANNELS; k++) {
        v[L->ch[k].y] = v[L->ch[k].y0];
        v[L->ch[k].yd] = 0.0;
    }
}

void ap_evaluate(const ApLayout *L, double *v) {
    int k;
    ap_saturate(L, v);
    for (k = 0; k < AP_CHANNELS; k++) {
        const ApChannel *c = &L->ch[k];
        double wn = v[c->wn];
        v[c->der_y] = v[c->yd];
        v[c->der_yd] = wn * wn * (v[c->sat] - v[c->y]) - 2.0 * v[c->zeta] * wn * v[c->yd];
    }
}

void ap_step(const ApLayout *L, double *v, SecondOrder cache[AP_CHANNELS], double h) {
    int k;
    ap_saturate(L, v);
    for (k = 0; k < AP_CHANNELS; k++) {
        const ApChannel *c = &L->ch[k];
        second_order_prepare(&cache[k], v[c->wn], v[c->zeta], h);
        second_order_step(&cache[k], v[c->sat], &v[c->y], &v[c->yd]);
    }
}
