/* The FMI 2.0 co-simulation API of the pncw-cosim FMUs, over their Python slave.
 *
 * Python is the process's own when it has a started one (fmpy, libcosimpy, a Dask worker),
 * else the interpreter the FMU carries, started once per process in a namespace of its own,
 * shared by every FMU binary built this way and never finalised (interpreter.h).
 *
 * Safety: every call checks its component against the live instances before touching it;
 * FMU states are keys into the Python side's registry, never pointers followed here; a
 * Python exception becomes fmi2Error with a logged message; every value handed to Python is
 * checked (a conversion that fails, such as text that is not UTF-8, is fmi2Error naming the
 * value, with no exception left pending), and so is every count (nvr larger than the FMU's
 * variables is refused before any array is read); fmi2Fatal only when the interpreter is
 * unusable (then no call touches Python), but fmi2Terminate and fmi2FreeInstance succeed
 * quietly while the host's interpreter is finalised; the host's logger is called with the
 * GIL released.
 */
#define _GNU_SOURCE
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "glibc_compat.h"
#include "interpreter.h"
#include "platform.h"
#include "slave_bridge.h"

#define MAX_CATEGORIES  1024        /* fmi2SetDebugLogging: more categories than any FMU has */
#define MAX_STATE_BYTES (64u << 20) /* fmi2DeSerializeFMUstate: far above any state's size */

#define ENTER(component, call)                                                                \
    Instance *c = registered(component);                                                      \
    if (!c) return fmi2Error; /* not a live instance of this FMU: touch nothing */            \
    PyGILState_STATE gil;                                                                     \
    if (!pncw_gil_take(&gil)) {                                                               \
        const char *why = pncw_python_why();                                                  \
        log_now(c, fmi2Fatal, "logStatusFatal", "%s: the Python interpreter is unusable%s%s", \
                call, why[0] ? ": " : "", why);                                               \
        return fmi2Fatal;                                                                     \
    }

#define LEAVE(status)          \
    P.PyGILState_Release(gil); \
    flush_log(c);              \
    return status;

/* --- FMI 2.0: the common functions ---------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

/* fmuResourceLocation as a path (platform.h). */
static char *resource_path(const char *uri) { return pncw_resource_path(uri); }

/* The model identifier: the binary's own file name without its extension. */
static void model_identifier(char *identifier, size_t size) {
    pncw_binary_name((void *)fmi2Instantiate, identifier, size);
    identifier[strcspn(identifier, ".")] = '\0';
}

/* Whether the arguments of fmi2Instantiate can make an instance (else logged). */
static int instantiable(Instance *c, fmi2String instanceName, fmi2Type fmuType,
                        fmi2String fmuGUID) {
    if (instanceName && *instanceName && fmuGUID && fmuType == fmi2CoSimulation) return 1;
    log_now(c, fmi2Error, "logStatusError", "fmi2Instantiate: %s",
            fmuType != fmi2CoSimulation
                ? "this FMU supports co-simulation only (fmuType = fmi2CoSimulation)"
                : "instanceName and fmuGUID must be given");
    return 0;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    Instance *c = calloc(1, sizeof *c);
    if (!c) return NULL;
    c->name = copy_text(instanceName);
    if (functions) {
        c->logger = functions->logger;
        c->environment = functions->componentEnvironment;
    }
    int arguments_ok = instantiable(c, instanceName, fmuType, fmuGUID);
    char *resources = arguments_ok ? resource_path(fmuResourceLocation) : NULL;
    if (arguments_ok && !resources)
        log_now(c, fmi2Error, "logStatusError",
                "fmi2Instantiate: fmuResourceLocation %s is not a local file URI",
                fmuResourceLocation ? fmuResourceLocation : "(null)");
    char start_line[4096] = "";
    int usable = resources && pncw_python_ensure(resources, start_line, sizeof start_line) == 1;
    if (start_line[0]) log_now(c, fmi2OK, "logStatusOK", "fmi2Instantiate: %s", start_line);
    if (resources && !usable)
        log_now(c, fmi2Fatal, "logStatusFatal", "fmi2Instantiate: %s", pncw_python_why());
    PyGILState_STATE gil;
    if (usable && !pncw_gil_take(&gil)) {
        log_now(c, fmi2Fatal, "logStatusFatal",
                "fmi2Instantiate: the Python interpreter is unusable");
        usable = 0;
    }
    int made = 0;
    if (usable) {
        char identifier[256];
        model_identifier(identifier, sizeof identifier);
        made = bridge_adapter(c, resources, instanceName, fmuGUID, identifier, loggingOn,
                              visible) == 0;
        P.PyGILState_Release(gil);
    }
    free(resources);
    flush_log(c);
    if (!made || !registry_add(c)) {
        if (made) log_now(c, fmi2Error, "logStatusError", "fmi2Instantiate: out of memory");
        free_instance_memory(c);
        return NULL;
    }
    return c;
}

