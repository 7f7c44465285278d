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

/* Transition matrix expm(A h), A = [[0, 1], [-wn^2, -2 zeta wn]] (row-major). */
void second_order_transition(double wn, double zeta, double h, double phi[4]);

/* Advance (y, y') by the step the channel's transition matrix was computed for, u held. */
void second_order_step(const SecondOrder *ch, double u, double *y, double *yd);

/* Make ch valid for (wn, zeta, h); recomputes phi only when one of them changed. */
void second_order_prepare(SecondOrder *ch, double wn, double zeta, double h);

#endif
