/* A host that embeds its own Python, opened with RTLD_LOCAL (as some tools load a scripting
 * runtime), then runs an FMU: the FMU must use that interpreter, not start a second one.
 *
 * usage: local_python_host LIBPYTHON BINARY URI GUID
 * prints the FMU's fmi2DoStep status and whether the host's interpreter was the one used
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...) {
    (void)e, (void)c;
    fprintf(stderr, "[%s %d] %s\n", n, (int)s, m);
}

int main(int argc, char **argv) {
    if (argc != 5) return 2;
    void *python = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!python) return 3;
    void (*initialize)(int) = (void (*)(int))dlsym(python, "Py_InitializeEx");
    void *(*save)(void) = (void *(*)(void))dlsym(python, "PyEval_SaveThread");
    int (*run)(const char *) = (int (*)(const char *))dlsym(python, "PyRun_SimpleString");
    int (*ensure)(void) = (int (*)(void))dlsym(python, "PyGILState_Ensure");
    void (*release)(int) = (void (*)(int))dlsym(python, "PyGILState_Release");
    initialize(0);
    run("import sys; sys.host_marker = 'the host interpreter'");
    save();
    void *lib = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
    if (!lib) return 3;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = ((fmi2InstantiateTYPE *)dlsym(lib, "fmi2Instantiate"))(
        "local", fmi2CoSimulation, argv[4], argv[3], &callbacks, 0, 0);
    if (!c) return 4;
    ((fmi2SetupExperimentTYPE *)dlsym(lib, "fmi2SetupExperiment"))(c, 0, 0.0, 0.0, 0, 0.0);
    ((fmi2EnterInitializationModeTYPE *)dlsym(lib, "fmi2EnterInitializationMode"))(c);
    ((fmi2ExitInitializationModeTYPE *)dlsym(lib, "fmi2ExitInitializationMode"))(c);
    int status = ((fmi2DoStepTYPE *)dlsym(lib, "fmi2DoStep"))(c, 0.0, 1e-3, 1);
    printf("doStep: %d\n", status);
    int gil = ensure();
    /* the FMU's modules live in the host's interpreter when it was the one used */
    run("import sys; print('shared:', any(n.startswith('pncw_cosim_') for n in sys.modules),"
        " getattr(sys, 'host_marker', None))");
    release(gil);
    return 0;
}
