/* A small FMI 3.0 frame, Co-Simulation and Model Exchange from one model file, for the test FMUs of
 * tests/c_fmus3.py.
 *
 * tests/c_fmus3.py writes "variables.h" from the model's variable list: the struct Variables (one field per
 * variable, named as the variable, `time` first), the table VARIABLES (value reference, type, offset, number
 * of elements, when it may be set), variables_start() (the start values of the XML), the offsets of the
 * continuous states and their derivatives, and the capability flags (HAS_CO_SIMULATION, HAS_MODEL_EXCHANGE,
 * CAN_GET_AND_SET_STATE, MIGHT_RETURN_EARLY, HAS_EVENT_MODE, N_STATES, N_EVENT_INDICATORS).
 * A model file includes this file and then defines
 *   static void model_calculate(Instance *m);                      outputs, derivatives and locals from the
 *                                                                  states, inputs, parameters and time
 *   static void model_event_indicators(Instance *m, double z[]);   ME: the N_EVENT_INDICATORS indicators
 *   static void model_update(Instance *m, Update *u);              the discrete changes at an event (ME; CS in
 *                                                                  event mode), and the next time event
 *   static fmi3Status model_step(Instance *m, double end, Step *s); CS: advance m->s.v.time towards end
 * The whole model state is the State struct (the variables, the mode, the flags): saving a state is a copy.
 * A function the model does not support logs why and returns fmi3Error; none of them crashes on a NULL
 * instance.
 */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define CAPACITY 256 /* bytes of a String (with its terminating zero) or a Binary variable */

typedef struct {
    size_t size;
    fmi3Byte data[CAPACITY];
} Bytes;

typedef enum {
    T_FLOAT32, T_FLOAT64, T_INT8, T_UINT8, T_INT16, T_UINT16, T_INT32, T_UINT32, T_INT64, T_UINT64,
    T_BOOLEAN, T_STRING, T_BINARY, T_ENUMERATION
} Type;

static const char *TYPE_NAMES[] = {"Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                                   "Int64", "UInt64", "Boolean", "String", "Binary", "Enumeration"};

typedef enum { SET_NEVER, SET_BEFORE_INITIALIZED, SET_ALWAYS } Settable;

typedef struct {
    fmi3ValueReference vr;
    const char *name;
    const char *causality;
    Type type;
    size_t offset;
    size_t count;
    Settable settable;
} VariableInfo;

#include "variables.h"

#define N_VARIABLES (sizeof VARIABLES / sizeof VARIABLES[0])

typedef enum { INSTANTIATED, INITIALIZATION_MODE, EVENT_MODE, CONTINUOUS_TIME_MODE, STEP_MODE, TERMINATED } Mode;

static const char *MODE_NAMES[] = {"Instantiated", "Initialization Mode", "Event Mode", "Continuous-Time Mode",
                                   "Step Mode", "Terminated"};

typedef struct {
    Variables v;
    Mode mode;
    int ended; /* the FMU asked to terminate the simulation */
} State;

typedef struct {
    State s;
    int model_exchange;
    int event_mode_used, early_return_allowed, logging;
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback logger;
    char name[128];
} Instance;

typedef struct { /* what model_update says, as fmi3UpdateDiscreteStates returns it */
    int discrete_states_need_update, terminate_simulation, values_of_continuous_states_changed;
    int next_event_time_defined;
    double next_event_time;
} Update;

typedef struct { /* what model_step says, as fmi3DoStep returns it (the time reached is m->s.v.time) */
    int event_handling_needed, terminate_simulation, early_return;
} Step;

static void model_calculate(Instance *m);
static void model_event_indicators(Instance *m, double z[]);
static void model_update(Instance *m, Update *u);
static fmi3Status model_step(Instance *m, double end, Step *s);

static void log_message(Instance *m, fmi3Status status, const char *category, const char *format, ...) {
    char text[512];
    va_list args;
    if (m->logger == NULL || (!m->logging && status == fmi3OK)) return;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    m->logger(m->environment, status, category, text);
}

static fmi3Status fail(Instance *m, const char *format, ...) {
    char text[512];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    log_message(m, fmi3Error, "logStatusError", "%s", text);
    return fmi3Error;
}

static fmi3Status unsupported(fmi3Instance c, const char *function, const char *why) {
    if (c == NULL) return fmi3Error;
    return fail((Instance *)c, "%s: not supported (%s)", function, why);
}

#define INSTANCE Instance *m = (Instance *)instance; if (m == NULL) return fmi3Error

static int in_mode(Instance *m, const char *function, int allowed) {
    if (allowed & (1 << m->s.mode)) return 1;
    fail(m, "%s is not allowed in %s", function, MODE_NAMES[m->s.mode]);
    return 0;
}
#define MODE(x) (1 << (x))

static int is_interface(Instance *m, const char *function, int model_exchange) {
    if (m->model_exchange == model_exchange) return 1;
    fail(m, "%s is a %s function; this instance is %s", function, model_exchange ? "Model Exchange" : "Co-Simulation",
         m->model_exchange ? "Model Exchange" : "Co-Simulation");
    return 0;
}

/* ---- creation, modes ------------------------------------------------------------------------------------ */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean on, size_t n, const fmi3String categories[]) {
    INSTANCE;
    (void)n; (void)categories;
    m->logging = on;
    return fmi3OK;
}