/* While the host's interpreter is finalised the instance's Python objects are left to it:
 * only the C side is freed, quietly. */
void fmi2FreeInstance(fmi2Component component) {
    Instance *c = registered(component);
    if (!c || !registry_remove(c)) return; /* NULL, freed already or not ours: nothing */
    PyGILState_STATE gil;
    if (!pncw_python_gone() && pncw_gil_take(&gil)) {
        bridge_release(c);
        P.PyGILState_Release(gil);
    }
    flush_log(c);
    free_instance_memory(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    ENTER(component, "fmi2SetDebugLogging")
    fmi2Status status = fmi2Error;
    if (nCategories > MAX_CATEGORIES) {
        log_later(c, "fmi2SetDebugLogging: nCategories = %zu, expected at most %d", nCategories,
                  MAX_CATEGORIES);
    } else if (nCategories > 0 && !categories) {
        log_later(c, "fmi2SetDebugLogging: categories is NULL for nCategories = %zu", nCategories);
    } else {
        PyObject *list =
            text_list(c, categories, nCategories, NULL, "fmi2SetDebugLogging", "category");
        if (list) {
            PyObject *items[] = {P.PyLong_FromLong(loggingOn), list};
            status = invoke_with(c, M_SET_DEBUG_LOGGING, 2, items, NULL);
        }
    }
    LEAVE(status)
}

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    ENTER(component, "fmi2SetupExperiment")
    PyObject *items[] = {P.PyLong_FromLong(toleranceDefined), P.PyFloat_FromDouble(tolerance),
                         P.PyFloat_FromDouble(startTime), P.PyLong_FromLong(stopTimeDefined),
                         P.PyFloat_FromDouble(stopTime)};
    fmi2Status status = invoke_with(c, M_SETUP_EXPERIMENT, 5, items, NULL);
    LEAVE(status)
}

static fmi2Status simple_call(fmi2Component component, int method, const char *call) {
    ENTER(component, call)
    fmi2Status status = invoke(c, method, NULL, NULL);
    LEAVE(status)
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return simple_call(c, M_ENTER_INIT, "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return simple_call(c, M_EXIT_INIT, "fmi2ExitInitializationMode");
}

/* While the host's interpreter is finalised (libcosim freeing its execution as Python
 * exits, say) there is nothing left to end: fmi2OK, Python untouched, nothing logged. */
fmi2Status fmi2Terminate(fmi2Component c) {
    if (registered(c) && pncw_python_gone()) return fmi2OK;
    return simple_call(c, M_TERMINATE, "fmi2Terminate");
}

fmi2Status fmi2Reset(fmi2Component component) {
    ENTER(component, "fmi2Reset")
    fmi2Status status = invoke(c, M_RESET, NULL, NULL);
    LEAVE(status)
}

/* --- values --------------------------------------------------------------------------------- */

static PyObject *view(const void *memory, size_t bytes, int flags) {
    return P.PyMemoryView_FromMemory((char *)memory, (Py_ssize_t)bytes, flags);
}

/* Whether a call with nvr values lacks its arrays (then an error is queued). */
static int missing_arrays(Instance *c, size_t nvr, const void *vr, const void *values) {
    if (nvr == 0 || (vr && values)) return 0;
    queue_message(c, fmi2Error, "logStatusError", "NULL value-reference or value array");
    return 1;
}

/* fmi2Get/Set of Real, Integer and Boolean in Python: the references and the host's buffer
 * of values of size bytes each, writable for a get. */
static fmi2Status python_values(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                                const void *values, size_t size, int method, int writable,
                                const char *call) {
    ENTER(component, call)
    fmi2Status status = fmi2OK;
    if (missing_arrays(c, nvr, vr, values) || !count_fits(c, nvr, call)) {
        status = fmi2Error;
    } else if (nvr > 0) {
        int flags = writable ? PNCW_PYBUF_WRITE : PNCW_PYBUF_READ;
        PyObject *items[] = {view(vr, nvr * sizeof *vr, PNCW_PYBUF_READ),
                             view(values, nvr * size, flags)};
        status = invoke_with(c, method, 2, items, NULL);
    }
    LEAVE(status)
}

static fmi2Status int_values(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                             const void *values, int method, int writable, const char *call) {
    return python_values(component, vr, nvr, values, sizeof(fmi2Integer), method, writable, call);
}

/* fmi2GetReal of outputs the slave has not computed for its time and inputs yet: Python
 * computes them into the buffer (or refuses, saying why), then C serves the call. */
static fmi2Status computed_get(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                               fmi2Real values[]) {
    ENTER(component, "fmi2GetReal")
    fmi2Status status = invoke(c, M_OUTPUTS, NULL, NULL);
    int stale = 0;
    if (status <= fmi2Warning && !buffered_get(c, vr, nvr, values, &stale)) {
        PyObject *items[] = {view(vr, nvr * sizeof *vr, PNCW_PYBUF_READ),
                             view(values, nvr * sizeof *values, PNCW_PYBUF_WRITE)};
        status = invoke_with(c, M_GET_REAL, 2, items, NULL); /* not expected: Python serves */
    }
    LEAVE(status)
}

/* The per-step calls: served from the instance's buffers without the GIL when they can be
 * (contract.h); else Python answers, as every other call. */
fmi2Status fmi2GetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    Instance *c = registered(component);
    int stale = 0;
    if (c && !pncw_python_gone() && buffered_get(c, vr, nvr, value, &stale)) return fmi2OK;
    if (stale) return computed_get(component, vr, nvr, value);
    return python_values(component, vr, nvr, value, sizeof *value, M_GET_REAL, 1, "fmi2GetReal");
}

