/* The instances of this binary and the calls into their Python Adapter (slave_bridge.h). */
#define _GNU_SOURCE
#include "slave_bridge.h"

#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "interpreter.h"
#include "platform.h"

#define LOG_PENDING PNCW_LOG_PENDING

#define PNCW_METHOD_NAME(id, name, n, args, returns) [id] = name,
const char *const METHOD_NAMES[M_COUNT] = {PNCW_ADAPTER_METHODS(PNCW_METHOD_NAME)};
#undef PNCW_METHOD_NAME
_Static_assert(sizeof(fmi2Boolean) == sizeof(fmi2Integer), "Booleans travel as C ints");
_Static_assert(sizeof(PncwRealEntry) == 2 * sizeof(int) + 2 * sizeof(double),
               "real_table's entries have no padding (PNCW_REAL_ENTRY_FORMAT)");

static pthread_mutex_t registry_lock = PTHREAD_MUTEX_INITIALIZER;
static Instance **live = NULL;
static size_t n_live = 0, live_capacity = 0;

int registry_add(Instance *instance) {
    pthread_mutex_lock(&registry_lock);
    int ok = 1;
    if (n_live == live_capacity) {
        size_t capacity = live_capacity ? 2 * live_capacity : 16;
        Instance **grown = realloc(live, capacity * sizeof *grown);
        if (grown) {
            live = grown;
            live_capacity = capacity;
        } else {
            ok = 0;
        }
    }
    if (ok) live[n_live++] = instance;
    pthread_mutex_unlock(&registry_lock);
    return ok;
}

int registry_remove(Instance *instance) {
    pthread_mutex_lock(&registry_lock);
    int found = 0;
    for (size_t i = 0; i < n_live; i++) {
        if (live[i] == instance) {
            live[i] = live[--n_live];
            found = 1;
            break;
        }
    }
    pthread_mutex_unlock(&registry_lock);
    return found;
}

Instance *registered(fmi2Component component) {
    pthread_mutex_lock(&registry_lock);
    Instance *found = NULL;
    for (size_t i = 0; i < n_live; i++) {
        if (live[i] == component) {
            found = live[i];
            break;
        }
    }
    pthread_mutex_unlock(&registry_lock);
    return found;
}

/* Call the host's logger with text as its message. The logger is printf-like in C hosts and
 * read verbatim by others (ctypes callbacks see no variadic arguments), so the text itself is
 * the message, its '%' doubled. */
static void call_logger(Instance *c, fmi2Status status, const char *category, const char *text) {
    char message[4096];
    size_t n = 0;
    for (const char *p = text; *p && n + 2 < sizeof message; p++) {
        if (*p == '%') message[n++] = '%';
        message[n++] = *p;
    }
    message[n] = '\0';
    c->logger(c->environment, c->name, status, category, message);
}

void log_now(Instance *c, fmi2Status status, const char *category, const char *format, ...) {
    if (!c || !c->logger) return;
    char text[2048];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    call_logger(c, status, category, text);
}

char *copy_text(const char *text) {
    char *copy = strdup(text ? text : "");
    return copy ? copy : strdup("");
}

void queue_message(Instance *c, int status, const char *category, const char *text) {
    if (c->n_messages == MAX_MESSAGES) return; /* a flood: the first ones tell the story */
    Message *m = &c->messages[c->n_messages++];
    m->status = status;
    m->category = copy_text(category);
    m->text = copy_text(text);
}