static Instance *instantiate(fmi3String name, fmi3String token, int model_exchange, int supported,
                             fmi3Boolean logging, fmi3InstanceEnvironment environment, fmi3LogMessageCallback logger) {
    Instance *m;
    const char *interface_name = model_exchange ? "Model Exchange" : "Co-Simulation";
    if (!supported || (token != NULL && strcmp(token, INSTANTIATION_TOKEN) != 0)) {
        char text[256];
        if (logger == NULL) return NULL;
        if (!supported) snprintf(text, sizeof text, "%s has no %s interface", MODEL_NAME, interface_name);
        else snprintf(text, sizeof text, "instantiation token %s is not %s's %s", token, MODEL_NAME,
                      INSTANTIATION_TOKEN);
        logger(environment, fmi3Error, "logStatusError", text);
        return NULL;
    }
    m = calloc(1, sizeof(Instance));
    if (m == NULL) return NULL;
    m->model_exchange = model_exchange;
    m->logging = logging;
    m->environment = environment;
    m->logger = logger;
    snprintf(m->name, sizeof m->name, "%s", name ? name : "");
    variables_start(&m->s.v);
    m->s.mode = INSTANTIATED;
    return m;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
                                          fmi3Boolean visible, fmi3Boolean logging,
                                          fmi3InstanceEnvironment environment, fmi3LogMessageCallback logger) {
    (void)resources; (void)visible;
    return instantiate(name, token, 1, HAS_MODEL_EXCHANGE, logging, environment, logger);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources,
                                         fmi3Boolean visible, fmi3Boolean logging, fmi3Boolean event_mode_used,
                                         fmi3Boolean early_return_allowed, const fmi3ValueReference required[],
                                         size_t n_required, fmi3InstanceEnvironment environment,
                                         fmi3LogMessageCallback logger, fmi3IntermediateUpdateCallback update) {
    Instance *m;
    (void)resources; (void)visible; (void)required; (void)update;
    if (event_mode_used && !HAS_EVENT_MODE) {
        if (logger) logger(environment, fmi3Error, "logStatusError", MODEL_NAME " has no event mode (hasEventMode)");
        return NULL;
    }
    if (n_required > 0) {
        if (logger) logger(environment, fmi3Error, "logStatusError", MODEL_NAME " has no intermediate variables");
        return NULL;
    }
    m = instantiate(name, token, 0, HAS_CO_SIMULATION, logging, environment, logger);
    if (m == NULL) return NULL;
    m->event_mode_used = event_mode_used;
    m->early_return_allowed = early_return_allowed;
    return m;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String resources,
                                               fmi3Boolean visible, fmi3Boolean logging,
                                               fmi3InstanceEnvironment environment, fmi3LogMessageCallback logger,
                                               fmi3ClockUpdateCallback clock_update,
                                               fmi3LockPreemptionCallback lock, fmi3UnlockPreemptionCallback unlock) {
    (void)name; (void)token; (void)resources; (void)visible; (void)logging; (void)clock_update; (void)lock;
    (void)unlock;
    if (logger != NULL) logger(environment, fmi3Error, "logStatusError", MODEL_NAME " has no Scheduled Execution");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean tolerance_defined, fmi3Float64 tolerance,
                                       fmi3Float64 start, fmi3Boolean stop_defined, fmi3Float64 stop) {
    INSTANCE;
    (void)tolerance_defined; (void)tolerance; (void)stop_defined; (void)stop;
    if (!in_mode(m, "fmi3EnterInitializationMode", MODE(INSTANTIATED))) return fmi3Error;
    m->s.v.time = start;
    m->s.mode = INITIALIZATION_MODE;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    INSTANCE;
    if (!in_mode(m, "fmi3ExitInitializationMode", MODE(INITIALIZATION_MODE))) return fmi3Error;
    model_calculate(m);
    m->s.mode = (m->model_exchange || m->event_mode_used) ? EVENT_MODE : STEP_MODE;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    INSTANCE;
    if (!m->model_exchange && !m->event_mode_used)
        return fail(m, "fmi3EnterEventMode: this Co-Simulation instance was instantiated with eventModeUsed false");
    if (!in_mode(m, "fmi3EnterEventMode", MODE(CONTINUOUS_TIME_MODE) | MODE(STEP_MODE) | MODE(EVENT_MODE)))
        return fmi3Error;
    m->s.mode = EVENT_MODE;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    INSTANCE;
    m->s.mode = TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    INSTANCE;
    memset(&m->s, 0, sizeof m->s);
    variables_start(&m->s.v);
    m->s.mode = INSTANTIATED;
    return fmi3OK;
}

