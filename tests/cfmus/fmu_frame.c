/* A minimal FMI 2.0 frame, Co-Simulation and (where the model provides it) Model Exchange, for the test FMUs of
 * tests/c_fmus.py.
 *
 * A model file defines N_REAL, N_INTEGER, N_BOOLEAN, N_STRING (the number of variables of each type; the value
 * reference of a variable is its index among those of its type), CAN_ROLL_BACK, and the functions
 *   static void model_start(Model *m);                             start values (at instantiation, reset)
 *   static void model_outputs(Model *m);                           outputs (and derivatives) that follow
 *                                                                  directly from states, inputs and time
 *   static fmi2Status model_step(Model *m, double t, double h);    CS: advance from t by h
 * and then includes this file.  A model with a Model Exchange interface also defines, before the include,
 * MODEL_EXCHANGE 1, N_STATES, N_EVENT_INDICATORS and STATE_VRS / DERIVATIVE_VRS (the Real value references of
 * its states and their derivatives, in order), and the functions
 *   static void model_event_indicators(Model *m, double z[]);
 *   static void model_event(Model *m, fmi2EventInfo *info);        the discrete changes at an event (info is
 *                                                                  cleared before), and the next time event
 * (a Model Exchange only model defines CO_SIMULATION 0 as well).
 * The whole model state is the Values struct, so saving a state is a copy.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef CO_SIMULATION
#define CO_SIMULATION 1
#endif

#define STRING_SIZE 64

#ifndef MODEL_EXCHANGE
#define MODEL_EXCHANGE 0
#define N_STATES 0
#define N_EVENT_INDICATORS 0
static const int STATE_VRS[1] = {0}, DERIVATIVE_VRS[1] = {0};
#endif

typedef struct {
    double r[N_REAL + 1];
    int i[N_INTEGER + 1];
    int b[N_BOOLEAN + 1];
    char s[N_STRING + 1][STRING_SIZE];
    double time;
    int terminated;
} Values;

typedef struct {
    Values v;
    const fmi2CallbackFunctions *callbacks;
    char name[STRING_SIZE];
    int logging;
    int model_exchange;
    double tolerance; /* fmi2SetupExperiment's, or -1 where it was not defined */
} Model;

static void model_start(Model *m);
static void model_outputs(Model *m);
static fmi2Status model_step(Model *m, double t, double h);
#if MODEL_EXCHANGE
static void model_event_indicators(Model *m, double z[]);
static void model_event(Model *m, fmi2EventInfo *info);
#endif

static void log_message(Model *m, fmi2Status status, const char *category, const char *format, ...) {
    char text[512];
    va_list args;
    if (!m->logging && status == fmi2OK) return;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    /* formatted here, passed as the message: a host's logger need not handle printf arguments */
    m->callbacks->logger(m->callbacks->componentEnvironment, m->name, status, category, text);
}

