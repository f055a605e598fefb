/* A C host that calls an FMU's FMI 2.0 functions in random order with random arguments, run
 * by tests/test_fmi_fuzz.py in a subprocess (a crash is a signal, a hang a timeout). It checks
 * that every answer is a status, never fmi2Fatal, and that every fmi2OK or fmi2Warning from a
 * getter gives values within the variable's declared range (finite Reals, Booleans 0 or 1,
 * non-NULL strings) and an unknown reference is never answered fmi2OK.
 *
 * usage: fuzz_host fuzz BINARY URI GUID SPEC SEED SEQUENCES CALLS
 *        fuzz_host bitflips BINARY URI GUID SPEC
 *        fuzz_host conversions BINARY URI GUID SPEC STRING_VR
 *   SPEC: one variable a line, "vr type causality min max" (type R, I, B or S; min and max
 *   -inf / inf when not declared). bitflips: every single-bit flip of a serialized state of
 *   the stepped FMU is refused, or restores exactly that state. conversions: text that is not
 *   UTF-8 and counts that overflow are refused, repeatedly, and the FMU then runs.
 */
#define _DEFAULT_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_VARS 256
#define BUFFER 64 /* values per call the host allocates (more than any FMU's variables) */
#define POOL 8    /* FMU states the host keeps */

typedef struct {
    fmi2ValueReference vr;
    char type; /* R, I, B, S */
    char causality[16];
    double lo, hi;
} Var;

static Var vars[MAX_VARS];
static int n_vars = 0;

#define API(X)                                                                                 \
    X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment) X(fmi2EnterInitializationMode) \
    X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) X(fmi2GetReal) X(fmi2SetReal)  \
    X(fmi2GetInteger) X(fmi2SetInteger) X(fmi2GetBoolean) X(fmi2SetBoolean) X(fmi2GetString)   \
    X(fmi2SetString) X(fmi2DoStep) X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate)   \
    X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate)         \
    X(fmi2GetRealStatus) X(fmi2GetStatus) X(fmi2SetDebugLogging) X(fmi2CancelStep)

static struct {
#define FIELD(name) name##TYPE *name;
    API(FIELD)
#undef FIELD
} F;

static const char *uri, *guid;
static long failures = 0, calls = 0, counts[6];
static unsigned long long seed_state;
static int sequence = 0, call_index = 0;

static int verbose = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env, (void)category;
    if (verbose) fprintf(stderr, "  log [%s %d] %s\n", name, (int)status, message);
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void fail(const char *what, const char *detail) {
    failures++;
    if (failures <= 20) printf("FAILED sequence %d call %d: %s %s\n", sequence, call_index, what, detail);
}

/* xorshift64*: reproducible from the seed the test prints */
static unsigned long long next(void) {
    seed_state ^= seed_state >> 12;
    seed_state ^= seed_state << 25;
    seed_state ^= seed_state >> 27;
    return seed_state * 2685821657736338717ULL;
}
static unsigned below(unsigned n) { return n ? (unsigned)(next() % n) : 0; }
static double uniform(void) { return (double)(next() >> 11) / 9007199254740992.0; }
static int chance(int percent) { return (int)below(100) < percent; }

static int load(const char *binary) {
    void *lib = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return -1;
    }
