/* The native FMI 2.0 co-simulation runtime of the pncw-cosim FMUs.
 *
 * The whole FMI 2.0 co-simulation C API over the FMU's Python slave (pncw_cosim/fmu/native.py,
 * loaded by resources/bootstrap.py). Python is the process's own when it has an initialised
 * one (fmpy, libcosimpy, a Dask worker), else the interpreter the FMU carries, started once
 * per process, shared by every FMU built this way and never finalised.
 *
 * Safety: every call checks its component against the live instances before touching it;
 * FMU states are keys into the Python side's registry, never pointers followed here; a
 * Python exception becomes fmi2Error with a logged message; every value handed to Python is
 * checked (a conversion that fails, such as text that is not UTF-8, is fmi2Error naming the
 * value, with no exception left pending), and so is every count (nvr larger than the FMU's
 * variables is refused before any array is read); fmi2Fatal only when the
 * interpreter is unusable (then no call touches Python); the host's logger is called with
 * the GIL released.
 */
#define _GNU_SOURCE
#include <dirent.h>
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

#include "fmi2Functions.h"
#include "python_api.h"
#include "glibc_compat.h"

#define BUNDLED_LIBRARY "libpython3.11.so.1.0"
#define BUNDLED_VERSION "3.11."
#define LOG_PENDING 0x100
#define MAX_MESSAGES 64
#define MAX_CATEGORIES 1024          /* fmi2SetDebugLogging: more categories than any FMU has */
#define MAX_STATE_BYTES (64u << 20) /* fmi2DeSerializeFMUstate: far above any state's size */

/* --- Python, once per process ------------------------------------------------------------- */

#ifdef PNCW_NO_BUNDLED_PYTHON
int pncw_start_bundled(void *handle, const char *folder, char *why, size_t why_size) {
    (void)handle, (void)folder;
    snprintf(why, why_size, "this FMU was built without a bundled Python: run it in a Python host");
    return -1;
}
#endif

static PythonApi P;
static int python_state = 0; /* 0: not looked for, 1: usable, -1: unusable (why_python) */
static char why_python[1024];
static pthread_mutex_t start_lock = PTHREAD_MUTEX_INITIALIZER;
static __thread int thread_has_state = 0; /* this thread's Python thread state is kept */
static char private_dir[PATH_MAX];

