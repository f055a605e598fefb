/* A C host that probes an FMU's FMI 3.0 error paths and calling sequence, run by
 * tests/test_fmi3_api.py in a subprocess so that a crash is seen. Each probe prints
 * "what: ok|FAILED" lines and exits 0 when the FMU answered every call as expected.
 *
 * usage: fmi3_probe_host PROBE BINARY RESOURCE_PATH TOKEN [ARGS ...]
 *   unknown-refs | alive-at-exit | refused
 *   wrong-state  VR_OUT VR_IN VR_PARAMETER
 *   discard      VR_OUT              (a step beyond the FMU's bounded work)
 *   values       VR_OUT VR_IN VR_INT32 VR_BOOLEAN IN_SATURATING VR_TIME
 *   states       VR_OUT BINARY2 RESOURCE_PATH2 TOKEN2
 */
#include <dlfcn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

typedef struct {
#define FUNCTIONS(X)                                                                            \
    X(fmi3GetVersion)                                                                           \
    X(fmi3SetDebugLogging)                                                                      \
    X(fmi3InstantiateCoSimulation)                                                              \
    X(fmi3InstantiateModelExchange)                                                             \
    X(fmi3InstantiateScheduledExecution)                                                        \
    X(fmi3FreeInstance)                                                                         \
    X(fmi3EnterInitializationMode) X(fmi3ExitInitializationMode) X(fmi3EnterEventMode)          \
        X(fmi3EnterStepMode) X(fmi3UpdateDiscreteStates) X(fmi3EvaluateDiscreteStates)          \
            X(fmi3EnterConfigurationMode) X(fmi3Terminate) X(fmi3Reset) X(fmi3GetFloat64)       \
                X(fmi3SetFloat64) X(fmi3GetInt32) X(fmi3SetInt32) X(fmi3GetBoolean)             \
                    X(fmi3SetBoolean) X(fmi3GetString) X(fmi3GetInt64) X(fmi3SetInt64)          \
                        X(fmi3GetFloat32) X(fmi3SetInt8) X(fmi3GetUInt64) X(fmi3GetBinary)      \
                            X(fmi3SetClock) X(fmi3DoStep) X(fmi3GetFMUState) X(fmi3SetFMUState) \
                                X(fmi3FreeFMUState) X(fmi3SerializedFMUStateSize)               \
                                    X(fmi3SerializeFMUState) X(fmi3DeserializeFMUState)         \
                                        X(fmi3GetDirectionalDerivative)                         \
                                            X(fmi3GetOutputDerivatives)                         \
                                                X(fmi3GetNumberOfVariableDependencies)          \
                                                    X(fmi3GetNumberOfContinuousStates)          \
                                                        X(fmi3SetTime)                          \
                                                            X(fmi3ActivateModelPartition)
#define FIELD(name) name##TYPE *name;
    FUNCTIONS(FIELD)
    const char *path, *token;
} Fmu;

static int failures = 0;

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                        fmi3String message) {
    (void)env;
    fprintf(stderr, "  log [%d %s] %s\n", (int)status, category ? category : "-", message);
}

static void expect(const char *what, int ok) {
    printf("%s: %s\n", what, ok ? "ok" : "FAILED");
    if (!ok) failures++;
}

static int load(Fmu *f, const char *binary, const char *path, const char *token) {
    void *lib = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return -1;
    }
