/*
 * UAV: autopilot (decoupled second-order p, q, r, v channels with saturated commands) driving the
 * kinematic model (3.10) on SO(3), in one FMU. Co-Simulation: the communication step is split
 * into n = ceil(h / dt) substeps; in each, the autopilot channels are propagated exactly (held
 * saturated commands) and evaluated at the RK4 stage times, and (3.10) is integrated by RK4 with
 * those exact rates and speed; the quaternion is renormalized after every substep.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "autopilot_core.h"
#include "fmu_model.h"
#include "uav_core.h"

#define CHANNEL(n)                                                                             \
    {VR_##n##_cmd, VR_##n##_c, VR_##n, VR_##n##_dot, VR_der_##n, VR_der_##n##_dot, VR_wn_##n, \
     VR_zeta_##n, VR_##n##0}

static const ApLayout LAYOUT = {
    {CHANNEL(p), CHANNEL(q), CHANNEL(r), CHANNEL(v)}, VR_p_max, VR_q_max, VR_r_max, VR_v_min,
    VR_v_max};

/* Work: transition matrices for the full substep and for its half (RK4 midpoint). */
typedef struct {
    SecondOrder full[AP_CHANNELS];
    SecondOrder half[AP_CHANNELS];
} Cache;

typedef char work_is_large_enough[(sizeof(Cache) <= sizeof(double) * MODEL_WORK_SIZE) ? 1 : -1];
static const KinLayout KIN = KIN_LAYOUT;

#define QUAT_LAMBDA 1.0

int model_check_parameters(const ModelData *m, char *msg, size_t len) {
    const double *v = m->v;
    if (!(v[VR_dt] > 0.0)) {
        snprintf(msg, len, "parameter dt = %g s, but an internal step > 0 is expected", v[VR_dt]);
        return 1;
    }
    if (!(v[VR_v0] >= 0.0)) {
        snprintf(msg, len, "parameter v0 = %g m/s, but an airspeed >= 0 is expected", v[VR_v0]);
        return 1;
    }
    return ap_check(&LAYOUT, v, msg, len);
}

void model_initialize(ModelData *m) {
    ap_initialize(&LAYOUT, m->v);
    kin_model_initialize(&KIN, m->v);
}

void model_evaluate(ModelData *m) {
    ap_evaluate(&LAYOUT, m->v);
    kin_model_evaluate(&KIN, m->v, QUAT_LAMBDA);
}

/* channel values (p, q, r, v) at a stage: y of each channel */
static void rates_of(const double *v, double omega[3], double *speed) {
    omega[0] = v[VR_p];
    omega[1] = v[VR_q];
    omega[2] = v[VR_r];
    *speed = v[VR_v];
}

int model_do_step(ModelData *m, double h, char *msg, size_t len) {
    double *v = m->v;
    Cache *cache = (Cache *)m->work;
    double wind[3] = {v[VR_wind_n], v[VR_wind_e], v[VR_wind_d]};
    double n_real = ceil(h / v[VR_dt] - 1e-9);
    long n, k;
    int i, j;
    double hs;
    if (n_real > 1e7) {
        snprintf(msg, len, "communication step %g s needs %g substeps of dt = %g s (> 1e7)", h,
                 n_real, v[VR_dt]);
        return 1;
    }
    n = n_real < 1.0 ? 1 : (long)n_real;
    hs = h / (double)n;
    ap_saturate(&LAYOUT, v);
    for (j = 0; j < AP_CHANNELS; j++) {
        const ApChannel *c = &LAYOUT.ch[j];
        second_order_prepare(&cache->full[j], v[c->wn], v[c->zeta], hs);
        second_order_prepare(&cache->half[j], v[c->wn], v[c->zeta], 0.5 * hs);
    }
    for (k = 0; k < n; k++) {
        double pos0[3], q0[4];
        double y_mid[AP_CHANNELS], yd_mid[AP_CHANNELS];
        double om[3][3], sp[3];
        double kp[4][3], kq[4][4], pos[3], q[4];
        kin_model_get_state(&KIN, v, pos0, q0);
        rates_of(v, om[0], &sp[0]);
        for (j = 0; j < AP_CHANNELS; j++) {
            const ApChannel *c = &LAYOUT.ch[j];
            y_mid[j] = v[c->y];
            yd_mid[j] = v[c->yd];
            second_order_step(&cache->half[j], v[c->sat], &y_mid[j], &yd_mid[j]);
            second_order_step(&cache->full[j], v[c->sat], &v[c->y], &v[c->yd]);
        }
        om[1][0] = y_mid[0];
        om[1][1] = y_mid[1];
        om[1][2] = y_mid[2];
        sp[1] = y_mid[3];
        rates_of(v, om[2], &sp[2]);
        /* RK4 stages at tau = 0, hs/2, hs/2, hs */
        kin_derivatives(q0, om[0], sp[0], wind, 0.0, kp[0], kq[0]);
        for (i = 0; i < 3; i++) pos[i] = pos0[i] + 0.5 * hs * kp[0][i];
        for (i = 0; i < 4; i++) q[i] = q0[i] + 0.5 * hs * kq[0][i];
        kin_derivatives(q, om[1], sp[1], wind, 0.0, kp[1], kq[1]);
        for (i = 0; i < 3; i++) pos[i] = pos0[i] + 0.5 * hs * kp[1][i];
        for (i = 0; i < 4; i++) q[i] = q0[i] + 0.5 * hs * kq[1][i];
        kin_derivatives(q, om[1], sp[1], wind, 0.0, kp[2], kq[2]);
        for (i = 0; i < 3; i++) pos[i] = pos0[i] + hs * kp[2][i];
        for (i = 0; i < 4; i++) q[i] = q0[i] + hs * kq[2][i];
        kin_derivatives(q, om[2], sp[2], wind, 0.0, kp[3], kq[3]);
        for (i = 0; i < 3; i++)
            pos[i] = pos0[i] + hs / 6.0 * (kp[0][i] + 2.0 * kp[1][i] + 2.0 * kp[2][i] + kp[3][i]);
        for (i = 0; i < 4; i++)
            q[i] = q0[i] + hs / 6.0 * (kq[0][i] + 2.0 * kq[1][i] + 2.0 * kq[2][i] + kq[3][i]);
        quat_normalize(q);
        kin_model_set_state(&KIN, v, pos, q);
    }
    return 0;
}