/* With the GIL held: the message of the pending Python exception, cleared. */
void queue_exception(Instance *c, const char *call) {
    PyObject *type = NULL, *value = NULL, *trace = NULL;
    P.PyErr_Fetch(&type, &value, &trace);
    const char *text = "unknown error";
    PyObject *str = value ? P.PyObject_Str(value) : (type ? P.PyObject_Str(type) : NULL);
    if (str) text = P.PyUnicode_AsUTF8AndSize(str, NULL);
    if (type && (!text || !text[0])) { /* MemoryError(): no text, its type says it */
        if (str) P.Py_DecRef(str);
        PyObject *name = P.PyObject_GetAttrString(type, "__name__");
        str = name ? P.PyObject_Str(name) : NULL;
        if (name) P.Py_DecRef(name);
        text = str ? P.PyUnicode_AsUTF8AndSize(str, NULL) : NULL;
    }
    char message[1536];
    snprintf(message, sizeof message, "%s: %s", call, text ? text : "unknown error");
    P.PyErr_Clear(); /* PyObject_Str or the UTF-8 view may have failed: nothing stays pending */
    queue_message(c, fmi2Error, "logStatusError", message);
    if (str) P.Py_DecRef(str);
    if (type) P.Py_DecRef(type);
    if (value) P.Py_DecRef(value);
    if (trace) P.Py_DecRef(trace);
}

/* With the GIL held: move the adapter's waiting messages into the instance's queue. */
static void fetch_log(Instance *c) {
    PyObject *list = P.PyObject_CallObject(c->methods[M_TAKE_LOG], NULL);
    if (!list) {
        P.PyErr_Clear();
        return;
    }
    Py_ssize_t n = P.PyList_Size(list);
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = P.PyList_GetItem(list, i);
        PyObject *status = item ? P.PyTuple_GetItem(item, 0) : NULL;
        PyObject *category = item ? P.PyTuple_GetItem(item, 1) : NULL;
        PyObject *text = item ? P.PyTuple_GetItem(item, 2) : NULL;
        if (status && category && text) {
            int code = (int)P.PyLong_AsLong(status);
            const char *category_text = P.PyUnicode_AsUTF8AndSize(category, NULL);
            const char *message = P.PyUnicode_AsUTF8AndSize(text, NULL);
            queue_message(c, code, category_text ? category_text : "logStatusError",
                          message ? message : "(a message that is not valid text)");
        }
        P.PyErr_Clear(); /* a failed conversion above: the next call starts clean */
    }
    P.PyErr_Clear();
    P.Py_DecRef(list);
}

/* Without the GIL: hand the queued messages to the host's logger. */
void flush_log(Instance *c) {
    for (int i = 0; i < c->n_messages; i++) {
        Message *m = &c->messages[i];
        if (c->logger) call_logger(c, (fmi2Status)m->status, m->category, m->text);
        free(m->category);
        free(m->text);
    }
    c->n_messages = 0;
}

/* With the GIL held: the status a Python method returned (an int, or the first item of a
 * tuple, whose second item is stored in *extra with a new reference). */
fmi2Status python_status(Instance *c, PyObject *result, const char *call, PyObject **extra) {
    if (!result) {
        queue_exception(c, call);
        return fmi2Error;
    }
    PyObject *code = result;
    if (extra) {
        code = P.PyTuple_GetItem(result, 0);
        *extra = P.PyTuple_GetItem(result, 1);
        if (!code || !*extra) {
            P.PyErr_Clear();
            P.Py_DecRef(result);
            queue_message(c, fmi2Error, "logStatusError", "the slave's answer is malformed");
            return fmi2Error;
        }
        P.Py_IncRef(*extra);
    }
    long status = P.PyLong_AsLong(code);
    P.Py_DecRef(result);
    if (status == -1 && P.PyErr_Occurred()) {
        queue_exception(c, call);
        return fmi2Error;
    }
    if (status & LOG_PENDING) fetch_log(c);
    status &= ~LOG_PENDING;
    return status >= fmi2OK && status <= fmi2Fatal ? (fmi2Status)status : fmi2Error;
}

/* Call a method with args (a new tuple, consumed; NULL for none); the status it returns. */
fmi2Status invoke(Instance *c, int method, PyObject *args, PyObject **extra) {
    PyObject *result = P.PyObject_CallObject(c->methods[method], args);
    if (args) P.Py_DecRef(args);
    return python_status(c, result, METHOD_NAMES[method], extra);
}

