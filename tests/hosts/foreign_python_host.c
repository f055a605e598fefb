/* A C host that carries its own CPython (as applications that embed Python for scripting
 * do) and runs FMUs beside it; tests/test_foreign_python_hosts.py runs it in a subprocess, so
 * that a crash is seen as a signal exit (after the frames on stderr).
 *
 * usage: foreign_python_host MODE LIBPYTHON PLAN
 *   MODE loaded:  dlopen(LIBPYTHON, RTLD_NOW | RTLD_GLOBAL), not started; run the FMUs; start
 *                 the host's Python (Py_Initialize through dlsym) and run a line in it; run
 *                 the FMUs again, the host's GIL held; run the line again
 *        linked:  the same with the host linked against libpython at build time (compiled
 *                 with -DLINKED_PYTHON; LIBPYTHON is not used)
 *        after:   the same, but LIBPYTHON (a bare soname, found through LD_LIBRARY_PATH) is
 *                 opened after the first round of FMUs
 *        started: load LIBPYTHON, Py_Initialize, release the GIL (PyEval_SaveThread), run
 *                 the FMUs, take the GIL back, run the line
 *        keyed:   no Python, LIBPYTHON is a COUNT: values kept in pthread keys, COUNT made
 *                 before the FMUs and one between two rounds of them
 *        threaded: no Python, LIBPYTHON is a COUNT of pthread keys (with a destructor) made
 *                 first; a thread of the host keeps values in them, runs the first round
 *                 and exits (its values destroyed by the host's libc); the main thread
 *                 runs the second round
 *   PLAN: one line per FMU, tab-separated:
 *         NAME BINARY URI GUID IN.csv OUT STEP STOP IN_VRS OUT_VRS [VR=INT ...]
 *         (IN_VRS, OUT_VRS comma-separated; the outputs of round r go to OUT-r.csv, the FMU
 *         stepped as csv_host.c does). Every FMU of a round is instantiated before the first
 *         is stepped.
 * Prints "key: value" lines: the host's libpython (path, link-map namespace, Py_IsInitialized
 * before the host started it), its sys.version, how many modules of the FMUs its interpreter
 * holds, what /proc/self/maps holds after each round (each libc.so.6 loaded: one per
 * namespace; each libpython), the pthread keys' values.
 * Exit status: 0 success, 2 usage, 3 load, 4 instantiate, 5 an FMI call failed, 6 Python.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <execinfo.h>
#include <link.h>
#include <pthread.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"

#define MAX_FMUS 8
#define MAX_VARS 64
#define MAX_FIELDS (10 + MAX_VARS)

/* ---- the host's own Python ------------------------------------------------------------ */

typedef struct {
    int (*is_initialized)(void);
    void (*initialize)(void);
    int (*run)(const char *);
    void *(*save_thread)(void);
    void (*restore_thread)(void *);
    int (*finalize)(void);
    int (*gil_check)(void);
} Python;

static Python py;

#ifdef LINKED_PYTHON
/* resolved by the dynamic linker at start, as in any host linked with -lpython3.X */
extern int Py_IsInitialized(void);
extern void Py_Initialize(void);
extern int PyRun_SimpleString(const char *);
extern void *PyEval_SaveThread(void);
extern void PyEval_RestoreThread(void *);
extern int Py_FinalizeEx(void);
extern int PyGILState_Check(void);

static int bind_python(const char *library) {
    (void)library;
    py = (Python){Py_IsInitialized, Py_Initialize, PyRun_SimpleString, PyEval_SaveThread,
                  PyEval_RestoreThread, Py_FinalizeEx, PyGILState_Check};
    return 0;
}
#else
#define BIND(field, name)                                                                  \
    *(void **)&py.field = dlsym(handle, name);                                             \
    if (!py.field) {                                                                       \
        fprintf(stderr, "the host's libpython has no %s\n", name);                        \
        return 3;                                                                          \
    }

