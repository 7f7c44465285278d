/*
 * UAVKinematics: the kinematic model (3.10) of Xargay's thesis on SO(3),
 *     p_dot = v w1 + wind,    R_dot = R hat([p, q, r]),    R = R_W^I,
 * where {W} is aligned with the air-relative velocity (with zero wind it is the thesis's
 * velocity frame and v the groundspeed). The attitude is a quaternion state; outputs use its
 * normalization, so R11..R33 are orthonormal to rounding. Co-Simulation steps are exact for
 * inputs held over the step.
 */
#include <stdio.h>

#include "fmu_model.h"
#include "uav_core.h"

static const KinLayout KIN = KIN_LAYOUT;

/* attraction of the unit sphere for the ME quaternion state [1/s] */
#define QUAT_LAMBDA 1.0

int model_check_parameters(const ModelData *m, char *msg, size_t len) {
    (void)m;
    (void)msg;
    (void)len;
    return 0; /* any finite initial position and attitude is valid */
}

void model_initialize(ModelData *m) { kin_model_initialize(&KIN, m->v); }

void model_evaluate(ModelData *m) { kin_model_evaluate(&KIN, m->v, QUAT_LAMBDA); }

int model_do_step(ModelData *m, double h, char *msg, size_t len) {
    double *v = m->v;
    double pos[3], q[4];
    double omega[3] = {v[VR_p], v[VR_q], v[VR_r]};
    double wind[3] = {v[VR_wind_n], v[VR_wind_e], v[VR_wind_d]};
    if (v[VR_v] < 0.0) {
        snprintf(msg, len, "input v = %g m/s, but the airspeed must be >= 0", v[VR_v]);
        return 1;
    }
    kin_model_get_state(&KIN, v, pos, q);
    kin_step_exact(pos, q, omega, v[VR_v], wind, h);
    kin_model_set_state(&KIN, v, pos, q);
    return 0;
}
