/* The master's stepping loop in C: the macro steps of a fixed-step Gauss-Seidel or Jacobi
 * coupling, the same calls in the same order as the Python loop of runner.py (its reference),
 * on the buffers that loop allocates and through the FMI functions fmpy loaded.
 *
 * pncw_loop_run steps from loop->k until `end` and returns: at `end` (PNCW_DONE), before a
 * step when *stop is set (PNCW_STOPPED), or at the first status above fmi2Warning or
 * non-finite output (PNCW_FAILED, the place in loop->failed_*); Python then raises what the
 * Python loop raises there. Built by stepping.py with the system C compiler; it includes no
 * FMI header (the types are the FMI 2.0 standard's: int status, unsigned value references,
 * double reals, int booleans).
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

typedef int (*RealIO)(void* component, const unsigned int* vr, size_t n, double* values);
typedef int (*DoStep)(void* component, double t, double h, int no_prior_state);

enum { PNCW_DONE = 0, PNCW_STOPPED = 1, PNCW_FAILED = 2 };
/* the call that failed: the Python loop's names for them are in stepping.py */
enum { CALL_SET = 0, CALL_GET = 1, CALL_STEP = 2, CALL_FINITE = 3 };

typedef struct {
    void* component;
    RealIO set_real, get_real;
    DoStep do_step;
    long decimation;
    int feedthrough;       /* read after its inputs are set, before it steps (Gauss-Seidel) */
    long due;              /* macro step at which the pending outputs become valid */
    size_t n_in, n_out;
    const unsigned int* in_vr;
    double* in_val;
    double* const* in_src; /* in_val[i] = *in_src[i]: the source instance's output */
    const unsigned int* out_vr;
    double* out_val;       /* this instance's slice of the output block */
    double* pending;       /* outputs of a multi-rate step, held until it ends */
} Slave;

typedef struct {
    Slave* slaves;         /* in the scenario's order */
    size_t n_slaves;
    int jacobi;
    long n;                /* macro steps of the run */
    double h;              /* base step */
    const double* block;   /* every instance's outputs, one row of the record */
    size_t block_len;
    double* log;           /* the record: row k holds the block after macro step k */
    long k;                /* the next macro step */
    long failed_slave;     /* where PNCW_FAILED happened: index into slaves, call, status */
    int failed_call, failed_status, failed_pending;
} Loop;

static int fail(Loop* loop, size_t slave, int call, int status, int pending) {
    loop->failed_slave = (long)slave;
    loop->failed_call = call;
    loop->failed_status = status;
    loop->failed_pending = pending;
    return PNCW_FAILED;
}

static int all_finite(const double* values, size_t n) {
    for (size_t i = 0; i < n; i++)
        if (!isfinite(values[i])) return 0;
    return 1;
}

static int write_inputs(Loop* loop, size_t i) {
    Slave* s = &loop->slaves[i];
    if (s->n_in == 0) return PNCW_DONE;
    for (size_t j = 0; j < s->n_in; j++) s->in_val[j] = *s->in_src[j];
    int status = s->set_real(s->component, s->in_vr, s->n_in, s->in_val);
    return status > 1 ? fail(loop, i, CALL_SET, status, 0) : PNCW_DONE;
}

static int read_into(Loop* loop, size_t i, double* into, int pending) {
    Slave* s = &loop->slaves[i];
    if (s->n_out > 0) {
        int status = s->get_real(s->component, s->out_vr, s->n_out, into);
        if (status > 1) return fail(loop, i, CALL_GET, status, pending);
    }
    return all_finite(into, s->n_out) ? PNCW_DONE : fail(loop, i, CALL_FINITE, 0, pending);
}

static long steps_of(const Loop* loop, const Slave* s, long k) {
    long left = loop->n - k;
    return s->decimation < left ? s->decimation : left;
}

static int do_step(Loop* loop, size_t i, long k) {
    Slave* s = &loop->slaves[i];
    double t = (double)k * loop->h;
    int status = s->do_step(s->component, t, (double)steps_of(loop, s, k) * loop->h, 1);
    return status > 1 ? fail(loop, i, CALL_STEP, status, 0) : PNCW_DONE;
}

/* a state-output instance's outputs at the end of its step; a multi-rate one's held */
static int read_after_step(Loop* loop, size_t i, long k) {
    Slave* s = &loop->slaves[i];
    long steps = steps_of(loop, s, k);
    if (steps == 1) return read_into(loop, i, s->out_val, 0);
    s->due = k + steps;
    return read_into(loop, i, s->pending, 1);
}

#define TRY(call)                             \
    do {                                      \
        int code_ = (call);                   \
        if (code_ != PNCW_DONE) return code_; \
    } while (0)

static int gauss_seidel_step(Loop* loop, long k) {
    for (size_t i = 0; i < loop->n_slaves; i++) {
        Slave* s = &loop->slaves[i];
        if (k % s->decimation) continue;
        TRY(write_inputs(loop, i));
        if (s->feedthrough) TRY(read_into(loop, i, s->out_val, 0));
        TRY(do_step(loop, i, k));
        if (!s->feedthrough) TRY(read_after_step(loop, i, k));
    }
    return PNCW_DONE;
}

static int jacobi_step(Loop* loop, long k) {
    for (size_t i = 0; i < loop->n_slaves; i++)
        if (k % loop->slaves[i].decimation == 0) TRY(write_inputs(loop, i));
    for (size_t i = 0; i < loop->n_slaves; i++)
        if (k % loop->slaves[i].decimation == 0) TRY(do_step(loop, i, k));
    for (size_t i = 0; i < loop->n_slaves; i++)
        if (k % loop->slaves[i].decimation == 0) TRY(read_after_step(loop, i, k));
    return PNCW_DONE;
}

int pncw_loop_run(Loop* loop, long end, const volatile int* stop) {
    size_t row = loop->block_len;
    while (loop->k < end) {
        long k = loop->k;
        if (*stop) return PNCW_STOPPED;
        TRY(loop->jacobi ? jacobi_step(loop, k) : gauss_seidel_step(loop, k));
        for (size_t i = 0; i < loop->n_slaves; i++) {
            Slave* s = &loop->slaves[i];
            if (s->decimation > 1 && s->due == k + 1)
                memcpy(s->out_val, s->pending, s->n_out * sizeof(double));
        }
        loop->k = k + 1;
        memcpy(loop->log + (size_t)loop->k * row, loop->block, row * sizeof(double));
    }
    return PNCW_DONE;
}
