/*
 * UAVKinematics: the kinematic model (3.10) of Xargay's thesis on SO(3),
 *     p_dot = v w1 + wind,    R_dot = R hat([p, q, r]),    R = R_W^I,
 * where {W} is aligned with the air-relative velocity (with zero wind it is the thesis's
 * velocity frame and v the groundspeed). The attitude is a quaternion state; outputs use its
 * normalization, so R11..R33 are orthonormal to rounding. Co-Simulation steps are exact for
 * inputs held over the step.
 */
#include <math.h>
#include <stdio.h>

#include "fmu_model.h"
#include "uav_core.h"

typedef char r_entries_are_contiguous[(VR_R33 - VR_R11 == 8) ? 1 : -1];

/* attraction of the unit sphere for the ME quaternion state [1/s] */
#define QUAT_LAMBDA 1.0

int model_check_parameters(const ModelData *m, char *msg, size_t len) {
    (void)m;
    (void)msg;
    (void)len;
    return 0; /* any finite initial position and attitude is valid */
}

void model_initialize(ModelData *m) {
    double *v = (double *)m->v;
    double q[4];
    quat_from_euler(v[VR_psi0], v[VR_gamma0], v[VR_phi0], q);
    v[VR_x] = v[VR_x0];
    v[VR_y] = v[VR_y0];
    v[VR_z] = v[VR_z0];
    v[VR_quat_w] = q[0];
    v[VR_quat_x] = q[1];
    v[VR_quat_y] = q[2];
    v[VR_quat_z] = q[3];
}

void model_evaluate(ModelData *m) {
    double *v = m->v;
    double q[4] = {v[VR_quat_w], v[VR_quat_x], v[VR_quat_y], v[VR_quat_z]};
    double omega[3] = {v[VR_p], v[VR_q], v[VR_r]};
    double wind[3] = {v[VR_wind_n], v[VR_wind_e], v[VR_wind_d]};
    double dpos[3], dq[4], R[9];
    int i;
    kin_derivatives(q, omega, v[VR_v], wind, QUAT_LAMBDA, dpos, dq);
    v[VR_der_x] = v[VR_vx] = dpos[0];
    v[VR_der_y] = v[VR_vy] = dpos[1];
    v[VR_der_z] = v[VR_vz] = dpos[2];
    v[VR_der_quat_w] = dq[0];
    v[VR_der_quat_x] = dq[1];
    v[VR_der_quat_y] = dq[2];
    v[VR_der_quat_z] = dq[3];
    v[VR_groundspeed] = sqrt(dpos[0] * dpos[0] + dpos[1] * dpos[1] + dpos[2] * dpos[2]);
    quat_normalize(q);
    v[VR_qw] = q[0];
    v[VR_qx] = q[1];
    v[VR_qy] = q[2];
    v[VR_qz] = q[3];
    quat_to_dcm(q, R);
    for (i = 0; i < 9; i++) v[VR_R11 + i] = R[i];
}

int model_do_step(ModelData *m, double h, char *msg, size_t len) {
    double *v = m->v;
    double pos[3] = {v[VR_x], v[VR_y], v[VR_z]};
    double q[4] = {v[VR_quat_w], v[VR_quat_x], v[VR_quat_y], v[VR_quat_z]};
    double omega[3] = {v[VR_p], v[VR_q], v[VR_r]};
    double wind[3] = {v[VR_wind_n], v[VR_wind_e], v[VR_wind_d]};
    if (v[VR_v] < 0.0) {
        snprintf(msg, len, "input v = %g m/s, but the airspeed must be >= 0", v[VR_v]);
        return 1;
    }
    kin_step_exact(pos, q, omega, v[VR_v], wind, h);
    v[VR_x] = pos[0];
    v[VR_y] = pos[1];
    v[VR_z] = pos[2];
    v[VR_quat_w] = q[0];
    v[VR_quat_x] = q[1];
    v[VR_quat_y] = q[2];
    v[VR_quat_z] = q[3];
    return 0;
}
