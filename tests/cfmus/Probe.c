/* A local that follows its input at once, and an output that depends on nothing: Real u (0, input), y (1,
 * output, always 0, no dependencies), z (2, local, = u).  FMI declares no dependencies for a local. */
#define N_REAL 3
#define N_INTEGER 0
#define N_BOOLEAN 0
#define N_STRING 0
#define CAN_ROLL_BACK 1
#include "fmu_frame.c"

static void model_start(Model *m) { (void)m; }

static void model_outputs(Model *m) { m->v.r[2] = m->v.r[0]; }

static fmi2Status model_step(Model *m, double t, double h) { (void)t; (void)h; m->v.r[1] = 0.0; return fmi2OK; }