/* ---- getting and setting variables ---------------------------------------------------------------------- */

static const VariableInfo *find(Instance *m, fmi3ValueReference vr) {
    size_t k;
    for (k = 0; k < N_VARIABLES; k++)
        if (VARIABLES[k].vr == vr) return &VARIABLES[k];
    fail(m, "no variable with value reference %u", vr);
    return NULL;
}

/* The variable of vr, if it is of the type a function of `kind` reads or writes (Int64 also reads and writes
 * Enumerations). */
static const VariableInfo *find_typed(Instance *m, fmi3ValueReference vr, Type kind, const char *function) {
    const VariableInfo *var = find(m, vr);
    if (var == NULL) return NULL;
    if (var->type == kind || (kind == T_INT64 && var->type == T_ENUMERATION)) return var;
    fail(m, "%s: %s (value reference %u) is a %s variable", function, var->name, vr, TYPE_NAMES[var->type]);
    return NULL;
}

static int may_set(Instance *m, const VariableInfo *var, const char *function) {
    if (var->settable == SET_ALWAYS) return 1;
    if (var->settable == SET_BEFORE_INITIALIZED && (m->s.mode == INSTANTIATED || m->s.mode == INITIALIZATION_MODE))
        return 1;
    fail(m, "%s: %s (%s) cannot be set %s", function, var->name, var->causality,
         var->settable == SET_NEVER ? "at all" : "after fmi3ExitInitializationMode");
    return 0;
}

static fmi3Status count_mismatch(Instance *m, const char *function, size_t given, size_t needed) {
    return fail(m, "%s: %zu values given for %zu elements", function, given, needed);
}

static fmi3Status get_values(fmi3Instance instance, Type kind, const char *function, const fmi3ValueReference vr[],
                             size_t nvr, void *values, size_t nvalues, size_t element) {
    size_t k, done = 0;
    INSTANCE;
    model_calculate(m);
    for (k = 0; k < nvr; k++) {
        const VariableInfo *var = find_typed(m, vr[k], kind, function);
        if (var == NULL) return fmi3Error;
        if (done + var->count > nvalues) return count_mismatch(m, function, nvalues, done + var->count);
        memcpy((char *)values + done * element, (char *)&m->s.v + var->offset, var->count * element);
        done += var->count;
    }
    return done == nvalues ? fmi3OK : count_mismatch(m, function, nvalues, done);
}

