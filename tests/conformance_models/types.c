/* Types: every input u_<t> has an output y_<t> of the same type: numbers y = u + 1 (Float32:
 * y = 2*u), Boolean y = !u, String y = "echo:" + u, Binary y = the bytes of u reversed. */
#include "model.h"

void model_initialize(Vars *v, double t0) {}

void model_update(Vars *v, double t) {
#if FMI_VERSION == 2
    v->y_real = v->u_real + 1;
    v->y_int = v->u_int + 1;
    v->y_bool = !v->u_bool;
    snprintf(v->y_str, sizeof v->y_str, "echo:%.*s", (int)(sizeof v->y_str - 6), v->u_str);
#else
    v->y_f32 = 2 * v->u_f32;
    v->y_f64 = v->u_f64 + 1;
    v->y_i8 = (int8_t)(v->u_i8 + 1);
    v->y_u8 = (uint8_t)(v->u_u8 + 1);
    v->y_i16 = (int16_t)(v->u_i16 + 1);
    v->y_u16 = (uint16_t)(v->u_u16 + 1);
    v->y_i32 = (int32_t)((uint32_t)v->u_i32 + 1u);
    v->y_u32 = v->u_u32 + 1u;
    v->y_i64 = (int64_t)((uint64_t)v->u_i64 + 1u);
    v->y_u64 = v->u_u64 + 1u;
    v->y_bool = !v->u_bool;
    snprintf(v->y_str, sizeof v->y_str, "echo:%.*s", (int)(sizeof v->y_str - 6), v->u_str);
    v->y_bin.size = v->u_bin.size;
    for (size_t i = 0; i < v->u_bin.size; i++) v->y_bin.data[i] = v->u_bin.data[v->u_bin.size - 1 - i];
#endif
}

void model_event_indicators(const Vars *v, double t, double z[]) {}

int model_event_update(Vars *v, double t, int *states_changed, double *next_time) { return 0; }

void model_advance(Vars *v, double t, double h) {}