static int bind_python(const char *library) {
    void *handle = dlopen(library, RTLD_NOW | RTLD_GLOBAL);
    if (!handle) {
        fprintf(stderr, "dlopen %s: %s\n", library, dlerror());
        return 3;
    }
    BIND(is_initialized, "Py_IsInitialized")
    BIND(initialize, "Py_Initialize")
    BIND(run, "PyRun_SimpleString")
    BIND(save_thread, "PyEval_SaveThread")
    BIND(restore_thread, "PyEval_RestoreThread")
    BIND(finalize, "Py_FinalizeEx")
    BIND(gil_check, "PyGILState_Check")
    return 0;
}
#endif

/* Which file and link-map namespace the host's Python functions come from. */
static void report_library(void) {
    Dl_info info;
    if (!dladdr(*(void **)&py.is_initialized, &info) || !info.dli_fname) {
        printf("host-library: unknown\n");
        return;
    }
    printf("host-library: %s\n", info.dli_fname);
    void *handle = dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD);
    Lmid_t lmid = -1;
    if (handle && dlinfo(handle, RTLD_DI_LMID, &lmid) == 0)
        printf("host-namespace: %ld\n", (long)lmid);
    printf("host-initialized-before-start: %d\n", py.is_initialized());
}

/* The line every host runs, and what its interpreter holds of the FMUs. */
static const char *LINE =
    "import sys, math, json\n"
    "print('host-python:', json.dumps(sys.version), flush=True)\n"
    "print('host-math:', math.sqrt(2.0), flush=True)\n"
    "fmu = sorted(n for n in sys.modules if n.startswith('pncw_cosim'))\n"
    "print('host-fmu-modules:', len(fmu), flush=True)\n";

static int run_line(void) {
    /* 1: the thread's PyGILState record is its own thread state (a pthread key of the host's) */
    printf("host-gil-check: %d\n", py.gil_check());
    fflush(stdout);
    return py.run(LINE) == 0 ? 0 : 6;
}

/* ---- the FMUs ----------------------------------------------------------------------------- */

typedef struct {
    char *field[MAX_FIELDS];
    int n_fields;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2Component c;
    double *rows;
    size_t n_rows, n_columns;
    fmi2ValueReference in[MAX_VARS], out[MAX_VARS];
    size_t n_in, n_out;
} Fmu;

enum { NAME, BINARY, URI, GUID, IN_CSV, OUT_CSV, STEP, STOP, IN_VRS, OUT_VRS, OPTIONS };

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s %d %s] ", name, (int)status, category);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static size_t parse_refs(const char *text, fmi2ValueReference refs[]) {
    size_t n = 0;
    char *copy = strdup(text), *save = NULL;
    for (char *item = strtok_r(copy, ",", &save); item && n < MAX_VARS; item = strtok_r(NULL, ",", &save))
        refs[n++] = (fmi2ValueReference)strtoul(item, NULL, 10);
    free(copy);
    return n;
}

static int read_inputs(Fmu *f) {
    FILE *in = fopen(f->field[IN_CSV], "r");
    char line[8192];
    if (!in || !fgets(line, sizeof line, in)) { /* the header */
        fprintf(stderr, "cannot read %s\n", f->field[IN_CSV]);
        return 2;
    }
    f->n_columns = f->n_in + 1;
    size_t capacity = 1024;
    f->rows = malloc(capacity * f->n_columns * sizeof(double));
    while (fgets(line, sizeof line, in)) {
        if (f->n_rows == capacity) f->rows = realloc(f->rows, (capacity *= 2) * f->n_columns * sizeof(double));
        char *save = NULL, *cell = strtok_r(line, ",\n", &save);
        for (size_t j = 0; j < f->n_columns; j++, cell = strtok_r(NULL, ",\n", &save))
            f->rows[f->n_rows * f->n_columns + j] = cell ? strtod(cell, NULL) : 0.0;
        f->n_rows++;
    }
    fclose(in);
    if (!f->n_rows) fprintf(stderr, "%s has no rows\n", f->field[IN_CSV]);
    return f->n_rows ? 0 : 2;
}

static int parse_plan_line(Fmu *f, char *line) {
    line[strcspn(line, "\n")] = '\0';
    for (char *rest = line; rest && f->n_fields < MAX_FIELDS;) /* an empty field is one too */
        f->field[f->n_fields++] = strdup(strsep(&rest, "\t"));
    if (f->n_fields < OPTIONS) {
        fprintf(stderr, "a plan line has %d fields, expected at least %d\n", f->n_fields, OPTIONS);
        return 2;
    }
    f->n_in = parse_refs(f->field[IN_VRS], f->in);
    f->n_out = parse_refs(f->field[OUT_VRS], f->out);
    return read_inputs(f);
}

