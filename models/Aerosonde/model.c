/*
 * Aerosonde: a vendor-style autopilot FMU. A 6-DoF rigid-body small fixed-wing airframe with the
 * Aerosonde parameters of R. W. Beard and T. W. McLain, "Small Unmanned Aircraft: Theory and
 * Practice", Princeton University Press, 2012 (Appendix E parameters; forces and moments and
 * Dryden gusts of Ch. 4; equations of motion of Ch. 3 with the attitude as a quaternion),
 * closed by the FMU's own inner loops (successive loop closure of Ch. 6):
 *
 *   - body-rate commands (q_b, r_b) become the Euler-angle rates they imply; the yaw part is
 *     flown bank-to-turn (coordinated turn phi_c = atan(Va psi_dot_c / g), limited, trimmed by
 *     the integral of the heading-rate error), with a yaw damper on the coordinated-turn body
 *     yaw rate;
 *   - the pitch-angle rate is integrated into a flight-path-angle reference (PI on the
 *     air-relative flight-path angle + pitch-rate damping on the elevator, body pitch-rate
 *     feedforward), so that zero commands hold altitude at any airspeed;
 *   - airspeed through the throttle (PI) and the pitch reference (pitch-to-airspeed term);
 *   - surface deflections, throttle, commanded rates, bank and airspeed are limited.
 *
 * Co-Simulation integrates with RK4 at dt_internal; the Dryden filters are driven by unit white
 * noise held over each substep (xorshift64* + Box-Muller, seeded by gust_seed). Model Exchange
 * is deterministic: the same equations without the gust noise (the filters stay at rest).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "fmu_model.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* ---- Appendix E: Aerosonde ----------------------------------------------------------- */
#define MASS 13.5
#define JX 0.8244
#define JY 1.135
#define JZ 1.759
#define JXZ 0.1204
#define S_WING 0.55
#define B_SPAN 2.8956
#define C_CHORD 0.18994
#define S_PROP 0.2027
#define RHO 1.2682
#define K_MOTOR 80.0
#define K_TP 0.0
#define K_OMEGA 0.0
#define E_OSW 0.9
#define C_L0 0.28
#define C_D0 0.03
#define C_M0 (-0.02338)
#define C_LA 3.45
#define C_DA 0.30
#define C_MA (-0.38)
#define C_LQ 0.0
#define C_DQ 0.0
#define C_MQ (-3.6)
#define C_LDE (-0.36)
#define C_DDE 0.0
#define C_MDE (-0.5)
#define C_PROP 1.0
#define M_BLEND 50.0
#define ALPHA0 0.4712
#define C_DP 0.0437
#define C_Y0 0.0
#define C_L_0 0.0
#define C_N0 0.0
#define C_YB (-0.98)
#define C_LB (-0.12)
#define C_NB 0.25
#define C_YP 0.0
#define C_LP (-0.26)
#define C_NP 0.022
#define C_YR 0.0
#define C_LR 0.14
#define C_NR (-0.35)
#define C_YDA 0.0
#define C_LDA 0.08
#define C_NDA 0.06
#define C_YDR (-0.17)
#define C_LDR 0.105
#define C_NDR (-0.032)
#define GRAVITY 9.81

/* Dryden gust-model parameters (Beard & McLain Ch. 4): low altitude (50 m), light turbulence */
#define L_U 200.0
#define L_V 200.0
#define L_W 50.0
#define SIGMA_U 1.06
#define SIGMA_V 1.06
#define SIGMA_W 0.7

/* ---- inner-loop gains (successive loop closure, Ch. 6, at Va = 20 m/s) --------------- */
#define KP_PHI 1.5
#define KD_PHI 0.05
#define K_TURN_I 1.0
#define KP_THETA (-2.3)
#define KD_THETA (-0.9)
#define KI_THETA (-0.6)
#define K_V_THETA 0.01
#define KP_V 0.06
#define KI_V 0.02
#define K_YAW 0.6
#define THETA_LIMIT (30.0 * DEG)
#define INT_LIMIT 1.0

#define DEG (M_PI / 180.0)
#define KNOT (1852.0 / 3600.0)
#define FOOT 0.3048
#define QUAT_LAMBDA 1.0
#define NX 22

