/* The FMI 2.0 co-simulation API, once for every native model (see fmu_model.h).
 *
 * Rules implemented here (FMI 2.0.4 §2.1, §2.2.7, §4.2):
 * - every call checks the FMU state it is made in; a call in the wrong state, a bad
 *   argument or a failed model hook returns fmi2Error, logs why, and puts the instance
 *   into the error state (only get, FMU-state restore, reset and free remain possible);
 * - real values must be finite, fixed parameters can only be set before
 *   fmi2ExitInitializationMode, outputs never;
 * - fmi2DoStep needs h > 0 and currentCommunicationPoint equal to the FMU time
 *   (relative 1e-9), so the master's t = k*h and the FMU time stay in step.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmu_model.h"
#include "guid.h"

/* ---- The variable table ------------------------------------------------------------- */

#define NOMIN (-HUGE_VAL)
#define NOMAX HUGE_VAL

typedef enum { TYPE_Real, TYPE_Integer, TYPE_Boolean } VariableType;
typedef enum { CAUSALITY_parameter, CAUSALITY_input, CAUSALITY_output, CAUSALITY_local } Causality;
/* No "tunable": models derive constants once, at fmi2ExitInitializationMode. */
typedef enum { VARIABILITY_fixed, VARIABILITY_discrete, VARIABILITY_continuous } Variability;

typedef struct {
    const char *name;
    VariableType type;
    Causality causality;
    Variability variability;
    size_t offset;  /* of the ModelData field */
    size_t size;    /* of the field, checked against the type at instantiation */
    double start, min, max;
} Variable;

#define VARIABLE_ROW(type, field, name, causality, variability, unit, start, min, max, description) \
    {name, TYPE_##type, CAUSALITY_##causality, VARIABILITY_##variability,                            \
     offsetof(ModelData, field), sizeof(((ModelData *)0)->field), start, min, max},

static const Variable VARIABLES[] = {MODEL_VARIABLES(VARIABLE_ROW)};
#define N_VARIABLES (sizeof VARIABLES / sizeof VARIABLES[0])

static const char *const TYPE_NAMES[] = {"Real", "Integer", "Boolean"};

static void *field_of(ModelData *m, const Variable *v) { return (char *)m + v->offset; }

static size_t type_size(VariableType type) {
    return type == TYPE_Real ? sizeof(fmi2Real) : type == TYPE_Integer ? sizeof(fmi2Integer) : sizeof(fmi2Boolean);
}

static void set_start_values(ModelData *m) {
    size_t i;
    for (i = 0; i < N_VARIABLES; i++) {
        const Variable *v = &VARIABLES[i];
        void *p = field_of(m, v);
        if (v->type == TYPE_Real) *(fmi2Real *)p = v->start;
        else if (v->type == TYPE_Integer) *(fmi2Integer *)p = (fmi2Integer)v->start;
        else *(fmi2Boolean *)p = v->start != 0.0 ? fmi2True : fmi2False;
    }
}

/* ---- Logging -------------------------------------------------------------------------- */

static const char *const CATEGORY_NAMES[] = {"logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError"};
#define N_CATEGORIES (sizeof CATEGORY_NAMES / sizeof CATEGORY_NAMES[0])

static void vlog(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, const char *instance, unsigned enabled,
                 fmi2Status status, const char *format, va_list args) {
    unsigned category = status == fmi2OK ? 0u : status == fmi2Warning ? 1u : status == fmi2Discard ? 2u : 3u;
    char text[1024], escaped[2 * sizeof text];
    size_t i, j = 0;
    if (!logger || !(enabled & (1u << category))) return;
    vsnprintf(text, sizeof text, format, args);
    /* The logger treats the message as a printf format (FMI 2.0.4 §2.1.5): escape '%'. */
    for (i = 0; text[i] != '\0'; i++) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    logger(env, instance, status, CATEGORY_NAMES[category], escaped);
}

void fmu_log(const ModelInstance *comp, fmi2Status status, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vlog(comp->logger, comp->environment, comp->instance_name, comp->log_categories, status, format, args);
    va_end(args);
}

/* Before an instance exists (fmi2Instantiate refusing), errors go straight to the logger. */
static void log_without_instance(const fmi2CallbackFunctions *functions, fmi2String instance, const char *format,
                                 ...) FMU_PRINTF(3, 4);