fmi2Status fmi2SetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    Instance *c = registered(component);
    if (c && !pncw_python_gone() && buffered_set(c, vr, nvr, value)) return fmi2OK;
    return python_values(component, vr, nvr, value, sizeof *value, M_SET_REAL, 0, "fmi2SetReal");
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    return int_values(c, vr, nvr, value, M_GET_INTEGER, 1, "fmi2GetInteger");
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    return int_values(c, vr, nvr, value, M_GET_BOOLEAN, 1, "fmi2GetBoolean");
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    return int_values(c, vr, nvr, value, M_SET_INTEGER, 0, "fmi2SetInteger");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    return int_values(c, vr, nvr, value, M_SET_BOOLEAN, 0, "fmi2SetBoolean");
}

fmi2Status fmi2GetString(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    ENTER(component, "fmi2GetString")
    fmi2Status status = fmi2OK;
    if (missing_arrays(c, nvr, vr, value) || !count_fits(c, nvr, "fmi2GetString")) {
        status = fmi2Error;
    } else if (nvr > 0) {
        PyObject *items[] = {view(vr, nvr * sizeof *vr, PNCW_PYBUF_READ)};
        status = invoke_with(c, M_GET_STRING, 1, items, NULL);
        PyObject *strings =
            status <= fmi2Warning ? P.PyObject_GetAttrString(c->adapter, "strings") : NULL;
        Py_ssize_t n = strings ? P.PyList_Size(strings) : -1;
        if (status <= fmi2Warning && (n != (Py_ssize_t)nvr || !copy_strings(c, strings, nvr))) {
            P.PyErr_Clear();
            queue_message(
                c, fmi2Error, "logStatusError",
                "fmi2GetString: the slave's strings could not be read (or memory is short)");
            status = fmi2Error;
        } else if (strings) {
            for (size_t i = 0; i < nvr; i++) value[i] = c->strings[i];
        }
        if (strings) P.Py_DecRef(strings);
    }
    LEAVE(status)
}

fmi2Status fmi2SetString(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    ENTER(component, "fmi2SetString")
    fmi2Status status = fmi2OK;
    if (missing_arrays(c, nvr, vr, value) || !count_fits(c, nvr, "fmi2SetString")) {
        status = fmi2Error;
    } else if (nvr > 0) {
        PyObject *list = text_list(c, value, nvr, vr, "fmi2SetString", "value");
        status = fmi2Error;
        if (list) {
            PyObject *items[] = {view(vr, nvr * sizeof *vr, PNCW_PYBUF_READ), list};
            status = invoke_with(c, M_SET_STRING, 2, items, NULL);
        }
    }
    LEAVE(status)
}

