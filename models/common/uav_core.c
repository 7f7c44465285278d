/* Numerical kernels of the plant models; see uav_core.h. */
#include <math.h>

#include "uav_core.h"

double uav_clamp(double value, double lo, double hi) {
    return value < lo ? lo : (value > hi ? hi : value);
}

void quat_mul(const double a[4], const double b[4], double out[4]) {
    double w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    double x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    double y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    double z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
    out[0] = w;
    out[1] = x;
    out[2] = y;
    out[3] = z;
}

double quat_normalize(double q[4]) {
    double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    int i;
    if (n > 0.0) {
        for (i = 0; i < 4; i++) q[i] /= n;
    }
    return n;
}

void quat_to_dcm(const double q[4], double R[9]) {
    double u[4] = {q[0], q[1], q[2], q[3]};
    double w, x, y, z;
    quat_normalize(u);
    w = u[0];
    x = u[1];
    y = u[2];
    z = u[3];
    R[0] = 1.0 - 2.0 * (y * y + z * z);
    R[1] = 2.0 * (x * y - w * z);
    R[2] = 2.0 * (x * z + w * y);
    R[3] = 2.0 * (x * y + w * z);
    R[4] = 1.0 - 2.0 * (x * x + z * z);
    R[5] = 2.0 * (y * z - w * x);
    R[6] = 2.0 * (x * z - w * y);
    R[7] = 2.0 * (y * z + w * x);
    R[8] = 1.0 - 2.0 * (x * x + y * y);
}

/* R_W^I = Rz(psi) Ry(gamma) Rx(phi): heading psi, flight-path angle gamma (climb > 0), bank phi. */
void quat_from_euler(double psi, double gamma, double phi, double q[4]) {
    double qz[4] = {cos(psi / 2), 0.0, 0.0, sin(psi / 2)};
    double qy[4] = {cos(gamma / 2), 0.0, sin(gamma / 2), 0.0};
    double qx[4] = {cos(phi / 2), sin(phi / 2), 0.0, 0.0};
    double t[4];
    quat_mul(qz, qy, t);
    quat_mul(t, qx, q);
    quat_normalize(q);
}

void kin_derivatives(const double q[4], const double omega[3], double v, const double wind[3],
                     double lambda, double dpos[3], double dq[4]) {
    double R[9];
    double w[4] = {0.0, omega[0], omega[1], omega[2]};
    double n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
    int i;
    quat_to_dcm(q, R);
    /* p_dot = v w1 + wind, w1 = first column of R_W^I */
    dpos[0] = v * R[0] + wind[0];
    dpos[1] = v * R[3] + wind[1];
    dpos[2] = v * R[6] + wind[2];
    /* R_dot = R hat(omega)  <=>  q_dot = 1/2 q (x) (0, omega) */
    quat_mul(q, w, dq);
    for (i = 0; i < 4; i++) dq[i] = 0.5 * dq[i] + lambda * (1.0 - n2) * q[i];
}

void kin_step_exact(double pos[3], double q[4], const double omega[3], double v,
                    const double wind[3], double h) {
    double R[9], a[3], b[3], d[3], dq[4], qn[4];
    double wn2 = omega[0] * omega[0] + omega[1] * omega[1] + omega[2] * omega[2];
    double wn = sqrt(wn2);
    double th = wn * h, th2 = th * th;
    double c1, c2, s;
    int i;
    /* int_0^h expm(tau hat(w)) dtau = h I + c1 hat(w) + c2 hat(w)^2 */
    if (th < 1e-3) {
        c1 = h * h * (0.5 - th2 / 24.0 + th2 * th2 / 720.0);
        c2 = h * h * h * (1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0);
        s = 0.5 * h * (1.0 - th2 / 24.0 + th2 * th2 / 1920.0); /* sin(th/2) / |w| */
    } else {
        c1 = (1.0 - cos(th)) / wn2;
        c2 = (h - sin(th) / wn) / wn2;
        s = sin(0.5 * th) / wn;
    }
    /* a = w x e1, b = w x (w x e1) */
    a[0] = 0.0;
    a[1] = omega[2];
    a[2] = -omega[1];
    b[0] = omega[1] * a[2] - omega[2] * a[1];
    b[1] = omega[2] * a[0] - omega[0] * a[2];
    b[2] = omega[0] * a[1] - omega[1] * a[0];
    for (i = 0; i < 3; i++) d[i] = c1 * a[i] + c2 * b[i];
    d[0] += h;
    quat_to_dcm(q, R);
    for (i = 0; i < 3; i++) {
        pos[i] += v * (R[3 * i] * d[0] + R[3 * i + 1] * d[1] + R[3 * i + 2] * d[2]) + wind[i] * h;
    }
    dq[0] = cos(0.5 * th);
    dq[1] = s * omega[0];
    dq[2] = s * omega[1];
    dq[3] = s * omega[2];
    quat_mul(q, dq, qn);
    quat_normalize(qn);
    for (i = 0; i < 4; i++) q[i] = qn[i];
}

