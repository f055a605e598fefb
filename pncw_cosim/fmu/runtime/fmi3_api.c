/* The FMI 3.0 co-simulation API of the pncw-cosim FMUs: a thin adapter over this binary's own
 * FMI 2.0 functions (fmi2_api.c), called directly, so that both APIs share one path into the
 * Python slave, its checks and its speed.
 *
 * An fmi3Instance is a small record of this file (the fmi2 instance it drives, the host's
 * environment and logMessage callback), checked against the live records before any call
 * touches it. The fmi2 layer's messages come back through forward_log, which formats them
 * and names the FMI 3.0 calls ("fmi2GetReal" is "fmi3GetFloat64" here). The FMU has no Event
 * Mode (hasEventMode = false), no clocks and no structural parameters: after
 * fmi3ExitInitializationMode it is in Step Mode, and every function of Event, Configuration,
 * Model Exchange and Scheduled Execution modes is refused with fmi3Error and a message. Its
 * variables are Float64, Int32, Boolean and String scalars (Int64 serves Enumerations, which
 * FMI 3.0 sets as Int64) and time, FMI 3.0's independent variable, whose value reference is
 * the slave's variable count (model_description3.py): the other types are refused, and
 * nValues must equal nValueReferences.
 */
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "slave_bridge.h" /* fmi2Functions.h; registered() for the variable count */

_Static_assert(sizeof(fmi3Int32) == sizeof(fmi2Integer), "Int32 values travel as they are");
_Static_assert(sizeof(fmi2Boolean) == sizeof(int), "Booleans are converted through ints");
_Static_assert(sizeof(fmi3Float64) == sizeof(fmi2Real), "Float64 values travel as they are");
_Static_assert((int)fmi3Fatal == (int)fmi2Fatal, "fmi2 statuses are fmi3 statuses");

#define INTS_ON_STACK 64 /* more than any of the FMUs has variables */

typedef struct {
    fmi2Component inner;
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
    size_t n_variables; /* the slave's; its count is the value reference of time */
    int logging_on;     /* fmi3OK messages only then (the fmi2 layer's start line included) */
} Instance3;

/* --- the live instances ----------------------------------------------------------------- */

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static Instance3 **live = NULL;
static size_t n_live = 0, capacity = 0;

static int add_live(Instance3 *w) {
    pthread_mutex_lock(&lock);
    if (n_live == capacity) {
        size_t grown = capacity ? 2 * capacity : 16;
        Instance3 **more = realloc(live, grown * sizeof *more);
        if (more) live = more, capacity = grown;
    }
    int ok = n_live < capacity;
    if (ok) live[n_live++] = w;
    pthread_mutex_unlock(&lock);
    return ok;
}

/* The live record of instance, or NULL (then nothing of it may be touched). */
static Instance3 *live_instance(fmi3Instance instance, int remove) {
    pthread_mutex_lock(&lock);
    Instance3 *found = NULL;
    for (size_t i = 0; i < n_live && !found; i++) {
        if (live[i] != instance) continue;
        found = live[i];
        if (remove) live[i] = live[--n_live];
    }
    pthread_mutex_unlock(&lock);
    return found;
}

/* --- messages --------------------------------------------------------------------------- */

/* The fmi2 layer's names for what an FMI 3.0 host called; the first match wins. */
static const char *const RENAMED[][2] = {
    {"fmi2Instantiate", "fmi3InstantiateCoSimulation"},
    {"fmi2SetupExperiment", "fmi3EnterInitializationMode"},
    {"fmi2GetRealStatus", "fmi3DoStep (lastSuccessfulTime)"},
    {"fmi2LastSuccessfulTime", "lastSuccessfulTime"},
    {"fmi2GetReal", "fmi3GetFloat64"},
    {"fmi2SetReal", "fmi3SetFloat64"},
    {"fmi2GetInteger", "fmi3GetInt32"},
    {"fmi2SetInteger", "fmi3SetInt32"},
    {"fmi2GetFMUstate", "fmi3GetFMUState"},
    {"fmi2SetFMUstate", "fmi3SetFMUState"},
    {"fmi2FreeFMUstate", "fmi3FreeFMUState"},
    {"fmi2SerializedFMUstateSize", "fmi3SerializedFMUStateSize"},
    {"fmi2SerializeFMUstate", "fmi3SerializeFMUState"},
    {"fmi2DeSerializeFMUstate", "fmi3DeserializeFMUState"},
    {"fmuGUID", "instantiationToken"},
    {"fmuResourceLocation", "resourcePath"},
    {"fmi2", "fmi3"}, /* the other names are FMI 3.0's too: fmi2DoStep, fmi2Reset, ... */
};