static fmi3Status set_values(fmi3Instance instance, Type kind, const char *function, const fmi3ValueReference vr[],
                             size_t nvr, const void *values, size_t nvalues, size_t element) {
    size_t k, done = 0;
    INSTANCE;
    for (k = 0; k < nvr; k++) {
        const VariableInfo *var = find_typed(m, vr[k], kind, function);
        if (var == NULL || !may_set(m, var, function)) return fmi3Error;
        if (done + var->count > nvalues) return count_mismatch(m, function, nvalues, done + var->count);
        memcpy((char *)&m->s.v + var->offset, (const char *)values + done * element, var->count * element);
        done += var->count;
    }
    return done == nvalues ? fmi3OK : count_mismatch(m, function, nvalues, done);
}

#define GETTER_SETTER(Kind, KIND)                                                                             \
    fmi3Status fmi3Get##Kind(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,               \
                             fmi3##Kind values[], size_t nvalues) {                                          \
        return get_values(instance, KIND, "fmi3Get" #Kind, vr, nvr, values, nvalues, sizeof(fmi3##Kind));   \
    }                                                                                                        \
    fmi3Status fmi3Set##Kind(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,               \
                             const fmi3##Kind values[], size_t nvalues) {                                    \
        return set_values(instance, KIND, "fmi3Set" #Kind, vr, nvr, values, nvalues, sizeof(fmi3##Kind));   \
    }

GETTER_SETTER(Float32, T_FLOAT32)
GETTER_SETTER(Float64, T_FLOAT64)
GETTER_SETTER(Int8, T_INT8)
GETTER_SETTER(UInt8, T_UINT8)
GETTER_SETTER(Int16, T_INT16)
GETTER_SETTER(UInt16, T_UINT16)
GETTER_SETTER(Int32, T_INT32)
GETTER_SETTER(UInt32, T_UINT32)
GETTER_SETTER(Int64, T_INT64)
GETTER_SETTER(UInt64, T_UINT64)
GETTER_SETTER(Boolean, T_BOOLEAN)

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                         size_t nvalues) {
    size_t k, i, done = 0;
    INSTANCE;
    model_calculate(m);
    for (k = 0; k < nvr; k++) {
        const VariableInfo *var = find_typed(m, vr[k], T_STRING, "fmi3GetString");
        if (var == NULL) return fmi3Error;
        if (done + var->count > nvalues) return count_mismatch(m, "fmi3GetString", nvalues, done + var->count);
        for (i = 0; i < var->count; i++) values[done++] = (char *)&m->s.v + var->offset + i * CAPACITY;
    }
    return done == nvalues ? fmi3OK : count_mismatch(m, "fmi3GetString", nvalues, done);
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                         size_t nvalues) {
    size_t k, i, done = 0;
    INSTANCE;
    for (k = 0; k < nvr; k++) {
        const VariableInfo *var = find_typed(m, vr[k], T_STRING, "fmi3SetString");
        if (var == NULL || !may_set(m, var, "fmi3SetString")) return fmi3Error;
        if (done + var->count > nvalues) return count_mismatch(m, "fmi3SetString", nvalues, done + var->count);
        for (i = 0; i < var->count; i++, done++) {
            const char *text = values[done] ? values[done] : "";
            if (strlen(text) >= CAPACITY)
                return fail(m, "fmi3SetString: %s takes at most %d bytes, not %zu", var->name, CAPACITY - 1,
                            strlen(text));
            strcpy((char *)&m->s.v + var->offset + i * CAPACITY, text);
        }
    }
    return done == nvalues ? fmi3OK : count_mismatch(m, "fmi3SetString", nvalues, done);
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t sizes[],
                         fmi3Binary values[], size_t nvalues) {
    size_t k, i, done = 0;
    INSTANCE;
    model_calculate(m);
    for (k = 0; k < nvr; k++) {
        const VariableInfo *var = find_typed(m, vr[k], T_BINARY, "fmi3GetBinary");
        if (var == NULL) return fmi3Error;
        if (done + var->count > nvalues) return count_mismatch(m, "fmi3GetBinary", nvalues, done + var->count);
        for (i = 0; i < var->count; i++, done++) {
            Bytes *bytes = (Bytes *)((char *)&m->s.v + var->offset) + i;
            sizes[done] = bytes->size;
            values[done] = bytes->data;
        }
    }
    return done == nvalues ? fmi3OK : count_mismatch(m, "fmi3GetBinary", nvalues, done);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[],
                         const fmi3Binary values[], size_t nvalues) {
    size_t k, i, done = 0;
    INSTANCE;
    for (k = 0; k < nvr; k++) {
        const VariableInfo *var = find_typed(m, vr[k], T_BINARY, "fmi3SetBinary");
        if (var == NULL || !may_set(m, var, "fmi3SetBinary")) return fmi3Error;
        if (done + var->count > nvalues) return count_mismatch(m, "fmi3SetBinary", nvalues, done + var->count);
        for (i = 0; i < var->count; i++, done++) {
            Bytes *bytes = (Bytes *)((char *)&m->s.v + var->offset) + i;
            if (sizes[done] > CAPACITY)
                return fail(m, "fmi3SetBinary: %s takes at most %d bytes, not %zu", var->name, CAPACITY, sizes[done]);
            if (sizes[done] > 0 && values[done] == NULL)
                return fail(m, "fmi3SetBinary: %s: a NULL value of %zu bytes", var->name, sizes[done]);
            if (sizes[done] > 0) memcpy(bytes->data, values[done], sizes[done]);
            bytes->size = sizes[done];
        }
    }
    return done == nvalues ? fmi3OK : count_mismatch(m, "fmi3SetBinary", nvalues, done);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)nvr; (void)values;
    return unsupported(instance, "fmi3GetClock", "the FMU has no clocks");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)nvr; (void)values;
    return unsupported(instance, "fmi3SetClock", "the FMU has no clocks");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr, size_t *n) {
    (void)vr; (void)n;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies", "see the ModelStructure");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t element_dependent[],
                                       fmi3ValueReference independents[], size_t element_independents[],
                                       fmi3DependencyKind kinds[], size_t n) {
    (void)dependent; (void)element_dependent; (void)independents; (void)element_independents; (void)kinds; (void)n;
    return unsupported(instance, "fmi3GetVariableDependencies", "see the ModelStructure");
}

