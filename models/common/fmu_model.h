/*
 * Contract between a model source (models/<Name>/model.c) and the FMI interface layers
 * (fmi2_layer.c, fmi3_layer.c). Every variable is a double stored at its value reference in
 * ModelInstance.v; model_vars.h, generated from models/<Name>/model.toml, names them (VR_*),
 * lists the continuous states and their derivatives, and gives start values, causality and
 * variability.
 */
#ifndef FMU_MODEL_H
#define FMU_MODEL_H

#include <stddef.h>

#include "model_vars.h"

#define MODEL_WORK_SIZE 64
#define MODEL_MESSAGE_SIZE 512

typedef struct {
    double v[N_VARS];
    double work[MODEL_WORK_SIZE]; /* model-private cache (e.g. transition matrices) */
} ModelData;

/* Return 0 if the parameters are usable, else nonzero with a message naming the parameter. */
int model_check_parameters(const ModelData *m, char *msg, size_t len);

/* Set the continuous states from the parameters (start of a simulation). */
void model_initialize(ModelData *m);

/* Compute outputs, derivatives and other calculated variables from states, inputs, parameters. */
void model_evaluate(ModelData *m);

/* Co-Simulation: advance the states from v[VR_time] by h > 0 with the inputs held; the layer
 * updates the time and calls model_evaluate afterwards. Return 0 or nonzero with a message. */
int model_do_step(ModelData *m, double h, char *msg, size_t len);

#endif