/* text with the FMI 3.0 names, and '#' written "##" (FMI 3.0 reads #<vr># as a variable). */
static void fmi3_text(const char *text, char *out, size_t size) {
    size_t n = 0;
    while (*text && n + 1 < size) {
        const char *name = NULL;
        size_t length = 0;
        for (size_t i = 0; i < sizeof RENAMED / sizeof *RENAMED && !name; i++) {
            length = strlen(RENAMED[i][0]);
            if (!strncmp(text, RENAMED[i][0], length)) name = RENAMED[i][1];
        }
        if (name) {
            for (; *name && n + 1 < size; name++) out[n++] = *name;
            text += length;
            continue;
        }
        if (*text == '#' && n + 2 < size) out[n++] = '#';
        out[n++] = *text++;
    }
    out[n] = '\0';
}

/* The fmi2 logger of this binary's instances: printf-like (fmi2_api.c doubles a '%'). */
static void forward_log(fmi2ComponentEnvironment environment, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    (void)name; /* the slave's messages name their instance */
    Instance3 *w = environment;
    if (!w || !w->log_message || !message || (status == fmi2OK && !w->logging_on)) return;
    char text[4096], renamed[8192];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    fmi3_text(text, renamed, sizeof renamed);
    w->log_message(w->environment, (fmi3Status)status, category, renamed);
}

/* Log an error of this file through the host's callback. A failed call's reason reaches the
 * logger whatever loggingOn is (the fmi2 layer's policy, and the Reference FMUs'); fmi3OK
 * messages only with loggingOn, as FMI 3.0 asks. */
static fmi3Status refuse(Instance3 *w, const char *format, ...) {
    if (!w || !w->log_message) return fmi3Error;
    char text[2048];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    w->log_message(w->environment, fmi3Error, "logStatusError", text);
    return fmi3Error;
}

#define INSTANCE(instance)                     \
    Instance3 *w = live_instance(instance, 0); \
    if (!w) return fmi3Error; /* not a live instance of this FMU: touch nothing */

/* --- version, logging, instances -------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    INSTANCE(instance)
    fmi2Status status = fmi2SetDebugLogging(w->inner, loggingOn, nCategories, categories);
    if (status <= fmi2Warning) w->logging_on = loggingOn; /* the categories: the slave's */
    return (fmi3Status)status;
}

/* resourcePath (an absolute path, '/' or '\' separated) as the file URI fmi2Instantiate
 * reads: /x y -> file:///x%20y, C:\x -> file:///C:/x, \\host\share -> file://host/share. */
