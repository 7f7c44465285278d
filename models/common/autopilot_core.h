/*
 * Closed-loop inner loop used with the kinematic model (3.10) in the thesis's simulations
 * (Sections 3.3, 4.4, 5.3, 6.3): decoupled second-order responses of the roll rate p, pitch rate q,
 * yaw rate r and speed v of the UAV with its autopilot to saturated commands,
 *     y'' = wn^2 (sat(y_cmd) - y) - 2 zeta wn y'.
 * Shared by the Autopilot and UAV models; variables are addressed by value reference.
 */
#ifndef AUTOPILOT_CORE_H
#define AUTOPILOT_CORE_H

#include <stddef.h>

#include "uav_core.h"

#define AP_CHANNELS 4 /* p, q, r, v */

typedef struct {
    unsigned int cmd, sat, y, yd, der_y, der_yd, wn, zeta, y0;
} ApChannel;

typedef struct {
    ApChannel ch[AP_CHANNELS];
    unsigned int p_max, q_max, r_max, v_min, v_max;
} ApLayout;

/* Check wn > 0, zeta > 0 and the limits; 0 if fine, else 1 with a message. */
int ap_check(const ApLayout *L, const double *v, char *msg, size_t len);

/* Saturated commands into v[ch.sat]. */
void ap_saturate(const ApLayout *L, double *v);

/* States from their initial-value parameters (derivatives start at 0). */
void ap_initialize(const ApLayout *L, double *v);

/* Saturated commands and state derivatives. */
void ap_evaluate(const ApLayout *L, double *v);

/* Exact step of all channels over h with the saturated commands held (cache: AP_CHANNELS
 * SecondOrder entries). */
void ap_step(const ApLayout *L, double *v, SecondOrder cache[AP_CHANNELS], double h);

#endif