static const int SX[NX] = {VR_pn,       VR_pe,        VR_pd,     VR_u,      VR_v,     VR_w,
                           VR_e0,       VR_e1,        VR_e2,     VR_e3,     VR_p,     VR_q,
                           VR_r,        VR_theta_ref, VR_int_theta, VR_int_phi, VR_int_v,
                           VR_gust_u,   VR_gust_v1,   VR_gust_v2, VR_gust_w1, VR_gust_w2};
static const int DX[NX] = {VR_der_pn,       VR_der_pe,        VR_der_pd,     VR_der_u,
                           VR_der_v,        VR_der_w,         VR_der_e0,     VR_der_e1,
                           VR_der_e2,       VR_der_e3,        VR_der_p,      VR_der_q,
                           VR_der_r,        VR_der_theta_ref, VR_der_int_theta, VR_der_int_phi,
                           VR_der_int_v,    VR_der_gust_u,    VR_der_gust_v1, VR_der_gust_v2,
                           VR_der_gust_w1,  VR_der_gust_w2};
enum { PN, PE, PD, U, V, W, E0, E1, E2, E3, P, Q, R, TREF, ITH, IPH, IV, GU, GV1, GV2, GW1, GW2 };

static double clamp(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

/* R_B^I of the quaternion e (normalized here), row-major */
static void quat_to_rot(const double e_in[4], double Rm[9]) {
    double n = sqrt(e_in[0] * e_in[0] + e_in[1] * e_in[1] + e_in[2] * e_in[2] + e_in[3] * e_in[3]);
    double w = e_in[0] / n, x = e_in[1] / n, y = e_in[2] / n, z = e_in[3] / n;
    Rm[0] = 1 - 2 * (y * y + z * z);
    Rm[1] = 2 * (x * y - w * z);
    Rm[2] = 2 * (x * z + w * y);
    Rm[3] = 2 * (x * y + w * z);
    Rm[4] = 1 - 2 * (x * x + z * z);
    Rm[5] = 2 * (y * z - w * x);
    Rm[6] = 2 * (x * z - w * y);
    Rm[7] = 2 * (y * z + w * x);
    Rm[8] = 1 - 2 * (x * x + y * y);
}

static void euler_of(const double Rm[9], double *phi, double *theta, double *psi) {
    *phi = atan2(Rm[7], Rm[8]);
    *theta = -asin(clamp(Rm[6], -1.0, 1.0));
    *psi = atan2(Rm[3], Rm[0]);
}

static void euler_to_quat(double phi, double theta, double psi, double e[4]) {
    double cf = cos(phi / 2), sf = sin(phi / 2), ct = cos(theta / 2), st = sin(theta / 2);
    double cp = cos(psi / 2), sp = sin(psi / 2);
    e[0] = cp * ct * cf + sp * st * sf;
    e[1] = cp * ct * sf - sp * st * cf;
    e[2] = cp * st * cf + sp * ct * sf;
    e[3] = sp * ct * cf - cp * st * sf;
}

/* Everything the derivatives and outputs need at one state. */
typedef struct {
    double Rm[9];
    double phi, theta, psi;
    double va, alpha, beta;
    double wind_ned[3];
    double de, da, dr, dt;
    double f[3], mom[3];
    double xdot[NX];
} Eval;

static double sigmoid_blend(double alpha) {
    double a = exp(-M_BLEND * (alpha - ALPHA0)), b = exp(M_BLEND * (alpha + ALPHA0));
    return (1.0 + a + b) / ((1.0 + a) * (1.0 + b));
}

/* Forces and moments in body axes (Beard & McLain Ch. 4: nonlinear lift, parabolic drag). */
static void forces_moments(const double *x, Eval *ev, double de, double da, double dr, double dt,
                           double ur, double vr, double wr) {
    double va = sqrt(ur * ur + vr * vr + wr * wr);
    double alpha, beta, qbar, sig, cl, cd, ca, sa, cx, cxq, cxde, cz, czq, czde, ar, bb, cc;
    double p = x[P], q = x[Q], r = x[R];
    const double *Rm = ev->Rm;
    if (va < 1e-3) va = 1e-3;
    alpha = atan2(wr, ur);
    beta = asin(clamp(vr / va, -1.0, 1.0));
    ev->va = va;
    ev->alpha = alpha;
    ev->beta = beta;
    qbar = 0.5 * RHO * va * va;
    sig = sigmoid_blend(alpha);
    ca = cos(alpha);
    sa = sin(alpha);
    cl = (1.0 - sig) * (C_L0 + C_LA * alpha) + sig * (2.0 * (alpha >= 0 ? 1.0 : -1.0) * sa * sa * ca);
    ar = B_SPAN * B_SPAN / S_WING;
    cd = C_DP + (C_L0 + C_LA * alpha) * (C_L0 + C_LA * alpha) / (M_PI * E_OSW * ar);
    cx = -cd * ca + cl * sa;
    cxq = -C_DQ * ca + C_LQ * sa;
    cxde = -C_DDE * ca + C_LDE * sa;
    cz = -cd * sa - cl * ca;
    czq = -C_DQ * sa - C_LQ * ca;
    czde = -C_DDE * sa - C_LDE * ca;
    bb = B_SPAN / (2.0 * va);
    cc = C_CHORD / (2.0 * va);
    /* gravity: R^T [0, 0, m g] */
    ev->f[0] = MASS * GRAVITY * Rm[6] + qbar * S_WING * (cx + cxq * cc * q + cxde * de) +
               0.5 * RHO * S_PROP * C_PROP * ((K_MOTOR * dt) * (K_MOTOR * dt) - va * va);
    ev->f[1] = MASS * GRAVITY * Rm[7] + qbar * S_WING * (C_Y0 + C_YB * beta + C_YP * bb * p +
                                                          C_YR * bb * r + C_YDA * da + C_YDR * dr);
    ev->f[2] = MASS * GRAVITY * Rm[8] + qbar * S_WING * (cz + czq * cc * q + czde * de);
    ev->mom[0] = qbar * S_WING * B_SPAN *
                     (C_L_0 + C_LB * beta + C_LP * bb * p + C_LR * bb * r + C_LDA * da + C_LDR * dr) -
                 K_TP * (K_OMEGA * dt) * (K_OMEGA * dt);
    ev->mom[1] = qbar * S_WING * C_CHORD * (C_M0 + C_MA * alpha + C_MQ * cc * q + C_MDE * de);
    ev->mom[2] = qbar * S_WING * B_SPAN *
                 (C_N0 + C_NB * beta + C_NP * bb * p + C_NR * bb * r + C_NDA * da + C_NDR * dr);
}

/* Dryden gust outputs (body axes) from the filter states at airspeed va. */
static void gust_body(const double *v, const double *x, double va, double g[3]) {
    double k = v[VR_gust_intensity];
    double av = va / L_V, aw = va / L_W;
    g[0] = x[GU];
    g[1] = k * SIGMA_V * sqrt(3.0 * av) * (av / sqrt(3.0) * x[GV1] + x[GV2]);
    g[2] = k * SIGMA_W * sqrt(3.0 * aw) * (aw / sqrt(3.0) * x[GW1] + x[GW2]);
}

/* Full evaluation at state x with the held noise (nu, nv, nw). */
static void evaluate(const double *v, const double *x, double nu, double nv, double nw, Eval *ev) {
    double e[4] = {x[E0], x[E1], x[E2], x[E3]};
    double wn = v[VR_wind_n_kt] * KNOT, we = v[VR_wind_e_kt] * KNOT, wd = v[VR_wind_d_kt] * KNOT;
    double wb[3], g[3], ur, vr, wr, va_est, k = v[VR_gust_intensity];
    double qc, rc, vc, psidot, psidot_c, thetadot_c, phi_c, theta_c, r_ff, lim, ephi, eth, ev_v, en;
    double *xd = ev->xdot, *Rm = ev->Rm, gam[9], G;
    double au, av, aw;
    int i;
    quat_to_rot(e, Rm);
    euler_of(Rm, &ev->phi, &ev->theta, &ev->psi);
    /* air-relative velocity: ground velocity minus (steady + gust) wind in body axes */
    wb[0] = Rm[0] * wn + Rm[3] * we + Rm[6] * wd;
    wb[1] = Rm[1] * wn + Rm[4] * we + Rm[7] * wd;
    wb[2] = Rm[2] * wn + Rm[5] * we + Rm[8] * wd;
    ur = x[U] - wb[0];
    vr = x[V] - wb[1];
    wr = x[W] - wb[2];
    va_est = sqrt(ur * ur + vr * vr + wr * wr);
    if (va_est < 1.0) va_est = 1.0;
    gust_body(v, x, va_est, g);
    ur -= g[0];
    vr -= g[1];
    wr -= g[2];
    for (i = 0; i < 3; i++) {
        double gb = g[0] * Rm[3 * i] + g[1] * Rm[3 * i + 1] + g[2] * Rm[3 * i + 2];
        ev->wind_ned[i] = (i == 0 ? wn : (i == 1 ? we : wd)) + gb;
    }
    ev->va = sqrt(ur * ur + vr * vr + wr * wr);

    /* ---- inner loops ---- */
    lim = v[VR_rate_limit_dps] * DEG;
    qc = clamp(v[VR_cmd_pitch_rate_dps] * DEG, -lim, lim);
    rc = clamp(v[VR_cmd_yaw_rate_dps] * DEG, -lim, lim);
    vc = clamp(v[VR_cmd_ias_kt], v[VR_ias_min_kt], v[VR_ias_max_kt]) * KNOT;
    {
        double cphi = cos(ev->phi), sphi = sin(ev->phi), cth = cos(ev->theta);
        if (fabs(cth) < 0.1) cth = cth < 0 ? -0.1 : 0.1;
        psidot_c = (qc * sphi + rc * cphi) / cth;
        thetadot_c = qc * cphi - rc * sphi;
        lim = v[VR_bank_limit_deg] * DEG;
        /* coordinated-turn bank, trimmed by the integral of the turn-rate error */
        psidot = (x[Q] * sphi + x[R] * cphi) / cth;
        phi_c = clamp(atan(ev->va * psidot_c / GRAVITY) + K_TURN_I * x[IPH], -lim, lim);
        r_ff = psidot_c * cphi * cth;
    }
    ev_v = vc - ev->va;
    /* flight-path hold: the pitch reference is a flight-path-angle reference, so that zero
     * commands hold altitude at any airspeed; the air-relative flight-path angle gamma_a */
    {
        double vad = Rm[6] * ur + Rm[7] * vr + Rm[8] * wr;
        double gamma_a = -asin(clamp(vad / (ev->va > 1.0 ? ev->va : 1.0), -1.0, 1.0));
        theta_c = clamp(x[TREF] + K_V_THETA * (ev->va - vc), -THETA_LIMIT, THETA_LIMIT);
        eth = theta_c - gamma_a;
    }
    ephi = phi_c - ev->phi;
    lim = v[VR_surface_limit_deg] * DEG;
    ev->da = clamp(KP_PHI * ephi - KD_PHI * x[P], -lim, lim);
    ev->de = clamp(v[VR_trim_elevator] + KP_THETA * eth - KD_THETA * (x[Q] - qc) + KI_THETA * x[ITH],
                   -lim, lim);
    ev->dr = clamp(K_YAW * (x[R] - r_ff), -lim, lim);
    ev->dt = clamp(v[VR_trim_throttle] + KP_V * ev_v + KI_V * x[IV], 0.0, 1.0);

    forces_moments(x, ev, ev->de, ev->da, ev->dr, ev->dt, ur, vr, wr);

    /* ---- rigid body (Beard & McLain Ch. 3), quaternion attitude ---- */
    xd[PN] = Rm[0] * x[U] + Rm[1] * x[V] + Rm[2] * x[W];
    xd[PE] = Rm[3] * x[U] + Rm[4] * x[V] + Rm[5] * x[W];
    xd[PD] = Rm[6] * x[U] + Rm[7] * x[V] + Rm[8] * x[W];
    xd[U] = x[R] * x[V] - x[Q] * x[W] + ev->f[0] / MASS;
    xd[V] = x[P] * x[W] - x[R] * x[U] + ev->f[1] / MASS;
    xd[W] = x[Q] * x[U] - x[P] * x[V] + ev->f[2] / MASS;
    en = QUAT_LAMBDA * (1.0 - (e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + e[3] * e[3]));
    xd[E0] = 0.5 * (-x[P] * e[1] - x[Q] * e[2] - x[R] * e[3]) + en * e[0];
    xd[E1] = 0.5 * (x[P] * e[0] + x[R] * e[2] - x[Q] * e[3]) + en * e[1];
    xd[E2] = 0.5 * (x[Q] * e[0] - x[R] * e[1] + x[P] * e[3]) + en * e[2];
    xd[E3] = 0.5 * (x[R] * e[0] + x[Q] * e[1] - x[P] * e[2]) + en * e[3];
    G = JX * JZ - JXZ * JXZ;
    gam[1] = JXZ * (JX - JY + JZ) / G;
    gam[2] = (JZ * (JZ - JY) + JXZ * JXZ) / G;
    gam[3] = JZ / G;
    gam[4] = JXZ / G;
    gam[5] = (JZ - JX) / JY;
    gam[6] = JXZ / JY;
    gam[7] = ((JX - JY) * JX + JXZ * JXZ) / G;
    gam[8] = JX / G;
    xd[P] = gam[1] * x[P] * x[Q] - gam[2] * x[Q] * x[R] + gam[3] * ev->mom[0] + gam[4] * ev->mom[2];
    xd[Q] = gam[5] * x[P] * x[R] - gam[6] * (x[P] * x[P] - x[R] * x[R]) + ev->mom[1] / JY;
    xd[R] = gam[7] * x[P] * x[Q] - gam[1] * x[Q] * x[R] + gam[4] * ev->mom[0] + gam[8] * ev->mom[2];

    /* ---- autopilot states, integrators frozen while their actuator saturates ---- */
    xd[TREF] = thetadot_c;
    if ((x[TREF] >= THETA_LIMIT && thetadot_c > 0) || (x[TREF] <= -THETA_LIMIT && thetadot_c < 0))
        xd[TREF] = 0.0;
    xd[ITH] = (fabs(ev->de) >= lim && eth * KI_THETA * (ev->de > 0 ? 1 : -1) > 0) ? 0.0 : eth;
    xd[IPH] = fabs(phi_c) >= v[VR_bank_limit_deg] * DEG ? 0.0 : psidot_c - psidot;
    xd[IV] = ((ev->dt >= 1.0 && ev_v > 0) || (ev->dt <= 0.0 && ev_v < 0)) ? 0.0 : ev_v;
    if (fabs(x[ITH]) > INT_LIMIT && x[ITH] * xd[ITH] > 0) xd[ITH] = 0.0;
    if (fabs(x[IPH]) > INT_LIMIT && x[IPH] * xd[IPH] > 0) xd[IPH] = 0.0;

    /* ---- Dryden filters (Ch. 4): unit-PSD white noise in, variance sigma^2 out ---- */
    au = va_est / L_U;
    av = va_est / L_V;
    aw = va_est / L_W;
    xd[GU] = -au * x[GU] + k * SIGMA_U * sqrt(2.0 * au) * nu;
    xd[GV1] = x[GV2];
    xd[GV2] = -av * av * x[GV1] - 2.0 * av * x[GV2] + nv;
    xd[GW1] = x[GW2];
    xd[GW2] = -aw * aw * x[GW1] - 2.0 * aw * x[GW2] + nw;
}

/* ---- gust noise: xorshift64* in two exact 32-bit halves, Box-Muller ------------------- */
static uint64_t rng_get(const double *v) {
    return ((uint64_t)v[VR_rng_hi] << 32) | (uint64_t)v[VR_rng_lo];
}

static void rng_put(double *v, uint64_t s) {
    v[VR_rng_hi] = (double)(s >> 32);
    v[VR_rng_lo] = (double)(s & 0xffffffffu);
}

static double rng_uniform(uint64_t *s) {
    uint64_t x = *s;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    *s = x;
    return ((double)((x * 2685821657736338717ULL) >> 11) + 0.5) / 9007199254740992.0;
}

static void rng_normals(double *v, double out[3]) {
    uint64_t s = rng_get(v);
    double u1 = rng_uniform(&s), u2 = rng_uniform(&s), u3 = rng_uniform(&s), u4 = rng_uniform(&s);
    double r1 = sqrt(-2.0 * log(u1)), r2 = sqrt(-2.0 * log(u3));
    out[0] = r1 * cos(2.0 * M_PI * u2);
    out[1] = r1 * sin(2.0 * M_PI * u2);
    out[2] = r2 * cos(2.0 * M_PI * u4);
    rng_put(v, s);
}

/* ---- trim (Beard & McLain Ch. 5): straight flight at Va, gamma ------------------------ */
static void trim_residual(const double *v, double va, double gamma, double alpha, double dt,
                          double *de_out, double res[2]) {
    double x[NX];
    Eval ev;
    double theta = alpha + gamma, de;
    memset(x, 0, sizeof(x));
    de = -(C_M0 + C_MA * alpha) / C_MDE;
    euler_to_quat(0.0, theta, 0.0, &x[E0]);
    quat_to_rot(&x[E0], ev.Rm);
    forces_moments(x, &ev, de, 0.0, 0.0, dt, va * cos(alpha), 0.0, va * sin(alpha));
    (void)v;
    res[0] = ev.f[0] / MASS;
    res[1] = ev.f[2] / MASS;
    *de_out = de;
}

static void trim(const double *v, double va, double gamma, double *alpha, double *de, double *dt) {
    double a = 0.1, t = 0.3, r[2], ra[2], rt[2], d;
    int it;
    for (it = 0; it < 50; it++) {
        double det, da_, dt_;
        trim_residual(v, va, gamma, a, t, de, r);
        if (fabs(r[0]) + fabs(r[1]) < 1e-12) break;
        trim_residual(v, va, gamma, a + 1e-6, t, &d, ra);
        trim_residual(v, va, gamma, a, t + 1e-6, &d, rt);
        {
            double j11 = (ra[0] - r[0]) / 1e-6, j12 = (rt[0] - r[0]) / 1e-6;
            double j21 = (ra[1] - r[1]) / 1e-6, j22 = (rt[1] - r[1]) / 1e-6;
            det = j11 * j22 - j12 * j21;
            if (fabs(det) < 1e-15) break;
            da_ = (j22 * r[0] - j12 * r[1]) / det;
            dt_ = (-j21 * r[0] + j11 * r[1]) / det;
        }
        a = clamp(a - da_, -0.3, 0.4);
        t = clamp(t - dt_, 0.0, 1.0);
    }
    trim_residual(v, va, gamma, a, t, de, r);
    *alpha = a;
    *dt = t;
}

/* ---- the contract of fmu_model.h -------------------------------------------------------- */
int model_check_parameters(const ModelData *m, char *msg, size_t len) {
    const double *v = m->v;
    double seed = v[VR_gust_seed];
    if (!(v[VR_dt_internal] > 0.0 && v[VR_dt_internal] <= 0.05)) {
        snprintf(msg, len, "parameter dt_internal = %g s, expected 0 < dt_internal <= 0.05 s",
                 v[VR_dt_internal]);
        return 1;
    }
    if (!(v[VR_init_ias_kt] >= 25.0 && v[VR_init_ias_kt] <= 80.0)) {
        snprintf(msg, len, "parameter init_ias_kt = %g kn, expected 25 .. 80 kn (trimmable)",
                 v[VR_init_ias_kt]);
        return 1;
    }
    if (!(v[VR_gust_intensity] >= 0.0 && v[VR_gust_intensity] <= 10.0)) {
        snprintf(msg, len, "parameter gust_intensity = %g, expected 0 .. 10", v[VR_gust_intensity]);
        return 1;
    }
    if (!(seed >= 1.0 && seed <= 2147483648.0 && seed == floor(seed))) {
        snprintf(msg, len, "parameter gust_seed = %g, expected an integer in 1 .. 2^31", seed);
        return 1;
    }
    if (!(v[VR_ias_min_kt] > 0.0 && v[VR_ias_min_kt] < v[VR_ias_max_kt])) {
        snprintf(msg, len, "parameters ias_min_kt = %g, ias_max_kt = %g: expected 0 < min < max",
                 v[VR_ias_min_kt], v[VR_ias_max_kt]);
        return 1;
    }
    if (!(v[VR_rate_limit_dps] > 0.0 && v[VR_bank_limit_deg] > 0.0 &&
          v[VR_bank_limit_deg] < 80.0 && v[VR_surface_limit_deg] > 0.0 &&
          v[VR_surface_limit_deg] <= 45.0)) {
        snprintf(msg, len,
                 "limits rate_limit_dps = %g, bank_limit_deg = %g, surface_limit_deg = %g: "
                 "expected > 0, bank < 80 deg, surfaces <= 45 deg",
                 v[VR_rate_limit_dps], v[VR_bank_limit_deg], v[VR_surface_limit_deg]);
        return 1;
    }
    return 0;
}

void model_initialize(ModelData *m) {
    double *v = m->v;
    double va = v[VR_init_ias_kt] * KNOT, gamma = v[VR_init_fpa_deg] * DEG;
    double chi = v[VR_init_track_deg] * DEG;
    double wn = v[VR_wind_n_kt] * KNOT, we = v[VR_wind_e_kt] * KNOT, wd = v[VR_wind_d_kt] * KNOT;
    double alpha, de, dt, e[4], Rm[9], cross, psi, vg[3];
    uint64_t s;
    int i;
    trim(v, va, gamma, &alpha, &de, &dt);
    /* crab: air velocity heading psi such that the ground track is chi (horizontal triangle) */
    cross = (-wn * sin(chi) + we * cos(chi)) / (va * cos(gamma));
    psi = chi - asin(clamp(cross, -0.99, 0.99));
    euler_to_quat(0.0, alpha + gamma, psi, e);
    quat_to_rot(e, Rm);
    vg[0] = va * cos(gamma) * cos(psi) + wn;
    vg[1] = va * cos(gamma) * sin(psi) + we;
    vg[2] = -va * sin(gamma) + wd;
    v[VR_pn] = v[VR_init_n_m];
    v[VR_pe] = v[VR_init_e_m];
    v[VR_pd] = v[VR_init_d_ft] * FOOT;
    for (i = 0; i < 3; i++) v[VR_u + i] = Rm[i] * vg[0] + Rm[3 + i] * vg[1] + Rm[6 + i] * vg[2];
    for (i = 0; i < 4; i++) v[VR_e0 + i] = e[i];
    v[VR_p] = v[VR_q] = v[VR_r] = 0.0;
    v[VR_theta_ref] = gamma;
    v[VR_int_theta] = v[VR_int_phi] = v[VR_int_v] = 0.0;
    v[VR_gust_u] = v[VR_gust_v1] = v[VR_gust_v2] = v[VR_gust_w1] = v[VR_gust_w2] = 0.0;
    v[VR_trim_elevator] = de;
    v[VR_trim_throttle] = dt;
    v[VR_trim_alpha] = alpha;
    s = (uint64_t)v[VR_gust_seed] * 0x9E3779B97F4A7C15ULL + 0x2545F4914F6CDD1DULL;
    if (s == 0) s = 1;
    rng_put(v, s);
    v[VR_noise_u] = v[VR_noise_v] = v[VR_noise_w] = 0.0;
}

static void get_state(const double *v, double *x) {
    int i;
    for (i = 0; i < NX; i++) x[i] = v[SX[i]];
}

void model_evaluate(ModelData *m) {
    double *v = m->v;
    double x[NX], vg[3], n;
    Eval ev;
    int i;
    get_state(v, x);
    evaluate(v, x, 0.0, 0.0, 0.0, &ev);
    for (i = 0; i < NX; i++) v[DX[i]] = ev.xdot[i];
    n = sqrt(x[E0] * x[E0] + x[E1] * x[E1] + x[E2] * x[E2] + x[E3] * x[E3]);
    v[VR_phi_deg] = ev.phi / DEG;
    v[VR_theta_deg] = ev.theta / DEG;
    v[VR_psi_deg] = ev.psi / DEG;
    v[VR_quat_body_w] = x[E0] / n;
    v[VR_quat_body_x] = x[E1] / n;
    v[VR_quat_body_y] = x[E2] / n;
    v[VR_quat_body_z] = x[E3] / n;
    v[VR_p_dps] = x[P] / DEG;
    v[VR_q_dps] = x[Q] / DEG;
    v[VR_r_dps] = x[R] / DEG;
    v[VR_ias_kt] = ev.va / KNOT;
    for (i = 0; i < 3; i++) vg[i] = ev.xdot[PN + i];
    v[VR_vel_n_mps] = vg[0];
    v[VR_vel_e_mps] = vg[1];
    v[VR_vel_d_mps] = vg[2];
    v[VR_gs_kt] = sqrt(vg[0] * vg[0] + vg[1] * vg[1] + vg[2] * vg[2]) / KNOT;
    v[VR_alpha_deg] = ev.alpha / DEG;
    v[VR_beta_deg] = ev.beta / DEG;
    v[VR_pos_n_m] = x[PN];
    v[VR_pos_e_m] = x[PE];
    v[VR_pos_d_ft] = x[PD] / FOOT;
    v[VR_alt_ft] = -x[PD] / FOOT;
    v[VR_wind_est_n_kt] = ev.wind_ned[0] / KNOT;
    v[VR_wind_est_e_kt] = ev.wind_ned[1] / KNOT;
    v[VR_wind_est_d_kt] = ev.wind_ned[2] / KNOT;
    v[VR_throttle] = ev.dt;
    v[VR_elevator_deg] = ev.de / DEG;
    v[VR_aileron_deg] = ev.da / DEG;
    v[VR_rudder_deg] = ev.dr / DEG;
}

int model_do_step(ModelData *m, double h, char *msg, size_t len) {
    double *v = m->v;
    double n_real = ceil(h / v[VR_dt_internal] - 1e-9), hs, scale;
    double x0[NX], xs[NX], k[4][NX], noise[3];
    Eval ev;
    long n, s;
    int i, j;
    if (n_real > 1e7) {
        snprintf(msg, len, "communication step %g s needs %g substeps of dt_internal = %g s", h,
                 n_real, v[VR_dt_internal]);
        return 1;
    }
    n = n_real < 1.0 ? 1 : (long)n_real;
    hs = h / (double)n;
    scale = v[VR_gust_intensity] > 0.0 ? 1.0 / sqrt(hs) : 0.0;
    for (s = 0; s < n; s++) {
        if (scale > 0.0) {
            rng_normals(v, noise);
            for (i = 0; i < 3; i++) noise[i] *= scale;
        } else {
            noise[0] = noise[1] = noise[2] = 0.0;
        }
        v[VR_noise_u] = noise[0];
        v[VR_noise_v] = noise[1];
        v[VR_noise_w] = noise[2];
        get_state(v, x0);
        for (j = 0; j < 4; j++) {
            double c = j == 0 ? 0.0 : (j == 3 ? 1.0 : 0.5);
            for (i = 0; i < NX; i++) xs[i] = x0[i] + (j == 0 ? 0.0 : c * hs * k[j - 1][i]);
            evaluate(v, xs, noise[0], noise[1], noise[2], &ev);
            memcpy(k[j], ev.xdot, sizeof(ev.xdot));
        }
        for (i = 0; i < NX; i++)
            v[SX[i]] = x0[i] + hs / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
        {
            double q = sqrt(v[VR_e0] * v[VR_e0] + v[VR_e1] * v[VR_e1] + v[VR_e2] * v[VR_e2] +
                            v[VR_e3] * v[VR_e3]);
            for (i = 0; i < 4; i++) v[VR_e0 + i] /= q;
        }
        for (i = 0; i < NX; i++)
            if (!isfinite(v[SX[i]])) {
                snprintf(msg, len, "state %d is not finite at substep %ld: the airframe diverged",
                         i, s);
                return 1;
            }
    }
    return 0;
}
