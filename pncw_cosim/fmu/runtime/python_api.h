/* The part of Python's C API the native runtime uses, resolved at run time with dlsym.
 *
 * The binary references no Python symbol at link time (it links with -z defs), so it loads
 * in a process that has no Python at all. Only functions of the 3.11 limited API are used
 * here, through pointers, so that the interpreter of a 3.11, 3.12 or 3.13 host serves; the
 * bundled interpreter's start (bundled.c) alone uses the 3.11 PyConfig.
 */
#ifndef PNCW_PYTHON_API_H
#define PNCW_PYTHON_API_H

#include <stddef.h>
#include <sys/types.h>

typedef struct _object PyObject;
typedef ssize_t Py_ssize_t;
typedef struct _ts PyThreadState;
typedef enum { PNCW_GIL_LOCKED, PNCW_GIL_UNLOCKED } PyGILState_STATE;

#define PNCW_PY_FILE_INPUT 257 /* Py_file_input */
#define PNCW_PYBUF_READ    0x100
#define PNCW_PYBUF_WRITE   0x200

/* X(return type, name, parameter list): every function the runtime calls */
#define PNCW_PYTHON_FUNCTIONS(X)                                         \
    X(int, Py_IsInitialized, (void))                                     \
    X(const char *, Py_GetVersion, (void))                               \
    X(PyGILState_STATE, PyGILState_Ensure, (void))                       \
    X(void, PyGILState_Release, (PyGILState_STATE))                      \
    X(PyThreadState *, PyEval_SaveThread, (void))                        \
    X(PyObject *, Py_CompileString, (const char *, const char *, int))   \
    X(PyObject *, PyEval_EvalCode, (PyObject *, PyObject *, PyObject *)) \
    X(PyObject *, PyEval_GetBuiltins, (void))                            \
    X(PyObject *, PyDict_New, (void))                                    \
    X(int, PyDict_SetItemString, (PyObject *, const char *, PyObject *)) \
    X(PyObject *, PyDict_GetItemString, (PyObject *, const char *))      \
    X(PyObject *, PyObject_GetAttrString, (PyObject *, const char *))    \
    X(PyObject *, PyObject_CallObject, (PyObject *, PyObject *))         \
    X(PyObject *, PyObject_Str, (PyObject *))                            \
    X(PyObject *, PyTuple_New, (Py_ssize_t))                             \
    X(int, PyTuple_SetItem, (PyObject *, Py_ssize_t, PyObject *))        \
    X(PyObject *, PyTuple_GetItem, (PyObject *, Py_ssize_t))             \
    X(PyObject *, PyList_New, (Py_ssize_t))                              \
    X(int, PyList_SetItem, (PyObject *, Py_ssize_t, PyObject *))         \
    X(Py_ssize_t, PyList_Size, (PyObject *))                             \
    X(PyObject *, PyList_GetItem, (PyObject *, Py_ssize_t))              \
    X(PyObject *, PyLong_FromLong, (long))                               \
    X(PyObject *, PyLong_FromUnsignedLongLong, (unsigned long long))     \
    X(long, PyLong_AsLong, (PyObject *))                                 \
    X(unsigned long long, PyLong_AsUnsignedLongLong, (PyObject *))       \
    X(PyObject *, PyFloat_FromDouble, (double))                          \
    X(double, PyFloat_AsDouble, (PyObject *))                            \
    X(PyObject *, PyUnicode_FromString, (const char *))                  \
    X(const char *, PyUnicode_AsUTF8AndSize, (PyObject *, Py_ssize_t *)) \
    X(PyObject *, PyBytes_FromStringAndSize, (const char *, Py_ssize_t)) \
    X(int, PyBytes_AsStringAndSize, (PyObject *, char **, Py_ssize_t *)) \
    X(PyObject *, PyMemoryView_FromMemory, (char *, Py_ssize_t, int))    \
    X(PyObject *, PyErr_Occurred, (void))                                \
    X(void, PyErr_Fetch, (PyObject **, PyObject **, PyObject **))        \
    X(void, PyErr_Clear, (void))                                         \
    X(void, Py_IncRef, (PyObject *))                                     \
    X(void, Py_DecRef, (PyObject *))

typedef struct {
#define PNCW_FIELD(ret, name, args) ret(*name) args;
    PNCW_PYTHON_FUNCTIONS(PNCW_FIELD)
#undef PNCW_FIELD
    int (*is_finalizing)(void); /* Py_IsFinalizing (3.13) or _Py_IsFinalizing; may be NULL */
} PythonApi;

/* Fill api from handle (a dlopen handle or RTLD_DEFAULT); the name of the first missing
 * function, or NULL when all were found. */
const char *pncw_resolve_python(void *handle, PythonApi *api);

/* Start the bundled interpreter (libpython loaded as handle, in a namespace of its own)
 * with home as its prefix and the n entries as its whole module search path, then run
 * after_start (Python source, may be NULL) in it; 0 on success, else -1 with the reason in
 * why. */
int pncw_start_bundled(void *handle, const char *home, const char *const entries[], int n,
                       const char *after_start, char *why, size_t why_size);

#endif
