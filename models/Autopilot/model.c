/*
 * Autopilot: the UAV with its inner-loop autopilot as decoupled second-order responses of
 * p, q, r and v to the commands p_cmd, q_cmd, r_cmd (saturated to the rate limits) and v_cmd
 * (saturated to [v_min, v_max]). Co-Simulation steps are the exact discretization of the
 * linear channels under held commands, so samples equal the continuous step responses.
 */
#include <string.h>

#include "autopilot_core.h"
#include "fmu_model.h"

#define CHANNEL(n)                                                                             \
    {VR_##n##_cmd, VR_##n##_c, VR_##n, VR_##n##_dot, VR_der_##n, VR_der_##n##_dot, VR_wn_##n, \
     VR_zeta_##n, VR_##n##0}

static const ApLayout LAYOUT = {
    {CHANNEL(p), CHANNEL(q), CHANNEL(r), CHANNEL(v)}, VR_p_max, VR_q_max, VR_r_max, VR_v_min,
    VR_v_max};

typedef char work_is_large_enough[(sizeof(SecondOrder) * AP_CHANNELS <=
                                   sizeof(double) * MODEL_WORK_SIZE) ? 1 : -1];

int model_check_parameters(const ModelData *m, char *msg, size_t len) {
    return ap_check(&LAYOUT, m->v, msg, len);
}

void model_initialize(ModelData *m) { ap_initialize(&LAYOUT, m->v); }

void model_evaluate(ModelData *m) { ap_evaluate(&LAYOUT, m->v); }

int model_do_step(ModelData *m, double h, char *msg, size_t len) {
    (void)msg;
    (void)len;
    ap_step(&LAYOUT, m->v, (SecondOrder *)m->work, h);
    return 0;
}
