/* A ball bouncing on the floor, Co-Simulation and Model Exchange: Real h (0, output), v (1, output), g (2),
 * e (3), der_h (4), der_v (5); Integer bounces (0, output, a counter the master can use as an event indicator).
 * CS: integrated exactly.  ME: states h, v, event indicator h (1 once the ball rests), the bounce in
 * fmi2NewDiscreteStates.  A bounce that leaves slower than REST_SPEED leaves the ball resting. */
#include <math.h>
#define N_REAL 6
#define N_INTEGER 1
#define N_BOOLEAN 0
#define N_STRING 0
#ifndef CAN_ROLL_BACK
#define CAN_ROLL_BACK 1
#endif
#define MODEL_EXCHANGE 1
#define N_STATES 2
#define N_EVENT_INDICATORS 1
static const int STATE_VRS[N_STATES] = {0, 1}, DERIVATIVE_VRS[N_STATES] = {4, 5};
#include "fmu_frame.c"

#define REST_SPEED 0.01 /* m/s: a bounce that leaves slower leaves the ball resting (no Zeno end) */

static void model_start(Model *m) {
    m->v.r[0] = 1.0;
    m->v.r[1] = 0.0;
    m->v.r[2] = 9.81;
    m->v.r[3] = 0.7;
}

static int resting(Model *m) { return m->v.r[0] <= 0.0 && m->v.r[1] == 0.0; }

static void model_outputs(Model *m) {
    m->v.r[4] = resting(m) ? 0.0 : m->v.r[1];
    m->v.r[5] = resting(m) ? 0.0 : -m->v.r[2];
}

static void model_event_indicators(Model *m, double z[]) { z[0] = resting(m) ? 1.0 : m->v.r[0]; }

static void model_event(Model *m, fmi2EventInfo *info) {
    if (m->v.r[0] > 0.0 || m->v.r[1] >= 0.0) return;
    m->v.r[0] = 0.0;
    m->v.r[1] = -m->v.r[3] * m->v.r[1];
    if (m->v.r[1] < REST_SPEED) m->v.r[1] = 0.0;
    m->v.i[0] += 1;
    info->valuesOfContinuousStatesChanged = fmi2True;
}

static fmi2Status model_step(Model *m, double t, double h) {
    double height = m->v.r[0], v = m->v.r[1], g = m->v.r[2], e = m->v.r[3], remaining = h;
    (void)t;
    while (remaining > 0.0 && !(height <= 0.0 && v == 0.0)) {
        double t_hit = (v + sqrt(v * v + 2.0 * g * height)) / g;
        if (t_hit >= remaining) {
            height += v * remaining - 0.5 * g * remaining * remaining;
            v -= g * remaining;
            break;
        }
        v = -e * (v - g * t_hit);
        if (v < REST_SPEED) v = 0.0;
        height = 0.0;
        m->v.i[0] += 1;
        remaining -= t_hit;
    }
    m->v.r[0] = height > 0.0 ? height : 0.0;
    m->v.r[1] = v;
    return fmi2OK;
}
