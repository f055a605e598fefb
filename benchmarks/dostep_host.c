/* The cost of one FMU's calls in a bare C host (no Python in the host: a native FMU starts
 * its bundled interpreter), for benchmarks/speed.py.
 *
 * usage: dostep_host BINARY URI GUID IN.csv STEP STOP IN_VRS OUT_VRS REPS [VR=INT ...]
 *   as tests/hosts/csv_host.c (inputs of row k set at t_k, a step to t_k+1, outputs read),
 *   REPS times, each on a fresh instance. Prints one line per repetition, the process's CPU
 *   time in microseconds per step: "all set doStep get": the three calls of a step, and each
 *   call's own (the CPU clock read around it, the cost of a read subtracted; CPU time, so
 *   that on a loaded machine other processes' time is not counted).
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

#define MAX_VARS 64
#define MAX_ROWS 100000

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env; (void)category;
    fprintf(stderr, "[%s %d] %s\n", name, (int)status, message);
}

static size_t parse_refs(const char *text, fmi2ValueReference refs[]) {
    size_t n = 0;
    char *copy = strdup(text), *save = NULL;
    for (char *item = strtok_r(copy, ",", &save); item && n < MAX_VARS;
         item = strtok_r(NULL, ",", &save))
        refs[n++] = (fmi2ValueReference)strtoul(item, NULL, 10);
    free(copy);
    return n;
}

static double now(clockid_t clock) {
    struct timespec ts;
    clock_gettime(clock, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static double rows[MAX_ROWS][MAX_VARS + 1];
static double clock_cost; /* seconds of CPU time one read of the CPU clock costs */

#define LOAD(name)                                                  \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);             \
    if (!name) { fprintf(stderr, "missing %s\n", #name); return 3; }
#define CHECK(call)                                                 \
    if ((call) > fmi2Warning) { fprintf(stderr, "%s failed\n", #call); return 5; }
#define TIMED(sum, call)                                            \
    do {                                                            \
        double a_ = now(CLOCK_PROCESS_CPUTIME_ID);                  \
        CHECK(call)                                                 \
        sum += now(CLOCK_PROCESS_CPUTIME_ID) - a_ - clock_cost;     \
    } while (0)

int main(int argc, char **argv) {
    if (argc < 10) {
        fprintf(stderr, "usage: %s BINARY URI GUID IN STEP STOP IN_VRS OUT_VRS REPS [VR=INT]\n",
                argv[0]);
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2GetReal) LOAD(fmi2SetInteger)
    LOAD(fmi2DoStep) LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)

    double step = atof(argv[5]), stop = atof(argv[6]);
    fmi2ValueReference in_refs[MAX_VARS], out_refs[MAX_VARS];
    size_t n_in = parse_refs(argv[7], in_refs), n_out = parse_refs(argv[8], out_refs);
    int reps = atoi(argv[9]);
    FILE *in = fopen(argv[4], "r");
    if (!in) return 2;
    char line[8192];
    size_t n_rows = 0;
    if (!fgets(line, sizeof line, in)) return 2; /* header */
    while (n_rows < MAX_ROWS && fgets(line, sizeof line, in)) {
        char *save = NULL;
        size_t column = 0;
        for (char *cell = strtok_r(line, ",\n", &save); cell && column <= MAX_VARS;
             cell = strtok_r(NULL, ",\n", &save))
            rows[n_rows][column++] = strtod(cell, NULL);
        n_rows++;
    }
    fclose(in);
    double t0 = now(CLOCK_PROCESS_CPUTIME_ID);
    for (int i = 0; i < 100000; i++) now(CLOCK_PROCESS_CPUTIME_ID);
    clock_cost = (now(CLOCK_PROCESS_CPUTIME_ID) - t0) / 100000;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    long n_steps = (long)(stop / step + 0.5);
    for (int rep = 0; rep < reps; rep++) {
        fmi2Component c = fmi2Instantiate("dostep_host", fmi2CoSimulation, argv[3], argv[2],
                                          &callbacks, fmi2False, fmi2False);
        if (!c) return 4;
        CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, stop))
        CHECK(fmi2EnterInitializationMode(c))
        for (int i = 10; i < argc; i++) {
            fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
            fmi2Integer value = atoi(strchr(argv[i], '=') + 1);
            CHECK(fmi2SetInteger(c, &vr, 1, &value))
        }
        CHECK(fmi2SetReal(c, in_refs, n_in, &rows[0][1]))
        CHECK(fmi2ExitInitializationMode(c))
        double values[MAX_VARS], t_set = 0, t_step = 0, t_get = 0;
        double all = now(CLOCK_PROCESS_CPUTIME_ID);
        for (long k = 0; k < n_steps; k++) {
            size_t row = (size_t)k < n_rows ? (size_t)k : n_rows - 1;
            TIMED(t_set, fmi2SetReal(c, in_refs, n_in, &rows[row][1]));
            TIMED(t_step, fmi2DoStep(c, k * step, step, fmi2True));
            TIMED(t_get, fmi2GetReal(c, out_refs, n_out, values));
        }
        all = now(CLOCK_PROCESS_CPUTIME_ID) - all - 6 * n_steps * clock_cost;
        printf("%.4f %.4f %.4f %.4f\n", all / n_steps * 1e6, t_set / n_steps * 1e6,
               t_step / n_steps * 1e6, t_get / n_steps * 1e6);
        fflush(stdout);
        CHECK(fmi2Terminate(c))
        fmi2FreeInstance(c);
    }
    return 0;
}
