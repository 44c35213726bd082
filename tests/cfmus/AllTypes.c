/* One input and one output of every FMI 2.0 type; each output takes its input's value at the end of a step.
 * Real r_in (0), r_out (1); Integer i_in (0), i_out (1), Enumeration e_in (2), e_out (3); Boolean b_in (0),
 * b_out (1); String s_in (0), s_out (1). */
#define N_REAL 2
#define N_INTEGER 4
#define N_BOOLEAN 2
#define N_STRING 2
#define CAN_ROLL_BACK 1
#include "fmu_frame.c"

static void model_start(Model *m) {
    m->v.i[2] = 1;
    m->v.i[3] = 1;
    snprintf(m->v.s[0], STRING_SIZE, "%s", "start");
    snprintf(m->v.s[1], STRING_SIZE, "%s", "start");
}

static void model_outputs(Model *m) { (void)m; }

static fmi2Status model_step(Model *m, double t, double h) {
    (void)t; (void)h;
    m->v.r[1] = m->v.r[0];
    m->v.i[1] = m->v.i[0];
    m->v.i[3] = m->v.i[2];
    m->v.b[1] = m->v.b[0];
    memcpy(m->v.s[1], m->v.s[0], STRING_SIZE);
    return fmi2OK;
}