static char *resource_uri(const char *path) {
    int drive = ((path[0] | 0x20) >= 'a' && (path[0] | 0x20) <= 'z') && path[1] == ':';
    int rooted = path[0] == '/' || path[0] == '\\';
    if (!drive && !rooted) return NULL;
    char *uri = malloc(8 + 3 * strlen(path) + 1);
    if (!uri) return NULL;
    size_t n = (size_t)sprintf(uri, drive ? "file:///" : "file:");
    if (rooted && !((path[1] == '/' || path[1] == '\\'))) n += (size_t)sprintf(uri + n, "//");
    for (const unsigned char *p = (const unsigned char *)path; *p; p++) {
        int plain = (*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z') ||
                    (*p >= '0' && *p <= '9') || strchr("-._~/:", *p);
        if (*p == '\\')
            uri[n++] = '/';
        else if (plain)
            uri[n++] = (char)*p;
        else
            n += (size_t)sprintf(uri + n, "%%%02X", *p);
    }
    uri[n] = '\0';
    return uri;
}

/* Why fmi3InstantiateCoSimulation's arguments cannot make an instance, or NULL. */
static const char *not_instantiable(fmi3String resourcePath, fmi3Boolean eventModeUsed,
                                    size_t nRequiredIntermediateVariables) {
    if (eventModeUsed)
        return "eventModeUsed = fmi3True, but this FMU has no Event Mode (hasEventMode = false)";
    if (nRequiredIntermediateVariables > 0)
        return "nRequiredIntermediateVariables > 0, but no variable of this FMU has "
               "intermediateUpdate = true (providesIntermediateUpdate = false)";
    if (!resourcePath) return "resourcePath is NULL: this FMU needs its resources folder";
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)earlyReturnAllowed; /* either way: this FMU never returns early */
    (void)requiredIntermediateVariables, (void)intermediateUpdate; /* never called back */
    Instance3 *w = calloc(1, sizeof *w);
    if (!w) return NULL;
    w->environment = instanceEnvironment;
    w->log_message = logMessage;
    w->logging_on = loggingOn;
    const char *why = not_instantiable(resourcePath, eventModeUsed, nRequiredIntermediateVariables);
    char *uri = why ? NULL : resource_uri(resourcePath);
    if (why) {
        refuse(w, "fmi3InstantiateCoSimulation: %s", why);
    } else if (!uri) {
        refuse(w, "fmi3InstantiateCoSimulation: resourcePath %.200s is not an absolute path",
               resourcePath);
    } else {
        fmi2CallbackFunctions callbacks = {forward_log, calloc, free, NULL, w};
        w->inner = fmi2Instantiate(instanceName, fmi2CoSimulation, instantiationToken, uri,
                                   &callbacks, visible, loggingOn);
    }
    free(uri);
    Instance *c = w->inner ? registered(w->inner) : NULL;
    if (c) w->n_variables = c->n_variables;
    if (!c || !add_live(w)) {
        if (w->inner) fmi2FreeInstance(w->inner);
        free(w);
        return NULL;
    }
    return w;
}

static fmi3Instance not_co_simulation(fmi3LogMessageCallback logMessage,
                                      fmi3InstanceEnvironment environment, const char *call) {
    if (logMessage) {
        char text[256];
        snprintf(text, sizeof text,
                 "%s: this FMU supports co-simulation only (fmi3InstantiateCoSimulation)", call);
        logMessage(environment, fmi3Error, "logStatusError", text);
    }
    return NULL;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible;
    (void)loggingOn;
    return not_co_simulation(logMessage, instanceEnvironment, "fmi3InstantiateModelExchange");
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible;
    (void)loggingOn, (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    return not_co_simulation(logMessage, instanceEnvironment, "fmi3InstantiateScheduledExecution");
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance3 *w = live_instance(instance, 1);
    if (!w) return;             /* NULL, freed already or not ours: nothing */
    fmi2FreeInstance(w->inner); /* may still log through w */
    free(w);
}

/* --- initialization, step mode, end ----------------------------------------------------- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    INSTANCE(instance)
    fmi2Status status = fmi2SetupExperiment(w->inner, toleranceDefined, tolerance, startTime,
                                            stopTimeDefined, stopTime);
    if (status > fmi2Warning) return (fmi3Status)status;
    fmi2Status entered = fmi2EnterInitializationMode(w->inner);
    return (fmi3Status)(entered > status ? entered : status);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    INSTANCE(instance)
    return (fmi3Status)fmi2ExitInitializationMode(w->inner); /* then in Step Mode */
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    INSTANCE(instance)
    return (fmi3Status)fmi2Terminate(w->inner);
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    INSTANCE(instance)
    return (fmi3Status)fmi2Reset(w->inner);
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    INSTANCE(instance)
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return refuse(w, "fmi3DoStep: an out-argument (eventHandlingNeeded, terminateSimulation, "
                         "earlyReturn, lastSuccessfulTime) is NULL");
    fmi2Status status = fmi2DoStep(w->inner, currentCommunicationPoint, communicationStepSize,
                                   noSetFMUStatePriorToCurrentPoint);
    *eventHandlingNeeded = fmi3False; /* no Event Mode */
    *terminateSimulation = fmi3False; /* a refused step says why in its status and message */
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = currentCommunicationPoint + communicationStepSize;
    if (status > fmi2Warning) { /* the time the FMU stayed at */
        fmi2Real reached = currentCommunicationPoint;
        if (fmi2GetRealStatus(w->inner, fmi2LastSuccessfulTime, &reached) > fmi2Warning)
            reached = currentCommunicationPoint;
        *lastSuccessfulTime = reached;
    }
    return (fmi3Status)status;
}

