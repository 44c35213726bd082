/* y = time until t_nan, NaN from then on: Real y (0, output), t_nan (1, parameter). */
#include <math.h>
#define N_REAL 2
#define N_INTEGER 0
#define N_BOOLEAN 0
#define N_STRING 0
#define CAN_ROLL_BACK 1
#include "fmu_frame.c"

static void model_start(Model *m) { m->v.r[1] = 0.35; }

static void model_outputs(Model *m) { m->v.r[0] = m->v.time < m->v.r[1] ? m->v.time : NAN; }

static fmi2Status model_step(Model *m, double t, double h) { (void)m; (void)t; (void)h; return fmi2OK; }
