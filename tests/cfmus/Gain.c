/* y = k u with direct feedthrough: Real u (0, input), y (1, output), k (2, parameter). */
#define N_REAL 3
#define N_INTEGER 0
#define N_BOOLEAN 0
#define N_STRING 0
#define CAN_ROLL_BACK 1
#include "fmu_frame.c"

static void model_start(Model *m) { m->v.r[2] = 2.0; }

static void model_outputs(Model *m) { m->v.r[1] = m->v.r[2] * m->v.r[0]; }

static fmi2Status model_step(Model *m, double t, double h) { (void)m; (void)t; (void)h; return fmi2OK; }