const char *pncw_resolve_python(void *handle, PythonApi *api) {
#define PNCW_RESOLVE(ret, name, args)                                                      \
    api->name = (ret(*) args)dlsym(handle, #name);                                         \
    if (!api->name) return #name;
    PNCW_PYTHON_FUNCTIONS(PNCW_RESOLVE)
#undef PNCW_RESOLVE
    api->is_finalizing = (int (*)(void))dlsym(handle, "Py_IsFinalizing");
    if (!api->is_finalizing) api->is_finalizing = (int (*)(void))dlsym(handle, "_Py_IsFinalizing");
    return NULL;
}

/* The version string of the interpreter is one the FMU's Python runs on. */
static int supported_version(const char *version) {
    int major = 0, minor = 0;
    if (sscanf(version, "%d.%d", &major, &minor) != 2) return 0;
    if (strstr(version, "free-threading")) return 0;
    return major == 3 && minor >= 11 && minor <= 13;
}

static int use_interpreter(void *handle, const char *origin) {
    const char *missing = pncw_resolve_python(handle, &P);
    if (missing) {
        snprintf(why_python, sizeof why_python, "the %s Python has no %s", origin, missing);
        return -1;
    }
    const char *version = P.Py_GetVersion();
    if (!supported_version(version)) {
        snprintf(why_python, sizeof why_python,
                 "the %s Python is %.40s: this FMU runs on CPython 3.11 to 3.13 with the GIL "
                 "(no free-threaded build)", origin, version);
        return -1;
    }
    return 1;
}

/* A libpython the host opened with RTLD_LOCAL: promote it to global so that its extension
 * modules find its symbols. */
static void *mapped_libpython(void) {
    FILE *maps = fopen("/proc/self/maps", "r");
    if (!maps) return NULL;
    char line[PATH_MAX + 128];
    void *handle = NULL;
    while (!handle && fgets(line, sizeof line, maps)) {
        char *path = strchr(line, '/');
        if (!path || !strstr(path, "/libpython3.")) continue;
        path[strcspn(path, "\n")] = '\0';
        handle = dlopen(path, RTLD_NOW | RTLD_GLOBAL | RTLD_NOLOAD);
    }
    fclose(maps);
    return handle;
}

static int copy_file(const char *from, const char *to, mode_t mode) {
    int in = open(from, O_RDONLY | O_CLOEXEC);
    if (in < 0) return -1;
    int out = open(to, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, mode);
    if (out < 0) {
        close(in);
        return -1;
    }
    char buffer[1 << 16];
    ssize_t n;
    int result = 0;
    while ((n = read(in, buffer, sizeof buffer)) > 0) {
        if (write(out, buffer, (size_t)n) != n) {
            result = -1;
            break;
        }
    }
    if (n < 0) result = -1;
    close(in);
    if (close(out) != 0) result = -1;
    return result;
}

/* Whether a directory entry is a folder (no stat: its symbol version is glibc 2.33's). */
static int is_folder(const struct dirent *entry, const char *path) {
    if (entry->d_type != DT_UNKNOWN) return entry->d_type == DT_DIR;
    DIR *dir = opendir(path);
    if (dir) closedir(dir);
    return dir != NULL;
}

/* Copy the folder tree from -> to (files and folders only). */
static int copy_tree(const char *from, const char *to) {
    DIR *dir = opendir(from);
    if (!dir) return -1;
    int result = 0;
    struct dirent *entry;
    while (result == 0 && (entry = readdir(dir))) {
        if (!strcmp(entry->d_name, ".") || !strcmp(entry->d_name, "..")) continue;
        char source[PATH_MAX], target[PATH_MAX];
        snprintf(source, sizeof source, "%s/%s", from, entry->d_name);
        snprintf(target, sizeof target, "%s/%s", to, entry->d_name);
        if (is_folder(entry, source)) {
            result = mkdir(target, 0700) == 0 ? copy_tree(source, target) : -1;
        } else {
            result = copy_file(source, target, 0600);
        }
    }
    closedir(dir);
    return result;
}

static void remove_tree(const char *path) {
    DIR *dir = opendir(path);
    if (dir) {
        struct dirent *entry;
        while ((entry = readdir(dir))) {
            if (!strcmp(entry->d_name, ".") || !strcmp(entry->d_name, "..")) continue;
            char child[PATH_MAX];
            snprintf(child, sizeof child, "%s/%s", path, entry->d_name);
            if (entry->d_type != DT_LNK && is_folder(entry, child)) {
                remove_tree(child);
            } else {
                unlink(child);
            }
        }
        closedir(dir);
    }
    rmdir(path);
}

static void remove_private_dir(void) {
    if (private_dir[0]) remove_tree(private_dir); /* the mapped files stay valid until exit */
}

static const char *temporary_root(void) {
    const char *root = getenv("TMPDIR");
    return root && *root ? root : "/tmp";
}

/* Start the interpreter the FMU carries in resources/python, from a copy private to the
 * process (a host may delete the FMU's extraction folder while others still run). */
static int start_bundled(const char *resources) {
    char source[PATH_MAX], library[PATH_MAX];
    snprintf(source, sizeof source, "%s/python", resources);
    snprintf(library, sizeof library, "%s/%s", source, BUNDLED_LIBRARY);
    if (access(library, R_OK) != 0) {
        snprintf(why_python, sizeof why_python,
                 "the process has no Python and this FMU carries none (%s is missing: it was "
                 "built without a shared libpython); run it in a Python host", library);
        return -1;
    }
    snprintf(private_dir, sizeof private_dir, "%s/pncw-cosim-python-%d-XXXXXX",
             temporary_root(), (int)getpid());
    if (!mkdtemp(private_dir) || copy_tree(source, private_dir) != 0) {
        snprintf(why_python, sizeof why_python, "cannot copy the bundled Python to %s: %s",
                 private_dir, strerror(errno));
        remove_private_dir();
        private_dir[0] = '\0';
        return -1;
    }
    atexit(remove_private_dir);
    snprintf(library, sizeof library, "%s/%s", private_dir, BUNDLED_LIBRARY);
    /* global: the extension modules of lib-dynload resolve libpython's symbols */
    void *handle = dlopen(library, RTLD_NOW | RTLD_GLOBAL);
    if (!handle) {
        snprintf(why_python, sizeof why_python, "cannot load the bundled Python: %s", dlerror());
        return -1;
    }
    if (use_interpreter(handle, "bundled") < 0) return -1;
    if (P.Py_IsInitialized()) return 1; /* another FMU binary started it meanwhile */
    if (strncmp(P.Py_GetVersion(), BUNDLED_VERSION, strlen(BUNDLED_VERSION)) != 0) {
        snprintf(why_python, sizeof why_python,
                 "a Python %.20s is loaded in this process but not started, and this FMU "
                 "carries CPython %s", P.Py_GetVersion(), BUNDLED_VERSION);
        return -1;
    }
    return pncw_start_bundled(handle, private_dir, why_python, sizeof why_python) == 0 ? 1 : -1;
}

static int find_python(const char *resources) {
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        int found = use_interpreter(RTLD_DEFAULT, "host's");
        if (found < 0 || P.Py_IsInitialized()) return found;
    }
    void *local = mapped_libpython();
    if (local) {
        int found = use_interpreter(local, "host's");
        if (found < 0 || P.Py_IsInitialized()) return found;
    }
    return start_bundled(resources);
}

