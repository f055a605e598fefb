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

/* The buffers an instance shares with its Adapter (contract.h): the per-step path. */
typedef struct {
    double *reals;        /* by value reference: the Real values as the slave has them */
    PncwRealEntry *table; /* by value reference: what C may serve and accept */
    int64_t words[W_COUNT];
    double last_time; /* fmi2LastSuccessfulTime */
} Buffers;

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
    Buffers *buffers; /* NULL until attached: then the per-step calls are served in C */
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

/* Without the GIL, the per-step path (contract.h): 1 when C served the call whole (the
 * values read or written, fmi2OK), 0 when Python must (nothing changed). A get of outputs
 * the slave has not computed sets *stale and answers 0. */
int buffered_get(Instance *c, const fmi2ValueReference vr[], size_t nvr, fmi2Real values[],
                 int *stale);
int buffered_set(Instance *c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real values[]);

/* Without the GIL: the steps (1 us ticks) of a doStep that passes the clock and sequence
 * checks, else 0 (do_step must decide and say why). */
long long checked_steps(Instance *c, fmi2Real time, fmi2Real step);

/* Without the GIL: a checked step of a model that holds no state, done (only the clock
 * moves, the outputs become stale): 1, else 0 (Python steps). */
int stepped_alone(Instance *c, long long steps, fmi2Real end);

#endif