static void log_without_instance(const fmi2CallbackFunctions *functions, fmi2String instance, const char *format,
                                 ...) {
    va_list args;
    va_start(args, format);
    vlog(functions->logger, functions->componentEnvironment, instance ? instance : "?", LOG_STATUS_ERROR, fmi2Error,
         format, args);
    va_end(args);
}

/* ---- FMU states and errors ------------------------------------------------------------- */

static const char *phase_name(Phase phase) {
    switch (phase) {
    case PHASE_INSTANTIATED: return "instantiated";
    case PHASE_INITIALIZATION: return "initializationMode";
    case PHASE_STEP_COMPLETE: return "stepComplete";
    case PHASE_TERMINATED: return "terminated";
    case PHASE_ERROR: return "error";
    case PHASE_EVENT_MODE: return "eventMode";
    case PHASE_CONTINUOUS_TIME: return "continuousTimeMode";
    }
    return "?";
}

#define ME_PHASES (PHASE_EVENT_MODE | PHASE_CONTINUOUS_TIME)
/* the states of an initialized instance, before fmi2Terminate */
#define RUNNING_PHASES (PHASE_STEP_COMPLETE | ME_PHASES)
#define ANY_PHASE (PHASE_INSTANTIATED | PHASE_INITIALIZATION | RUNNING_PHASES | PHASE_TERMINATED | PHASE_ERROR)
#define GET_PHASES (PHASE_INITIALIZATION | RUNNING_PHASES | PHASE_TERMINATED | PHASE_ERROR)
#define SET_PHASES (PHASE_INSTANTIATED | PHASE_INITIALIZATION | RUNNING_PHASES)
#define STATUS_PHASES (PHASE_STEP_COMPLETE | PHASE_TERMINATED | PHASE_ERROR)

static fmi2Status fail(ModelInstance *comp, const char *format, ...) FMU_PRINTF(2, 3);
static fmi2Status fail(ModelInstance *comp, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vlog(comp->logger, comp->environment, comp->instance_name, comp->log_categories, fmi2Error, format, args);
    va_end(args);
    comp->state.phase = PHASE_ERROR;
    return fmi2Error;
}

/* The instance if `c` may call `function` in its current state, else NULL (logged). */
static ModelInstance *enter(fmi2Component c, const char *function, unsigned allowed) {
    ModelInstance *comp = (ModelInstance *)c;
    if (!comp) return NULL;
    if (!(comp->state.phase & allowed)) {
        fail(comp, "%s: not allowed in state %s", function, phase_name(comp->state.phase));
        return NULL;
    }
    return comp;
}

/* ---- Resource location ----------------------------------------------------------------- */