/* --- stepping ------------------------------------------------------------------------------- */

/* A step C checked (steps > 0): the model's step in Python (advance); else do_step, which
 * makes every check and says why it refuses. */
static fmi2Status python_step(fmi2Component component, fmi2Real time, fmi2Real step,
                              fmi2Boolean no_set_prior, long long steps) {
    ENTER(component, "fmi2DoStep")
    fmi2Status status;
    if (steps > 0) {
        PyObject *items[] = {P.PyLong_FromUnsignedLongLong((unsigned long long)steps),
                             P.PyFloat_FromDouble(time + step)};
        status = invoke_with(c, M_ADVANCE, 2, items, NULL);
    } else {
        PyObject *items[] = {P.PyFloat_FromDouble(time), P.PyFloat_FromDouble(step),
                             P.PyLong_FromLong(no_set_prior)};
        status = invoke_with(c, M_DO_STEP, 3, items, NULL);
    }
    LEAVE(status)
}

fmi2Status fmi2DoStep(fmi2Component component, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = registered(component);
    long long steps = c && !pncw_python_gone()
                          ? checked_steps(c, currentCommunicationPoint, communicationStepSize)
                          : 0;
    if (steps > 0 && stepped_alone(c, steps, currentCommunicationPoint + communicationStepSize))
        return fmi2OK;
    return python_step(component, currentCommunicationPoint, communicationStepSize,
                       noSetFMUStatePriorToCurrentPoint, steps);
}