/* Serialise start-up across the FMU binaries of the process (each has its own copy of this
 * file's statics): an exclusive lock on a file named after the process, the one name every
 * binary of the process derives alike. The folder is shared (TMPDIR, /tmp): another user may
 * have planted the name, a link (opened, it would create a file wherever it points) or a
 * file they hold locked (every start-up would wait on it). So the name is opened without
 * following a link, kept only if it is a regular file of ours that no one else may write,
 * else the next of a few names is tried, all taken: start-up goes on without the lock; and
 * the lock is waited for a bounded time only. */
#define LOCK_NAMES 4      /* names tried in turn, the same sequence in every binary */
#define LOCK_WAIT_MS 60000 /* another binary's start-up copies and starts a Python: seconds */
static char lock_path[PATH_MAX];

static void remove_lock_file(void) {
    if (lock_path[0]) unlink(lock_path);
}

/* fstat as the system call: glibc's fstat symbol is glibc 2.33's (the kernel's struct stat
 * is glibc's on Linux x86-64 and aarch64). */
static int file_status(int fd, struct stat *info) {
#if defined(__linux__) && defined(SYS_fstat)
    return (int)syscall(SYS_fstat, fd, info);
#else
    return fstat(fd, info);
#endif
}

static int own_lock_file(int fd) {
    struct stat info;
    return file_status(fd, &info) == 0 && S_ISREG(info.st_mode) && info.st_uid == geteuid() &&
           info.st_nlink == 1 && (info.st_mode & (S_IWGRP | S_IWOTH)) == 0;
}

static int open_lock_file(void) {
    for (int n = 0; n < LOCK_NAMES; n++) {
        const char *root = temporary_root();
        if (n == 0)
            snprintf(lock_path, sizeof lock_path, "%s/pncw-cosim-python-%d.lock", root,
                     (int)getpid());
        else
            snprintf(lock_path, sizeof lock_path, "%s/pncw-cosim-python-%d-%d.lock", root,
                     (int)getpid(), n);
        int fd = open(lock_path, O_RDWR | O_CREAT | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC, 0600);
        if (fd >= 0 && own_lock_file(fd)) return fd;
        if (fd >= 0) close(fd);
    }
    lock_path[0] = '\0'; /* none is ours: nothing to remove at exit */
    return -1;
}

static int lock_process(void) {
    static int registered;
    int fd = open_lock_file();
    if (fd < 0) return -1;
    if (!registered) atexit(remove_lock_file);
    registered = 1;
    const struct timespec pause = {0, 10 * 1000 * 1000};
    for (int waited = 0; flock(fd, LOCK_EX | LOCK_NB) != 0; waited += 10) {
        if ((errno != EWOULDBLOCK && errno != EINTR) || waited >= LOCK_WAIT_MS) {
            close(fd); /* held by a process of ours for a minute: start without it */
            return -1;
        }
        nanosleep(&pause, NULL);
    }
    return fd;
}

