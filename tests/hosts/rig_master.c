/* A small C co-simulation master: the master's Gauss-Seidel algorithm (pncw_cosim/master/
 * runner.py) over the native FMUs, from a plan file the test writes from a loaded scenario.
 * It prints one recorded output per base step (%.17g), for a bit-for-bit comparison.
 *
 * Plan (whitespace separated): n h INSTANCES, then per instance
 *   binary uri guid decimation feedthrough n_params (vr kind value)* n_outs (vr)*
 *   n_ins (vr source_instance source_output)*
 * then the order (instance indices) and the recorded (instance, output index).
 * usage: rig_master PLAN [product|sum|nanoseconds]
 *   the host's time arithmetic: t = k*h (the default), t += h, or t = ns/1e9 (libcosim's)
 * uri: the resource URI, or the resources folder's path (made into a URI here). Cross-compiled
 * for win64 too, run under wine (host_platform.h).
 */
#include "host_platform.h"

#include "fmi2Functions.h"

#define MAX 16
#define MAX_VARS 64

typedef struct {
    fmi2Component c;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2ExitInitializationModeTYPE *exit_init;
    int decimation, feedthrough, due;
    int n_out, n_in;
    fmi2ValueReference out_vr[MAX_VARS], in_vr[MAX_VARS];
    int in_source[MAX_VARS], in_index[MAX_VARS];
    double out[MAX_VARS], pending[MAX_VARS], in[MAX_VARS];
} Slave;

static Slave slaves[MAX];

