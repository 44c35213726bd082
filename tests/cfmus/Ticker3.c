/* Time events and an input-caused state event (FMI 3.0 Model Exchange, no continuous states).  ticks counts
 * the time events at period, 2 period, ... (nextEventTime); the event indicator z = u, and the first time u
 * falls from positive to zero or below, touched latches true and t_touch the time (as a controller that detects
 * contact from its input would).  u_sign is u's sign at the last event (0 before the initial event update). */
#include "fmu3_frame.c"

static void model_calculate(Instance *m) { m->s.v.z = m->s.v.u; }

static void model_event_indicators(Instance *m, double z[]) { z[0] = m->s.v.z; }

static void model_update(Instance *m, Update *u) {
    Variables *v = &m->s.v;
    int sign = v->u > 0.0 ? 1 : -1;
    while (v->time >= (v->ticks + 1) * v->period - 1e-10 * fmax(1.0, v->time)) v->ticks += 1;
    if (v->u_sign > 0 && sign < 0 && !v->touched) {
        v->touched = fmi3True;
        v->t_touch = v->time;
        log_message(m, fmi3OK, "logEvents", "u fell to %g at t = %.17g: touched", v->u, v->time);
    }
    v->u_sign = sign;
    u->next_event_time_defined = 1;
    u->next_event_time = (v->ticks + 1) * v->period;
}

static fmi3Status model_step(Instance *m, double end, Step *s) {
    (void)end; (void)s;
    return fail(m, "Ticker3 has no Co-Simulation interface");
}
