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

int pncw_start_bundled(void *handle, const char *folder, char *why, size_t why_size);

#define RESOLVE(name)                                                                      \
    __typeof__(name) *p_##name = (__typeof__(name) *)dlsym(handle, #name);                 \
    if (!p_##name) {                                                                       \
        snprintf(why, why_size, "the bundled libpython has no %s", #name);               \
        return -1;                                                                         \
    }

static int failed(PyStatus status, const char *step, char *why, size_t why_size) {
    snprintf(why, why_size, "starting the bundled Python failed at %s: %s", step,
             status.err_msg ? status.err_msg : "unknown error");
    return -1;
}

int pncw_start_bundled(void *handle, const char *folder, char *why, size_t why_size) {
    RESOLVE(PyConfig_InitIsolatedConfig)
    RESOLVE(PyConfig_SetBytesString)
    RESOLVE(PyConfig_Clear)
    RESOLVE(PyWideStringList_Append)
    RESOLVE(PyStatus_Exception)
    RESOLVE(Py_InitializeFromConfig)
    RESOLVE(Py_DecodeLocale)
    RESOLVE(PyMem_RawFree)
    RESOLVE(PyEval_SaveThread)

    PyConfig config;
    p_PyConfig_InitIsolatedConfig(&config); /* no signal handlers, locale and env untouched */
    config.site_import = 0;
    config.write_bytecode = 0;
    config.user_site_directory = 0;
    config.buffered_stdio = 0; /* nothing waits in a buffer for a Py_Finalize that never comes */
    PyStatus status = p_PyConfig_SetBytesString(&config, &config.home, folder);
    if (p_PyStatus_Exception(status)) {
        p_PyConfig_Clear(&config);
        return failed(status, "home", why, why_size);
    }
    const char *entries[] = {"python311.zip", "lib-dynload"};
    config.module_search_paths_set = 1;
    for (size_t i = 0; i < sizeof entries / sizeof entries[0]; i++) {
        char path[4096];
        snprintf(path, sizeof path, "%s/%s", folder, entries[i]);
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
    p_PyEval_SaveThread(); /* the GIL is taken per call, by any thread */
    return 0;
}
