/* Scheduled: a placeholder model for an FMU that offers only Scheduled Execution (which the
 * layer refuses to instantiate); x stays 0. */
#include "model.h"

void model_initialize(Vars *v, double t0) { v->x = 0.0; }
void model_update(Vars *v, double t) {}
void model_event_indicators(const Vars *v, double t, double z[]) {}
int model_event_update(Vars *v, double t, int *states_changed, double *next_time) { return 0; }
void model_advance(Vars *v, double t, double h) {}