/* A new tuple of the n items (each a new reference, consumed, NULL when its creation failed);
 * NULL, every item released and no exception pending, when one is NULL or memory is short. */
PyObject *tuple_of(int n, PyObject *items[]) {
    PyObject *tuple = P.PyTuple_New(n);
    for (int i = 0; i < n; i++) {
        if (!items[i] || !tuple) {
            for (int j = i; j < n; j++)
                if (items[j]) P.Py_DecRef(items[j]);
            if (tuple) P.Py_DecRef(tuple);
            P.PyErr_Clear();
            return NULL;
        }
        P.PyTuple_SetItem(tuple, i, items[i]); /* steals */
    }
    return tuple;
}

/* Call a method with the n items as its arguments (see tuple_of); fmi2Error with a message
 * when they could not be made, and the method is not called. */
fmi2Status invoke_with(Instance *c, int method, int n, PyObject *items[], PyObject **extra) {
    PyObject *args = tuple_of(n, items);
    if (!args) {
        char message[256];
        snprintf(message, sizeof message,
                 "%s: its arguments could not be handed to Python (out of memory)",
                 METHOD_NAMES[method]);
        queue_message(c, fmi2Error, "logStatusError", message);
        return fmi2Error;
    }
    return invoke(c, method, args, extra);
}

/* Whether nvr values fit the FMU (then nvr * an element size cannot overflow either); else
 * an error is queued naming nvr. */
int count_fits(Instance *c, size_t nvr, const char *call) {
    if (nvr <= c->n_variables) return 1;
    char message[256];
    snprintf(message, sizeof message,
             "%s: nvr = %zu is more than the FMU's %zu variables: expected at most %zu values",
             call, nvr, c->n_variables, c->n_variables);
    queue_message(c, fmi2Error, "logStatusError", message);
    return 0;
}

/* Queue an error message (printf-like) for the host, handed over when the call ends. */
void log_later(Instance *c, const char *format, ...) {
    char text[1024];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    queue_message(c, fmi2Error, "logStatusError", text);
}

/* With the GIL held: a new list of the n C strings as Python str, or NULL with a message
 * naming the first that is NULL or not valid UTF-8 (by its value reference when vr is given,
 * else by its index); no exception stays pending. */
PyObject *text_list(Instance *c, const fmi2String texts[], size_t n, const fmi2ValueReference vr[],
                    const char *call, const char *what) {
    PyObject *list = P.PyList_New((Py_ssize_t)n);
    if (!list) {
        P.PyErr_Clear();
        log_later(c, "%s: out of memory for %zu texts", call, n);
        return NULL;
    }
    for (size_t i = 0; i < n; i++) {
        PyObject *text = texts[i] ? P.PyUnicode_FromString(texts[i]) : NULL;
        if (!text) {
            P.PyErr_Clear();
            char where[64];
            if (vr)
                snprintf(where, sizeof where, "for vr %u", (unsigned)vr[i]);
            else
                snprintf(where, sizeof where, "%zu", i);
            log_later(c, "%s: %s %s is %s", call, what, where,
                      texts[i] ? "not valid UTF-8" : "NULL");
            P.Py_DecRef(list);
            return NULL;
        }
        P.PyList_SetItem(list, (Py_ssize_t)i, text); /* steals */
    }
    return list;
}

/* With the GIL held: copy the n bytes objects of the list into c->strings; 0 on failure. */
int copy_strings(Instance *c, PyObject *list, size_t n) {
    for (size_t i = 0; i < c->n_strings; i++) free(c->strings[i]);
    free(c->strings);
    c->strings = calloc(n, sizeof *c->strings);
    c->n_strings = c->strings ? n : 0;
    if (!c->strings) return 0;
    for (size_t i = 0; i < n; i++) {
        char *bytes = NULL;
        Py_ssize_t length = 0;
        PyObject *item = P.PyList_GetItem(list, (Py_ssize_t)i);
        if (!item || P.PyBytes_AsStringAndSize(item, &bytes, &length) != 0) return 0;
        c->strings[i] = copy_text(bytes);
    }
    return 1;
}