#define GET(name)                                       \
    if (!(f->name = (name##TYPE *)dlsym(lib, #name))) { \
        fprintf(stderr, "missing %s\n", #name);         \
        return -1;                                      \
    }
    FUNCTIONS(GET)
    f->path = path;
    f->token = token;
    return 0;
}

static fmi3Instance instantiate(Fmu *f, const char *name) {
    return f->fmi3InstantiateCoSimulation(name, f->token, f->path, fmi3False, fmi3True, fmi3False,
                                          fmi3False, NULL, 0, NULL, log_message, NULL);
}

static fmi3Instance start(Fmu *f, const char *name) {
    fmi3Instance c = instantiate(f, name);
    if (c &&
        (f->fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) > fmi3Warning ||
         f->fmi3ExitInitializationMode(c) > fmi3Warning)) {
        f->fmi3FreeInstance(c);
        return NULL;
    }
    return c;
}

/* doStep from t with step h: its status, and whether the out-arguments say
 * "reached" */
static fmi3Status step(Fmu *f, fmi3Instance c, double t, double h, double *reached) {
    fmi3Boolean event = fmi3True, terminate = fmi3True, early = fmi3True;
    fmi3Float64 last = -1.0;
    fmi3Status status = f->fmi3DoStep(c, t, h, fmi3True, &event, &terminate, &early, &last);
    if (event || terminate || early) last = -2.0; /* never: no event mode, no early return */
    if (reached) *reached = last;
    return status;
}

static double run_steps(Fmu *f, fmi3Instance c, fmi3ValueReference out, double t0, int n) {
    double value = 0.0, reached;
    for (int k = 0; k < n; k++) {
        double t = t0 + k * 1e-3;
        if (step(f, c, t, 1e-3, &reached) != fmi3OK || reached != t + 1e-3) return -1e300;
        f->fmi3GetFloat64(c, &out, 1, &value, 1);
    }
    return value;
}

static fmi3ValueReference ref(char **argv, int argc, int i) {
    return i < argc ? (fmi3ValueReference)strtoul(argv[i], NULL, 10) : 0;
}

static void probe_unknown_refs(Fmu *f) {
    fmi3Instance c = start(f, "unknown-refs");
    expect("instantiated", c != NULL);
    fmi3ValueReference bad = 999999;
    double value = 0.0;
    expect("first unknown reference -> fmi3Error",
           f->fmi3GetFloat64(c, &bad, 1, &value, 1) == fmi3Error);
    expect("second unknown reference -> fmi3Error",
           f->fmi3GetFloat64(c, &bad, 1, &value, 1) == fmi3Error);
    expect("unknown input reference -> fmi3Error",
           f->fmi3SetFloat64(c, &bad, 1, &value, 1) == fmi3Error);
    expect("then doStep -> fmi3OK", step(f, c, 0.0, 1e-3, NULL) == fmi3OK);
    expect("garbage instance -> fmi3Error",
           step(f, (fmi3Instance)(uintptr_t)0xdeadbeef, 0.0, 1e-3, NULL) == fmi3Error);
    expect("NULL instance -> fmi3Error", step(f, NULL, 0.0, 1e-3, NULL) == fmi3Error);
    f->fmi3FreeInstance(c);
    expect("a freed instance -> fmi3Error", step(f, c, 1e-3, 1e-3, NULL) == fmi3Error);
    expect("a freed instance's getter -> fmi3Error",
           f->fmi3GetFloat64(c, &bad, 1, &value, 1) == fmi3Error);
    f->fmi3FreeInstance(c); /* freed twice: nothing */
    f->fmi3FreeInstance(NULL);
}

static void probe_wrong_state(Fmu *f, fmi3ValueReference out, fmi3ValueReference in,
                              fmi3ValueReference parameter) {
    fmi3Instance c = instantiate(f, "wrong-state");
    expect("instantiated", c != NULL);
    double value = 0.0, reached = 0.0;
    expect("doStep before initialization -> fmi3Error", step(f, c, 0.0, 1e-3, NULL) == fmi3Error);
    expect("exit before enter -> fmi3Error", f->fmi3ExitInitializationMode(c) == fmi3Error);
    expect("fmi3EnterStepMode -> fmi3Error", f->fmi3EnterStepMode(c) == fmi3Error);
    expect("fmi3EnterEventMode -> fmi3Error", f->fmi3EnterEventMode(c) == fmi3Error);
    fmi3Boolean b[5];
    fmi3Float64 next;
    expect("fmi3UpdateDiscreteStates -> fmi3Error",
           f->fmi3UpdateDiscreteStates(c, &b[0], &b[1], &b[2], &b[3], &b[4], &next) == fmi3Error);
    expect("fmi3EvaluateDiscreteStates -> fmi3Error",
           f->fmi3EvaluateDiscreteStates(c) == fmi3Error);
    expect("fmi3EnterConfigurationMode -> fmi3Error",
           f->fmi3EnterConfigurationMode(c) == fmi3Error);
    expect("a start time < 0 -> fmi3Error",
           f->fmi3EnterInitializationMode(c, fmi3False, 0.0, -1.0, fmi3False, 0.0) == fmi3Error);
    expect("enter initialization",
           f->fmi3EnterInitializationMode(c, fmi3True, 1e-6, 0.0, fmi3True, 1.0) == fmi3OK);
    expect("enter twice -> fmi3Error",
           f->fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3Error);
    expect("doStep in initialization -> fmi3Error", step(f, c, 0.0, 1e-3, NULL) == fmi3Error);
    expect("exit initialization", f->fmi3ExitInitializationMode(c) == fmi3OK);
    expect("fmi3EnterStepMode in step mode -> fmi3Error", f->fmi3EnterStepMode(c) == fmi3Error);
    f->fmi3GetFloat64(c, &parameter, 1, &value, 1);
    expect("a parameter set in step mode -> fmi3Error",
           f->fmi3SetFloat64(c, &parameter, 1, &value, 1) == fmi3Error);
    double input = 0.0;
    f->fmi3GetFloat64(c, &in, 1, &input, 1);
    expect("an input set in step mode", f->fmi3SetFloat64(c, &in, 1, &input, 1) == fmi3OK);
    expect("doStep", step(f, c, 0.0, 1e-3, &reached) == fmi3OK && reached == 1e-3);
    expect("doStep at a time that is not the FMU's -> fmi3Error",
           step(f, c, 0.5, 1e-3, &reached) == fmi3Error);
    expect("doStep after the error, at the FMU's time -> fmi3OK",
           step(f, c, 1e-3, 1e-3, &reached) == fmi3OK && reached == 2e-3);
    expect("doStep with a NULL out-argument -> fmi3Error",
           f->fmi3DoStep(c, 2e-3, 1e-3, fmi3True, NULL, NULL, NULL, NULL) == fmi3Error);
    expect("terminate", f->fmi3Terminate(c) == fmi3OK);
    expect("doStep after terminate -> fmi3Error", step(f, c, 2e-3, 1e-3, NULL) == fmi3Error);
    expect("terminate twice -> fmi3Error", f->fmi3Terminate(c) == fmi3Error);
    expect("reset", f->fmi3Reset(c) == fmi3OK);
    expect("a parameter set after reset", f->fmi3SetFloat64(c, &parameter, 1, &value, 1) == fmi3OK);
    expect("a new run after reset",
           f->fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK &&
               f->fmi3ExitInitializationMode(c) == fmi3OK);
    expect("it steps from time 0", run_steps(f, c, out, 0.0, 3) > -1e300);
    f->fmi3FreeInstance(c);
}

static void probe_discard(Fmu *f, fmi3ValueReference out) {
    fmi3Instance c = start(f, "discard");
    expect("instantiated", c != NULL);
    double before = run_steps(f, c, out, 0.0, 5), value = 0.0, reached = 0.0;
    expect("five steps", before > -1e300);
    expect("a step beyond the bounded work -> fmi3Discard",
           step(f, c, 5e-3, 1e3, &reached) == fmi3Discard);
    expect("lastSuccessfulTime is the time the FMU stayed at", reached == 5e-3);
    f->fmi3GetFloat64(c, &out, 1, &value, 1);
    expect("the outputs are those before the step", value == before);
    expect("the next step runs", step(f, c, 5e-3, 1e-3, &reached) == fmi3OK && reached == 6e-3);
    f->fmi3FreeInstance(c);
}

static void probe_values(Fmu *f, fmi3ValueReference out, fmi3ValueReference in,
                         fmi3ValueReference int32, fmi3ValueReference boolean, double saturating,
                         fmi3ValueReference time) {
    fmi3Instance c = instantiate(f, "values");
    expect("instantiated", c != NULL);
    fmi3ValueReference two[2] = {out, out};
    double reals[2] = {0.0, 0.0};
    fmi3Int32 integer = -1;
    expect("fmi3GetVersion is 3.0", !strcmp(f->fmi3GetVersion(), "3.0"));
    expect("nValues > nValueReferences -> fmi3Error",
           f->fmi3GetFloat64(c, two, 1, reals, 2) == fmi3Error);
    expect("nValues < nValueReferences -> fmi3Error",
           f->fmi3SetFloat64(c, &in, 1, reals, 0) == fmi3Error);
    expect("Int32 nValues mismatch -> fmi3Error",
           f->fmi3GetInt32(c, &int32, 1, &integer, 2) == fmi3Error);
    fmi3Boolean flags[2] = {fmi3False, fmi3False};
    expect("Boolean nValues mismatch -> fmi3Error",
           f->fmi3SetBoolean(c, &boolean, 1, flags, 2) == fmi3Error);
    fmi3String text = NULL;
    expect("String nValues mismatch -> fmi3Error",
           f->fmi3GetString(c, &out, 1, &text, 0) == fmi3Error);
    size_t huge = (size_t)1 << 62;
    expect("nValueReferences = 2^62 -> fmi3Error before any array is read",
           f->fmi3GetFloat64(c, two, huge, reals, huge) == fmi3Error &&
               f->fmi3SetBoolean(c, &boolean, huge, flags, huge) == fmi3Error);
    expect("two Float64 values", f->fmi3GetFloat64(c, two, 2, reals, 2) == fmi3OK);
    expect("Int32 value", f->fmi3GetInt32(c, &int32, 1, &integer, 1) == fmi3OK && integer >= 0);
    fmi3Int64 wide_integer = -1, beyond = (fmi3Int64)1 << 40;
    expect("the Int32 as an Int64 (Enumerations)",
           f->fmi3GetInt64(c, &int32, 1, &wide_integer, 1) == fmi3OK && wide_integer == integer);
    expect("an Int64 beyond 32 bits -> fmi3Error",
           f->fmi3SetInt64(c, &int32, 1, &beyond, 1) == fmi3Error);
    expect("an Int64 within them", f->fmi3SetInt64(c, &int32, 1, &wide_integer, 1) == fmi3OK);
    expect("a Float64 read as a String -> fmi3Error",
           f->fmi3GetString(c, &out, 1, &text, 1) == fmi3Error);
    float single = 0.0f;
    int8_t small = 0;
    uint64_t wide = 0;
    size_t size = 0;
    fmi3Binary binary = NULL;
    fmi3Clock clock = fmi3ClockInactive;
    expect("Float32 -> fmi3Error", f->fmi3GetFloat32(c, &out, 1, &single, 1) == fmi3Error);
    expect("Int8 -> fmi3Error", f->fmi3SetInt8(c, &in, 1, &small, 1) == fmi3Error);
    expect("UInt64 -> fmi3Error", f->fmi3GetUInt64(c, &out, 1, &wide, 1) == fmi3Error);
    expect("Binary -> fmi3Error", f->fmi3GetBinary(c, &out, 1, &size, &binary, 1) == fmi3Error);
    expect("Clock -> fmi3Error", f->fmi3SetClock(c, &in, 1, &clock) == fmi3Error);
    expect("no Float32 asked -> fmi3OK", f->fmi3GetFloat32(c, NULL, 0, NULL, 0) == fmi3OK);
    fmi3Float64 sensitivity = 0.0, seed = 1.0;
    fmi3Int32 order = 1;
    size_t count = 0;
    expect("directional derivative -> fmi3Error",
           f->fmi3GetDirectionalDerivative(c, &out, 1, &in, 1, &seed, 1, &sensitivity, 1) ==
               fmi3Error);
    expect("output derivatives -> fmi3Error",
           f->fmi3GetOutputDerivatives(c, &out, 1, &order, &sensitivity, 1) == fmi3Error);
    expect("variable dependencies -> fmi3Error",
           f->fmi3GetNumberOfVariableDependencies(c, out, &count) == fmi3Error);
    expect("continuous states (Model Exchange) -> fmi3Error",
           f->fmi3GetNumberOfContinuousStates(c, &count) == fmi3Error);
    expect("fmi3SetTime (Model Exchange) -> fmi3Error", f->fmi3SetTime(c, 0.0) == fmi3Error);
    expect("fmi3ActivateModelPartition (Scheduled Execution) -> fmi3Error",
           f->fmi3ActivateModelPartition(c, 0, 0.0) == fmi3Error);
    const char *unknown[] = {"noSuchCategory"};
    expect("an unknown log category -> fmi3Error",
           f->fmi3SetDebugLogging(c, fmi3True, 1, unknown) == fmi3Error);
    expect("debug logging on", f->fmi3SetDebugLogging(c, fmi3True, 0, NULL) == fmi3OK);
    expect("initialized",
           f->fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK &&
               f->fmi3ExitInitializationMode(c) == fmi3OK);
    expect("a saturating input", f->fmi3SetFloat64(c, &in, 1, &saturating, 1) == fmi3OK);
    double at[2] = {-1.0, -1.0};
    fmi3ValueReference with_time[2] = {out, time};
    expect("time is the start time", f->fmi3GetFloat64(c, &time, 1, at, 1) == fmi3OK && at[0] == 0);
    expect("a step", step(f, c, 0.0, 1e-3, NULL) == fmi3OK);
    expect("time and an output",
           f->fmi3GetFloat64(c, with_time, 2, at, 2) == fmi3OK && at[1] == 1e-3 &&
               f->fmi3GetFloat64(c, &out, 1, reals, 1) == fmi3OK && reals[0] == at[0]);
    expect("time set -> fmi3Error", f->fmi3SetFloat64(c, &time, 1, at, 1) == fmi3Error);
    unsigned char bytes[2] = {0x55, 0x55};
    expect("Boolean value", f->fmi3GetBoolean(c, &boolean, 1, (fmi3Boolean *)bytes, 1) == fmi3OK);
    expect("a true Boolean is the byte 1, the next byte untouched",
           bytes[0] == 1 && bytes[1] == 0x55);
    fmi3Boolean yes = fmi3True;
    expect("an output Boolean set -> fmi3Error",
           f->fmi3SetBoolean(c, &boolean, 1, &yes, 1) == fmi3Error);
    f->fmi3FreeInstance(c);
}

static void probe_refused(Fmu *f) {
    fmi3ValueReference none = 0;
    expect("Model Exchange -> NULL",
           !f->fmi3InstantiateModelExchange("me", f->token, f->path, fmi3False, fmi3True, NULL,
                                            log_message));
    expect("Scheduled Execution -> NULL",
           !f->fmi3InstantiateScheduledExecution("se", f->token, f->path, fmi3False, fmi3True, NULL,
                                                 log_message, NULL, NULL, NULL));
    expect("eventModeUsed -> NULL",
           !f->fmi3InstantiateCoSimulation("events", f->token, f->path, fmi3False, fmi3True,
                                           fmi3True, fmi3False, NULL, 0, NULL, log_message, NULL));
    expect("required intermediate variables -> NULL",
           !f->fmi3InstantiateCoSimulation("intermediate", f->token, f->path, fmi3False, fmi3True,
                                           fmi3False, fmi3False, &none, 1, NULL, log_message,
                                           NULL));
    expect("resourcePath NULL -> NULL",
           !f->fmi3InstantiateCoSimulation("no-path", f->token, NULL, fmi3False, fmi3True,
                                           fmi3False, fmi3False, NULL, 0, NULL, log_message, NULL));
    expect("a relative resourcePath -> NULL",
           !f->fmi3InstantiateCoSimulation("relative", f->token, "resources/", fmi3False, fmi3True,
                                           fmi3False, fmi3False, NULL, 0, NULL, log_message, NULL));
    expect("another FMU's token -> NULL",
           !f->fmi3InstantiateCoSimulation("token", "{00000000-0000-0000-0000-000000000000}",
                                           f->path, fmi3False, fmi3True, fmi3False, fmi3False, NULL,
                                           0, NULL, log_message, NULL));
    expect("no instance name -> NULL",
           !f->fmi3InstantiateCoSimulation(NULL, f->token, f->path, fmi3False, fmi3True, fmi3False,
                                           fmi3False, NULL, 0, NULL, log_message, NULL));
    fmi3Instance c =
        f->fmi3InstantiateCoSimulation("early", f->token, f->path, fmi3False, fmi3False, fmi3False,
                                       fmi3True, NULL, 0, NULL, NULL, NULL);
    expect("earlyReturnAllowed and no logMessage: accepted", c != NULL);
    expect("and it runs",
           c && f->fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK &&
               f->fmi3ExitInitializationMode(c) == fmi3OK && step(f, c, 0.0, 1e-3, NULL) == fmi3OK);
    expect("its errors are quiet", c && step(f, c, 5.0, 1e-3, NULL) == fmi3Error);
    f->fmi3FreeInstance(c);
}

static void probe_states(Fmu *f, fmi3ValueReference out, Fmu *other_fmu) {
    fmi3Instance c = start(f, "states");
    fmi3FMUState state = NULL, copy = NULL, foreign = NULL;
    expect("get state", f->fmi3GetFMUState(c, &state) == fmi3OK && state != NULL);
    double before = run_steps(f, c, out, 0.0, 5);
    size_t size = 0;
    expect("state size", f->fmi3SerializedFMUStateSize(c, state, &size) == fmi3OK && size > 0);
    fmi3Byte *bytes = malloc(size);
    expect("serialize", f->fmi3SerializeFMUState(c, state, bytes, size) == fmi3OK);
    expect("a too small buffer -> fmi3Error",
           f->fmi3SerializeFMUState(c, state, bytes, size / 2) == fmi3Error);
    expect("deserialize", f->fmi3DeserializeFMUState(c, bytes, size, &copy) == fmi3OK && copy);
    fmi3FMUState bad = NULL;
    expect("truncated bytes -> fmi3Error",
           f->fmi3DeserializeFMUState(c, bytes, size / 2, &bad) == fmi3Error);
    memset(bytes + size / 3, 'x', size / 3);
    expect("damaged bytes -> fmi3Error",
           f->fmi3DeserializeFMUState(c, bytes, size, &bad) == fmi3Error);
    expect("garbage bytes -> fmi3Error",
           f->fmi3DeserializeFMUState(c, (const fmi3Byte *)"\xff\xfe\x00garbage", 10, &bad) ==
               fmi3Error);
    expect("garbage state pointer -> fmi3Error",
           f->fmi3SetFMUState(c, (fmi3FMUState)(uintptr_t)0xdeadbeef) == fmi3Error);
    fmi3Instance other = start(other_fmu, "other");
    expect("the other FMU's state", other && other_fmu->fmi3GetFMUState(other, &foreign) == fmi3OK);
    expect("a foreign state -> fmi3Error", f->fmi3SetFMUState(c, foreign) == fmi3Error);
    other_fmu->fmi3FreeFMUState(other, &foreign);
    other_fmu->fmi3FreeInstance(other);
    expect("set a valid state after the errors", f->fmi3SetFMUState(c, state) == fmi3OK);
    expect("the restored run repeats exactly", run_steps(f, c, out, 0.0, 5) == before);
    expect("the deserialized state repeats it too",
           f->fmi3SetFMUState(c, copy) == fmi3OK && run_steps(f, c, out, 0.0, 5) == before);
    expect("reset after the errors", f->fmi3Reset(c) == fmi3OK);
    expect("free state", f->fmi3FreeFMUState(c, &state) == fmi3OK && state == NULL);
    expect("free a NULL state", f->fmi3FreeFMUState(c, &state) == fmi3OK);
    expect("a freed state -> fmi3Error",
           f->fmi3SetFMUState(c, (fmi3FMUState)(uintptr_t)1) == fmi3Error);
    free(bytes);
    f->fmi3FreeInstance(c); /* frees copy with it */
}

int main(int argc, char **argv) {
    if (argc < 5) return 2;
    const char *probe = argv[1];
    Fmu f;
    if (load(&f, argv[2], argv[3], argv[4]) != 0) return 3;
    if (!strcmp(probe, "unknown-refs")) {
        probe_unknown_refs(&f);
    } else if (!strcmp(probe, "alive-at-exit")) {
        fmi3Instance a = start(&f, "alive-a"), b = start(&f, "alive-b");
        expect("two instances", a && b);
        expect("both step", a && b && step(&f, a, 0.0, 1e-3, NULL) == fmi3OK &&
                                step(&f, b, 0.0, 1e-3, NULL) == fmi3OK);
        /* exit with both alive: the process must end cleanly */
    } else if (!strcmp(probe, "refused")) {
        probe_refused(&f);
    } else if (!strcmp(probe, "wrong-state") && argc > 7) {
        probe_wrong_state(&f, ref(argv, argc, 5), ref(argv, argc, 6), ref(argv, argc, 7));
    } else if (!strcmp(probe, "discard") && argc > 5) {
        probe_discard(&f, ref(argv, argc, 5));
    } else if (!strcmp(probe, "values") && argc > 10) {
        probe_values(&f, ref(argv, argc, 5), ref(argv, argc, 6), ref(argv, argc, 7),
                     ref(argv, argc, 8), atof(argv[9]), ref(argv, argc, 10));
    } else if (!strcmp(probe, "states") && argc > 8) {
        Fmu g;
        if (load(&g, argv[6], argv[7], argv[8]) != 0) return 3;
        probe_states(&f, ref(argv, argc, 5), &g);
    } else {
        return 2;
    }
    return failures ? 1 : 0;
}
