/* A bare FMI 2.0 co-simulation host: load the binary, instantiate, step on a CSV of inputs,
 * write the outputs, free. It knows nothing of Python; the tests run it with `env -i`, and as
 * root inside a mount namespace in which no Python installation can be found; cross-compiled
 * for win64, under wine (host_platform.h).
 *
 * usage: csv_host BINARY RESOURCES GUID IN.csv OUT.csv STEP STOP IN_VRS OUT_VRS [INT_VR=V ...]
 *   RESOURCES: the resource URI, or the resources folder's path (made into a URI here)
 *   IN_VRS, OUT_VRS: comma-separated value references (Real), the inputs in IN.csv's column
 *   order after time. At t_k the inputs of row k are set, the FMU steps to t_k+1 and the
 *   outputs are recorded at t_k+1 (as fmpy's simulate_fmu does); time is k*STEP.
 * Exit status: 0 success, 2 usage, 3 load, 4 instantiate, 5 an FMI call failed.
 */
#include "host_platform.h"

#include <stdarg.h>

#include "fmi2Functions.h"

#define MAX_VARS 64
#define MAX_ROWS 100000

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

static size_t parse_refs(const char *text, fmi2ValueReference refs[]) {
    size_t n = 0;
    char *copy = strdup(text), *save = NULL;
    for (char *item = strtok_r(copy, ",", &save); item && n < MAX_VARS; item = strtok_r(NULL, ",", &save))
        refs[n++] = (fmi2ValueReference)strtoul(item, NULL, 10);
    free(copy);
    return n;
}

#define LOAD(name)                                                                         \
    name##TYPE *name = (name##TYPE *)host_symbol(lib, #name);                              \
    if (!name) {                                                                           \
        fprintf(stderr, "missing %s\n", #name);                                           \
        return 3;                                                                          \
    }

#define CHECK(call)                                                                        \
    if ((call) > fmi2Warning) {                                                            \
        fprintf(stderr, "%s failed\n", #call);                                            \
        return 5;                                                                          \
    }

int main(int argc, char **argv) {
    host_arguments(&argc, &argv);
    if (argc < 10) {
        fprintf(stderr, "usage: %s BINARY RESOURCES GUID IN OUT STEP STOP IN_VRS OUT_VRS [VR=INT ...]\n", argv[0]);
        return 2;
    }
    void *lib = host_open(argv[1]);
    if (!lib) {
        fprintf(stderr, "cannot load %s: %s\n", argv[1], host_error());
        return 3;
    }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2GetReal) LOAD(fmi2SetInteger)
    LOAD(fmi2DoStep) LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)

    double step = atof(argv[6]), stop = atof(argv[7]);
    fmi2ValueReference in_refs[MAX_VARS], out_refs[MAX_VARS];
    size_t n_in = parse_refs(argv[8], in_refs), n_out = parse_refs(argv[9], out_refs);

    FILE *in = host_fopen(argv[4], "r");
    if (!in) return 2;
    static double rows[MAX_ROWS][MAX_VARS + 1];
    char line[8192];
    size_t n_rows = 0;
    if (!fgets(line, sizeof line, in)) return 2; /* header */
    while (n_rows < MAX_ROWS && fgets(line, sizeof line, in)) {
        char *save = NULL;
        size_t column = 0;
        for (char *cell = strtok_r(line, ",\n", &save); cell && column <= MAX_VARS; cell = strtok_r(NULL, ",\n", &save))
            rows[n_rows][column++] = strtod(cell, NULL);
        n_rows++;
    }
    fclose(in);

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("csv_host", fmi2CoSimulation, argv[3],
                                      host_resource_uri(argv[2]), &callbacks, fmi2False, fmi2False);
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

    FILE *out = host_fopen(argv[5], "wb"); /* the same bytes on every platform */
    double values[MAX_VARS];
    long n_steps = (long)(stop / step + 0.5);
    CHECK(fmi2GetReal(c, out_refs, n_out, values))
    for (long k = 0; k <= n_steps; k++) {
        fprintf(out, "%.17g", k * step);
        for (size_t j = 0; j < n_out; j++) fprintf(out, ",%.17g", values[j]);
        fprintf(out, "\n");
        if (k == n_steps) break;
        size_t row = (size_t)k < n_rows ? (size_t)k : n_rows - 1;
        CHECK(fmi2SetReal(c, in_refs, n_in, &rows[row][1]))
        CHECK(fmi2DoStep(c, k * step, step, fmi2True))
        CHECK(fmi2GetReal(c, out_refs, n_out, values))
    }
    fclose(out);
    CHECK(fmi2Terminate(c))
    fmi2FreeInstance(c);
    return 0;
}
