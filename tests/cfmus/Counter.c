/* Counts its steps and ends the simulation itself: Integer count (0, output), limit (1, parameter).  The step
 * that would go past the limit returns fmi2Discard with fmi2Terminated true. */
#define N_REAL 0
#define N_INTEGER 2
#define N_BOOLEAN 0
#define N_STRING 0
#define CAN_ROLL_BACK 1
#include "fmu_frame.c"

static void model_start(Model *m) { m->v.i[1] = 5; }

static void model_outputs(Model *m) { (void)m; }

static fmi2Status model_step(Model *m, double t, double h) {
    (void)h;
    if (m->v.i[0] >= m->v.i[1]) {
        m->v.terminated = 1;
        log_message(m, fmi2Discard, "logStatusDiscard", "count reached its limit %d at t = %g: done", m->v.i[1], t);
        return fmi2Discard;
    }
    m->v.i[0] += 1;
    if (m->v.i[0] == m->v.i[1]) log_message(m, fmi2Warning, "logStatusWarning", "count is at its limit");
    return m->v.i[0] == m->v.i[1] ? fmi2Warning : fmi2OK;
}
