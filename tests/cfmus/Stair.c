/* Like the Reference-FMUs' Stair: counter (0, output) goes up by one every step and the FMU ends the simulation
 * itself: the step that brings it to limit (1, parameter) returns fmi2Discard with fmi2Terminated true, having
 * reached the end of that step (fmi2LastSuccessfulTime). */
#define N_REAL 0
#define N_INTEGER 2
#define N_BOOLEAN 0
#define N_STRING 0
#define CAN_ROLL_BACK 1
#include "fmu_frame.c"

static void model_start(Model *m) { m->v.i[1] = 10; }

static void model_outputs(Model *m) { (void)m; }

static fmi2Status model_step(Model *m, double t, double h) {
    m->v.i[0] += 1;
    if (m->v.i[0] >= m->v.i[1]) {
        m->v.terminated = 1;
        m->v.time = t + h; /* the step was taken: the FMU got to its end */
        log_message(m, fmi2Discard, "logStatusDiscard", "counter reached %d at t = %g: done", m->v.i[0], t + h);
        return fmi2Discard;
    }
    return fmi2OK;
}