static fmi2Status bad_reference(Model *m, const char *kind, fmi2ValueReference vr) {
    log_message(m, fmi2Error, "logStatusError", "no %s variable with value reference %u", kind, vr);
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    (void)n; (void)categories;
    ((Model *)c)->logging = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *callbacks, fmi2Boolean visible, fmi2Boolean logging) {
    Model *m;
    (void)guid; (void)location; (void)visible;
    if (callbacks == NULL || callbacks->logger == NULL) return NULL;
    if ((type == fmi2ModelExchange && !MODEL_EXCHANGE) || (type == fmi2CoSimulation && !CO_SIMULATION)) {
        callbacks->logger(callbacks->componentEnvironment, name, fmi2Error, "logStatusError",
                          type == fmi2ModelExchange ? "this FMU has no Model Exchange interface"
                                                    : "this FMU has no Co-Simulation interface");
        return NULL;
    }
    m = calloc(1, sizeof(Model));
    if (m == NULL) return NULL;
    m->model_exchange = type == fmi2ModelExchange;
    m->callbacks = callbacks;
    m->logging = logging;
    snprintf(m->name, sizeof m->name, "%s", name ? name : "");
    model_start(m);
    return m;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    (void)stop_defined; (void)stop;
    ((Model *)c)->tolerance = tolerance_defined ? tolerance : -1.0;
    ((Model *)c)->v.time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { model_outputs((Model *)c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c) {
    Model *m = (Model *)c;
#ifdef RESET_KEEPS_FIRST_INTEGER /* a defective reset, for the tests of the master's reuse of instances */
    int kept = m->v.i[0];
#endif
    memset(&m->v, 0, sizeof m->v);
    model_start(m);
#ifdef RESET_KEEPS_FIRST_INTEGER
    m->v.i[0] = kept;
#endif
    return fmi2OK;
}

#define GETTER_SETTER(Kind, field, count, Type)                                                          \
    fmi2Status fmi2Get##Kind(fmi2Component c, const fmi2ValueReference vr[], size_t n, Type value[]) {   \
        Model *m = (Model *)c;                                                                           \
        size_t k;                                                                                        \
        model_outputs(m);                                                                                \
        for (k = 0; k < n; k++) {                                                                        \
            if (vr[k] >= (count)) return bad_reference(m, #Kind, vr[k]);                                 \
            value[k] = m->v.field[vr[k]];                                                                \
        }                                                                                                \
        return fmi2OK;                                                                                   \
    }                                                                                                    \
    fmi2Status fmi2Set##Kind(fmi2Component c, const fmi2ValueReference vr[], size_t n, const Type value[]) { \
        Model *m = (Model *)c;                                                                           \
        size_t k;                                                                                        \
        for (k = 0; k < n; k++) {                                                                        \
            if (vr[k] >= (count)) return bad_reference(m, #Kind, vr[k]);                                 \
            m->v.field[vr[k]] = value[k];                                                                \
        }                                                                                                \
        return fmi2OK;                                                                                   \
    }

GETTER_SETTER(Real, r, N_REAL, fmi2Real)
GETTER_SETTER(Integer, i, N_INTEGER, fmi2Integer)
GETTER_SETTER(Boolean, b, N_BOOLEAN, fmi2Boolean)

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    Model *m = (Model *)c;
    size_t k;
    model_outputs(m);
    for (k = 0; k < n; k++) {
        if (vr[k] >= N_STRING) return bad_reference(m, "String", vr[k]);
        value[k] = m->v.s[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    Model *m = (Model *)c;
    size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] >= N_STRING) return bad_reference(m, "String", vr[k]);
        snprintf(m->v.s[vr[k]], STRING_SIZE, "%s", value[k] ? value[k] : "");
    }
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Model *m = (Model *)c;
    if (!CAN_ROLL_BACK) {
        log_message(m, fmi2Error, "logStatusError", "this FMU cannot get its state");
        return fmi2Error;
    }
    if (*state == NULL) *state = malloc(sizeof(Values));
    if (*state == NULL) return fmi2Error;
    memcpy(*state, &m->v, sizeof(Values));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    Model *m = (Model *)c;
    if (!CAN_ROLL_BACK || state == NULL) return fmi2Error;
    memcpy(&m->v, state, sizeof(Values));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)c;
    free(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c; (void)state;
    *size = sizeof(Values);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    (void)c;
    if (size < sizeof(Values)) return fmi2Error;
    memcpy(bytes, state, sizeof(Values));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    (void)c;
    if (size < sizeof(Values)) return fmi2Error;
    if (*state == NULL) *state = malloc(sizeof(Values));
    if (*state == NULL) return fmi2Error;
    memcpy(*state, bytes, sizeof(Values));
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                        fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    log_message((Model *)c, fmi2Error, "logStatusError", "no directional derivatives");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    log_message((Model *)c, fmi2Error, "logStatusError", "no input derivatives");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    log_message((Model *)c, fmi2Error, "logStatusError", "no output derivatives");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set_prior) {
    Model *m = (Model *)c;
    fmi2Status status;
    (void)no_set_prior;
    if (m->model_exchange) {
        log_message(m, fmi2Error, "logStatusError", "fmi2DoStep on a Model Exchange instance");
        return fmi2Error;
    }
    if (m->v.terminated) {
        log_message(m, fmi2Error, "logStatusError", "doStep after the FMU has terminated the simulation");
        return fmi2Error;
    }
    status = model_step(m, t, h);
    if (status == fmi2OK || status == fmi2Warning) m->v.time = t + h;
    return status;
}

fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = ((Model *)c)->v.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (s != fmi2Terminated) return fmi2Discard;
    *value = ((Model *)c)->v.terminated;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

/* ---- Model Exchange ----------------------------------------------------------------------------------------- */

static fmi2Status not_model_exchange(Model *m, const char *function) {
    if (m->model_exchange) return fmi2OK;
    log_message(m, fmi2Error, "logStatusError", "%s: this instance is not a Model Exchange one", function);
    return fmi2Error;
}

static fmi2Status wrong_size(Model *m, const char *function, size_t n, size_t expected) {
    log_message(m, fmi2Error, "logStatusError", "%s: %zu values given, the model has %zu", function, n, expected);
    return fmi2Error;
}

fmi2Status fmi2EnterEventMode(fmi2Component c) { return not_model_exchange((Model *)c, "fmi2EnterEventMode"); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    Model *m = (Model *)c;
    if (not_model_exchange(m, "fmi2NewDiscreteStates") != fmi2OK) return fmi2Error;
    memset(info, 0, sizeof *info);
#if MODEL_EXCHANGE
    model_event(m, info);
    if (info->terminateSimulation) m->v.terminated = 1;
#endif
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    return not_model_exchange((Model *)c, "fmi2EnterContinuousTimeMode");
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean no_set_prior, fmi2Boolean *enter_event_mode,
                                       fmi2Boolean *terminate) {
    (void)no_set_prior;
    *enter_event_mode = fmi2False;
    *terminate = fmi2False;
    return not_model_exchange((Model *)c, "fmi2CompletedIntegratorStep");
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    Model *m = (Model *)c;
    if (not_model_exchange(m, "fmi2SetTime") != fmi2OK) return fmi2Error;
    m->v.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t n) {
    Model *m = (Model *)c;
    size_t k;
    if (not_model_exchange(m, "fmi2SetContinuousStates") != fmi2OK) return fmi2Error;
    if (n != N_STATES) return wrong_size(m, "fmi2SetContinuousStates", n, N_STATES);
    for (k = 0; k < n; k++) m->v.r[STATE_VRS[k]] = x[k];
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t n) {
    Model *m = (Model *)c;
    size_t k;
    if (not_model_exchange(m, "fmi2GetContinuousStates") != fmi2OK) return fmi2Error;
    if (n != N_STATES) return wrong_size(m, "fmi2GetContinuousStates", n, N_STATES);
    for (k = 0; k < n; k++) x[k] = m->v.r[STATE_VRS[k]];
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t n) {
    Model *m = (Model *)c;
    size_t k;
    if (not_model_exchange(m, "fmi2GetDerivatives") != fmi2OK) return fmi2Error;
    if (n != N_STATES) return wrong_size(m, "fmi2GetDerivatives", n, N_STATES);
    model_outputs(m);
    for (k = 0; k < n; k++) dx[k] = m->v.r[DERIVATIVE_VRS[k]];
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t n) {
    Model *m = (Model *)c;
    if (not_model_exchange(m, "fmi2GetEventIndicators") != fmi2OK) return fmi2Error;
    if (n != N_EVENT_INDICATORS) return wrong_size(m, "fmi2GetEventIndicators", n, N_EVENT_INDICATORS);
    model_outputs(m);
#if MODEL_EXCHANGE
    model_event_indicators(m, z);
#else
    (void)z;
#endif
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real nominals[], size_t n) {
    Model *m = (Model *)c;
    size_t k;
    if (not_model_exchange(m, "fmi2GetNominalsOfContinuousStates") != fmi2OK) return fmi2Error;
    if (n != N_STATES) return wrong_size(m, "fmi2GetNominalsOfContinuousStates", n, N_STATES);
    for (k = 0; k < n; k++) nominals[k] = 1.0;
    return fmi2OK;
}