/* ---- the FMU state -------------------------------------------------------------------------------------- */

static int can_save(Instance *m, const char *function) {
    if (CAN_GET_AND_SET_STATE) return 1;
    fail(m, "%s: not supported (%s cannot get and set its state: canGetAndSetFMUState is false)", function,
         MODEL_NAME);
    return 0;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state) {
    INSTANCE;
    if (!can_save(m, "fmi3GetFMUState")) return fmi3Error;
    if (state == NULL) return fail(m, "fmi3GetFMUState: NULL state pointer");
    if (*state == NULL) *state = malloc(sizeof(State));
    if (*state == NULL) return fail(m, "fmi3GetFMUState: out of memory");
    memcpy(*state, &m->s, sizeof(State));
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) {
    INSTANCE;
    if (!can_save(m, "fmi3SetFMUState")) return fmi3Error;
    if (state == NULL) return fail(m, "fmi3SetFMUState: NULL state");
    memcpy(&m->s, state, sizeof(State));
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state) {
    INSTANCE;
    if (!can_save(m, "fmi3FreeFMUState")) return fmi3Error;
    if (state != NULL) {
        free(*state);
        *state = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state, size_t *size) {
    INSTANCE;
    (void)state;
    if (!can_save(m, "fmi3SerializedFMUStateSize")) return fmi3Error;
    *size = sizeof(State);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    INSTANCE;
    if (!can_save(m, "fmi3SerializeFMUState")) return fmi3Error;
    if (state == NULL || size < sizeof(State))
        return fail(m, "fmi3SerializeFMUState: a state needs %zu bytes, not %zu", sizeof(State), size);
    memcpy(bytes, state, sizeof(State));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte bytes[], size_t size, fmi3FMUState *state) {
    INSTANCE;
    if (!can_save(m, "fmi3DeserializeFMUState")) return fmi3Error;
    if (size != sizeof(State))
        return fail(m, "fmi3DeserializeFMUState: a serialized state of %s has %zu bytes, not %zu", MODEL_NAME,
                    sizeof(State), size);
    if (*state == NULL) *state = malloc(sizeof(State));
    if (*state == NULL) return fail(m, "fmi3DeserializeFMUState: out of memory");
    memcpy(*state, bytes, sizeof(State));
    return fmi3OK;
}

/* ---- what the models do not provide ---------------------------------------------------------------------- */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nu,
                                        const fmi3ValueReference knowns[], size_t nk, const fmi3Float64 seed[],
                                        size_t ns, fmi3Float64 sensitivity[], size_t nsens) {
    (void)unknowns; (void)nu; (void)knowns; (void)nk; (void)seed; (void)ns; (void)sensitivity; (void)nsens;
    return unsupported(instance, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives is false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nu,
                                    const fmi3ValueReference knowns[], size_t nk, const fmi3Float64 seed[],
                                    size_t ns, fmi3Float64 sensitivity[], size_t nsens) {
    (void)unknowns; (void)nu; (void)knowns; (void)nk; (void)seed; (void)ns; (void)sensitivity; (void)nsens;
    return unsupported(instance, "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterConfigurationMode", "the FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3ExitConfigurationMode", "the FMU has no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)n; (void)intervals; (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalDecimal", "the FMU has no clocks");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)n; (void)counters; (void)resolutions; (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalFraction", "the FMU has no clocks");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 shifts[]) {
    (void)vr; (void)n; (void)shifts;
    return unsupported(instance, "fmi3GetShiftDecimal", "the FMU has no clocks");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr; (void)n; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3GetShiftFraction", "the FMU has no clocks");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                  const fmi3Float64 intervals[]) {
    (void)vr; (void)n; (void)intervals;
    return unsupported(instance, "fmi3SetIntervalDecimal", "the FMU has no clocks");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)n; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetIntervalFraction", "the FMU has no clocks");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                               const fmi3Float64 shifts[]) {
    (void)vr; (void)n; (void)shifts;
    return unsupported(instance, "fmi3SetShiftDecimal", "the FMU has no clocks");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)n; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetShiftFraction", "the FMU has no clocks");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return unsupported(instance, "fmi3EvaluateDiscreteStates", "providesEvaluateDiscreteStates is false");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nvalues) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nvalues;
    return unsupported(instance, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clock, fmi3Float64 time) {
    (void)clock; (void)time;
    return unsupported(instance, "fmi3ActivateModelPartition", "the FMU has no Scheduled Execution");
}