static void unlock_process(int fd) {
    if (fd >= 0) close(fd); /* the file stays: another binary may be waiting on it */
}

static int ensure_python(const char *resources) {
    pthread_mutex_lock(&start_lock);
    if (python_state == 0) {
        int fd = lock_process();
        python_state = find_python(resources);
        unlock_process(fd);
    }
    int state = python_state;
    pthread_mutex_unlock(&start_lock);
    return state;
}

static int python_usable(void) {
    return python_state == 1 && P.Py_IsInitialized() && !(P.is_finalizing && P.is_finalizing());
}

/* Take the GIL from any thread; a thread Python does not know gets one thread state, kept
 * for the thread's life (not created and destroyed per call). */
static int gil_take(PyGILState_STATE *gil) {
    if (!python_usable()) return 0;
    if (!thread_has_state) {
        PyGILState_STATE first = P.PyGILState_Ensure();
        thread_has_state = 1;
        if (first == PNCW_GIL_UNLOCKED) P.PyEval_SaveThread(); /* keep it, release the GIL */
    }
    *gil = P.PyGILState_Ensure();
    return 1;
}

/* --- instances ------------------------------------------------------------------------------ */

enum {
    M_SET_DEBUG_LOGGING, M_SETUP_EXPERIMENT, M_ENTER_INIT, M_EXIT_INIT, M_TERMINATE, M_RESET,
    M_GET_INTEGER, M_GET_BOOLEAN, M_GET_STRING, M_SET_INTEGER,
    M_SET_BOOLEAN, M_SET_STRING, M_DO_STEP, M_GET_STATE, M_UPDATE_STATE, M_SET_STATE,
    M_FREE_STATE, M_SERIALIZE_STATE, M_DESERIALIZE_STATE, M_REAL_STATUS, M_TAKE_LOG,
    M_REAL_PLAN, M_FREE_INSTANCE, M_COUNT
};
static const char *const METHOD_NAMES[M_COUNT] = {
    [M_SET_DEBUG_LOGGING] = "set_debug_logging", [M_SETUP_EXPERIMENT] = "setup_experiment",
    [M_ENTER_INIT] = "enter_initialization_mode", [M_EXIT_INIT] = "exit_initialization_mode",
    [M_TERMINATE] = "terminate", [M_RESET] = "reset", [M_GET_INTEGER] = "get_integer",
    [M_GET_BOOLEAN] = "get_boolean", [M_GET_STRING] = "get_string",
    [M_SET_INTEGER] = "set_integer", [M_SET_BOOLEAN] = "set_boolean",
    [M_SET_STRING] = "set_string", [M_DO_STEP] = "do_step", [M_GET_STATE] = "get_state",
    [M_UPDATE_STATE] = "update_state", [M_SET_STATE] = "set_state",
    [M_FREE_STATE] = "free_state", [M_SERIALIZE_STATE] = "serialize_state",
    [M_DESERIALIZE_STATE] = "deserialize_state", [M_REAL_STATUS] = "real_status",
    [M_TAKE_LOG] = "take_log", [M_REAL_PLAN] = "real_plan",
    [M_FREE_INSTANCE] = "free_instance"};
_Static_assert(sizeof(fmi2Boolean) == sizeof(fmi2Integer), "Booleans travel as C ints");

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

static pthread_mutex_t registry_lock = PTHREAD_MUTEX_INITIALIZER;
static Instance **live = NULL;
static size_t n_live = 0, live_capacity = 0;