/* With the GIL held: the state key the slave returned into *state (the key released); the
 * status, fmi2Error when the key is not a number. */
fmi2Status state_of_key(Instance *c, fmi2Status status, PyObject *key, fmi2FMUstate *state,
                        const char *call) {
    unsigned long long value = P.PyLong_AsUnsignedLongLong(key);
    P.Py_DecRef(key);
    if (value == (unsigned long long)-1 && P.PyErr_Occurred()) {
        P.PyErr_Clear();
        log_later(c, "%s: the slave's state key is not a number", call);
        return fmi2Error;
    }
    if (status <= fmi2Warning) *state = (fmi2FMUstate)(uintptr_t)value;
    return status;
}

PyObject *run_bootstrap(Instance *c, const char *resources) {
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/bootstrap.py", resources);
    char why[PNCW_WHY];
    off_t size = 0;
    int fd = pncw_open_regular(path, &size, why, sizeof why); /* no FIFO, link or device */
    FILE *file = fd >= 0 ? fdopen(fd, "rb") : NULL;
    if (!file) {
        if (fd >= 0) close(fd);
        queue_message(c, fmi2Error, "logStatusError", why);
        return NULL;
    }
    char *source = malloc((size_t)size + 1);
    size_t read = source ? fread(source, 1, (size_t)size, file) : 0;
    fclose(file);
    if (!source || read != (size_t)size) {
        free(source);
        queue_message(c, fmi2Error, "logStatusError", "cannot read resources/bootstrap.py");
        return NULL;
    }
    source[size] = '\0';
    PyObject *code = P.Py_CompileString(source, path, PNCW_PY_FILE_INPUT);
    free(source);
    PyObject *globals = code ? P.PyDict_New() : NULL;
    PyObject *done = NULL;
    if (globals) {
        P.PyDict_SetItemString(globals, "__builtins__", P.PyEval_GetBuiltins());
        PyObject *name = P.PyUnicode_FromString("pncw_cosim_bootstrap");
        if (name && P.PyDict_SetItemString(globals, "__name__", name) == 0)
            done = P.PyEval_EvalCode(code, globals, globals);
        if (name) P.Py_DecRef(name);
    }
    if (code) P.Py_DecRef(code);
    if (!done) {
        queue_exception(c, "loading resources/bootstrap.py");
        if (globals) P.Py_DecRef(globals);
        return NULL;
    }
    P.Py_DecRef(done);
    return globals;
}

static void free_buffers(Buffers *b) {
    if (!b) return;
    free(b->reals);
    free(b->table);
    free(b);
}

void free_instance_memory(Instance *c) {
    free_buffers(c->buffers);
    for (size_t i = 0; i < c->n_strings; i++) free(c->strings[i]);
    free(c->strings);
    free(c->serialized);
    free(c->name);
    free(c);
}

/* With the GIL held: the Adapter's real_table as n entries, or NULL (an error queued). */
static PncwRealEntry *real_table(Instance *c, size_t n) {
    PyObject *bytes = P.PyObject_GetAttrString(c->adapter, "real_table");
    char *data = NULL;
    Py_ssize_t size = -1;
    if (bytes && P.PyBytes_AsStringAndSize(bytes, &data, &size) != 0) size = -1;
    PncwRealEntry *table = size == (Py_ssize_t)(n * sizeof *table) ? malloc(size + !size) : NULL;
    if (table) memcpy(table, data, (size_t)size);
    P.PyErr_Clear();
    if (bytes) P.Py_DecRef(bytes);
    if (!table)
        queue_message(c, fmi2Error, "logStatusError",
                      "fmi2Instantiate: the slave's real_table does not describe its variables");
    return table;
}