static int hex_digit(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* The local path of a file URI, percent-decoded, or NULL (with *why set) if `uri` is not
 * one. Accepts file:///path, file://localhost/path and the file:/path form some importers
 * pass (FMI 2.0.4 §2.1.5, fmi2Instantiate: a file URI with or without the authority). */
static char *path_from_uri(ModelInstance *comp, const char *uri, const char **why) {
    const char *p;
    char *path, *out;
    if (strncmp(uri, "file:", 5) != 0) {
        *why = "not a file: URI";
        return NULL;
    }
    p = uri + 5;
    if (strncmp(p, "//", 2) == 0) {
        p += 2;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
        else if (*p != '/') {
            *why = "remote hosts are not supported";
            return NULL;
        }
    }
    if (*p != '/') {
        *why = "the path is not absolute";
        return NULL;
    }
#ifdef _WIN32
    if (p[1] != '\0' && p[2] == ':') p++; /* file:///C:/dir -> C:/dir */
#endif
    path = out = (char *)comp->allocate_memory(strlen(p) + 1, 1);
    if (!path) {
        *why = "out of memory";
        return NULL;
    }
    while (*p) {
        if (*p == '%') {
            int hi = hex_digit(p[1]), lo = hi < 0 ? -1 : hex_digit(p[2]);
            if (lo < 0 || (hi == 0 && lo == 0)) {
                comp->free_memory(path);
                *why = "invalid percent-encoding";
                return NULL;
            }
            *out++ = (char)(hi * 16 + lo);
            p += 3;
        } else {
            *out++ = *p++;
        }
    }
    *out = '\0';
    return path;
}

/* ---- Inquire version numbers, logging ---------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    ModelInstance *comp = enter(c, "fmi2SetDebugLogging", ANY_PHASE);
    unsigned mask = 0;
    size_t i, k;
    if (!comp) return fmi2Error;
    if (nCategories == 0) {
        mask = (1u << N_CATEGORIES) - 1u;
    } else {
        if (!categories) return fail(comp, "fmi2SetDebugLogging: categories is NULL");
        for (i = 0; i < nCategories; i++) {
            for (k = 0; k < N_CATEGORIES; k++)
                if (categories[i] && strcmp(categories[i], CATEGORY_NAMES[k]) == 0) break;
            if (k == N_CATEGORIES)
                return fail(comp, "fmi2SetDebugLogging: unknown log category \"%s\"",
                            categories[i] ? categories[i] : "(null)");
            mask |= 1u << k;
        }
    }
    if (loggingOn) comp->log_categories |= mask;
    else comp->log_categories &= ~mask;
    return fmi2OK;
}

/* ---- Creation and destruction ----------------------------------------------------------- */

static void reset_state(ModelInstance *comp) {
    memset(&comp->state, 0, sizeof comp->state);
    comp->state.phase = PHASE_INSTANTIATED;
    comp->state.outputs_stale = fmi2True;
    set_start_values(&comp->state.data);
}

static void free_instance(ModelInstance *comp) {
    fmi2CallbackFreeMemory free_memory = comp->free_memory;
    if (comp->instance_name) free_memory(comp->instance_name);
    if (comp->resource_path) free_memory(comp->resource_path);
    free_memory(comp);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    ModelInstance *comp;
    size_t i;
    (void)visible; /* no user interface */
    if (!functions || !functions->allocateMemory || !functions->freeMemory) {
        if (functions) log_without_instance(functions, instanceName, "fmi2Instantiate: memory callbacks are missing");
        return NULL;
    }
    if (!instanceName || instanceName[0] == '\0') {
        log_without_instance(functions, instanceName, "fmi2Instantiate: instanceName is empty");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation && !(MODEL_EXCHANGE && fmuType == fmi2ModelExchange)) {
        log_without_instance(functions, instanceName, "fmi2Instantiate: %s supports %s only", MODEL_IDENTIFIER,
                             MODEL_EXCHANGE ? "co-simulation and model exchange" : "co-simulation");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        log_without_instance(functions, instanceName, "fmi2Instantiate: GUID %s does not match this FMU (%s)",
                             fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }
    for (i = 0; i < N_VARIABLES; i++) {
        if (VARIABLES[i].size != type_size(VARIABLES[i].type)) {
            log_without_instance(functions, instanceName,
                                 "fmi2Instantiate: variable %s is declared %s but its ModelData field has %u bytes",
                                 VARIABLES[i].name, TYPE_NAMES[VARIABLES[i].type], (unsigned)VARIABLES[i].size);
            return NULL;
        }
    }
    comp = (ModelInstance *)functions->allocateMemory(1, sizeof *comp);
    if (!comp) return NULL;
    comp->type = fmuType;
    comp->logger = functions->logger;
    comp->allocate_memory = functions->allocateMemory;
    comp->free_memory = functions->freeMemory;
    comp->environment = functions->componentEnvironment;
    comp->log_categories = LOG_STATUS_WARNING | LOG_STATUS_DISCARD | LOG_STATUS_ERROR | (loggingOn ? LOG_EVENTS : 0u);
    comp->instance_name = (char *)functions->allocateMemory(strlen(instanceName) + 1, 1);
    if (!comp->instance_name) {
        free_instance(comp);
        return NULL;
    }
    strcpy(comp->instance_name, instanceName);
    if (fmuResourceLocation && fmuResourceLocation[0] != '\0') {
        const char *why = NULL;
        comp->resource_path = path_from_uri(comp, fmuResourceLocation, &why);
        /* Only a model that reads resources needs the path: a warning, not a refusal. */
        if (!comp->resource_path)
            fmu_log(comp, fmi2Warning, "fmi2Instantiate: resource location \"%s\" ignored: %s", fmuResourceLocation,
                    why);
        else
            fmu_log(comp, fmi2OK, "fmi2Instantiate: resources at \"%s\"", comp->resource_path);
    }
    reset_state(comp);
    fmu_log(comp, fmi2OK, "fmi2Instantiate: %s instantiated", MODEL_IDENTIFIER);
    return comp;
}

void fmi2FreeInstance(fmi2Component c) {
    ModelInstance *comp = (ModelInstance *)c;
    if (!comp) return;
    fmu_log(comp, fmi2OK, "fmi2FreeInstance");
    free_instance(comp);
}

/* ---- Initialization, termination, reset ------------------------------------------------- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ModelInstance *comp = enter(c, "fmi2SetupExperiment", PHASE_INSTANTIATED);
    if (!comp) return fmi2Error;
    if (!isfinite(startTime)) return fail(comp, "fmi2SetupExperiment: startTime = %g is not finite", startTime);
    if (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime))
        return fail(comp, "fmi2SetupExperiment: stopTime = %g must be finite and >= startTime = %g", stopTime,
                    startTime);
    if (toleranceDefined)
        fmu_log(comp, fmi2OK, "fmi2SetupExperiment: tolerance %g ignored (the FMU's parameters set its integration)",
                tolerance);
    comp->state.start_time = startTime;
    comp->state.time = startTime;
    comp->state.last_successful_time = startTime;
    comp->state.stop_time_defined = stopTimeDefined ? fmi2True : fmi2False;
    comp->state.stop_time = stopTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ModelInstance *comp = enter(c, "fmi2EnterInitializationMode", PHASE_INSTANTIATED);
    if (!comp) return fmi2Error;
    comp->state.phase = PHASE_INITIALIZATION;
    comp->state.outputs_stale = fmi2True;
    return fmi2OK;
}

static fmi2Status check_ranges(ModelInstance *comp) {
    size_t i;
    for (i = 0; i < N_VARIABLES; i++) {
        const Variable *v = &VARIABLES[i];
        double x;
        if (v->causality != CAUSALITY_parameter || v->type == TYPE_Boolean) continue;
        x = v->type == TYPE_Real ? *(fmi2Real *)field_of(&comp->state.data, v)
                                 : (double)*(fmi2Integer *)field_of(&comp->state.data, v);
        if (x < v->min)
            return fail(comp, "fmi2ExitInitializationMode: parameter %s = %.15g is below its minimum %.15g", v->name,
                        x, v->min);
        if (x > v->max)
            return fail(comp, "fmi2ExitInitializationMode: parameter %s = %.15g is above its maximum %.15g", v->name,
                        x, v->max);
    }
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ModelInstance *comp = enter(c, "fmi2ExitInitializationMode", PHASE_INITIALIZATION);
    if (!comp) return fmi2Error;
    if (check_ranges(comp) != fmi2OK) return fmi2Error;
    if (model_validate(comp) != fmi2OK) {
        comp->state.phase = PHASE_ERROR;
        return fmi2Error;
    }
    model_initialize(&comp->state.data);
    comp->state.outputs_stale = fmi2True;
    comp->state.last_successful_time = comp->state.time;
    /* model exchange continues in event mode (FMI 2.0.4 §3.2.3), co-simulation steps */
    comp->state.phase = comp->type == fmi2ModelExchange ? PHASE_EVENT_MODE : PHASE_STEP_COMPLETE;
    fmu_log(comp, fmi2OK, "fmi2ExitInitializationMode: initialized at t = %.17g s", comp->state.time);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ModelInstance *comp = enter(c, "fmi2Terminate", RUNNING_PHASES);
    if (!comp) return fmi2Error;
    comp->state.phase = PHASE_TERMINATED;
    fmu_log(comp, fmi2OK, "fmi2Terminate at t = %.17g s", comp->state.time);
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    ModelInstance *comp = enter(c, "fmi2Reset", ANY_PHASE);
    if (!comp) return fmi2Error;
    reset_state(comp);
    fmu_log(comp, fmi2OK, "fmi2Reset");
    return fmi2OK;
}

/* ---- Getting and setting variable values ------------------------------------------------ */

static const Variable *lookup(ModelInstance *comp, const char *function, fmi2ValueReference vr, VariableType type) {
    if (vr >= N_VARIABLES) {
        fail(comp, "%s: unknown value reference %u", function, (unsigned)vr);
        return NULL;
    }
    if (VARIABLES[vr].type != type) {
        fail(comp, "%s: value reference %u (%s) is a %s, not a %s variable", function, (unsigned)vr,
             VARIABLES[vr].name, TYPE_NAMES[VARIABLES[vr].type], TYPE_NAMES[type]);
        return NULL;
    }
    return &VARIABLES[vr];
}

static fmi2Status get_values(fmi2Component c, const char *function, VariableType type, const fmi2ValueReference vr[],
                             size_t nvr, void *values) {
    ModelInstance *comp = enter(c, function, GET_PHASES);
    ModelState *s;
    size_t i;
    if (!comp) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!vr || !values) return fail(comp, "%s: NULL array argument", function);
    s = &comp->state;
    if (s->outputs_stale) {
        if (s->phase == PHASE_INITIALIZATION) model_initialize(&s->data);
        model_calculate_outputs(&s->data, s->time);
        s->outputs_stale = fmi2False;
    }
    for (i = 0; i < nvr; i++) {
        const Variable *v = lookup(comp, function, vr[i], type);
        const void *p;
        if (!v) return fmi2Error;
        p = field_of(&s->data, v);
        if (type == TYPE_Real) ((fmi2Real *)values)[i] = *(const fmi2Real *)p;
        else if (type == TYPE_Integer) ((fmi2Integer *)values)[i] = *(const fmi2Integer *)p;
        else ((fmi2Boolean *)values)[i] = *(const fmi2Boolean *)p;
    }
    return fmi2OK;
}