/* --- values ----------------------------------------------------------------------------- */

/* Whether a get or set of nvr scalars may go on (else refused, naming the counts). */
static int counts_fit(Instance3 *w, size_t nvr, size_t nValues, const char *call) {
    if (nValues != nvr) {
        refuse(w,
               "%s: nValues = %zu, expected nValueReferences = %zu (every variable of this "
               "FMU is a scalar)",
               call, nValues, nvr);
        return 0;
    }
    if (nvr > w->n_variables + 1) { /* with time */
        refuse(w, "%s: nValueReferences = %zu is more than the FMU's %zu variables", call, nvr,
               w->n_variables + 1);
        return 0;
    }
    return 1;
}

/* Where time, FMI 3.0's independent variable, is in vr (model_description3.py gives it the
 * value reference after the slave's variables, which FMI 2.0 does not declare), or nvr. */
static size_t time_index(Instance3 *w, const fmi3ValueReference vr[], size_t nvr) {
    for (size_t i = 0; vr && i < nvr; i++)
        if (vr[i] == w->n_variables) return i;
    return nvr;
}

/* fmi3GetFloat64 of references that include time: the FMU's time (the slave's clock as
 * fmi2LastSuccessfulTime reports it) there, the others from fmi2GetReal. */
static fmi3Status get_with_time(Instance3 *w, const fmi3ValueReference vr[], size_t nvr,
                                fmi3Float64 values[]) {
    fmi2Real time = 0.0;
    fmi2Status status = fmi2GetRealStatus(w->inner, fmi2LastSuccessfulTime, &time);
    fmi2ValueReference others[INTS_ON_STACK];
    fmi2Real got[INTS_ON_STACK];
    size_t n = 0;
    for (size_t i = 0; i < nvr; i++) /* nvr <= the variable count + 1 */
        if (vr[i] != w->n_variables) {
            if (n == INTS_ON_STACK) return refuse(w, "fmi3GetFloat64: too many references");
            others[n++] = vr[i];
        }
    if (status <= fmi2Warning && n > 0) {
        fmi2Status more = fmi2GetReal(w->inner, others, n, got);
        status = more > status ? more : status;
    }
    if (status > fmi2Warning) return (fmi3Status)status;
    for (size_t i = 0, k = 0; i < nvr; i++) values[i] = vr[i] == w->n_variables ? time : got[k++];
    return (fmi3Status)status;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    INSTANCE(instance)
    if (!counts_fit(w, nvr, nValues, "fmi3GetFloat64")) return fmi3Error;
    if (values && time_index(w, vr, nvr) < nvr) return get_with_time(w, vr, nvr, values);
    return (fmi3Status)fmi2GetReal(w->inner, vr, nvr, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    INSTANCE(instance)
    if (!counts_fit(w, nvr, nValues, "fmi3SetFloat64")) return fmi3Error;
    if (time_index(w, vr, nvr) < nvr)
        return refuse(w,
                      "fmi3SetFloat64: time (value reference %zu) is the independent "
                      "variable: only fmi3DoStep advances it",
                      w->n_variables);
    return (fmi3Status)fmi2SetReal(w->inner, vr, nvr, values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues) {
    INSTANCE(instance)
    if (!counts_fit(w, nvr, nValues, "fmi3GetInt32")) return fmi3Error;
    return (fmi3Status)fmi2GetInteger(w->inner, vr, nvr, (fmi2Integer *)values);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues) {
    INSTANCE(instance)
    if (!counts_fit(w, nvr, nValues, "fmi3SetInt32")) return fmi3Error;
    return (fmi3Status)fmi2SetInteger(w->inner, vr, nvr, (const fmi2Integer *)values);
}

/* fmi3Boolean is a C bool, fmi2Boolean an int (and fmi3Int64 wider than fmi2Integer):
 * converted through a buffer of nvr ints. */
static int *int_buffer(Instance3 *w, int *on_stack, size_t nvr, const char *call) {
    if (nvr <= INTS_ON_STACK) return on_stack;
    int *buffer = malloc(nvr * sizeof *buffer); /* nvr <= the variable count */
    if (!buffer) refuse(w, "%s: out of memory", call);
    return buffer;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues) {
    INSTANCE(instance)
    if (!counts_fit(w, nvr, nValues, "fmi3GetBoolean")) return fmi3Error;
    fmi2Boolean on_stack[INTS_ON_STACK];
    fmi2Boolean *buffer = int_buffer(w, on_stack, nvr, "fmi3GetBoolean");
    if (!buffer) return fmi3Error;
    fmi2Status status = fmi2GetBoolean(w->inner, vr, nvr, values ? buffer : NULL);
    if (status <= fmi2Warning)
        for (size_t i = 0; i < nvr; i++) values[i] = buffer[i] != fmi2False;
    if (buffer != on_stack) free(buffer);
    return (fmi3Status)status;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    INSTANCE(instance)
    if (!counts_fit(w, nvr, nValues, "fmi3SetBoolean")) return fmi3Error;
    fmi2Boolean on_stack[INTS_ON_STACK];
    fmi2Boolean *buffer = int_buffer(w, on_stack, nvr, "fmi3SetBoolean");
    if (!buffer) return fmi3Error;
    if (values)
        for (size_t i = 0; i < nvr; i++) buffer[i] = values[i] ? fmi2True : fmi2False;
    fmi2Status status = fmi2SetBoolean(w->inner, vr, nvr, values ? buffer : NULL);
    if (buffer != on_stack) free(buffer);
    return (fmi3Status)status;
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues) {
    INSTANCE(instance)
    if (!counts_fit(w, nvr, nValues, "fmi3GetString")) return fmi3Error;
    return (fmi3Status)fmi2GetString(w->inner, vr, nvr, values); /* valid until the next call */
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues) {
    INSTANCE(instance)
    if (!counts_fit(w, nvr, nValues, "fmi3SetString")) return fmi3Error;
    return (fmi3Status)fmi2SetString(w->inner, vr, nvr, values);
}

/* Int64: how FMI 3.0 gets and sets Enumeration variables; the slave's integers are 32-bit,
 * so a value beyond them is refused before anything is set. */
fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int64 values[], size_t nValues) {
    INSTANCE(instance)
    if (!counts_fit(w, nvr, nValues, "fmi3GetInt64")) return fmi3Error;
    fmi2Integer on_stack[INTS_ON_STACK];
    fmi2Integer *buffer = int_buffer(w, on_stack, nvr, "fmi3GetInt64");
    if (!buffer) return fmi3Error;
    fmi2Status status = fmi2GetInteger(w->inner, vr, nvr, values ? buffer : NULL);
    if (status <= fmi2Warning)
        for (size_t i = 0; i < nvr; i++) values[i] = buffer[i];
    if (buffer != on_stack) free(buffer);
    return (fmi3Status)status;
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int64 values[], size_t nValues) {
    INSTANCE(instance)
    if (!counts_fit(w, nvr, nValues, "fmi3SetInt64")) return fmi3Error;
    for (size_t i = 0; values && vr && i < nvr; i++)
        if (values[i] < INT32_MIN || values[i] > INT32_MAX)
            return refuse(w,
                          "fmi3SetInt64: value %lld for vr %u is beyond the FMU's 32-bit "
                          "integers",
                          (long long)values[i], (unsigned)vr[i]);
    fmi2Integer on_stack[INTS_ON_STACK];
    fmi2Integer *buffer = int_buffer(w, on_stack, nvr, "fmi3SetInt64");
    if (!buffer) return fmi3Error;
    if (values)
        for (size_t i = 0; i < nvr; i++) buffer[i] = (fmi2Integer)values[i];
    fmi2Status status = fmi2SetInteger(w->inner, vr, nvr, values ? buffer : NULL);
    if (buffer != on_stack) free(buffer);
    return (fmi3Status)status;
}

/* A type this FMU has no variable of: no reference can be one (none asked: nothing to do). */
static fmi3Status no_such_type(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const char *call, const char *type) {
    INSTANCE(instance)
    if (nvr == 0) return fmi3OK;
    if (!vr) return refuse(w, "%s: valueReferences is NULL", call);
    return refuse(w,
                  "%s: value reference %u is no %s variable: this FMU has none (its variables "
                  "are Float64, Int32 or Int64, Boolean and String)",
                  call, (unsigned)vr[0], type);
}

#define NO_SUCH_TYPE(type, value_type)                                                         \
    fmi3Status fmi3Get##type(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             value_type values[], size_t nValues) {                            \
        (void)values, (void)nValues;                                                           \
        return no_such_type(instance, vr, nvr, "fmi3Get" #type, #type);                        \
    }                                                                                          \
    fmi3Status fmi3Set##type(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             const value_type values[], size_t nValues) {                      \
        (void)values, (void)nValues;                                                           \
        return no_such_type(instance, vr, nvr, "fmi3Set" #type, #type);                        \
    }

NO_SUCH_TYPE(Float32, fmi3Float32)
NO_SUCH_TYPE(Int8, fmi3Int8)
NO_SUCH_TYPE(UInt8, fmi3UInt8)
NO_SUCH_TYPE(Int16, fmi3Int16)
NO_SUCH_TYPE(UInt16, fmi3UInt16)
NO_SUCH_TYPE(UInt32, fmi3UInt32)
NO_SUCH_TYPE(UInt64, fmi3UInt64)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    return no_such_type(instance, vr, nvr, "fmi3GetBinary", "Binary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    return no_such_type(instance, vr, nvr, "fmi3SetBinary", "Binary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[]) {
    (void)values;
    return no_such_type(instance, vr, nvr, "fmi3GetClock", "Clock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    (void)values;
    return no_such_type(instance, vr, nvr, "fmi3SetClock", "Clock");
}

/* --- FMU states: the fmi2 layer's checked keys ------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    INSTANCE(instance)
    return (fmi3Status)fmi2GetFMUstate(w->inner, (fmi2FMUstate *)FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    INSTANCE(instance)
    return (fmi3Status)fmi2SetFMUstate(w->inner, FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    INSTANCE(instance)
    return (fmi3Status)fmi2FreeFMUstate(w->inner, (fmi2FMUstate *)FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    INSTANCE(instance)
    return (fmi3Status)fmi2SerializedFMUstateSize(w->inner, FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    INSTANCE(instance)
    return (fmi3Status)fmi2SerializeFMUstate(w->inner, FMUState, (fmi2Byte *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    INSTANCE(instance)
    return (fmi3Status)fmi2DeSerializeFMUstate(w->inner, (const fmi2Byte *)serializedState, size,
                                               (fmi2FMUstate *)FMUState);
}

/* --- what this FMU does not provide ------------------------------------------------------ */

static fmi3Status not_provided(fmi3Instance instance, const char *call, const char *why) {
    INSTANCE(instance)
    return refuse(w, "%s: %s", call, why);
}

#define NO_EVENT_MODE "this FMU has no Event Mode (hasEventMode = false): it is in Step Mode"
#define NOT_ME        "not a Model Exchange instance (this FMU supports co-simulation only)"

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3EnterEventMode", NO_EVENT_MODE);
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3EnterStepMode", NO_EVENT_MODE);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return not_provided(instance, "fmi3EvaluateDiscreteStates", NO_EVENT_MODE);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate, (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged, (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined, (void)nextEventTime;
    return not_provided(instance, "fmi3UpdateDiscreteStates", NO_EVENT_MODE);
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3EnterConfigurationMode",
                        "this FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3ExitConfigurationMode",
                        "this FMU has no structural parameters");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference, (void)nDependencies;
    return not_provided(instance, "fmi3GetNumberOfVariableDependencies",
                        "not provided (providesPerElementDependencies = false: the "
                        "dependencies are the model description's)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents;
    (void)elementIndicesOfIndependents, (void)dependencyKinds, (void)nDependencies;
    return not_provided(instance, "fmi3GetVariableDependencies",
                        "not provided (providesPerElementDependencies = false: the "
                        "dependencies are the model description's)");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    return not_provided(instance, "fmi3GetDirectionalDerivative",
                        "not provided (providesDirectionalDerivatives = false)");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    return not_provided(instance, "fmi3GetAdjointDerivative",
                        "not provided (providesAdjointDerivatives = false)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    return not_provided(instance, "fmi3GetOutputDerivatives",
                        "not provided (maxOutputDerivativeOrder = 0)");
}

/* Clocks: this FMU has none. */

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)intervals, (void)qualifiers;
    return no_such_type(instance, vr, nvr, "fmi3GetIntervalDecimal", "Clock");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)counters, (void)resolutions, (void)qualifiers;
    return no_such_type(instance, vr, nvr, "fmi3GetIntervalFraction", "Clock");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)shifts;
    return no_such_type(instance, vr, nvr, "fmi3GetShiftDecimal", "Clock");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)counters, (void)resolutions;
    return no_such_type(instance, vr, nvr, "fmi3GetShiftFraction", "Clock");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)intervals;
    return no_such_type(instance, vr, nvr, "fmi3SetIntervalDecimal", "Clock");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)counters, (void)resolutions;
    return no_such_type(instance, vr, nvr, "fmi3SetIntervalFraction", "Clock");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)shifts;
    return no_such_type(instance, vr, nvr, "fmi3SetShiftDecimal", "Clock");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)counters, (void)resolutions;
    return no_such_type(instance, vr, nvr, "fmi3SetShiftFraction", "Clock");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference, (void)activationTime;
    return not_provided(instance, "fmi3ActivateModelPartition",
                        "not a Scheduled Execution instance (this FMU supports co-simulation "
                        "only)");
}

/* Model Exchange: never an instance of this FMU. */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3EnterContinuousTimeMode", NOT_ME);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    return not_provided(instance, "fmi3CompletedIntegratorStep", NOT_ME);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    return not_provided(instance, "fmi3SetTime", NOT_ME);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates, (void)nContinuousStates;
    return not_provided(instance, "fmi3SetContinuousStates", NOT_ME);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    (void)derivatives, (void)nContinuousStates;
    return not_provided(instance, "fmi3GetContinuousStateDerivatives", NOT_ME);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    (void)eventIndicators, (void)nEventIndicators;
    return not_provided(instance, "fmi3GetEventIndicators", NOT_ME);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates, (void)nContinuousStates;
    return not_provided(instance, "fmi3GetContinuousStates", NOT_ME);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    (void)nominals, (void)nContinuousStates;
    return not_provided(instance, "fmi3GetNominalsOfContinuousStates", NOT_ME);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    (void)nEventIndicators;
    return not_provided(instance, "fmi3GetNumberOfEventIndicators", NOT_ME);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    (void)nContinuousStates;
    return not_provided(instance, "fmi3GetNumberOfContinuousStates", NOT_ME);
}
