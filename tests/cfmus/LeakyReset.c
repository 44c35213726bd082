/* Counts its doSteps, and its fmi2Reset forgets to clear the count: Integer count (0, output).  A fresh
 * instance starts at 0, a reset one where the last run ended. */
#define N_REAL 0
#define N_INTEGER 1
#define N_BOOLEAN 0
#define N_STRING 0
#define CAN_ROLL_BACK 1
#define RESET_KEEPS_FIRST_INTEGER
#include "fmu_frame.c"

static void model_start(Model *m) { (void)m; }

static void model_outputs(Model *m) { (void)m; }

static fmi2Status model_step(Model *m, double t, double h) {
    (void)t; (void)h;
    m->v.i[0] += 1;
    return fmi2OK;
}