#define GET(name)                                                                              \
    if (!(F.name = (name##TYPE *)dlsym(lib, #name))) return -1;
    API(GET)
#undef GET
    return 0;
}

static int read_spec(const char *path) {
    FILE *file = fopen(path, "r");
    if (!file) return -1;
    Var v;
    char lo[64], hi[64];
    while (n_vars < MAX_VARS &&
           fscanf(file, "%u %c %15s %63s %63s", &v.vr, &v.type, v.causality, lo, hi) == 5) {
        v.lo = strtod(lo, NULL);
        v.hi = strtod(hi, NULL);
        vars[n_vars++] = v;
    }
    fclose(file);
    return n_vars > 0 ? 0 : -1;
}

static const Var *find(fmi2ValueReference vr, char type) {
    for (int i = 0; i < n_vars; i++)
        if (vars[i].vr == vr && vars[i].type == type) return &vars[i];
    return NULL;
}

/* A status is one of the five; fmi2Fatal never (the interpreter must stay usable). */
static fmi2Status seen(fmi2Status status, const char *call) {
    calls++;
    char detail[64];
    snprintf(detail, sizeof detail, "returned %d", (int)status);
    if ((int)status < 0 || (int)status > fmi2Pending) fail(call, detail);
    else counts[status]++;
    if (status == fmi2Fatal) fail(call, detail);
    return status;
}

/* --- random arguments ------------------------------------------------------------------------ */

static fmi2ValueReference random_vr(char type) {
    if (chance(80)) {
        for (int tries = 0; tries < 8; tries++) {
            const Var *v = &vars[below((unsigned)n_vars)];
            if (v->type == type || chance(10)) return v->vr;
        }
    }
    static const fmi2ValueReference odd[] = {0, 1, 999999, 0x7fffffff, 0xffffffff};
    return chance(50) ? odd[below(5)] : (fmi2ValueReference)next();
}

static size_t random_count(void) {
    static const size_t huge[] = {(size_t)1 << 62, (size_t)1 << 63, SIZE_MAX, 1000, BUFFER};
    if (chance(5)) return huge[below(5)]; /* refused before any array is read */
    if (chance(5)) return 0;
    return 1 + below(4);
}

static double random_real(const Var *v) {
    static const double odd[] = {NAN, INFINITY, -INFINITY, 1e308, -1e308, 0.0, -1.0, 1e-300,
                                 -0.0, 5e-324};
    if (chance(35)) return odd[below(10)];
    if (v && isfinite(v->lo) && isfinite(v->hi)) return v->lo + (v->hi - v->lo) * uniform();
    if (v && isfinite(v->lo)) return v->lo + uniform() * 1e6;
    return (uniform() - 0.5) * pow(10.0, below(12));
}

static void random_text(char *text, size_t size) {
    static const char *const names[] = {"cnc_cycle.csv", "", "/nonexistent.csv", "logAll",
                                        "logStatusError", "/etc/passwd"};
    if (chance(40)) {
        snprintf(text, size, "%s", names[below(6)]);
        return;
    }
    size_t n = below((unsigned)size - 1);
    for (size_t i = 0; i < n; i++) text[i] = (char)(1 + below(255)); /* invalid UTF-8 often */
    text[n] = '\0';
}

/* --- the calls ------------------------------------------------------------------------------- */

typedef struct {
    fmi2Component c;
    double time;      /* the FMU's time as the host believes it */
    fmi2FMUstate states[POOL];
    char *blob;       /* the last serialized state */
    size_t blob_size;
} Run;

static void check_value(const Var *v, double value, const char *call, fmi2ValueReference vr) {
    char detail[160];
    if (!v) {
        snprintf(detail, sizeof detail, "gave fmi2OK for vr %u, which is not a variable of its type",
                 (unsigned)vr);
        fail(call, detail);
    } else if (!(value >= v->lo && value <= v->hi)) {
        snprintf(detail, sizeof detail, "vr %u = %.17g outside [%g, %g]", (unsigned)vr, value, v->lo,
                 v->hi);
        fail(call, detail);
    } else if (v->type == 'R' && !isfinite(value)) {
        snprintf(detail, sizeof detail, "vr %u = %g is not finite", (unsigned)vr, value);
        fail(call, detail);
    }
}

static void sync_time(Run *r) {
    double t = NAN;
    if (seen(F.fmi2GetRealStatus(r->c, fmi2LastSuccessfulTime, &t), "fmi2GetRealStatus") <= fmi2Warning) {
        if (!isfinite(t) || t < 0) fail("fmi2GetRealStatus", "gave a time that is not finite or < 0");
        else r->time = t;
    }
}

static void do_get(Run *r, char type) {
    fmi2ValueReference vr[BUFFER];
    size_t n = random_count();
    size_t used = n < BUFFER ? n : BUFFER;
    for (size_t i = 0; i < used; i++) vr[i] = random_vr(type);
    const fmi2ValueReference *refs = chance(3) ? NULL : vr;
    fmi2Status s;
    if (type == 'R') {
        double values[BUFFER];
        s = seen(F.fmi2GetReal(r->c, refs, n, values), "fmi2GetReal");
        for (size_t i = 0; s <= fmi2Warning && refs && i < used; i++)
            check_value(find(vr[i], 'R'), values[i], "fmi2GetReal", vr[i]);
    } else if (type == 'I' || type == 'B') {
        fmi2Integer values[BUFFER];
        s = type == 'I' ? seen(F.fmi2GetInteger(r->c, refs, n, values), "fmi2GetInteger")
                        : seen(F.fmi2GetBoolean(r->c, refs, n, values), "fmi2GetBoolean");
        for (size_t i = 0; s <= fmi2Warning && refs && i < used; i++) {
            const Var *v = find(vr[i], type);
            Var boolean = {vr[i], 'B', "", 0, 1};
            check_value(v ? (type == 'B' ? &boolean : v) : NULL, values[i],
                        type == 'I' ? "fmi2GetInteger" : "fmi2GetBoolean", vr[i]);
        }
    } else {
        fmi2String values[BUFFER];
        s = seen(F.fmi2GetString(r->c, refs, n, values), "fmi2GetString");
        for (size_t i = 0; s <= fmi2Warning && refs && i < used; i++) {
            if (!find(vr[i], 'S')) check_value(NULL, 0, "fmi2GetString", vr[i]);
            else if (!values[i]) fail("fmi2GetString", "gave a NULL string with fmi2OK");
            else if (strlen(values[i]) > 100000) fail("fmi2GetString", "gave an endless string");
        }
    }
}

static void do_set(Run *r, char type) {
    fmi2ValueReference vr[BUFFER];
    size_t n = random_count();
    size_t used = n < BUFFER ? n : BUFFER;
    for (size_t i = 0; i < used; i++) vr[i] = random_vr(type);
    const fmi2ValueReference *refs = chance(3) ? NULL : vr;
    if (type == 'R') {
        double values[BUFFER];
        for (size_t i = 0; i < used; i++) values[i] = random_real(find(vr[i], 'R'));
        seen(F.fmi2SetReal(r->c, refs, n, values), "fmi2SetReal");
    } else if (type == 'I' || type == 'B') {
        fmi2Integer values[BUFFER];
        for (size_t i = 0; i < used; i++) values[i] = chance(50) ? (fmi2Integer)below(3) : (fmi2Integer)next();
        if (type == 'I') seen(F.fmi2SetInteger(r->c, refs, n, values), "fmi2SetInteger");
        else seen(F.fmi2SetBoolean(r->c, refs, n, values), "fmi2SetBoolean");
    } else {
        static char texts[BUFFER][24];
        fmi2String values[BUFFER];
        for (size_t i = 0; i < used; i++) {
            random_text(texts[i], sizeof texts[i]);
            values[i] = chance(5) ? NULL : texts[i];
        }
        seen(F.fmi2SetString(r->c, refs, n, values), "fmi2SetString");
    }
}

static void do_step(Run *r) {
    static const double steps[] = {1e-3, 1e-3, 1e-3, 1e-2, 1e-6, 0.0, -1e-3, NAN, INFINITY, 1e9,
                                   1.5e-7, 0.05};
    double h = steps[below(12)];
    sync_time(r);
    double t = chance(85) ? r->time : random_real(NULL);
    fmi2Status s = seen(F.fmi2DoStep(r->c, t, h, chance(50)), "fmi2DoStep");
    double before = r->time;
    sync_time(r);
    if (s <= fmi2Warning && fabs(r->time - (t + h)) > 1e-9)
        fail("fmi2DoStep", "completed, but the last successful time is not its end");
    if (s == fmi2Discard && r->time != before) {
        char detail[160];
        snprintf(detail, sizeof detail, "discarded at t = %.17g over h = %g, but the last successful "
                 "time moved from %.17g to %.17g", t, h, before, r->time);
        fail("fmi2DoStep", detail);
    }
}

static void do_state(Run *r) {
    fmi2FMUstate *slot = &r->states[below(POOL)];
    switch (below(7)) {
    case 0: /* new, or into one it holds */
        seen(F.fmi2GetFMUstate(r->c, slot), "fmi2GetFMUstate");
        break;
    case 1:
        if (chance(10)) seen(F.fmi2SetFMUstate(r->c, (fmi2FMUstate)(uintptr_t)next()), "fmi2SetFMUstate");
        else if (seen(F.fmi2SetFMUstate(r->c, *slot), "fmi2SetFMUstate") <= fmi2Warning) sync_time(r);
        break;
    case 2:
        seen(F.fmi2FreeFMUstate(r->c, slot), "fmi2FreeFMUstate");
        break;
    case 3: {
        size_t size = 0;
        if (*slot && seen(F.fmi2SerializedFMUstateSize(r->c, *slot, &size), "fmi2SerializedFMUstateSize") <= fmi2Warning) {
            size_t room = chance(10) ? size / 2 : size;
            char *blob = malloc(room ? room : 1);
            if (seen(F.fmi2SerializeFMUstate(r->c, *slot, blob, room), "fmi2SerializeFMUstate") <= fmi2Warning) {
                free(r->blob);
                r->blob = blob, r->blob_size = room;
            } else {
                free(blob);
            }
        }
        break;
    }
    case 4: { /* the kept bytes, damaged or not, or random bytes */
        fmi2FMUstate *target = &r->states[below(POOL)];
        if (*target) break; /* a slot in use is not overwritten: the pool is freed at the end */
        if (r->blob && chance(70)) {
            char *copy = malloc(r->blob_size);
            memcpy(copy, r->blob, r->blob_size);
            size_t size = r->blob_size;
            if (chance(50)) copy[below((unsigned)size)] ^= (char)(1u << below(8));
            if (chance(10)) size = below((unsigned)size);
            seen(F.fmi2DeSerializeFMUstate(r->c, copy, size, target), "fmi2DeSerializeFMUstate");
            free(copy);
        } else {
            char noise[64];
            for (int i = 0; i < 64; i++) noise[i] = (char)next();
            seen(F.fmi2DeSerializeFMUstate(r->c, noise, below(64), target), "fmi2DeSerializeFMUstate");
        }
        break;
    }
    case 5: {
        fmi2FMUstate garbage = (fmi2FMUstate)(uintptr_t)next();
        size_t size = 0;
        seen(F.fmi2SerializedFMUstateSize(r->c, garbage, &size), "fmi2SerializedFMUstateSize");
        break;
    }
    default:
        seen(F.fmi2FreeFMUstate(r->c, NULL), "fmi2FreeFMUstate");
    }
}

static void do_mode(Run *r) {
    static const double times[] = {0.0, 0.0, -1.0, NAN, INFINITY, 1e-3, 1.5e-7, 1e308};
    switch (below(9)) {
    case 0:
        seen(F.fmi2SetupExperiment(r->c, chance(50), random_real(NULL), times[below(8)], chance(50),
                                   times[below(8)]), "fmi2SetupExperiment");
        sync_time(r);
        break;
    case 1:
        seen(F.fmi2EnterInitializationMode(r->c), "fmi2EnterInitializationMode");
        break;
    case 2:
    case 3:
        seen(F.fmi2ExitInitializationMode(r->c), "fmi2ExitInitializationMode");
        break;
    case 4:
        seen(F.fmi2Terminate(r->c), "fmi2Terminate");
        break;
    case 5:
        if (seen(F.fmi2Reset(r->c), "fmi2Reset") <= fmi2Warning) r->time = 0.0;
        break;
    case 6: {
        static char texts[8][24];
        fmi2String categories[8];
        for (int i = 0; i < 8; i++) {
            random_text(texts[i], sizeof texts[i]);
            categories[i] = chance(5) ? NULL : texts[i];
        }
        size_t n = chance(10) ? (chance(50) ? SIZE_MAX : 5000) : below(9);
        seen(F.fmi2SetDebugLogging(r->c, chance(50), n, chance(5) ? NULL : categories),
             "fmi2SetDebugLogging");
        break;
    }
    case 7: {
        double t = 0;
        seen(F.fmi2GetRealStatus(r->c, (fmi2StatusKind)below(6), chance(5) ? NULL : &t), "fmi2GetRealStatus");
        break;
    }
    default: {
        fmi2Status value;
        seen(F.fmi2GetStatus(r->c, (fmi2StatusKind)below(4), &value), "fmi2GetStatus");
        seen(F.fmi2CancelStep(r->c), "fmi2CancelStep");
    }
    }
}

/* The calling sequence first most of the time, so that every mode is reached; then anything. */
static void random_call(Run *r, int k) {
    if (k == 0 && chance(80)) {
        seen(F.fmi2SetupExperiment(r->c, 0, 0.0, 0.0, 0, 0.0), "fmi2SetupExperiment");
        seen(F.fmi2EnterInitializationMode(r->c), "fmi2EnterInitializationMode");
        if (chance(50)) do_set(r, 'R');
        seen(F.fmi2ExitInitializationMode(r->c), "fmi2ExitInitializationMode");
        return;
    }
    static const char types[] = "RRRIBS";
    switch (below(10)) {
    case 0:
    case 1:
        do_get(r, types[below(6)]);
        break;
    case 2:
    case 3:
        do_set(r, types[below(6)]);
        break;
    case 4:
    case 5:
    case 6:
        do_step(r);
        break;
    case 7:
    case 8:
        do_state(r);
        break;
    default:
        do_mode(r);
    }
}

static int fuzz(unsigned long long seed, int sequences, int n_calls) {
    seed_state = seed ? seed : 1;
    for (sequence = 0; sequence < sequences; sequence++) {
        Run r = {0};
        char name[32];
        snprintf(name, sizeof name, "fuzz-%d", sequence);
        r.c = F.fmi2Instantiate(name, fmi2CoSimulation, guid, uri, &callbacks, 0, chance(50));
        if (!r.c) {
            fail("fmi2Instantiate", "returned NULL");
            return 1;
        }
        for (call_index = 0; call_index < n_calls; call_index++) random_call(&r, call_index);
        if (chance(50)) /* free the host's states; else fmi2FreeInstance frees them */
            for (int i = 0; i < POOL; i++) F.fmi2FreeFMUstate(r.c, &r.states[i]);
        F.fmi2FreeInstance(r.c);
        free(r.blob);
    }
    printf("seed: %llu\nsequences: %d\ncalls: %ld\n", seed, sequences, calls);
    printf("ok: %ld\nwarning: %ld\ndiscard: %ld\nerror: %ld\nfatal: %ld\nfailures: %ld\n",
           counts[0], counts[1], counts[2], counts[3], counts[4], failures);
    return failures ? 1 : 0;
}

/* --- single-bit flips of a serialized state --------------------------------------------------- */

static int bitflips(void) {
    fmi2Component c = F.fmi2Instantiate("bitflips", fmi2CoSimulation, guid, uri, &callbacks, 0, 0);
    if (!c || F.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) > fmi2Warning ||
        F.fmi2EnterInitializationMode(c) > fmi2Warning || F.fmi2ExitInitializationMode(c) > fmi2Warning)
        return 3;
    for (int k = 0; k < 20; k++) F.fmi2DoStep(c, k * 1e-3, 1e-3, 1); /* a state that has moved */
    fmi2FMUstate state = NULL;
    size_t size = 0;
    if (F.fmi2GetFMUstate(c, &state) != fmi2OK || F.fmi2SerializedFMUstateSize(c, state, &size) != fmi2OK)
        return 3;
    char *original = malloc(size), *copy = malloc(size), *again = malloc(size);
    if (F.fmi2SerializeFMUstate(c, state, original, size) != fmi2OK) return 3;
    long refused = 0, identical = 0;
    for (size_t bit = 0; bit < 8 * size; bit++) {
        memcpy(copy, original, size);
        copy[bit / 8] ^= (char)(1u << (bit % 8));
        fmi2FMUstate restored = NULL;
        fmi2Status s = F.fmi2DeSerializeFMUstate(c, copy, size, &restored);
        if (s == fmi2Error) {
            refused++;
            continue;
        }
        size_t n = 0;
        int same = s <= fmi2Warning && F.fmi2SerializedFMUstateSize(c, restored, &n) == fmi2OK &&
                   n == size && F.fmi2SerializeFMUstate(c, restored, again, n) == fmi2OK &&
                   !memcmp(again, original, size);
        if (same) identical++;
        else {
            char detail[64];
            snprintf(detail, sizeof detail, "bit %zu flipped: accepted as another state", bit);
            fail("fmi2DeSerializeFMUstate", detail);
        }
        F.fmi2FreeFMUstate(c, &restored);
    }
    fmi2FMUstate fine = NULL;
    if (F.fmi2DeSerializeFMUstate(c, original, size, &fine) != fmi2OK) fail("fmi2DeSerializeFMUstate", "refused the intact state");
    printf("bits: %zu\nrefused: %ld\nidentical: %ld\nfailures: %ld\n", 8 * size, refused, identical, failures);
    F.fmi2FreeInstance(c); /* its states with it */
    free(original), free(copy), free(again);
    return failures ? 1 : 0;
}

/* --- conversions that fail, and counts that overflow ------------------------------------------ */

static int expect(const char *what, int ok) {
    printf("%s: %s\n", what, ok ? "ok" : "FAILED");
    if (!ok) failures++;
    return ok;
}

static int conversions(fmi2ValueReference text_vr) {
    verbose = 1;
    fmi2Component c = F.fmi2Instantiate("conversions", fmi2CoSimulation, guid, uri, &callbacks, 0, 0);
    if (!expect("instantiated", c != NULL)) return 1;
    fmi2String bad[] = {"\xff\xfe.csv"}, bad_category[] = {"\xff"}, none[] = {NULL};
    int all = 1;
    for (int k = 0; k < 50; k++) { /* a pending exception or a NULL item would show by now */
        all &= F.fmi2SetString(c, &text_vr, 1, bad) == fmi2Error;
        all &= F.fmi2SetString(c, &text_vr, 1, none) == fmi2Error;
        all &= F.fmi2SetDebugLogging(c, 1, 1, bad_category) == fmi2Error;
        verbose = 0;
    }
    verbose = 1;
    expect("text that is not UTF-8 or NULL -> fmi2Error, 50 times", all);
    double values[4] = {0};
    fmi2ValueReference vr[4] = {0};
    size_t huge[] = {(size_t)1 << 62, (size_t)1 << 63, SIZE_MAX};
    all = 1;
    for (int i = 0; i < 3; i++) {
        all &= F.fmi2GetReal(c, vr, huge[i], values) == fmi2Error;
        all &= F.fmi2SetReal(c, vr, huge[i], values) == fmi2Error;
        all &= F.fmi2GetInteger(c, vr, huge[i], (fmi2Integer *)values) == fmi2Error;
        all &= F.fmi2SetString(c, vr, huge[i], bad) == fmi2Error;
    }
    expect("nvr = 2^62, 2^63, SIZE_MAX -> fmi2Error", all);
    expect("then the calling sequence", F.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == fmi2OK &&
                                           F.fmi2EnterInitializationMode(c) == fmi2OK &&
                                           F.fmi2ExitInitializationMode(c) == fmi2OK);
    expect("and a step", F.fmi2DoStep(c, 0.0, 1e-3, 1) <= fmi2Warning);
    F.fmi2FreeInstance(c);
    return failures ? 1 : 0;
}

int main(int argc, char **argv) {
    if (argc < 6) return 2;
    uri = argv[3], guid = argv[4];
    if (load(argv[2]) != 0 || read_spec(argv[5]) != 0) return 3;
    if (!strcmp(argv[1], "bitflips")) return bitflips();
    if (!strcmp(argv[1], "conversions") && argc >= 7)
        return conversions((fmi2ValueReference)strtoul(argv[6], NULL, 10));
    if (!strcmp(argv[1], "fuzz") && argc >= 9)
        return fuzz(strtoull(argv[6], NULL, 10), atoi(argv[7]), atoi(argv[8]));
    return 2;
}