#define LOAD(var, type, name)                                                              \
    type *var = (type *)dlsym(lib, name);                                                  \
    if (!var) {                                                                            \
        fprintf(stderr, "%s has no %s\n", f->field[BINARY], name);                        \
        return 3;                                                                          \
    }

#define CHECK(call)                                                                        \
    if ((call) > fmi2Warning) {                                                            \
        fprintf(stderr, "%s: %s failed\n", f->field[NAME], #call);                        \
        return 5;                                                                          \
    }

static int instantiate(Fmu *f) {
    void *lib = dlopen(f->field[BINARY], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 3;
    }
    LOAD(inst, fmi2InstantiateTYPE, "fmi2Instantiate")
    LOAD(setup, fmi2SetupExperimentTYPE, "fmi2SetupExperiment")
    LOAD(enter, fmi2EnterInitializationModeTYPE, "fmi2EnterInitializationMode")
    LOAD(exit_init, fmi2ExitInitializationModeTYPE, "fmi2ExitInitializationMode")
    LOAD(set_integer, fmi2SetIntegerTYPE, "fmi2SetInteger")
    *(void **)&f->set_real = dlsym(lib, "fmi2SetReal");
    *(void **)&f->get_real = dlsym(lib, "fmi2GetReal");
    *(void **)&f->do_step = dlsym(lib, "fmi2DoStep");
    *(void **)&f->terminate = dlsym(lib, "fmi2Terminate");
    *(void **)&f->free_instance = dlsym(lib, "fmi2FreeInstance");
    if (!f->set_real || !f->get_real || !f->do_step || !f->terminate || !f->free_instance) return 3;
    f->c = inst(f->field[NAME], fmi2CoSimulation, f->field[GUID], f->field[URI], &callbacks,
                fmi2False, fmi2False);
    if (!f->c) {
        fprintf(stderr, "%s: fmi2Instantiate returned NULL\n", f->field[NAME]);
        return 4;
    }
    CHECK(setup(f->c, fmi2False, 0.0, 0.0, fmi2True, atof(f->field[STOP])))
    CHECK(enter(f->c))
    for (int i = OPTIONS; i < f->n_fields; i++) {
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(f->field[i], NULL, 10);
        fmi2Integer value = atoi(strchr(f->field[i], '=') + 1);
        CHECK(set_integer(f->c, &vr, 1, &value))
    }
    CHECK(f->set_real(f->c, f->in, f->n_in, &f->rows[1]))
    CHECK(exit_init(f->c))
    return 0;
}

/* At t_k the inputs of row k are set, the FMU steps to t_k+1, the outputs are recorded. */
static int step_through(Fmu *f, int round) {
    char path[4096];
    snprintf(path, sizeof path, "%s-%d.csv", f->field[OUT_CSV], round);
    FILE *out = fopen(path, "w");
    if (!out) {
        fprintf(stderr, "cannot write %s\n", path);
        return 2;
    }
    double step = atof(f->field[STEP]), values[MAX_VARS];
    long n_steps = (long)(atof(f->field[STOP]) / step + 0.5);
    CHECK(f->get_real(f->c, f->out, f->n_out, values))
    for (long k = 0; k <= n_steps; k++) {
        fprintf(out, "%.17g", k * step);
        for (size_t j = 0; j < f->n_out; j++) fprintf(out, ",%.17g", values[j]);
        fprintf(out, "\n");
        if (k == n_steps) break;
        size_t row = (size_t)k < f->n_rows ? (size_t)k : f->n_rows - 1;
        CHECK(f->set_real(f->c, f->in, f->n_in, &f->rows[row * f->n_columns + 1]))
        CHECK(f->do_step(f->c, k * step, step, fmi2True))
        CHECK(f->get_real(f->c, f->out, f->n_out, values))
    }
    fclose(out);
    return 0;
}

/* What the FMUs loaded: each copy of libc (one per link-map namespace) and of libpython. */
static void report_maps(void) {
    FILE *maps = fopen("/proc/self/maps", "r");
    if (!maps) return;
    char line[4096];
    int libc = 0;
    while (fgets(line, sizeof line, maps)) {
        unsigned long offset;
        char path[4096] = "";
        if (sscanf(line, "%*s %*s %lx %*s %*s %4095[^\n]", &offset, path) < 1 || offset != 0) continue;
        const char *base = strrchr(path, '/') ? strrchr(path, '/') + 1 : path;
        if (strcmp(base, "libc.so.6") == 0) libc++;
        if (strstr(base, "libpython")) printf("maps-libpython: %s\n", path);
    }
    fclose(maps);
    printf("maps-libc: %d\n", libc);
}

/* One round: every FMU of the plan instantiated, then each stepped through its inputs, the
 * outputs written to OUT-<round>.csv, then all freed. */
static int run_fmus(const char *plan_path, int round) {
    Fmu *fmus = calloc(MAX_FMUS, sizeof(Fmu));
    int n = 0, status;
    FILE *plan = fopen(plan_path, "r");
    if (!plan) {
        fprintf(stderr, "cannot read %s\n", plan_path);
        return 2;
    }
    char line[16384];
    while (n < MAX_FMUS && fgets(line, sizeof line, plan))
        if ((status = parse_plan_line(&fmus[n++], line))) return status;
    fclose(plan);
    for (int i = 0; i < n; i++)
        if ((status = instantiate(&fmus[i]))) return status;
    for (int i = 0; i < n; i++)
        if ((status = step_through(&fmus[i], round))) return status;
    report_maps();
    for (int i = 0; i < n; i++) {
        Fmu *f = &fmus[i];
        CHECK(f->terminate(f->c))
        f->free_instance(f->c);
    }
    printf("fmus: %d\n", n);
    free(fmus); /* the rows and texts stay: the host ends soon */
    return 0;
}

/* A crash: the frames to stderr (for the test's transcript), then the signal's own end. */
static void on_crash(int sig) {
    static const char head[] = "foreign_python_host: crashed; frames:\n";
    void *frames[64];
    int n = backtrace(frames, 64);
    if (write(2, head, sizeof head - 1) > 0) backtrace_symbols_fd(frames, n, 2);
    signal(sig, SIG_DFL);
    raise(sig);
}

static void report_crashes(void) {
    void *frame;
    backtrace(&frame, 1); /* loads what backtrace needs now, not in the handler */
    const int signals[] = {SIGSEGV, SIGBUS, SIGABRT, SIGILL, SIGFPE};
    for (size_t i = 0; i < sizeof signals / sizeof *signals; i++) signal(signals[i], on_crash);
}

/* loaded, linked, after: the FMUs, the host's Python, then the FMUs again (the runtime's
 * choice of interpreter, made at the first FMU, is kept) with the host's GIL held. */
static int fmus_then_python(const char *library, const char *plan, int bind_first) {
    int status;
    if (bind_first && (status = bind_python(library))) return status;
    if ((status = run_fmus(plan, 1))) return status;
    if (!bind_first && (status = bind_python(library))) return status;
    report_library();
    py.initialize();
    if ((status = run_line()) || (status = run_fmus(plan, 2)) || (status = run_line())) return status;
    printf("host-finalize: %d\n", py.finalize());
    return 0;
}

/* started: the host's Python first, its GIL released while the FMUs run. */
static int python_then_fmus(const char *library, const char *plan) {
    int status;
    if ((status = bind_python(library))) return status;
    report_library();
    py.initialize();
    void *main_thread = py.save_thread();
    if ((status = run_fmus(plan, 1))) return status;
    py.restore_thread(main_thread);
    if ((status = run_line())) return status;
    printf("host-finalize: %d\n", py.finalize());
    return 0;
}

/* keyed: no Python; the host keeps values in pthread keys (as many libraries do): COUNT made
 * before the FMUs, one between two rounds of them: each keeps its own value, a new one
 * starts empty. */
#define MAX_KEYS 256

static int kept(const pthread_key_t keys[], void *const values[], int n) {
    int same = 0;
    for (int i = 0; i < n; i++) same += pthread_getspecific(keys[i]) == values[i];
    return same;
}

static int keys_beside_fmus(int count, const char *plan) {
    static char value[MAX_KEYS + 1];
    static pthread_key_t keys[MAX_KEYS + 1];
    static void *values[MAX_KEYS + 1];
    int status;
    if (count < 1 || count > MAX_KEYS) return 2;
    for (int i = 0; i <= count; i++) values[i] = &value[i];
    for (int i = 0; i < count; i++)
        if (pthread_key_create(&keys[i], NULL) || pthread_setspecific(keys[i], values[i])) return 2;
    if ((status = run_fmus(plan, 1))) return status;
    printf("host-keys-before: %d of %d kept\n", kept(keys, values, count), count);
    if (pthread_key_create(&keys[count], NULL)) return 2;
    printf("host-new-key: %s\n", pthread_getspecific(keys[count]) ? "holds a value" : "empty");
    if (pthread_setspecific(keys[count], values[count])) return 2;
    if ((status = run_fmus(plan, 2))) return status;
    printf("host-keys-after: %d of %d kept\n", kept(keys, values, count + 1), count + 1);
    return 0;
}

/* threaded: a host's thread that ran the FMUs ends while the host holds keys 32 and beyond
 * (second-level blocks of the thread's control block, freed by the libc that started it). */
static pthread_key_t thread_keys[MAX_KEYS];
static int thread_count, thread_kept, destroyed;
static const char *thread_plan;
static char thread_value[MAX_KEYS];

static void destroy(void *value) {
    if (value) __atomic_add_fetch(&destroyed, 1, __ATOMIC_RELAXED);
}

static void *fmus_in_a_thread(void *status) {
    static void *values[MAX_KEYS];
    for (int i = 0; i < thread_count; i++) {
        values[i] = &thread_value[i];
        if (pthread_setspecific(thread_keys[i], values[i])) {
            *(int *)status = 2;
            return NULL;
        }
    }
    *(int *)status = run_fmus(thread_plan, 1);
    thread_kept = kept(thread_keys, values, thread_count);
    return NULL;
}

static int keys_beside_a_thread(int count, const char *plan) {
    static char value[MAX_KEYS];
    static void *values[MAX_KEYS];
    int status = 0;
    if (count < 1 || count > MAX_KEYS) return 2;
    for (int i = 0; i < count; i++) {
        values[i] = &value[i];
        if (pthread_key_create(&thread_keys[i], destroy)) return 2;
        if (pthread_setspecific(thread_keys[i], values[i])) return 2;
    }
    thread_count = count, thread_plan = plan;
    pthread_t thread;
    if (pthread_create(&thread, NULL, fmus_in_a_thread, &status) || pthread_join(thread, NULL))
        return 2;
    if (status) return status;
    printf("thread-keys: %d of %d kept\n", thread_kept, count);
    printf("thread-values-destroyed: %d\n", destroyed);
    printf("host-keys-before: %d of %d kept\n", kept(thread_keys, values, count), count);
    if ((status = run_fmus(plan, 2))) return status;
    printf("host-keys-after: %d of %d kept\n", kept(thread_keys, values, count), count);
    return 0;
}

int main(int argc, char **argv) {
    if (argc != 4) {
        fprintf(stderr, "usage: %s loaded|linked|started|after|keyed|threaded LIBPYTHON PLAN\n",
                argv[0]);
        return 2;
    }
    const char *mode = argv[1], *library = argv[2], *plan = argv[3];
    setvbuf(stdout, NULL, _IOLBF, 0);
    report_crashes();
    if (strcmp(mode, "loaded") == 0 || strcmp(mode, "linked") == 0)
        return fmus_then_python(library, plan, 1);
    if (strcmp(mode, "after") == 0) return fmus_then_python(library, plan, 0);
    if (strcmp(mode, "started") == 0) return python_then_fmus(library, plan);
    if (strcmp(mode, "keyed") == 0) return keys_beside_fmus(atoi(library), plan);
    if (strcmp(mode, "threaded") == 0) return keys_beside_a_thread(atoi(library), plan);
    fprintf(stderr, "unknown mode %s\n", mode);
    return 2;
}