static void logger(fmi2ComponentEnvironment e, fmi2String name, fmi2Status status, fmi2String cat,
                   fmi2String message, ...) {
    (void)e, (void)cat;
    fprintf(stderr, "[%s %d] %s\n", name, (int)status, message);
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

#define OK(call)                                                                           \
    if ((call) > fmi2Warning) {                                                            \
        fprintf(stderr, "failed: %s\n", #call);                                           \
        exit(5);                                                                           \
    }

static void write_inputs(Slave *s) {
    if (!s->n_in) return;
    for (int i = 0; i < s->n_in; i++) s->in[i] = slaves[s->in_source[i]].out[s->in_index[i]];
    OK(s->set_real(s->c, s->in_vr, (size_t)s->n_in, s->in))
}

static void read_outputs(Slave *s, double *into) {
    if (s->n_out) OK(s->get_real(s->c, s->out_vr, (size_t)s->n_out, into))
}

int main(int argc, char **argv) {
    host_arguments(&argc, &argv);
    if (argc < 2) return 2;
    const char *arithmetic = argc > 2 ? argv[2] : "product";
    FILE *plan = host_fopen(argv[1], "r");
    if (!plan) return 2;
    long n;
    double h;
    int count;
    if (fscanf(plan, "%ld %lf %d", &n, &h, &count) != 3 || count > MAX) return 2;
    char binary[4096], uri[4096], guid[256];
    for (int i = 0; i < count; i++) {
        Slave *s = &slaves[i];
        int n_params;
        if (fscanf(plan, "%4095s %4095s %255s %d %d %d", binary, uri, guid, &s->decimation,
                   &s->feedthrough, &n_params) != 6)
            return 2;
        void *lib = host_open(binary);
        if (!lib) {
            fprintf(stderr, "cannot load %s: %s\n", binary, host_error());
            return 3;
        }
        fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)host_symbol(lib, "fmi2Instantiate");
        fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)host_symbol(lib, "fmi2SetupExperiment");
        fmi2SetIntegerTYPE *set_integer = (fmi2SetIntegerTYPE *)host_symbol(lib, "fmi2SetInteger");
        fmi2EnterInitializationModeTYPE *enter =
            (fmi2EnterInitializationModeTYPE *)host_symbol(lib, "fmi2EnterInitializationMode");
        s->set_real = (fmi2SetRealTYPE *)host_symbol(lib, "fmi2SetReal");
        s->get_real = (fmi2GetRealTYPE *)host_symbol(lib, "fmi2GetReal");
        s->do_step = (fmi2DoStepTYPE *)host_symbol(lib, "fmi2DoStep");
        char name[32];
        snprintf(name, sizeof name, "slave%d", i);
        s->c = instantiate(name, fmi2CoSimulation, guid, host_resource_uri(uri), &callbacks, 0, 0);
        if (!s->c) return 4;
        OK(setup(s->c, 0, 0.0, 0.0, 1, n * h))
        for (int p = 0; p < n_params; p++) {
            fmi2ValueReference vr;
            char kind;
            double value;
            if (fscanf(plan, "%u %c %lf", &vr, &kind, &value) != 3) return 2;
            if (kind == 'I') {
                fmi2Integer v = (fmi2Integer)value;
                OK(set_integer(s->c, &vr, 1, &v))
            } else {
                OK(s->set_real(s->c, &vr, 1, &value))
            }
        }
        OK(enter(s->c))
        if (fscanf(plan, "%d", &s->n_out) != 1) return 2;
        for (int j = 0; j < s->n_out; j++)
            if (fscanf(plan, "%u", &s->out_vr[j]) != 1) return 2;
        if (fscanf(plan, "%d", &s->n_in) != 1) return 2;
        for (int j = 0; j < s->n_in; j++)
            if (fscanf(plan, "%u %d %d", &s->in_vr[j], &s->in_source[j], &s->in_index[j]) != 3)
                return 2;
        s->due = -1;
        s->exit_init = (fmi2ExitInitializationModeTYPE *)host_symbol(lib, "fmi2ExitInitializationMode");
    }
    int order[MAX], rec_instance, rec_index;
    for (int i = 0; i < count; i++)
        if (fscanf(plan, "%d", &order[i]) != 1) return 2;
    if (fscanf(plan, "%d %d", &rec_instance, &rec_index) != 2) return 2;
    fclose(plan);

    for (int i = 0; i < count; i++) read_outputs(&slaves[order[i]], slaves[order[i]].out);
    for (int pass = 0; pass < 2; pass++) { /* settle the initial values, as the master does */
        for (int i = 0; i < count; i++) {
            write_inputs(&slaves[order[i]]);
            read_outputs(&slaves[order[i]], slaves[order[i]].out);
        }
    }
    for (int i = 0; i < count; i++) {
        Slave *s = &slaves[order[i]];
        OK(s->exit_init(s->c))
        read_outputs(s, s->out);
    }
    printf("%.17g\n", slaves[rec_instance].out[rec_index]);
    double sum = 0.0;
    long long ns = 0, h_ns = (long long)(h * 1e9 + 0.5);
    for (long k = 0; k < n; k++) {
        double t = !strcmp(arithmetic, "sum") ? sum : !strcmp(arithmetic, "nanoseconds") ? ns / 1e9 : k * h;
        sum += h;
        ns += h_ns;
        for (int i = 0; i < count; i++) {
            Slave *s = &slaves[order[i]];
            if (k % s->decimation) continue;
            write_inputs(s);
            if (s->feedthrough) read_outputs(s, s->out);
            long steps = s->decimation < n - k ? s->decimation : n - k;
            OK(s->do_step(s->c, t, steps * h, 1))
            if (!s->feedthrough) {
                if (steps == 1) {
                    read_outputs(s, s->out);
                } else {
                    read_outputs(s, s->pending);
                    s->due = (int)(k + steps);
                }
            }
        }
        for (int i = 0; i < count; i++) {
            Slave *s = &slaves[order[i]];
            if (s->decimation > 1 && s->due == k + 1) memcpy(s->out, s->pending, sizeof(double) * (size_t)s->n_out);
        }
        printf("%.17g\n", slaves[rec_instance].out[rec_index]);
    }
    return 0;
}
