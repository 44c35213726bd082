/* Time events and an input-caused state event (FMI 2.0 Model Exchange only, no continuous states): Real u
 * (0, input), t_touch (1, output), period (2, parameter); Integer ticks (0, output), u_sign (1, local: u's sign
 * at the last event, 0 before the initial event update); Boolean touched (0, output).  ticks counts the time
 * events at period, 2 period, ...; the event indicator is u, and its first fall from positive to zero or below
 * latches touched (and t_touch, its time). */
#include <math.h>
#define N_REAL 3
#define N_INTEGER 2
#define N_BOOLEAN 1
#define N_STRING 0
#ifndef CAN_ROLL_BACK
#define CAN_ROLL_BACK 1
#endif
#define CO_SIMULATION 0
#define MODEL_EXCHANGE 1
#define N_STATES 0
#define N_EVENT_INDICATORS 1
static const int STATE_VRS[1] = {0}, DERIVATIVE_VRS[1] = {0};
#include "fmu_frame.c"

static void model_start(Model *m) {
    m->v.r[0] = 1.0;
    m->v.r[2] = 0.25;
}

static void model_outputs(Model *m) { (void)m; }

static void model_event_indicators(Model *m, double z[]) { z[0] = m->v.r[0]; }

static void model_event(Model *m, fmi2EventInfo *info) {
    double time = m->v.time, period = m->v.r[2];
    int sign = m->v.r[0] > 0.0 ? 1 : -1;
    while (time >= (m->v.i[0] + 1) * period - 1e-10 * fmax(1.0, time)) m->v.i[0] += 1;
    if (m->v.i[1] > 0 && sign < 0 && !m->v.b[0]) {
        m->v.b[0] = fmi2True;
        m->v.r[1] = time;
    }
    m->v.i[1] = sign;
    info->nextEventTimeDefined = fmi2True;
    info->nextEventTime = (m->v.i[0] + 1) * period;
}

static fmi2Status model_step(Model *m, double t, double h) {
    (void)t; (void)h;
    log_message(m, fmi2Error, "logStatusError", "Ticker has no Co-Simulation interface");
    return fmi2Error;
}
