/*
 * Time the combined UAV model's Co-Simulation step in C alone: the same work fmi2DoStep does
 * (model_do_step + model_evaluate), without the FMI layer or Python.
 * Usage: uav_step_driver N H   -> prints "<nanoseconds per step> <final x>"
 */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#define FMU_LAYER_TABLES
#include "fmu_model.h"

int main(int argc, char **argv) {
    static ModelData m;
    long n = argc > 1 ? atol(argv[1]) : 100000;
    double h = argc > 2 ? atof(argv[2]) : 0.01;
    char msg[MODEL_MESSAGE_SIZE];
    struct timespec t0, t1;
    long k;
    int i;
    for (i = 0; i < N_VARS; i++) m.v[i] = START_VALUES[i];
    m.v[VR_q_cmd] = 0.05;
    m.v[VR_r_cmd] = 0.1;
    m.v[VR_v_cmd] = 25.0;
    if (model_check_parameters(&m, msg, sizeof(msg)) != 0) {
        fprintf(stderr, "%s\n", msg);
        return 1;
    }
    model_initialize(&m);
    model_evaluate(&m);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (k = 0; k < n; k++) {
        if (model_do_step(&m, h, msg, sizeof(msg)) != 0) {
            fprintf(stderr, "%s\n", msg);
            return 1;
        }
        m.v[VR_time] += h;
        model_evaluate(&m);
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    printf("%.3f %.6f\n",
           ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / (double)n, m.v[VR_x]);
    return 0;
}