/* With the GIL held: the instance's buffers, handed to the Adapter's attach; 0 on success,
 * else -1 (messages queued). */
static int attach(Instance *c) {
    Buffers *b = calloc(1, sizeof *b);
    if (b) b->reals = calloc(c->n_variables + 1, sizeof *b->reals); /* + 1: never calloc(0) */
    if (b && b->reals) b->table = real_table(c, c->n_variables);
    if (!b || !b->reals || !b->table) {
        if (!b || !b->reals)
            queue_message(c, fmi2Error, "logStatusError", "fmi2Instantiate: out of memory");
        free_buffers(b);
        return -1;
    }
    PyObject *items[] = {
        P.PyMemoryView_FromMemory((char *)b->reals, (Py_ssize_t)(c->n_variables * sizeof *b->reals),
                                  PNCW_PYBUF_WRITE),
        P.PyMemoryView_FromMemory((char *)b->words, (Py_ssize_t)sizeof b->words, PNCW_PYBUF_WRITE),
        P.PyMemoryView_FromMemory((char *)&b->last_time, (Py_ssize_t)sizeof b->last_time,
                                  PNCW_PYBUF_WRITE)};
    c->buffers = b; /* the views point into it: freed with the instance, after the Adapter */
    return invoke_with(c, M_ATTACH, 3, items, NULL) <= fmi2Warning ? 0 : -1;
}

int bridge_adapter(Instance *c, const char *resources, const char *instance_name, const char *guid,
                   const char *identifier, int logging_on, int visible) {
    PyObject *globals = run_bootstrap(c, resources);
    PyObject *instantiate = globals ? P.PyDict_GetItemString(globals, "instantiate") : NULL;
    if (instantiate) {
        PyObject *items[PNCW_INSTANTIATE_ARGUMENTS] = {
            P.PyUnicode_FromString(resources), P.PyUnicode_FromString(instance_name),
            P.PyUnicode_FromString(guid),      P.PyUnicode_FromString(identifier),
            P.PyLong_FromLong(logging_on),     P.PyLong_FromLong(visible)};
        static const char *const what[] = {"fmuResourceLocation", "instanceName", "fmuGUID"};
        for (int i = 0; i < 3; i++) {
            if (!items[i]) {
                P.PyErr_Clear();
                char message[256];
                snprintf(message, sizeof message, "fmi2Instantiate: %s is not valid UTF-8",
                         what[i]);
                queue_message(c, fmi2Error, "logStatusError", message);
            }
        }
        int converted = items[0] && items[1] && items[2];
        PyObject *args = tuple_of(PNCW_INSTANTIATE_ARGUMENTS, items);
        c->adapter = args ? P.PyObject_CallObject(instantiate, args) : NULL;
        if (args) P.Py_DecRef(args);
        if (!c->adapter && converted) queue_exception(c, "fmi2Instantiate");
    }
    for (int m = 0; c->adapter && m < M_COUNT; m++) {
        c->methods[m] = P.PyObject_GetAttrString(c->adapter, METHOD_NAMES[m]);
        if (!c->methods[m]) {
            queue_exception(c, "fmi2Instantiate");
            for (int k = 0; k < m; k++) P.Py_DecRef(c->methods[k]);
            P.Py_DecRef(c->adapter);
            c->adapter = NULL;
        }
    }
    if (c->adapter) {
        PyObject *count = P.PyObject_GetAttrString(c->adapter, "n_variables");
        long n = count ? P.PyLong_AsLong(count) : -1;
        if (count) P.Py_DecRef(count);
        P.PyErr_Clear();
        c->n_variables = n > 0 ? (size_t)n : 0; /* unknown: every nvr > 0 is refused */
        PyObject *pending = P.PyObject_CallObject(c->methods[M_TAKE_LOG], NULL);
        if (pending)
            P.Py_DecRef(pending); /* instantiation chatter: nothing to report */
        else
            P.PyErr_Clear();
    }
    if (globals) P.Py_DecRef(globals);
    if (c->adapter && attach(c) != 0) {
        bridge_release(c);
        c->adapter = NULL;
    }
    return c->adapter ? 0 : -1;
}