/* ---- events (Model Exchange, and Co-Simulation in event mode) -------------------------------------------- */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *need_update, fmi3Boolean *terminate,
                                    fmi3Boolean *nominals_changed, fmi3Boolean *values_changed,
                                    fmi3Boolean *next_defined, fmi3Float64 *next_time) {
    Update u = {0, 0, 0, 0, 0.0};
    INSTANCE;
    if (!in_mode(m, "fmi3UpdateDiscreteStates", MODE(EVENT_MODE))) return fmi3Error;
    model_update(m, &u);
    if (u.terminate_simulation) m->s.ended = 1;
    if (need_update) *need_update = u.discrete_states_need_update;
    if (terminate) *terminate = u.terminate_simulation;
    if (nominals_changed) *nominals_changed = fmi3False;
    if (values_changed) *values_changed = u.values_of_continuous_states_changed;
    if (next_defined) *next_defined = u.next_event_time_defined;
    if (next_time) *next_time = u.next_event_time_defined ? u.next_event_time : 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    INSTANCE;
    if (!is_interface(m, "fmi3EnterContinuousTimeMode", 1)) return fmi3Error;
    if (!in_mode(m, "fmi3EnterContinuousTimeMode", MODE(EVENT_MODE))) return fmi3Error;
    m->s.mode = CONTINUOUS_TIME_MODE;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean no_set_prior, fmi3Boolean *enter_event_mode,
                                       fmi3Boolean *terminate) {
    INSTANCE;
    (void)no_set_prior;
    if (!is_interface(m, "fmi3CompletedIntegratorStep", 1)) return fmi3Error;
    if (enter_event_mode) *enter_event_mode = fmi3False;
    if (terminate) *terminate = fmi3False;
    return fmi3OK;
}

/* ---- Model Exchange: time, states, derivatives, event indicators ------------------------------------------ */

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    INSTANCE;
    if (!is_interface(m, "fmi3SetTime", 1)) return fmi3Error;
    m->s.v.time = time;
    return fmi3OK;
}

