/* The instances of this binary and the calls into their Python Adapter (contract.h).
 *
 * Every function with a PyObject or that calls Python runs with the GIL held; flush_log and
 * the registry without it. */
#ifndef PNCW_SLAVE_BRIDGE_H
#define PNCW_SLAVE_BRIDGE_H

#include <stddef.h>
#include <stdint.h>

#include "contract.h"
#include "fmi2Functions.h"
#include "python_api.h"

#define MAX_MESSAGES 64

extern const char *const METHOD_NAMES[M_COUNT];

/* The per-step fast path: per list of references a host passes to fmi2GetReal or
 * fmi2SetReal, the Python callable that serves it (a host asks for the same lists every
 * step); dropped at fmi2Reset. */
#define PLANS 8
typedef struct {
    size_t n;
    fmi2ValueReference *refs;
    PyObject *plan;
} Plan;

typedef struct {
    int status;
    char *category;
    char *text;
} Message;

typedef struct {
    char *name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
    PyObject *adapter;
    PyObject *methods[M_COUNT];
    size_t n_variables; /* nvr beyond it is refused before an array is read */
    Message messages[MAX_MESSAGES];
    int n_messages;
    char **strings; /* fmi2GetString's results, valid until the next call */
    size_t n_strings;
    char *serialized; /* the bytes of the state last measured by SerializedFMUstateSize */
    size_t serialized_size;
    uintptr_t serialized_key;
    Plan plans[2][PLANS]; /* [0]: fmi2GetReal, [1]: fmi2SetReal */
    int next_plan[2];
} Instance;

int registry_add(Instance *instance);
int registry_remove(Instance *instance);
Instance *registered(fmi2Component component);
void log_now(Instance *c, fmi2Status status, const char *category, const char *format, ...);
char *copy_text(const char *text);
void queue_message(Instance *c, int status, const char *category, const char *text);
void queue_exception(Instance *c, const char *call);
void flush_log(Instance *c);
fmi2Status python_status(Instance *c, PyObject *result, const char *call, PyObject **extra);
fmi2Status invoke(Instance *c, int method, PyObject *args, PyObject **extra);
PyObject *tuple_of(int n, PyObject *items[]);
fmi2Status invoke_with(Instance *c, int method, int n, PyObject *items[], PyObject **extra);
int count_fits(Instance *c, size_t nvr, const char *call);
void drop_plans(Instance *c);
PyObject *real_plan(Instance *c, int kind, const fmi2ValueReference vr[], size_t nvr);
void log_later(Instance *c, const char *format, ...);
PyObject *text_list(Instance *c, const fmi2String texts[], size_t n, const fmi2ValueReference vr[],
                    const char *call, const char *what);
int copy_strings(Instance *c, PyObject *list, size_t n);
fmi2Status state_of_key(Instance *c, fmi2Status status, PyObject *key, fmi2FMUstate *state,
                        const char *call);
PyObject *run_bootstrap(Instance *c, const char *resources);
void free_instance_memory(Instance *c);

/* With the GIL held: the Adapter of a new instance from bootstrap.py's instantiate, its
 * methods and variable count in c; 0 on success, else -1 (messages queued). */
int bridge_adapter(Instance *c, const char *resources, const char *instance_name, const char *guid,
                   const char *identifier, int logging_on, int visible);

/* With the GIL held: release the Adapter and its methods (after its free_instance). */
void bridge_release(Instance *c);

#endif
