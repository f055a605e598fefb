/* A C host that probes an FMU's error paths, run by tests/test_no_crash.py in a subprocess
 * so that a crash is seen. Each probe prints "name: result" lines and exits 0 when the FMU
 * answered every call as expected (a crash exits with a signal).
 *
 * usage: probe_host PROBE BINARY URI GUID [VR_OUT VR_IN [BINARY2 URI2 GUID2]]
 *   PROBE: unknown-refs | alive-at-exit | states | threads | first-threads | cycles |
 *          deleted-folder | after-namespaces (these two on POSIX only)
 *   URI: the resource URI, or the resources folder's path (made into a URI here).
 * Cross-compiled for win64 too, run under wine (host_platform.h).
 */
#define _XOPEN_SOURCE 700
#define _DEFAULT_SOURCE
#define _GNU_SOURCE /* dlmopen */
#include "host_platform.h"

#include <pthread.h>
#include <stdarg.h>
#ifndef _WIN32
#include <ftw.h>
#endif

#include "fmi2Functions.h"

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2DoStepTYPE *do_step;
    fmi2ResetTYPE *reset;
    fmi2GetFMUstateTYPE *get_state;
    fmi2SetFMUstateTYPE *set_state;
    fmi2FreeFMUstateTYPE *free_state;
    fmi2SerializedFMUstateSizeTYPE *state_size;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
    fmi2GetRealStatusTYPE *real_status;
    const char *uri, *guid;
} Fmu;

static int quiet = 0;
static int failures = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env, (void)category;
    if (!quiet) fprintf(stderr, "  log [%s %d] %s\n", name, (int)status, message);
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void expect(const char *what, int ok) {
    printf("%s: %s\n", what, ok ? "ok" : "FAILED");
    if (!ok) failures++;
}

static int load(Fmu *f, const char *binary, const char *uri, const char *guid) {
    void *lib = host_open(binary);
    if (!lib) {
        fprintf(stderr, "cannot load %s: %s\n", binary, host_error());
        return -1;
    }
#define GET(field, name) f->field = (name##TYPE *)host_symbol(lib, #name)
    GET(instantiate, fmi2Instantiate);
    GET(free_instance, fmi2FreeInstance);
    GET(setup, fmi2SetupExperiment);
    GET(enter, fmi2EnterInitializationMode);
    GET(exit_init, fmi2ExitInitializationMode);
    GET(get_real, fmi2GetReal);
    GET(set_real, fmi2SetReal);
    GET(do_step, fmi2DoStep);
    GET(reset, fmi2Reset);
    GET(get_state, fmi2GetFMUstate);
    GET(set_state, fmi2SetFMUstate);
    GET(free_state, fmi2FreeFMUstate);
    GET(state_size, fmi2SerializedFMUstateSize);
    GET(serialize, fmi2SerializeFMUstate);
    GET(deserialize, fmi2DeSerializeFMUstate);
    GET(real_status, fmi2GetRealStatus);
    f->uri = host_resource_uri(uri);
    f->guid = guid;
    return 0;
}

static fmi2Component start(Fmu *f, const char *name) {
    fmi2Component c = f->instantiate(name, fmi2CoSimulation, f->guid, f->uri, &callbacks, 0, 0);
    if (c && (f->setup(c, 0, 0.0, 0.0, 0, 0.0) > fmi2Warning || f->enter(c) > fmi2Warning ||
              f->exit_init(c) > fmi2Warning)) {
        f->free_instance(c);
        return NULL;
    }
    return c;
}

static double run_steps(Fmu *f, fmi2Component c, fmi2ValueReference out, int n) {
    double value = 0.0;
    for (int k = 0; k < n; k++) {
        if (f->do_step(c, k * 1e-3, 1e-3, 1) != fmi2OK) return -1e300;
        f->get_real(c, &out, 1, &value);
    }
    return value;
}

typedef struct {
    Fmu *f;
    fmi2ValueReference out;
    double result;
    char name[32];
} Job;

static void *thread_job(void *arg) {
    Job *job = arg;
    fmi2Component c = start(job->f, job->name);
    job->result = c ? run_steps(job->f, c, job->out, 2000) : -1e300;
    if (c) job->f->free_instance(c);
    return NULL;
}

typedef struct {
    Fmu *f;
    pthread_barrier_t *barrier;
    fmi2Component c;
} Starter;