void second_order_transition(double wn, double zeta, double h, double phi[4]) {
    /* expm(A h) = exp(s h) (c I + S (A - s I)), s = -zeta wn, disc = s^2 - wn^2 */
    double s = -zeta * wn;
    double disc = wn * wn * (zeta * zeta - 1.0);
    double x = disc * h * h;
    double c, S, e, beta;
    if (fabs(x) < 1e-5) {
        c = 1.0 + x / 2.0 + x * x / 24.0;
        S = h * (1.0 + x / 6.0 + x * x / 120.0);
    } else if (disc < 0.0) {
        beta = sqrt(-disc);
        c = cos(beta * h);
        S = sin(beta * h) / beta;
    } else {
        beta = sqrt(disc);
        c = cosh(beta * h);
        S = sinh(beta * h) / beta;
    }
    e = exp(s * h);
    /* A - s I = [[zeta wn, 1], [-wn^2, -zeta wn]] */
    phi[0] = e * (c + S * zeta * wn);
    phi[1] = e * S;
    phi[2] = -e * S * wn * wn;
    phi[3] = e * (c - S * zeta * wn);
}

void second_order_prepare(SecondOrder *ch, double wn, double zeta, double h) {
    if (ch->wn != wn || ch->zeta != zeta || ch->h != h) {
        second_order_transition(wn, zeta, h, ch->phi);
        ch->wn = wn;
        ch->zeta = zeta;
        ch->h = h;
    }
}

void second_order_step(const SecondOrder *ch, double u, double *y, double *yd) {
    /* the equilibrium under a held u is (u, 0): shift, propagate, shift back */
    double e = *y - u, ed = *yd;
    *y = u + ch->phi[0] * e + ch->phi[1] * ed;
    *yd = ch->phi[2] * e + ch->phi[3] * ed;
}

void kin_model_get_state(const KinLayout *k, const double *v, double pos[3], double q[4]) {
    int i;
    for (i = 0; i < 3; i++) pos[i] = v[k->pos[i]];
    for (i = 0; i < 4; i++) q[i] = v[k->quat[i]];
}

void kin_model_set_state(const KinLayout *k, double *v, const double pos[3], const double q[4]) {
    int i;
    for (i = 0; i < 3; i++) v[k->pos[i]] = pos[i];
    for (i = 0; i < 4; i++) v[k->quat[i]] = q[i];
}

void kin_model_initialize(const KinLayout *k, double *v) {
    double pos[3] = {v[k->pos0[0]], v[k->pos0[1]], v[k->pos0[2]]};
    double q[4];
    quat_from_euler(v[k->euler0[0]], v[k->euler0[1]], v[k->euler0[2]], q);
    kin_model_set_state(k, v, pos, q);
}

void kin_model_evaluate(const KinLayout *k, double *v, double lambda) {
    double pos[3], q[4], dpos[3], dq[4], R[9];
    double omega[3] = {v[k->omega[0]], v[k->omega[1]], v[k->omega[2]]};
    double wind[3] = {v[k->wind[0]], v[k->wind[1]], v[k->wind[2]]};
    int i;
    kin_model_get_state(k, v, pos, q);
    kin_derivatives(q, omega, v[k->speed], wind, lambda, dpos, dq);
    for (i = 0; i < 3; i++) v[k->der_pos[i]] = v[k->vel[i]] = dpos[i];
    for (i = 0; i < 4; i++) v[k->der_quat[i]] = dq[i];
    v[k->groundspeed] = sqrt(dpos[0] * dpos[0] + dpos[1] * dpos[1] + dpos[2] * dpos[2]);
    quat_normalize(q);
    for (i = 0; i < 4; i++) v[k->quat_out[i]] = q[i];
    quat_to_dcm(q, R);
    for (i = 0; i < 9; i++) v[k->dcm_out[i]] = R[i];
}
