/* Starting the interpreter an FMU carries, in a process that has no Python.
 *
 * Compiled against the headers of the interpreter it starts (the build interpreter, whose
 * libpython the FMU carries), because PyConfig's layout is version specific. No function is
 * referenced directly: each comes from the dlopen handle of that libpython.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <dlfcn.h>

#include "glibc_compat.h"
#include <stdio.h>
#include <string.h>

int pncw_start_bundled(void *handle, const char *home, const char *const entries[], int n,
                       const char *after_start, char *why, size_t why_size);

#define RESOLVE(name)                                                      \
    __typeof__(name) *p_##name = (__typeof__(name) *)dlsym(handle, #name); \
    if (!p_##name) {                                                       \
        snprintf(why, why_size, "the bundled libpython has no %s", #name); \
        return -1;                                                         \
    }

static int failed(PyStatus status, const char *step, char *why, size_t why_size) {
    snprintf(why, why_size, "starting the bundled Python failed at %s: %s", step,
             status.err_msg ? status.err_msg : "unknown error");
    return -1;
}

int pncw_start_bundled(void *handle, const char *home, const char *const entries[], int n,
                       const char *after_start, char *why, size_t why_size) {
    RESOLVE(PyConfig_InitIsolatedConfig)
    RESOLVE(PyConfig_SetBytesString)
    RESOLVE(PyConfig_Clear)
    RESOLVE(PyWideStringList_Append)
    RESOLVE(PyStatus_Exception)
    RESOLVE(Py_InitializeFromConfig)
    RESOLVE(Py_DecodeLocale)
    RESOLVE(PyMem_RawFree)
    RESOLVE(PyEval_SaveThread)
    RESOLVE(PyRun_SimpleStringFlags)

    PyConfig config;
    p_PyConfig_InitIsolatedConfig(&config); /* no signal handlers, locale and env untouched */
    config.site_import = 0;
    config.write_bytecode = 0;
    config.user_site_directory = 0;
    config.buffered_stdio = 0; /* nothing waits in a buffer for a Py_Finalize that never comes */
    PyStatus status = p_PyConfig_SetBytesString(&config, &config.home, home);
    if (p_PyStatus_Exception(status)) {
        p_PyConfig_Clear(&config);
        return failed(status, "home", why, why_size);
    }
    config.module_search_paths_set = 1; /* entries: paths, or /proc/self/fd/N of a zip */
    for (int i = 0; i < n; i++) {
        const char *path = entries[i];
        wchar_t *wide = p_Py_DecodeLocale(path, NULL);
        if (!wide) {
            p_PyConfig_Clear(&config);
            snprintf(why, why_size, "cannot decode the path %s", path);
            return -1;
        }
        status = p_PyWideStringList_Append(&config.module_search_paths, wide);
        p_PyMem_RawFree(wide);
        if (p_PyStatus_Exception(status)) {
            p_PyConfig_Clear(&config);
            return failed(status, "module_search_paths", why, why_size);
        }
    }
    status = p_Py_InitializeFromConfig(&config);
    p_PyConfig_Clear(&config);
    if (p_PyStatus_Exception(status)) {
        return failed(status, "Py_InitializeFromConfig", why, why_size);
    }
    if (after_start && p_PyRun_SimpleStringFlags(after_start, NULL) != 0) {
        snprintf(why, why_size, "the bundled Python started, but its module finder failed");
        p_PyEval_SaveThread();
        return -1;
    }
    p_PyEval_SaveThread(); /* the GIL is taken per call, by any thread */
    return 0;
}