fmi2Status fmi2CancelStep(fmi2Component component) {
    Instance *c = registered(component);
    if (!c) return fmi2Error;
    log_now(c, fmi2Error, "logStatusError", "fmi2CancelStep: doStep never returns fmi2Pending");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component component, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    Instance *c = registered(component);
    if (!c) return fmi2Error;
    log_now(c, fmi2Error, "logStatusError",
            "fmi2SetRealInputDerivatives: the FMU does not interpolate inputs "
            "(canInterpolateInputs = false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component component, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    Instance *c = registered(component);
    if (!c) return fmi2Error;
    log_now(c, fmi2Error, "logStatusError",
            "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder = 0)");
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component component,
                                        const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown, (void)nUnknown, (void)vKnown, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    Instance *c = registered(component);
    if (!c) return fmi2Error;
    log_now(c, fmi2Error, "logStatusError",
            "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative = false)");
    return fmi2Error;
}

/* --- FMU states: keys into the Python side's registry ---------------------------------------- */

static PyObject *key_object(fmi2FMUstate state) {
    return P.PyLong_FromUnsignedLongLong((unsigned long long)(uintptr_t)state);
}

fmi2Status fmi2GetFMUstate(fmi2Component component, fmi2FMUstate *state) {
    ENTER(component, "fmi2GetFMUstate")
    fmi2Status status;
    if (!state) {
        queue_message(c, fmi2Error, "logStatusError", "fmi2GetFMUstate: state is NULL");
        status = fmi2Error;
    } else if (*state) { /* the host reuses a state it holds */
        PyObject *items[] = {key_object(*state)};
        status = invoke_with(c, M_UPDATE_STATE, 1, items, NULL);
    } else {
        PyObject *key = NULL;
        status = invoke(c, M_GET_STATE, NULL, &key);
        if (key) status = state_of_key(c, status, key, state, "fmi2GetFMUstate");
    }
    LEAVE(status)
}

fmi2Status fmi2SetFMUstate(fmi2Component component, fmi2FMUstate state) {
    ENTER(component, "fmi2SetFMUstate")
    PyObject *items[] = {key_object(state)};
    fmi2Status status = invoke_with(c, M_SET_STATE, 1, items, NULL);
    LEAVE(status)
}

fmi2Status fmi2FreeFMUstate(fmi2Component component, fmi2FMUstate *state) {
    ENTER(component, "fmi2FreeFMUstate")
    fmi2Status status = fmi2OK;
    if (state && *state) {
        PyObject *items[] = {key_object(*state)};
        status = invoke_with(c, M_FREE_STATE, 1, items, NULL);
        if (status <= fmi2Warning) *state = NULL;
    }
    LEAVE(status)
}

/* With the GIL held: the serialized bytes of state into c->serialized. */
static fmi2Status serialize(Instance *c, fmi2FMUstate state) {
    if (c->serialized && c->serialized_key == (uintptr_t)state) return fmi2OK;
    PyObject *items[] = {key_object(state)};
    PyObject *bytes = NULL;
    fmi2Status status = invoke_with(c, M_SERIALIZE_STATE, 1, items, &bytes);
    if (bytes) {
        char *data = NULL;
        Py_ssize_t size = 0;
        if (status <= fmi2Warning && P.PyBytes_AsStringAndSize(bytes, &data, &size) == 0) {
            free(c->serialized);
            c->serialized = malloc(size > 0 ? (size_t)size : 1);
            if (c->serialized) {
                memcpy(c->serialized, data, (size_t)size);
                c->serialized_size = (size_t)size;
                c->serialized_key = (uintptr_t)state;
            } else {
                status = fmi2Error;
            }
        }
        P.PyErr_Clear();
        P.Py_DecRef(bytes);
    }
    return status;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component component, fmi2FMUstate state, size_t *size) {
    ENTER(component, "fmi2SerializedFMUstateSize")
    free(c->serialized);
    c->serialized = NULL; /* the state may have changed since: measure it now */
    fmi2Status status = size ? serialize(c, state) : fmi2Error;
    if (status <= fmi2Warning) *size = c->serialized_size;
    LEAVE(status)
}

fmi2Status fmi2SerializeFMUstate(fmi2Component component, fmi2FMUstate state, fmi2Byte serialized[],
                                 size_t size) {
    ENTER(component, "fmi2SerializeFMUstate")
    fmi2Status status = serialized ? serialize(c, state) : fmi2Error;
    if (status <= fmi2Warning && size < c->serialized_size) {
        queue_message(c, fmi2Error, "logStatusError",
                      "fmi2SerializeFMUstate: the buffer is too small");
        status = fmi2Error;
    } else if (status <= fmi2Warning) {
        memcpy(serialized, c->serialized, c->serialized_size);
    }
    free(c->serialized);
    c->serialized = NULL;
    LEAVE(status)
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte serialized[],
                                   size_t size, fmi2FMUstate *state) {
    ENTER(component, "fmi2DeSerializeFMUstate")
    fmi2Status status = fmi2Error;
    if (!state || (!serialized && size)) {
        queue_message(c, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate: NULL argument");
    } else if (size > MAX_STATE_BYTES) {
        log_later(c,
                  "fmi2DeSerializeFMUstate: size = %zu bytes, more than any state of this FMU "
                  "(at most %u)",
                  size, MAX_STATE_BYTES);
    } else {
        PyObject *items[] = {
            P.PyBytes_FromStringAndSize(serialized ? serialized : "", (Py_ssize_t)size)};
        PyObject *key = NULL;
        status = invoke_with(c, M_DESERIALIZE_STATE, 1, items, &key);
        if (key) status = state_of_key(c, status, key, state, "fmi2DeSerializeFMUstate");
    }
    LEAVE(status)
}

/* --- status queries ------------------------------------------------------------------------- */

fmi2Status fmi2GetStatus(fmi2Component component, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    Instance *c = registered(component);
    if (!c) return fmi2Error;
    log_now(c, fmi2Error, "logStatusError", "fmi2GetStatus: no asynchronous step is pending");
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s, fmi2Real *value) {
    ENTER(component, "fmi2GetRealStatus")
    fmi2Status status = fmi2Error;
    if (!value) {
        log_later(c, "fmi2GetRealStatus: value is NULL");
    } else {
        PyObject *items[] = {P.PyLong_FromLong((long)s)};
        PyObject *time = NULL;
        status = invoke_with(c, M_REAL_STATUS, 1, items, &time);
        if (time) {
            double t = P.PyFloat_AsDouble(time);
            if (t == -1.0 && P.PyErr_Occurred()) {
                P.PyErr_Clear();
                log_later(c, "fmi2GetRealStatus: the slave's time is not a number");
                status = fmi2Error;
            } else if (status <= fmi2Warning) {
                *value = t;
            }
            P.Py_DecRef(time);
        }
    }
    LEAVE(status)
}

static fmi2Status no_status(fmi2Component component, const char *call) {
    Instance *c = registered(component);
    if (!c) return fmi2Error;
    log_now(c, fmi2Error, "logStatusError", "%s: no asynchronous step is pending", call);
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetStringStatus");
}
