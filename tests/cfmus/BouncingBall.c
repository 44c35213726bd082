/* A ball bouncing on the floor, integrated exactly: Real h (0, output), v (1, output), g (2), e (3);
 * Integer bounces (0, output, a counter the master can use as an event indicator). */
#include <math.h>
#define N_REAL 4
#define N_INTEGER 1
#define N_BOOLEAN 0
#define N_STRING 0
#ifndef CAN_ROLL_BACK
#define CAN_ROLL_BACK 1
#endif
#include "fmu_frame.c"

#define REST_SPEED 1e-9

static void model_start(Model *m) {
    m->v.r[0] = 1.0;
    m->v.r[1] = 0.0;
    m->v.r[2] = 9.81;
    m->v.r[3] = 0.7;
}

static void model_outputs(Model *m) { (void)m; }

static fmi2Status model_step(Model *m, double t, double h) {
    double height = m->v.r[0], v = m->v.r[1], g = m->v.r[2], e = m->v.r[3], remaining = h;
    (void)t;
    while (remaining > 0.0) {
        double t_hit;
        if (height <= 0.0 && fabs(v) < REST_SPEED) { height = 0.0; v = 0.0; break; }
        t_hit = (v + sqrt(v * v + 2.0 * g * height)) / g;
        if (t_hit >= remaining) {
            height += v * remaining - 0.5 * g * remaining * remaining;
            v -= g * remaining;
            break;
        }
        v = -e * (v - g * t_hit);
        height = 0.0;
        m->v.i[0] += 1;
        remaining -= t_hit;
    }
    m->v.r[0] = height > 0.0 ? height : 0.0;
    m->v.r[1] = v;
    return fmi2OK;
}
