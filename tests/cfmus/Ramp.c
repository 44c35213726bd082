/* y = time: Real y (0, output). */
#define N_REAL 1
#define N_INTEGER 0
#define N_BOOLEAN 0
#define N_STRING 0
#define CAN_ROLL_BACK 1
#include "fmu_frame.c"

static void model_start(Model *m) { (void)m; }

static void model_outputs(Model *m) { m->v.r[0] = m->v.time; }

static fmi2Status model_step(Model *m, double t, double h) { (void)m; (void)t; (void)h; return fmi2OK; }
