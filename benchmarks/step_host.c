/* A bare FMI 2.0 host timing an FMU's per-step calls (benchmarks/fast_path.py).
 *
 * usage: step_host BINARY URI GUID IN.csv STEP IN_VRS OUT_VRS [VR=INT ...]
 *   Steps the FMU over IN.csv's rows (the inputs of row k set at t_k, then
 * doStep to t_k+1, then the outputs read, as tests/hosts/csv_host.c does) and
 * prints, per call, the median and the mean of its durations (monotonic clock)
 * in microseconds, and the process's CPU time per step of the whole loop. Exit
 * status: 0 success, 2 usage, 3 load, 4 instantiate, 5 an FMI call failed.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

#define MAX_VARS 64
#define MAX_ROWS 100000

static void logger(fmi2ComponentEnvironment env, fmi2String name,
                   fmi2Status status, fmi2String category, fmi2String message,
                   ...) {
  (void)env;
  fprintf(stderr, "[%s %d %s] %s\n", name, (int)status, category, message);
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
  struct timespec t;
  clock_gettime(clock, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

static int by_value(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static void report(const char *what, double durations[], size_t n) {
  double sum = 0;
  for (size_t i = 0; i < n; i++)
    sum += durations[i];
  qsort(durations, n, sizeof *durations, by_value);
  printf("%s_median_us: %.4f\n%s_mean_us: %.4f\n", what, durations[n / 2] * 1e6,
         what, sum / n * 1e6);
}

#define LOAD(name)                                                             \
  name##TYPE *name = (name##TYPE *)dlsym(lib, #name);                          \
  if (!name) {                                                                 \
    fprintf(stderr, "missing %s\n", #name);                                    \
    return 3;                                                                  \
  }

#define CHECK(call)                                                            \
  if ((call) > fmi2Warning) {                                                  \
    fprintf(stderr, "%s failed\n", #call);                                     \
    return 5;                                                                  \
  }

static double rows[MAX_ROWS][MAX_VARS + 1];
static double set_s[MAX_ROWS], step_s[MAX_ROWS], get_s[MAX_ROWS];

int main(int argc, char **argv) {
  if (argc < 8) {
    fprintf(stderr,
            "usage: %s BINARY URI GUID IN STEP IN_VRS OUT_VRS [VR=INT ...]\n",
            argv[0]);
    return 2;
  }
  void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
  if (!lib) {
    fprintf(stderr, "dlopen: %s\n", dlerror());
    return 3;
  }
  LOAD(fmi2Instantiate)
  LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
      LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2GetReal)
          LOAD(fmi2SetInteger) LOAD(fmi2DoStep) LOAD(fmi2Terminate)
              LOAD(fmi2FreeInstance)

                  double step = atof(argv[5]);
  fmi2ValueReference in_refs[MAX_VARS], out_refs[MAX_VARS];
  size_t n_in = parse_refs(argv[6], in_refs),
         n_out = parse_refs(argv[7], out_refs);
  FILE *in = fopen(argv[4], "r");
  if (!in)
    return 2;
  char line[8192];
  size_t n_rows = 0;
  if (!fgets(line, sizeof line, in))
    return 2; /* header */
  while (n_rows < MAX_ROWS && fgets(line, sizeof line, in)) {
    char *save = NULL;
    size_t column = 0;
    for (char *cell = strtok_r(line, ",\n", &save); cell && column <= MAX_VARS;
         cell = strtok_r(NULL, ",\n", &save))
      rows[n_rows][column++] = strtod(cell, NULL);
    n_rows++;
  }
  fclose(in);
  if (n_rows < 2)
    return 2;

  fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
  fmi2Component c = fmi2Instantiate("step_host", fmi2CoSimulation, argv[3],
                                    argv[2], &callbacks, fmi2False, fmi2False);
  if (!c)
    return 4;
  CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
  CHECK(fmi2EnterInitializationMode(c))
  for (int i = 8; i < argc; i++) {
    fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
    fmi2Integer value = atoi(strchr(argv[i], '=') + 1);
    CHECK(fmi2SetInteger(c, &vr, 1, &value))
  }
  CHECK(fmi2SetReal(c, in_refs, n_in, &rows[0][1]))
  CHECK(fmi2ExitInitializationMode(c))

  double values[MAX_VARS];
  size_t n = n_rows - 1;
  double cpu = now(CLOCK_PROCESS_CPUTIME_ID);
  for (size_t k = 0; k < n; k++) {
    double a = now(CLOCK_MONOTONIC);
    CHECK(fmi2SetReal(c, in_refs, n_in, &rows[k][1]))
    double b = now(CLOCK_MONOTONIC);
    CHECK(fmi2DoStep(c, k * step, step, fmi2True))
    double d = now(CLOCK_MONOTONIC);
    CHECK(fmi2GetReal(c, out_refs, n_out, values))
    double e = now(CLOCK_MONOTONIC);
    set_s[k] = b - a, step_s[k] = d - b, get_s[k] = e - d;
  }
  cpu = now(CLOCK_PROCESS_CPUTIME_ID) - cpu;
  printf("steps: %zu\ncpu_per_step_us: %.4f\n", n, cpu / n * 1e6);
  report("set", set_s, n);
  report("doStep", step_s, n);
  report("get", get_s, n);
  /* the same calls back to back, without a clock read around each */
  const long repeats = 100000;
  double a = now(CLOCK_PROCESS_CPUTIME_ID);
  for (long i = 0; i < repeats; i++)
    CHECK(fmi2GetReal(c, out_refs, n_out, values))
  double b = now(CLOCK_PROCESS_CPUTIME_ID);
  for (long i = 0; i < repeats; i++)
    CHECK(fmi2SetReal(c, in_refs, n_in, &rows[n - 1][1]))
  double d = now(CLOCK_PROCESS_CPUTIME_ID);
  printf("get_repeated_us: %.4f\nset_repeated_us: %.4f\n",
         (b - a) / repeats * 1e6, (d - b) / repeats * 1e6);
  CHECK(fmi2Terminate(c))
  fmi2FreeInstance(c);
  return 0;
}