static void *start_at_once(void *arg) {
    Starter *s = arg;
    char name[32];
    snprintf(name, sizeof name, "thread-%p", arg);
    pthread_barrier_wait(s->barrier);
    s->c = s->f->instantiate(name, fmi2CoSimulation, s->f->guid, s->f->uri, &callbacks, 0, 0);
    return NULL;
}

#ifndef _WIN32
static int remove_entry(const char *path, const struct stat *info, int flag, struct FTW *ftw) {
    (void)info, (void)flag, (void)ftw;
    return remove(path);
}
#endif

int main(int argc, char **argv) {
    host_arguments(&argc, &argv);
    if (argc < 5) return 2;
    const char *probe = argv[1];
    Fmu f;
    if (load(&f, argv[2], argv[3], argv[4]) != 0) return 3;
    fmi2ValueReference out = argc > 5 ? (fmi2ValueReference)atoi(argv[5]) : 0;
    fmi2ValueReference in = argc > 6 ? (fmi2ValueReference)atoi(argv[6]) : 0;

    if (!strcmp(probe, "unknown-refs")) {
        fmi2Component c = start(&f, "unknown-refs");
        expect("instantiated", c != NULL);
        fmi2ValueReference bad = 999999;
        double value = 0.0;
        expect("first unknown reference -> fmi2Error", f.get_real(c, &bad, 1, &value) == fmi2Error);
        expect("second unknown reference -> fmi2Error", f.get_real(c, &bad, 1, &value) == fmi2Error);
        expect("unknown input reference -> fmi2Error", f.set_real(c, &bad, 1, &value) == fmi2Error);
        expect("then doStep -> fmi2OK", f.do_step(c, 0.0, 1e-3, 1) == fmi2OK);
        expect("garbage component -> fmi2Error",
               f.do_step((fmi2Component)(uintptr_t)0xdeadbeef, 0.0, 1e-3, 1) == fmi2Error);
        expect("NULL component -> fmi2Error", f.do_step(NULL, 0.0, 1e-3, 1) == fmi2Error);
        f.free_instance(c);
        expect("a freed component -> fmi2Error", f.do_step(c, 0.0, 1e-3, 1) == fmi2Error);
        f.free_instance(c); /* freed twice: nothing */
        f.free_instance(NULL);
    } else if (!strcmp(probe, "alive-at-exit")) {
        fmi2Component a = start(&f, "alive-a"), b = start(&f, "alive-b");
        expect("two instances", a && b);
        expect("both step", run_steps(&f, a, out, 10) > -1e300 && run_steps(&f, b, out, 10) > -1e300);
        /* exit with both alive: the process must end cleanly */
    } else if (!strcmp(probe, "states")) {
        fmi2Component c = start(&f, "states");
        fmi2FMUstate state = NULL, copy = NULL, foreign = NULL;
        expect("get state", f.get_state(c, &state) == fmi2OK && state != NULL);
        double before = run_steps(&f, c, out, 5);
        size_t size = 0;
        expect("state size", f.state_size(c, state, &size) == fmi2OK && size > 0);
        char *bytes = malloc(size);
        expect("serialize", f.serialize(c, state, bytes, size) == fmi2OK);
        expect("truncated bytes -> fmi2Error", f.deserialize(c, bytes, size / 2, &copy) == fmi2Error);
        memset(bytes + size / 3, 'x', size / 3);
        expect("damaged bytes -> fmi2Error", f.deserialize(c, bytes, size, &copy) == fmi2Error);
        expect("garbage bytes -> fmi2Error", f.deserialize(c, "\xff\xfe\x00garbage", 10, &copy) == fmi2Error);
        expect("garbage state pointer -> fmi2Error",
               f.set_state(c, (fmi2FMUstate)(uintptr_t)0xdeadbeef) == fmi2Error);
        if (argc > 9) { /* a state of another FMU */
            Fmu g;
            load(&g, argv[7], argv[8], argv[9]);
            fmi2Component other = start(&g, "other");
            expect("other FMU's state", g.get_state(other, &foreign) == fmi2OK);
            expect("foreign state -> fmi2Error", f.set_state(c, foreign) == fmi2Error);
            g.free_state(other, &foreign);
            g.free_instance(other);
        }
        expect("set a valid state after the errors", f.set_state(c, state) == fmi2OK);
        double again = run_steps(&f, c, out, 5);
        expect("the restored run repeats exactly", again == before);
        expect("reset after errors", f.reset(c) == fmi2OK);
        expect("free state", f.free_state(c, &state) == fmi2OK && state == NULL);
        fmi2FMUstate stale = (fmi2FMUstate)(uintptr_t)1;
        expect("a freed state -> fmi2Error", f.set_state(c, stale) == fmi2Error);
        free(bytes);
        f.free_instance(c);
    } else if (!strcmp(probe, "threads")) {
        Job jobs[2] = {{&f, out, 0.0, "thread-a"}, {&f, out, 0.0, "thread-b"}};
        Job alone = {&f, out, 0.0, "alone"};
        thread_job(&alone);
        pthread_t threads[2];
        for (int i = 0; i < 2; i++) pthread_create(&threads[i], NULL, thread_job, &jobs[i]);
        for (int i = 0; i < 2; i++) pthread_join(threads[i], NULL);
        expect("two threads on two instances give the single-thread result",
               alone.result > -1e300 && jobs[0].result == alone.result && jobs[1].result == alone.result);
    } else if (!strcmp(probe, "first-threads")) {
        /* the process's first instances, made by many threads at once */
        int n = argc > 7 ? atoi(argv[7]) : 16;
        Starter starters[64];
        pthread_t threads[64];
        pthread_barrier_t barrier;
        n = n < 1 ? 1 : n > 64 ? 64 : n;
        pthread_barrier_init(&barrier, NULL, (unsigned)n);
        for (int i = 0; i < n; i++) {
            starters[i] = (Starter){&f, &barrier, NULL};
            pthread_create(&threads[i], NULL, start_at_once, &starters[i]);
        }
        int made = 0;
        for (int i = 0; i < n; i++) pthread_join(threads[i], NULL);
        for (int i = 0; i < n; i++) made += starters[i].c != NULL;
        printf("instances made: %d of %d\n", made, n);
        expect("every thread's first instance", made == n);
        for (int i = 0; i < n; i++)
            if (starters[i].c) f.free_instance(starters[i].c);
#ifndef _WIN32
    } else if (!strcmp(probe, "after-namespaces")) {
        /* a host that made many link-map namespaces (each with a C library) before */
        int n = argc > 7 ? atoi(argv[7]) : 12, made = 0;
        while (made < n && dlmopen(LM_ID_NEWLM, "libz.so.1", RTLD_NOW)) made++;
        printf("namespaces made: %d\n", made);
        fmi2Component c = start(&f, "after-namespaces");
        expect("instance after the namespaces", c != NULL);
        if (c) f.free_instance(c);
#endif
    } else if (!strcmp(probe, "cycles")) {
        quiet = 1;
        int n = argc > 7 ? atoi(argv[7]) : 1000;
        for (int k = 0; k < 50; k++) f.free_instance(start(&f, "warm-up")); /* caches, arenas */
        long before = host_resident_kb(), middle = before;
        int ok = 1;
        for (int k = 0; k < n && ok; k++) {
            if (k == n / 2) middle = host_resident_kb(); /* the growth of the second half */
            fmi2Component c = start(&f, "cycle");
            ok = c != NULL && f.do_step(c, 0.0, 1e-3, 1) == fmi2OK;
            f.free_instance(c);
        }
        long after = host_resident_kb();
        expect("every cycle", ok);
        printf("resident_kb_before: %ld\nresident_kb_middle: %ld\nresident_kb_after: %ld\n"
               "cycles: %d\n", before, middle, after, n);
        (void)in;
#ifndef _WIN32
    } else if (!strcmp(probe, "deleted-folder")) {
        fmi2Component a = start(&f, "first");
        expect("first instance", a != NULL);
        /* argv[7]: the first FMU's extraction folder, deleted while it runs */
        expect("folder deleted", argc > 7 && nftw(argv[7], remove_entry, 16, FTW_DEPTH | FTW_PHYS) == 0);
        expect("the first steps on", run_steps(&f, a, out, 10) > -1e300);
        if (argc > 10) {
            Fmu g;
            load(&g, argv[8], argv[9], argv[10]);
            fmi2Component b = start(&g, "second");
            expect("a second FMU starts after the deletion", b != NULL);
            expect("and steps", b && run_steps(&g, b, out, 10) > -1e300);
            if (b) g.free_instance(b);
        }
        f.free_instance(a);
#endif
    } else {
        return 2;
    }
    return failures ? 1 : 0;
}
