/* A bare FMI 3.0 co-simulation host: dlopen the binary, instantiate, step on a CSV of inputs,
 * write the outputs, free (csv_host.c's run through the FMI 3.0 functions). It knows nothing
 * of Python; the tests run it with `env -i`, and as root inside a mount namespace in which no
 * Python installation can be found.
 *
 * usage: fmi3_host BINARY RESOURCE_PATH TOKEN IN.csv OUT.csv STEP STOP IN_VRS OUT_VRS
 *        [VR=INT ...]
 *   IN_VRS, OUT_VRS: comma-separated value references (Float64), the inputs in IN.csv's
 *   column order after time. At t_k the inputs of row k are set, the FMU steps to t_k+1 and
 *   the outputs are recorded at t_k+1 (as fmpy's simulate_fmu does); time is k*STEP. Every
 *   doStep must answer lastSuccessfulTime = t_k + STEP and no event, termination or early
 *   return.
 * Exit status: 0 success, 2 usage, 3 load, 4 instantiate, 5 an FMI call failed.
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define MAX_VARS 64
#define MAX_ROWS 100000

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                        fmi3String message) {
    fprintf(stderr, "[%s %d %s] %s\n", (const char *)env, (int)status, category ? category : "-",
            message);
}

static size_t parse_refs(const char *text, fmi3ValueReference refs[]) {
    size_t n = 0;
    char *copy = strdup(text), *save = NULL;
    for (char *item = strtok_r(copy, ",", &save); item && n < MAX_VARS;
         item = strtok_r(NULL, ",", &save))
        refs[n++] = (fmi3ValueReference)strtoul(item, NULL, 10);
    free(copy);
    return n;
}

#define LOAD(name)                                      \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name); \
    if (!name) {                                        \
        fprintf(stderr, "missing %s\n", #name);         \
        return 3;                                       \
    }

#define CHECK(call)                            \
    if ((call) > fmi3Warning) {                \
        fprintf(stderr, "%s failed\n", #call); \
        return 5;                              \
    }

int main(int argc, char **argv) {
    if (argc < 10) {
        fprintf(stderr,
                "usage: %s BINARY PATH TOKEN IN OUT STEP STOP IN_VRS OUT_VRS "
                "[VR=INT]\n",
                argv[0]);
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 3;
    }
    LOAD(fmi3InstantiateCoSimulation)
    LOAD(fmi3EnterInitializationMode)
    LOAD(fmi3ExitInitializationMode)
    LOAD(fmi3SetFloat64) LOAD(fmi3GetFloat64) LOAD(fmi3SetInt32) LOAD(fmi3DoStep)
        LOAD(fmi3Terminate) LOAD(fmi3FreeInstance)

            double step = atof(argv[6]),
                   stop = atof(argv[7]);
    fmi3ValueReference in_refs[MAX_VARS], out_refs[MAX_VARS];
    size_t n_in = parse_refs(argv[8], in_refs), n_out = parse_refs(argv[9], out_refs);

    FILE *in = fopen(argv[4], "r");
    if (!in) return 2;
    static double rows[MAX_ROWS][MAX_VARS + 1];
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

    fmi3Instance c =
        fmi3InstantiateCoSimulation("fmi3_host", argv[3], argv[2], fmi3False, fmi3False, fmi3False,
                                    fmi3False, NULL, 0, "fmi3_host", log_message, NULL);
    if (!c) return 4;
    for (int i = 10; i < argc; i++) {
        fmi3ValueReference vr = (fmi3ValueReference)strtoul(argv[i], NULL, 10);
        fmi3Int32 value = atoi(strchr(argv[i], '=') + 1);
        CHECK(fmi3SetInt32(c, &vr, 1, &value, 1))
    }
    CHECK(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3True, stop))
    CHECK(fmi3SetFloat64(c, in_refs, n_in, &rows[0][1], n_in))
    CHECK(fmi3ExitInitializationMode(c))

    FILE *out = fopen(argv[5], "w");
    double values[MAX_VARS];
    long n_steps = (long)(stop / step + 0.5);
    CHECK(fmi3GetFloat64(c, out_refs, n_out, values, n_out))
    for (long k = 0; k <= n_steps; k++) {
        fprintf(out, "%.17g", k * step);
        for (size_t j = 0; j < n_out; j++) fprintf(out, ",%.17g", values[j]);
        fprintf(out, "\n");
        if (k == n_steps) break;
        size_t row = (size_t)k < n_rows ? (size_t)k : n_rows - 1;
        fmi3Boolean event = fmi3True, terminate = fmi3True, early = fmi3True;
        fmi3Float64 reached = -1.0;
        CHECK(fmi3SetFloat64(c, in_refs, n_in, &rows[row][1], n_in))
        CHECK(fmi3DoStep(c, k * step, step, fmi3True, &event, &terminate, &early, &reached))
        if (event || terminate || early || reached != k * step + step) {
            fprintf(stderr, "doStep at %.17g: event %d terminate %d early %d reached %.17g\n",
                    k * step, event, terminate, early, reached);
            return 5;
        }
        CHECK(fmi3GetFloat64(c, out_refs, n_out, values, n_out))
    }
    fclose(out);
    CHECK(fmi3Terminate(c))
    fmi3FreeInstance(c);
    return 0;
}