static int registry_add(Instance *instance) {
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

static int registry_remove(Instance *instance) {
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

static Instance *registered(fmi2Component component) {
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

static void log_now(Instance *c, fmi2Status status, const char *category, const char *format, ...) {
    if (!c || !c->logger) return;
    char text[2048];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    call_logger(c, status, category, text);
}

static char *copy_text(const char *text) {
    char *copy = strdup(text ? text : "");
    return copy ? copy : strdup("");
}

static void queue_message(Instance *c, int status, const char *category, const char *text) {
    if (c->n_messages == MAX_MESSAGES) return; /* a flood: the first ones tell the story */
    Message *m = &c->messages[c->n_messages++];
    m->status = status;
    m->category = copy_text(category);
    m->text = copy_text(text);
}

/* With the GIL held: the message of the pending Python exception, cleared. */
static void queue_exception(Instance *c, const char *call) {
    PyObject *type = NULL, *value = NULL, *trace = NULL;
    P.PyErr_Fetch(&type, &value, &trace);
    const char *text = "unknown error";
    PyObject *str = value ? P.PyObject_Str(value) : (type ? P.PyObject_Str(type) : NULL);
    if (str) text = P.PyUnicode_AsUTF8AndSize(str, NULL);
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
static void flush_log(Instance *c) {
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
static fmi2Status python_status(Instance *c, PyObject *result, const char *call, PyObject **extra) {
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
static fmi2Status invoke(Instance *c, int method, PyObject *args, PyObject **extra) {
    PyObject *result = P.PyObject_CallObject(c->methods[method], args);
    if (args) P.Py_DecRef(args);
    return python_status(c, result, METHOD_NAMES[method], extra);
}

/* A new tuple of the n items (each a new reference, consumed, NULL when its creation failed);
 * NULL, every item released and no exception pending, when one is NULL or memory is short. */
static PyObject *tuple_of(int n, PyObject *items[]) {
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
static fmi2Status invoke_with(Instance *c, int method, int n, PyObject *items[], PyObject **extra) {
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
static int count_fits(Instance *c, size_t nvr, const char *call) {
    if (nvr <= c->n_variables) return 1;
    char message[256];
    snprintf(message, sizeof message,
             "%s: nvr = %zu is more than the FMU's %zu variables: expected at most %zu values",
             call, nvr, c->n_variables, c->n_variables);
    queue_message(c, fmi2Error, "logStatusError", message);
    return 0;
}

/* With the GIL held: drop every kept plan (their slave is gone at fmi2Reset). */
static void drop_plans(Instance *c) {
    for (int kind = 0; kind < 2; kind++) {
        for (int i = 0; i < PLANS; i++) {
            Plan *p = &c->plans[kind][i];
            if (p->plan) P.Py_DecRef(p->plan);
            free(p->refs);
            memset(p, 0, sizeof *p);
        }
    }
}

/* With the GIL held: the kept plan for these references, made when new; NULL on failure. */
static PyObject *real_plan(Instance *c, int kind, const fmi2ValueReference vr[], size_t nvr) {
    for (int i = 0; i < PLANS; i++) {
        Plan *p = &c->plans[kind][i];
        if (p->plan && p->n == nvr && !memcmp(p->refs, vr, nvr * sizeof *vr)) return p->plan;
    }
    PyObject *items[] = {P.PyMemoryView_FromMemory((char *)vr, (Py_ssize_t)(nvr * sizeof *vr), PNCW_PYBUF_READ),
                         P.PyUnicode_FromString(kind ? "set" : "get")};
    PyObject *args = tuple_of(2, items);
    PyObject *plan = args ? P.PyObject_CallObject(c->methods[M_REAL_PLAN], args) : NULL;
    if (args) P.Py_DecRef(args);
    fmi2ValueReference *refs = malloc(nvr * sizeof *vr);
    if (!plan || !refs) {
        if (plan) P.Py_DecRef(plan);
        free(refs);
        return NULL;
    }
    memcpy(refs, vr, nvr * sizeof *vr);
    Plan *slot = &c->plans[kind][c->next_plan[kind]];
    c->next_plan[kind] = (c->next_plan[kind] + 1) % PLANS;
    if (slot->plan) P.Py_DecRef(slot->plan);
    free(slot->refs);
    *slot = (Plan){nvr, refs, plan};
    return plan;
}

/* fmi2GetReal / fmi2SetReal through their plan (kind 0 / 1). */
static fmi2Status real_values(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                              const fmi2Real *values, int kind, const char *call);

/* Queue an error message (printf-like) for the host, handed over when the call ends. */
static void log_later(Instance *c, const char *format, ...) {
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
static PyObject *text_list(Instance *c, const fmi2String texts[], size_t n,
                           const fmi2ValueReference vr[], const char *call, const char *what) {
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
            if (vr) snprintf(where, sizeof where, "for vr %u", (unsigned)vr[i]);
            else snprintf(where, sizeof where, "%zu", i);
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
static int copy_strings(Instance *c, PyObject *list, size_t n) {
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
static fmi2Status state_of_key(Instance *c, fmi2Status status, PyObject *key, fmi2FMUstate *state,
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

#define ENTER(component, call)                                                             \
    Instance *c = registered(component);                                                   \
    if (!c) return fmi2Error; /* not a live instance of this FMU: touch nothing */         \
    PyGILState_STATE gil;                                                                  \
    if (!gil_take(&gil)) {                                                                 \
        log_now(c, fmi2Fatal, "logStatusFatal", "%s: the Python interpreter is unusable%s%s", \
                call, why_python[0] ? ": " : "", why_python);                              \
        return fmi2Fatal;                                                                  \
    }

#define LEAVE(status)                                                                      \
    P.PyGILState_Release(gil);                                                             \
    flush_log(c);                                                                          \
    return status;

/* --- FMI 2.0: the common functions ---------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

/* fmuResourceLocation as a path: file:/, file:// and file:/// URIs, every %XX decoded. */
static char *resource_path(const char *uri) {
    if (!uri) return NULL;
    const char *path = uri;
    if (!strncmp(path, "file:", 5)) {
        path += 5;
        if (!strncmp(path, "//", 2)) {
            path += 2;
            if (!strncmp(path, "localhost/", 10)) path += 9;
            else if (*path != '/') return NULL; /* a remote host */
        }
    }
    char *out = malloc(strlen(path) + 1);
    if (!out) return NULL;
    size_t n = 0;
    for (const char *p = path; *p; p++) {
        unsigned int byte;
        if (p[0] == '%' && p[1] && p[2] && sscanf(p + 1, "%2x", &byte) == 1) {
            out[n++] = (char)byte;
            p += 2;
        } else {
            out[n++] = *p;
        }
    }
    while (n > 1 && out[n - 1] == '/') n--;
    out[n] = '\0';
    return out;
}

static PyObject *run_bootstrap(Instance *c, const char *resources) {
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/bootstrap.py", resources);
    FILE *file = fopen(path, "rb");
    if (!file) {
        queue_message(c, fmi2Error, "logStatusError", "resources/bootstrap.py is missing");
        return NULL;
    }
    fseek(file, 0, SEEK_END);
    long size = ftell(file);
    fseek(file, 0, SEEK_SET);
    char *source = size >= 0 ? malloc((size_t)size + 1) : NULL;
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

static void free_instance_memory(Instance *c) {
    for (int kind = 0; kind < 2; kind++)
        for (int i = 0; i < PLANS; i++) free(c->plans[kind][i].refs); /* NULL once dropped */
    for (size_t i = 0; i < c->n_strings; i++) free(c->strings[i]);
    free(c->strings);
    free(c->serialized);
    free(c->name);
    free(c);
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
    if (!instanceName || !*instanceName || !fmuGUID || fmuType != fmi2CoSimulation) {
        log_now(c, fmi2Error, "logStatusError",
                "fmi2Instantiate: %s", fmuType != fmi2CoSimulation
                    ? "this FMU supports co-simulation only (fmuType = fmi2CoSimulation)"
                    : "instanceName and fmuGUID must be given");
        free_instance_memory(c);
        return NULL;
    }
    char *resources = resource_path(fmuResourceLocation);
    if (!resources) {
        log_now(c, fmi2Error, "logStatusError",
                "fmi2Instantiate: fmuResourceLocation %s is not a local file URI",
                fmuResourceLocation ? fmuResourceLocation : "(null)");
        free_instance_memory(c);
        return NULL;
    }
    if (ensure_python(resources) != 1) {
        log_now(c, fmi2Fatal, "logStatusFatal", "fmi2Instantiate: %s", why_python);
        free(resources);
        free_instance_memory(c);
        return NULL;
    }
    PyGILState_STATE gil;
    if (!gil_take(&gil)) {
        log_now(c, fmi2Fatal, "logStatusFatal", "fmi2Instantiate: the Python interpreter is unusable");
        free(resources);
        free_instance_memory(c);
        return NULL;
    }
    PyObject *globals = run_bootstrap(c, resources);
    PyObject *instantiate = globals ? P.PyDict_GetItemString(globals, "instantiate") : NULL;
    if (instantiate) {
        PyObject *items[] = {
            P.PyUnicode_FromString(resources), P.PyUnicode_FromString(instanceName),
            P.PyUnicode_FromString(fmuGUID), P.PyUnicode_FromString(""),
            P.PyLong_FromLong(loggingOn), P.PyLong_FromLong(visible)};
        static const char *const what[] = {"fmuResourceLocation", "instanceName", "fmuGUID"};
        for (int i = 0; i < 3; i++) {
            if (!items[i]) {
                P.PyErr_Clear();
                char message[256];
                snprintf(message, sizeof message, "fmi2Instantiate: %s is not valid UTF-8", what[i]);
                queue_message(c, fmi2Error, "logStatusError", message);
            }
        }
        /* the model identifier: the binary's own file name */
        Dl_info self;
        if (dladdr((void *)fmi2Instantiate, &self) && self.dli_fname) {
            const char *base = strrchr(self.dli_fname, '/');
            char identifier[256];
            snprintf(identifier, sizeof identifier, "%s", base ? base + 1 : self.dli_fname);
            identifier[strcspn(identifier, ".")] = '\0';
            P.Py_DecRef(items[3]);
            items[3] = P.PyUnicode_FromString(identifier);
        }
        int converted = items[0] && items[1] && items[2];
        PyObject *args = tuple_of(6, items);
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
        if (pending) P.Py_DecRef(pending); /* instantiation chatter: nothing to report */
        else P.PyErr_Clear();
    }
    if (globals) P.Py_DecRef(globals);
    P.PyGILState_Release(gil);
    free(resources);
    flush_log(c);
    if (!c->adapter || !registry_add(c)) {
        if (c->adapter) log_now(c, fmi2Error, "logStatusError", "fmi2Instantiate: out of memory");
        free_instance_memory(c);
        return NULL;
    }
    return c;
}

void fmi2FreeInstance(fmi2Component component) {
    Instance *c = registered(component);
    if (!c || !registry_remove(c)) return; /* NULL, freed already or not ours: nothing */
    PyGILState_STATE gil;
    if (gil_take(&gil)) { /* an interpreter being finalised is left alone */
        PyObject *done = P.PyObject_CallObject(c->methods[M_FREE_INSTANCE], NULL); /* its states */
        if (done) P.Py_DecRef(done);
        P.PyErr_Clear();
        drop_plans(c);
        for (int m = 0; m < M_COUNT; m++) P.Py_DecRef(c->methods[m]);
        P.Py_DecRef(c->adapter);
        P.PyGILState_Release(gil);
    }
    flush_log(c);
    free_instance_memory(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean loggingOn,
                               size_t nCategories, const fmi2String categories[]) {
    ENTER(component, "fmi2SetDebugLogging")
    fmi2Status status = fmi2Error;
    if (nCategories > MAX_CATEGORIES) {
        log_later(c, "fmi2SetDebugLogging: nCategories = %zu, expected at most %d", nCategories,
                  MAX_CATEGORIES);
    } else if (nCategories > 0 && !categories) {
        log_later(c, "fmi2SetDebugLogging: categories is NULL for nCategories = %zu", nCategories);
    } else {
        PyObject *list = text_list(c, categories, nCategories, NULL, "fmi2SetDebugLogging",
                                   "category");
        if (list) {
            PyObject *items[] = {P.PyLong_FromLong(loggingOn), list};
            status = invoke_with(c, M_SET_DEBUG_LOGGING, 2, items, NULL);
        }
    }
    LEAVE(status)
}

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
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

fmi2Status fmi2Terminate(fmi2Component c) { return simple_call(c, M_TERMINATE, "fmi2Terminate"); }

fmi2Status fmi2Reset(fmi2Component component) {
    ENTER(component, "fmi2Reset")
    drop_plans(c);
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

/* fmi2Get/SetInteger and Boolean: the references and the host's buffer, writable for a get. */
static fmi2Status int_values(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                             const void *values, int method, int writable, const char *call) {
    ENTER(component, call)
    fmi2Status status = fmi2OK;
    if (missing_arrays(c, nvr, vr, values) || !count_fits(c, nvr, call)) {
        status = fmi2Error;
    } else if (nvr > 0) {
        int flags = writable ? PNCW_PYBUF_WRITE : PNCW_PYBUF_READ;
        PyObject *items[] = {view(vr, nvr * sizeof *vr, PNCW_PYBUF_READ),
                             view(values, nvr * sizeof(fmi2Integer), flags)};
        status = invoke_with(c, method, 2, items, NULL);
    }
    LEAVE(status)
}

static fmi2Status real_values(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                              const fmi2Real *values, int kind, const char *call) {
    ENTER(component, call)
    fmi2Status status = fmi2OK;
    if (missing_arrays(c, nvr, vr, values) || !count_fits(c, nvr, call)) {
        status = fmi2Error;
    } else if (nvr > 0) {
        PyObject *plan = real_plan(c, kind, vr, nvr);
        PyObject *buffer = plan ? view(values, nvr * sizeof *values, kind ? PNCW_PYBUF_READ : PNCW_PYBUF_WRITE) : NULL;
        PyObject *items[] = {buffer};
        PyObject *args = buffer ? tuple_of(1, items) : NULL;
        PyObject *result = args ? P.PyObject_CallObject(plan, args) : NULL;
        if (args) P.Py_DecRef(args);
        status = python_status(c, result, call, NULL);
    }
    LEAVE(status)
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    return real_values(c, vr, nvr, value, 0, "fmi2GetReal");
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    return int_values(c, vr, nvr, value, M_GET_INTEGER, 1, "fmi2GetInteger");
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    return int_values(c, vr, nvr, value, M_GET_BOOLEAN, 1, "fmi2GetBoolean");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    return real_values(c, vr, nvr, value, 1, "fmi2SetReal");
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
        PyObject *strings = status <= fmi2Warning ? P.PyObject_GetAttrString(c->adapter, "strings") : NULL;
        Py_ssize_t n = strings ? P.PyList_Size(strings) : -1;
        if (status <= fmi2Warning && (n != (Py_ssize_t)nvr || !copy_strings(c, strings, nvr))) {
            P.PyErr_Clear();
            queue_message(c, fmi2Error, "logStatusError",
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

fmi2Status fmi2DoStep(fmi2Component component, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    ENTER(component, "fmi2DoStep")
    PyObject *items[] = {P.PyFloat_FromDouble(currentCommunicationPoint),
                         P.PyFloat_FromDouble(communicationStepSize),
                         P.PyLong_FromLong(noSetFMUStatePriorToCurrentPoint)};
    fmi2Status status = invoke_with(c, M_DO_STEP, 3, items, NULL);
    LEAVE(status)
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

fmi2Status fmi2GetDirectionalDerivative(fmi2Component component, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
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
        queue_message(c, fmi2Error, "logStatusError", "fmi2SerializeFMUstate: the buffer is too small");
        status = fmi2Error;
    } else if (status <= fmi2Warning) {
        memcpy(serialized, c->serialized, c->serialized_size);
    }
    free(c->serialized);
    c->serialized = NULL;
    LEAVE(status)
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte serialized[], size_t size,
                                   fmi2FMUstate *state) {
    ENTER(component, "fmi2DeSerializeFMUstate")
    fmi2Status status = fmi2Error;
    if (!state || (!serialized && size)) {
        queue_message(c, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate: NULL argument");
    } else if (size > MAX_STATE_BYTES) {
        log_later(c, "fmi2DeSerializeFMUstate: size = %zu bytes, more than any state of this FMU "
                  "(at most %u)", size, MAX_STATE_BYTES);
    } else {
        PyObject *items[] = {P.PyBytes_FromStringAndSize(serialized ? serialized : "", (Py_ssize_t)size)};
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
