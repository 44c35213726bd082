/* A ball bouncing on the floor (FMI 3.0, Model Exchange and Co-Simulation): states h, v; a bounce reverses v
 * scaled by e, and a ball that leaves the floor slower than v_min rests there.
 * ME: event indicator h (1 once the ball rests, so that it is not zero for ever), the bounce in
 * fmi3UpdateDiscreteStates.  CS: integrated exactly between bounces; with earlyReturnAllowed (and
 * MIGHT_RETURN_EARLY) doStep returns at each bounce, after handling it, or, with eventModeUsed as well, before
 * it, asking for event handling (the bounce then happens in fmi3UpdateDiscreteStates). */
#include "fmu3_frame.c"

static void bounce(Variables *v) {
    v->h = 0.0;
    v->v = -v->e * v->v;
    v->bounces += 1;
    if (v->v < v->v_min) {
        v->v = 0.0;
        v->resting = fmi3True;
    }
}

static void model_calculate(Instance *m) {
    Variables *v = &m->s.v;
    v->der_h = v->resting ? 0.0 : v->v;
    v->der_v = v->resting ? 0.0 : -v->g;
}

static void model_event_indicators(Instance *m, double z[]) { z[0] = m->s.v.resting ? 1.0 : m->s.v.h; }

static void model_update(Instance *m, Update *u) {
    Variables *v = &m->s.v;
    if (!v->resting && v->h <= 0.0 && v->v < 0.0) {
        bounce(v);
        u->values_of_continuous_states_changed = 1;
        log_message(m, fmi3OK, "logEvents", "bounce %d at t = %.17g", v->bounces, v->time);
    }
}

static fmi3Status model_step(Instance *m, double end, Step *s) {
    Variables *v = &m->s.v;
    while (!v->resting) {
        double remaining = end - v->time, g = v->g;
        double t_hit = (v->v + sqrt(v->v * v->v + 2.0 * g * v->h)) / g; /* when h reaches 0 */
        if (t_hit >= remaining) {
            v->h += v->v * remaining - 0.5 * g * remaining * remaining;
            v->v -= g * remaining;
            break;
        }
        v->h = 0.0;
        v->v -= g * t_hit;
        v->time += t_hit;
        if (MIGHT_RETURN_EARLY && m->early_return_allowed) {
            s->early_return = 1;
            if (m->event_mode_used) {
                s->event_handling_needed = 1;
                return fmi3OK;
            }
            bounce(v);
            return fmi3OK;
        }
        bounce(v);
    }
    if (v->h < 0.0) v->h = 0.0;
    v->time = end;
    return fmi3OK;
}