static fmi2Status set_values(fmi2Component c, const char *function, VariableType type, const fmi2ValueReference vr[],
                             size_t nvr, const void *values) {
    ModelInstance *comp = enter(c, function, SET_PHASES);
    ModelState *s;
    size_t i;
    if (!comp) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!vr || !values) return fail(comp, "%s: NULL array argument", function);
    s = &comp->state;
    for (i = 0; i < nvr; i++) {
        const Variable *v = lookup(comp, function, vr[i], type);
        void *p;
        if (!v) return fmi2Error;
        if (v->causality == CAUSALITY_output) return fail(comp, "%s: %s is an output and cannot be set", function, v->name);
        if (v->causality == CAUSALITY_local)
            return fail(comp, "%s: %s is a local variable and cannot be set", function, v->name);
        if ((s->phase & RUNNING_PHASES) && v->variability == VARIABILITY_fixed)
            return fail(comp, "%s: fixed parameter %s can only be set before fmi2ExitInitializationMode", function,
                        v->name);
        p = field_of(&s->data, v);
        if (type == TYPE_Real) {
            fmi2Real x = ((const fmi2Real *)values)[i];
            if (!isfinite(x)) return fail(comp, "%s: %s = %g is not finite", function, v->name, x);
            *(fmi2Real *)p = x;
        } else if (type == TYPE_Integer) {
            *(fmi2Integer *)p = ((const fmi2Integer *)values)[i];
        } else {
            *(fmi2Boolean *)p = ((const fmi2Boolean *)values)[i] ? fmi2True : fmi2False;
        }
    }
    s->outputs_stale = fmi2True;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return get_values(c, "fmi2GetReal", TYPE_Real, vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return get_values(c, "fmi2GetInteger", TYPE_Integer, vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    return get_values(c, "fmi2GetBoolean", TYPE_Boolean, vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    ModelInstance *comp = enter(c, "fmi2GetString", GET_PHASES);
    (void)vr;
    (void)value;
    if (!comp) return fmi2Error;
    return nvr == 0 ? fmi2OK : fail(comp, "fmi2GetString: %s has no String variables", MODEL_IDENTIFIER);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return set_values(c, "fmi2SetReal", TYPE_Real, vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    return set_values(c, "fmi2SetInteger", TYPE_Integer, vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    return set_values(c, "fmi2SetBoolean", TYPE_Boolean, vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    ModelInstance *comp = enter(c, "fmi2SetString", SET_PHASES);
    (void)vr;
    (void)value;
    if (!comp) return fmi2Error;
    return nvr == 0 ? fmi2OK : fail(comp, "fmi2SetString: %s has no String variables", MODEL_IDENTIFIER);
}

/* ---- FMU state: a copy of the POD ModelState --------------------------------------------- */

/* Serialized form: this header, then the ModelState bytes. The GUID ties a serialized state
 * to the build that wrote it (same struct layout). */
typedef struct {
    char guid[48];
    size_t state_size;
} SerializedHeader;

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ModelInstance *comp = enter(c, "fmi2GetFMUstate", ANY_PHASE);
    if (!comp) return fmi2Error;
    if (!FMUstate) return fail(comp, "fmi2GetFMUstate: FMUstate is NULL");
    if (!*FMUstate) {
        *FMUstate = comp->allocate_memory(1, sizeof(ModelState));
        if (!*FMUstate) return fail(comp, "fmi2GetFMUstate: out of memory");
    }
    memcpy(*FMUstate, &comp->state, sizeof(ModelState));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    ModelInstance *comp = enter(c, "fmi2SetFMUstate", ANY_PHASE);
    if (!comp) return fmi2Error;
    if (!FMUstate) return fail(comp, "fmi2SetFMUstate: FMUstate is NULL");
    memcpy(&comp->state, FMUstate, sizeof(ModelState));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ModelInstance *comp = enter(c, "fmi2FreeFMUstate", ANY_PHASE);
    if (!comp) return fmi2Error;
    if (!FMUstate) return fail(comp, "fmi2FreeFMUstate: FMUstate is NULL");
    if (*FMUstate) comp->free_memory(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    ModelInstance *comp = enter(c, "fmi2SerializedFMUstateSize", ANY_PHASE);
    if (!comp) return fmi2Error;
    if (!FMUstate || !size) return fail(comp, "fmi2SerializedFMUstateSize: NULL argument");
    *size = sizeof(SerializedHeader) + sizeof(ModelState);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    ModelInstance *comp = enter(c, "fmi2SerializeFMUstate", ANY_PHASE);
    SerializedHeader header;
    if (!comp) return fmi2Error;
    if (!FMUstate || !serializedState) return fail(comp, "fmi2SerializeFMUstate: NULL argument");
    if (size != sizeof header + sizeof(ModelState))
        return fail(comp, "fmi2SerializeFMUstate: buffer of %u bytes, need %u", (unsigned)size,
                    (unsigned)(sizeof header + sizeof(ModelState)));
    memset(&header, 0, sizeof header);
    strncpy(header.guid, MODEL_GUID, sizeof header.guid - 1);
    header.state_size = sizeof(ModelState);
    memcpy(serializedState, &header, sizeof header);
    memcpy(serializedState + sizeof header, FMUstate, sizeof(ModelState));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    ModelInstance *comp = enter(c, "fmi2DeSerializeFMUstate", ANY_PHASE);
    SerializedHeader header, expected;
    if (!comp) return fmi2Error;
    if (!serializedState || !FMUstate) return fail(comp, "fmi2DeSerializeFMUstate: NULL argument");
    if (size != sizeof header + sizeof(ModelState))
        return fail(comp, "fmi2DeSerializeFMUstate: %u bytes, a %s state has %u", (unsigned)size, MODEL_IDENTIFIER,
                    (unsigned)(sizeof header + sizeof(ModelState)));
    memcpy(&header, serializedState, sizeof header);
    memset(&expected, 0, sizeof expected);
    strncpy(expected.guid, MODEL_GUID, sizeof expected.guid - 1);
    expected.state_size = sizeof(ModelState);
    if (memcmp(header.guid, expected.guid, sizeof header.guid) != 0 || header.state_size != expected.state_size)
        return fail(comp, "fmi2DeSerializeFMUstate: the state was serialized by another FMU or build");
    if (!*FMUstate) {
        *FMUstate = comp->allocate_memory(1, sizeof(ModelState));
        if (!*FMUstate) return fail(comp, "fmi2DeSerializeFMUstate: out of memory");
    }
    memcpy(*FMUstate, serializedState + sizeof header, sizeof(ModelState));
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    ModelInstance *comp = enter(c, "fmi2GetDirectionalDerivative", GET_PHASES);
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    if (!comp) return fmi2Error;
    return fail(comp, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=\"false\")");
}

/* ---- Co-simulation ------------------------------------------------------------------------ */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    ModelInstance *comp = enter(c, "fmi2SetRealInputDerivatives", SET_PHASES);
    (void)vr;
    (void)order;
    (void)value;
    if (!comp) return fmi2Error;
    return nvr == 0 ? fmi2OK
                    : fail(comp, "fmi2SetRealInputDerivatives: inputs are held constant over a step "
                                 "(canInterpolateInputs=\"false\")");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    ModelInstance *comp = enter(c, "fmi2GetRealOutputDerivatives", STATUS_PHASES);
    (void)vr;
    (void)order;
    (void)value;
    if (!comp) return fmi2Error;
    return nvr == 0 ? fmi2OK
                    : fail(comp, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=\"0\")");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    ModelInstance *comp = enter(c, "fmi2DoStep", PHASE_STEP_COMPLETE);
    double t = currentCommunicationPoint, h = communicationStepSize;
    ModelState *s;
    fmi2Status status;
    (void)noSetFMUStatePriorToCurrentPoint; /* the state is small: nothing to discard */
    if (!comp) return fmi2Error;
    s = &comp->state;
    if (!(isfinite(h) && h > 0.0)) return fail(comp, "fmi2DoStep: communicationStepSize = %g must be finite and > 0", h);
    if (!isfinite(t) || fabs(t - s->time) > 1e-9 * fmax(fabs(s->time), h))
        return fail(comp, "fmi2DoStep: currentCommunicationPoint = %.17g s does not match the FMU time %.17g s", t,
                    s->time);
    if (s->stop_time_defined && t + h > s->stop_time + 1e-9 * fmax(fabs(s->stop_time), h))
        return fail(comp, "fmi2DoStep: the step to %.17g s ends after stopTime = %.17g s", t + h, s->stop_time);
    status = model_do_step(comp, t, h);
    if (status > fmi2Warning) {
        s->phase = PHASE_ERROR;
        return fmi2Error;
    }
    s->time = t + h;
    s->last_successful_time = s->time;
    s->outputs_stale = fmi2True;
    return status;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    ModelInstance *comp = (ModelInstance *)c;
    if (!comp) return fmi2Error;
    return fail(comp, "fmi2CancelStep: no asynchronous step is in progress (fmi2DoStep never returns fmi2Pending)");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    ModelInstance *comp = enter(c, "fmi2GetStatus", STATUS_PHASES);
    (void)s;
    (void)value;
    if (!comp) return fmi2Error;
    fmu_log(comp, fmi2Discard, "fmi2GetStatus: only defined after fmi2Pending, which this FMU never returns");
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    ModelInstance *comp = enter(c, "fmi2GetRealStatus", STATUS_PHASES);
    if (!comp) return fmi2Error;
    if (!value) return fail(comp, "fmi2GetRealStatus: value is NULL");
    if (s != fmi2LastSuccessfulTime) {
        fmu_log(comp, fmi2Discard, "fmi2GetRealStatus: status kind %d not available", (int)s);
        return fmi2Discard;
    }
    *value = comp->state.last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    ModelInstance *comp = enter(c, "fmi2GetIntegerStatus", STATUS_PHASES);
    (void)value;
    if (!comp) return fmi2Error;
    fmu_log(comp, fmi2Discard, "fmi2GetIntegerStatus: status kind %d not available", (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    ModelInstance *comp = enter(c, "fmi2GetBooleanStatus", STATUS_PHASES);
    if (!comp) return fmi2Error;
    if (!value) return fail(comp, "fmi2GetBooleanStatus: value is NULL");
    if (s != fmi2Terminated) {
        fmu_log(comp, fmi2Discard, "fmi2GetBooleanStatus: status kind %d not available", (int)s);
        return fmi2Discard;
    }
    *value = fmi2False; /* the model never asks to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    ModelInstance *comp = enter(c, "fmi2GetStringStatus", STATUS_PHASES);
    (void)value;
    if (!comp) return fmi2Error;
    fmu_log(comp, fmi2Discard, "fmi2GetStringStatus: status kind %d not available", (int)s);
    return fmi2Discard;
}

/* ---- Model exchange (FMI 2.0.4 §3), for a model with MODEL_EXCHANGE 1 ---------------------- */
#if MODEL_EXCHANGE

/* Check an array argument of a model-exchange call: present and of the model's length. */
static fmi2Status check_array(ModelInstance *comp, const char *function, const void *array, size_t n, size_t expect,
                              const char *what) {
    if (n != expect) return fail(comp, "%s: %s has %u elements, this FMU has %u", function, what, (unsigned)n,
                                 (unsigned)expect);
    if (n && !array) return fail(comp, "%s: NULL array argument", function);
    return fmi2OK;
}

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    ModelInstance *comp = enter(c, "fmi2EnterEventMode", ME_PHASES);
    if (!comp) return fmi2Error;
    comp->state.phase = PHASE_EVENT_MODE;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    ModelInstance *comp = enter(c, "fmi2NewDiscreteStates", PHASE_EVENT_MODE);
    if (!comp) return fmi2Error;
    if (!info) return fail(comp, "fmi2NewDiscreteStates: eventInfo is NULL");
    /* No discrete states and no time events: an event only restarts the integration. */
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    ModelInstance *comp = enter(c, "fmi2EnterContinuousTimeMode", PHASE_EVENT_MODE);
    if (!comp) return fmi2Error;
    comp->state.phase = PHASE_CONTINUOUS_TIME;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    ModelInstance *comp = enter(c, "fmi2CompletedIntegratorStep", PHASE_CONTINUOUS_TIME);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!comp) return fmi2Error;
    if (!enterEventMode || !terminateSimulation)
        return fail(comp, "fmi2CompletedIntegratorStep: NULL argument");
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    comp->state.last_successful_time = comp->state.time;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    ModelInstance *comp = enter(c, "fmi2SetTime", ME_PHASES);
    if (!comp) return fmi2Error;
    if (!isfinite(time)) return fail(comp, "fmi2SetTime: time = %g is not finite", time);
    comp->state.time = time;
    comp->state.outputs_stale = fmi2True;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    ModelInstance *comp = enter(c, "fmi2SetContinuousStates", ME_PHASES);
    size_t i;
    if (!comp || check_array(comp, "fmi2SetContinuousStates", x, nx, N_STATES, "x") != fmi2OK) return fmi2Error;
    for (i = 0; i < nx; i++)
        if (!isfinite(x[i]))
            return fail(comp, "fmi2SetContinuousStates: x[%u] = %g is not finite", (unsigned)i, x[i]);
    model_set_states(&comp->state.data, x);
    comp->state.outputs_stale = fmi2True;
    return fmi2OK;
}

#define ME_GET_PHASES (ME_PHASES | PHASE_TERMINATED)

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    ModelInstance *comp = enter(c, "fmi2GetContinuousStates", ME_GET_PHASES);
    if (!comp || check_array(comp, "fmi2GetContinuousStates", x, nx, N_STATES, "x") != fmi2OK) return fmi2Error;
    model_get_states(&comp->state.data, x);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    ModelInstance *comp = enter(c, "fmi2GetDerivatives", ME_GET_PHASES);
    if (!comp || check_array(comp, "fmi2GetDerivatives", derivatives, nx, N_STATES, "derivatives") != fmi2OK)
        return fmi2Error;
    model_get_derivatives(&comp->state.data, comp->state.time, derivatives);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    ModelInstance *comp = enter(c, "fmi2GetEventIndicators", ME_GET_PHASES);
    if (!comp || check_array(comp, "fmi2GetEventIndicators", eventIndicators, ni, N_EVENT_INDICATORS,
                             "eventIndicators") != fmi2OK)
        return fmi2Error;
    model_get_event_indicators(&comp->state.data, eventIndicators);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    ModelInstance *comp = enter(c, "fmi2GetNominalsOfContinuousStates", PHASE_INSTANTIATED | ME_GET_PHASES);
    size_t i;
    if (!comp || check_array(comp, "fmi2GetNominalsOfContinuousStates", x_nominal, nx, N_STATES, "x_nominal") != fmi2OK)
        return fmi2Error;
    for (i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}

#endif
