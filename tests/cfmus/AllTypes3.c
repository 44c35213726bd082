/* One input and one output of every FMI 3.0 type (Float32 ... UInt64, Boolean, String, Binary, Enumeration)
 * and a Float64 array of 3: each output is its input, at once (direct feedthrough), in CS and ME alike. */
#include "fmu3_frame.c"

static void model_calculate(Instance *m) {
    Variables *v = &m->s.v;
    v->float32_out = v->float32_in;
    v->float64_out = v->float64_in;
    v->int8_out = v->int8_in;
    v->uint8_out = v->uint8_in;
    v->int16_out = v->int16_in;
    v->uint16_out = v->uint16_in;
    v->int32_out = v->int32_in;
    v->uint32_out = v->uint32_in;
    v->int64_out = v->int64_in;
    v->uint64_out = v->uint64_in;
    v->boolean_out = v->boolean_in;
    memcpy(v->string_out, v->string_in, CAPACITY);
    v->binary_out = v->binary_in;
    v->enumeration_out = v->enumeration_in;
    memcpy(v->array_out, v->array_in, sizeof v->array_out);
}

static void model_event_indicators(Instance *m, double z[]) { (void)m; (void)z; }

static void model_update(Instance *m, Update *u) { (void)m; (void)u; }

static fmi3Status model_step(Instance *m, double end, Step *s) {
    (void)s;
    m->s.v.time = end;
    return fmi3OK;
}