void bridge_release(Instance *c) {
    PyObject *done = P.PyObject_CallObject(c->methods[M_FREE_INSTANCE], NULL); /* its states */
    if (done) P.Py_DecRef(done);
    P.PyErr_Clear();
    for (int m = 0; m < M_COUNT; m++) P.Py_DecRef(c->methods[m]);
    P.Py_DecRef(c->adapter);
}

/* --- the per-step path, without the GIL ------------------------------------------------------ */

int buffered_get(Instance *c, const fmi2ValueReference vr[], size_t nvr, fmi2Real values[],
                 int *stale) {
    Buffers *b = c->buffers;
    *stale = 0;
    if (!b || nvr > c->n_variables || (nvr && (!vr || !values))) return 0;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= c->n_variables) return 0;
        int kind = b->table[vr[i]].kind;
        if (kind == PNCW_NOT_REAL) return 0; /* Python names the reference */
        if (kind == PNCW_REAL_OUTPUT && !b->words[W_OUTPUTS_VALID]) *stale = 1;
    }
    if (*stale) return 0;
    for (size_t i = 0; i < nvr; i++) values[i] = b->reals[vr[i]];
    return 1;
}

int buffered_set(Instance *c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real values[]) {
    Buffers *b = c->buffers;
    if (!b || nvr > c->n_variables || (nvr && (!vr || !values))) return 0;
    int64_t mode = b->words[W_MODE];
    if (mode < 0 || mode > 30) return 0;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= c->n_variables) return 0;
        const PncwRealEntry *e = &b->table[vr[i]];
        double value = values[i];
        /* NaN fails both comparisons: Python refuses it, naming the input */
        if (!(e->set_modes & (1 << mode)) || !(value >= e->minimum && value <= e->maximum))
            return 0;
    }
    for (size_t i = 0; i < nvr; i++) b->reals[vr[i]] = values[i];
    if (nvr) {
        b->words[W_CHANGED] = 1;
        b->words[W_OUTPUTS_VALID] = 0;
    }
    return 1;
}

#define TICKS_PER_SECOND 1e6
#define TICK_TOLERANCE   1e-3 /* components/timing.py's TOLERANCE */
#define MAX_TICKS        9e15 /* below 2^53: every tick count and sum exact as a double */

static double magnitude(double x) { return x < 0 ? -x : x; } /* no libm: NaN stays NaN */

/* components/timing.py's check_point and whole_ticks, for the accepted case only. */
long long checked_steps(Instance *c, fmi2Real time, fmi2Real step) {
    Buffers *b = c->buffers;
    if (!b || b->words[W_STEP] == 0) return 0;
    int64_t ticks = b->words[W_TICKS];
    double at = time * TICKS_PER_SECOND, scaled = step * TICKS_PER_SECOND;
    if (!(magnitude(at - (double)ticks) <= TICK_TOLERANCE)) return 0; /* NaN too */
    if (!(scaled > 0.5 && scaled < MAX_TICKS) || (double)ticks >= MAX_TICKS - scaled) return 0;
    long long whole = (long long)(scaled + 0.5); /* positive: truncation rounds */
    if (!(magnitude(scaled - (double)whole) <= TICK_TOLERANCE)) return 0;
    return whole;
}

int stepped_alone(Instance *c, long long steps, fmi2Real end) {
    Buffers *b = c->buffers;
    if (b->words[W_STEP] != 2) return 0;
    b->words[W_TICKS] += steps;
    b->words[W_OUTPUTS_VALID] = 0;
    b->words[W_CHANGED] = 1;
    b->last_time = end;
    return 1;
}