static int state_count(Instance *m, const char *function, size_t n, size_t expected) {
    if (n == expected) return 1;
    fail(m, "%s: %zu values given; %s has %zu", function, n, MODEL_NAME, expected);
    return 0;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t n) {
    size_t k;
    INSTANCE;
    if (!is_interface(m, "fmi3SetContinuousStates", 1) || !state_count(m, "fmi3SetContinuousStates", n, N_STATES))
        return fmi3Error;
    for (k = 0; k < n; k++) *(double *)((char *)&m->s.v + STATES[k]) = x[k];
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
    size_t k;
    INSTANCE;
    if (!is_interface(m, "fmi3GetContinuousStates", 1) || !state_count(m, "fmi3GetContinuousStates", n, N_STATES))
        return fmi3Error;
    for (k = 0; k < n; k++) x[k] = *(double *)((char *)&m->s.v + STATES[k]);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 dx[], size_t n) {
    size_t k;
    INSTANCE;
    if (!is_interface(m, "fmi3GetContinuousStateDerivatives", 1) ||
        !state_count(m, "fmi3GetContinuousStateDerivatives", n, N_STATES))
        return fmi3Error;
    model_calculate(m);
    for (k = 0; k < n; k++) dx[k] = *(double *)((char *)&m->s.v + DERIVATIVES[k]);
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t n) {
    size_t k;
    INSTANCE;
    if (!is_interface(m, "fmi3GetNominalsOfContinuousStates", 1) ||
        !state_count(m, "fmi3GetNominalsOfContinuousStates", n, N_STATES))
        return fmi3Error;
    for (k = 0; k < n; k++) nominals[k] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 z[], size_t n) {
    INSTANCE;
    if (!is_interface(m, "fmi3GetEventIndicators", 1) ||
        !state_count(m, "fmi3GetEventIndicators", n, N_EVENT_INDICATORS))
        return fmi3Error;
    model_calculate(m);
    if (n > 0) model_event_indicators(m, z);
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    INSTANCE;
    *n = N_EVENT_INDICATORS;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    INSTANCE;
    *n = N_STATES;
    return fmi3OK;
}

/* ---- Co-Simulation -------------------------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    INSTANCE;
    if (!is_interface(m, "fmi3EnterStepMode", 0)) return fmi3Error;
    if (!in_mode(m, "fmi3EnterStepMode", MODE(EVENT_MODE))) return fmi3Error;
    m->s.mode = STEP_MODE;
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h, fmi3Boolean no_set_prior,
                      fmi3Boolean *event_handling_needed, fmi3Boolean *terminate, fmi3Boolean *early_return,
                      fmi3Float64 *last_successful_time) {
    Step s = {0, 0, 0};
    fmi3Status status;
    double end = t + h;
    INSTANCE;
    (void)no_set_prior;
    if (!is_interface(m, "fmi3DoStep", 0) || !in_mode(m, "fmi3DoStep", MODE(STEP_MODE))) return fmi3Error;
    if (m->s.ended) return fail(m, "fmi3DoStep after the FMU ended the simulation at t = %.17g", m->s.v.time);
    if (!(h >= 0.0)) return fail(m, "fmi3DoStep: communicationStepSize %g is negative", h);
    if (fabs(t - m->s.v.time) > 1e-9 * fmax(1.0, fabs(t)))
        return fail(m, "fmi3DoStep from t = %.17g, but the FMU is at t = %.17g (after an early return, continue "
                    "from lastSuccessfulTime)", t, m->s.v.time);
    m->s.v.time = t;
    status = model_step(m, end, &s);
    if (s.early_return && !m->early_return_allowed) /* a defect of the model file, not of the importer */
        return fail(m, "fmi3DoStep: %s returned early without earlyReturnAllowed", MODEL_NAME);
    if (s.terminate_simulation) m->s.ended = 1;
    if (event_handling_needed) *event_handling_needed = s.event_handling_needed;
    if (terminate) *terminate = s.terminate_simulation;
    if (early_return) *early_return = s.early_return;
    if (last_successful_time) *last_successful_time = m->s.v.time;
    return status;
}
