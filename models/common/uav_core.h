/*
 * Numerical kernels shared by the plant models: quaternion algebra on SO(3), the kinematic
 * model (3.10) of the thesis, and the exact discretization of a second-order linear channel.
 *
 * Conventions: {I} is North-East-Down; the unit quaternion q = (w, x, y, z) (Hamilton) represents
 * R_W^I, which maps components in the velocity frame {W} to {I}; R is stored row-major.
 */
#ifndef UAV_CORE_H
#define UAV_CORE_H

/* Second-order channel y'' = wn^2 (u - y) - 2 zeta wn y', sampled exactly under a held u. */
typedef struct {
    double wn;   /* natural frequency [rad/s] */
    double zeta; /* damping ratio [-] */
    double h;    /* step the transition matrix was computed for [s] */
    double phi[4];
} SecondOrder;

double uav_clamp(double value, double lo, double hi);

void quat_mul(const double a[4], const double b[4], double out[4]);
double quat_normalize(double q[4]);
void quat_to_dcm(const double q[4], double R[9]);
void quat_from_euler(double psi, double gamma, double phi, double q[4]);

/* d/dt of (p_I, q) for (3.10) with ground velocity v w1 + wind; lambda > 0 adds the term
 * lambda (1 - |q|^2) q that makes the unit sphere attractive for a continuous integrator. */
void kin_derivatives(const double q[4], const double omega[3], double v, const double wind[3],
                     double lambda, double dpos[3], double dq[4]);

/* Exact solution of (3.10) over h for omega, v and wind held constant. */
void kin_step_exact(double pos[3], double q[4], const double omega[3], double v,
                    const double wind[3], double h);

/* Value references (indices into a model's variable array v) of the variables of (3.10) that
 * UAVKinematics and UAV share; fill it with KIN_LAYOUT in a model source (model_vars.h). */
typedef struct {
    unsigned int pos0[3], euler0[3];      /* parameters x0, y0, z0; psi0, gamma0, phi0 */
    unsigned int pos[3], quat[4];         /* states x, y, z; quat_w, quat_x, quat_y, quat_z */
    unsigned int der_pos[3], der_quat[4]; /* their derivatives */
    unsigned int omega[3], speed;         /* rates p, q, r and airspeed v */
    unsigned int wind[3];                 /* wind_n, wind_e, wind_d */
    unsigned int vel[3], groundspeed;     /* outputs vx, vy, vz, groundspeed */
    unsigned int quat_out[4], dcm_out[9]; /* outputs qw..qz (normalized) and R11..R33 */
} KinLayout;

#define KIN_LAYOUT                                                                             \
    {{VR_x0, VR_y0, VR_z0},                                                                    \
     {VR_psi0, VR_gamma0, VR_phi0},                                                            \
     {VR_x, VR_y, VR_z},                                                                       \
     {VR_quat_w, VR_quat_x, VR_quat_y, VR_quat_z},                                             \
     {VR_der_x, VR_der_y, VR_der_z},                                                           \
     {VR_der_quat_w, VR_der_quat_x, VR_der_quat_y, VR_der_quat_z},                             \
     {VR_p, VR_q, VR_r},                                                                       \
     VR_v,                                                                                     \
     {VR_wind_n, VR_wind_e, VR_wind_d},                                                        \
     {VR_vx, VR_vy, VR_vz},                                                                    \
     VR_groundspeed,                                                                           \
     {VR_qw, VR_qx, VR_qy, VR_qz},                                                             \
     {VR_R11, VR_R12, VR_R13, VR_R21, VR_R22, VR_R23, VR_R31, VR_R32, VR_R33}}

/* Initial state: position (x0, y0, z0), attitude Rz(psi0) Ry(gamma0) Rx(phi0). */
void kin_model_initialize(const KinLayout *k, double *v);

/* Derivatives of (3.10) (lambda as in kin_derivatives), ground velocity and speed, and the
 * attitude outputs from the normalized quaternion, for the current states and inputs in v. */
void kin_model_evaluate(const KinLayout *k, double *v, double lambda);

/* Copy the states (position, quaternion) out of / into v. */
void kin_model_get_state(const KinLayout *k, const double *v, double pos[3], double q[4]);
void kin_model_set_state(const KinLayout *k, double *v, const double pos[3], const double q[4]);

/* Transition matrix expm(A h), A = [[0, 1], [-wn^2, -2 zeta wn]] (row-major). */
void second_order_transition(double wn, double zeta, double h, double phi[4]);

/* Advance (y, y') by the step the channel's transition matrix was computed for, u held. */
void second_order_step(const SecondOrder *ch, double u, double *y, double *yd);

/* Make ch valid for (wn, zeta, h); recomputes phi only when one of them changed. */
void second_order_prepare(SecondOrder *ch, double wn, double zeta, double h);

#endif
