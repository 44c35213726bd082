/* Counts, and ends the simulation itself when count reaches limit (FMI 3.0, Co-Simulation and Model Exchange).
 * CS: each doStep adds one; the step that reaches the limit returns terminateSimulation true (status OK,
 * lastSuccessfulTime its end).  ME: a time event at every whole second adds one (nextEventTime); the event
 * that reaches the limit returns terminateSimulation true from fmi3UpdateDiscreteStates. */
#include "fmu3_frame.c"

static void model_calculate(Instance *m) { (void)m; }

static void model_event_indicators(Instance *m, double z[]) { (void)m; (void)z; }

static void model_update(Instance *m, Update *u) {
    Variables *v = &m->s.v;
    if (v->time >= (v->count + 1) - 1e-10 * fmax(1.0, v->time)) v->count += 1; /* the time event is due */
    if (v->count >= v->limit) {
        u->terminate_simulation = 1;
        log_message(m, fmi3OK, "logEvents", "count reached its limit %d at t = %g: done", v->limit, v->time);
        return;
    }
    u->next_event_time_defined = 1;
    u->next_event_time = v->count + 1;
}

static fmi3Status model_step(Instance *m, double end, Step *s) {
    Variables *v = &m->s.v;
    v->count += 1;
    v->time = end;
    if (v->count >= v->limit) {
        s->terminate_simulation = 1;
        log_message(m, fmi3OK, "logEvents", "count reached its limit %d at t = %g: done", v->limit, end);
    }
    return fmi3OK;
}
