/* Two threads calling an FMU's fmi2GetReal while the caller holds the GIL (tests/test_fast_path.py).
 *
 * start() runs `calls` fmi2GetReal calls on each of two instances, one thread each;
 * hold_until_done(), called through ctypes.PyDLL (the GIL stays held), waits for both
 * threads: 1 when they finished meanwhile (so no call waited for the GIL), 0 after `seconds`;
 * finish() joins them and gives the count of calls that did not answer fmi2OK (0).
 */
#define _POSIX_C_SOURCE 200809L
#include <pthread.h>
#include <stddef.h>
#include <time.h>

typedef int (*GetReal)(void *, const unsigned *, size_t, double *);

typedef struct {
    GetReal get;
    void *instance;
    const unsigned *vr;
    size_t n;
    long calls;
    double *values;
    long failures;
} Job;

static Job jobs[2];
static pthread_t threads[2];
static int finished = 0;
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static pthread_cond_t changed = PTHREAD_COND_INITIALIZER;

static void *work(void *argument) {
    Job *job = argument;
    for (long i = 0; i < job->calls; i++)
        if (job->get(job->instance, job->vr, job->n, job->values) != 0) job->failures++;
    pthread_mutex_lock(&lock);
    finished++;
    pthread_cond_signal(&changed);
    pthread_mutex_unlock(&lock);
    return NULL;
}

int start(GetReal get, void *a, void *b, const unsigned *vr, size_t n, long calls,
          double *values_a, double *values_b) {
    void *instances[2] = {a, b};
    double *values[2] = {values_a, values_b};
    for (int i = 0; i < 2; i++) {
        jobs[i] = (Job){get, instances[i], vr, n, calls, values[i], 0};
        if (pthread_create(&threads[i], NULL, work, &jobs[i])) return -1;
    }
    return 0;
}

int hold_until_done(int seconds) {
    struct timespec until;
    clock_gettime(CLOCK_REALTIME, &until);
    until.tv_sec += seconds;
    pthread_mutex_lock(&lock);
    while (finished < 2)
        if (pthread_cond_timedwait(&changed, &lock, &until)) break;
    int done = finished == 2;
    pthread_mutex_unlock(&lock);
    return done;
}

long finish(void) {
    for (int i = 0; i < 2; i++) pthread_join(threads[i], NULL);
    return jobs[0].failures + jobs[1].failures;
}
