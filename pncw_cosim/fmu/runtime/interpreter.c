/* Finding or starting the process's Python (interpreter.h), and where the bundled one runs.
 *
 * The bundled CPython and everything it loads live in a link-map namespace of their own
 * (dlmopen): no symbol of it is visible to the host, no symbol of the host's binds to it, so
 * a host's own libpython, loaded or started before or after, is left alone. Its files are
 * loaded from the first place that works: memory (sealed memfds, nothing on disk), a private
 * folder in TMPDIR, /tmp or XDG_RUNTIME_DIR, the FMU's extraction folder in place.
 */
#define _GNU_SOURCE
#include "interpreter.h"

#include <dirent.h>
#include <dlfcn.h>
#include <elf.h>
#include <errno.h>
#include <limits.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "glibc_compat.h"
#include "platform.h"

#define BUNDLED_LIBRARY "libpython3.11.so.1.0"
#define BUNDLED_ZIP     "python311.zip"
#define KEYS_LIBRARY    "pncw-keys.so" /* keys_shim.c: the namespace's pthread keys */
#define BUNDLED_VERSION "3.11."
#define FOLDER_PREFIX   "pncw-cosim-python-"
#define MAX_CARRIED     64  /* libraries.txt: more than any interpreter needs */
#define MAX_EXTENSIONS  256 /* lib-dynload: idem */
#define SHARED_ABI      1   /* raise with the SONAME's number when PncwShared changes */
#define SHARED_MAGIC    0x706e63772d726e31ULL /* "pncw-rn1": our struct, not a namesake's */
#define STATIC_TLS      "cannot allocate memory in static TLS block"

enum { NOT_LOOKED_FOR = 0, USABLE = 1, UNUSABLE = -1 };
enum { HOST = 1, BUNDLED = 2 };

/* The process-wide state: the one in the first runtime binary loaded serves every binary. */
typedef struct {
    unsigned long long magic;
    int abi;
    size_t size;
    pthread_mutex_t lock; /* start-up, across binaries */
    int state;
    int kind;
    long namespace_id;     /* the bundled interpreter's */
    void *libpython;       /* its handle there, or the host's (RTLD_DEFAULT included) */
    char why[2048];        /* state UNUSABLE: why */
    char folder[PATH_MAX]; /* a private copy, removed at exit */
} PncwShared;

static PncwShared own_shared = {SHARED_MAGIC,
                                SHARED_ABI,
                                sizeof(PncwShared),
                                PTHREAD_MUTEX_INITIALIZER,
                                NOT_LOOKED_FOR,
                                0,
                                0,
                                NULL,
                                "",
                                ""};
/* Exported under its name for the other binaries; this one uses own_shared, bound here (a
 * preloaded namesake of the exported symbol would otherwise take the place of ours). */
extern __attribute__((visibility("default"), alias("own_shared"))) PncwShared pncw_runtime_shared;

PythonApi P;
static int api_ready = 0; /* P filled from the shared libpython handle */
/* The namespace's own libc sets up its per-thread ctype tables only in threads it starts:
 * a host's thread calls this before it first runs the bundled Python (else isalpha & co.
 * read through a NULL table). NULL for a host's interpreter. */
static void (*namespace_thread_init)(void);
static __thread int thread_has_state = 0; /* this thread's Python thread state is kept */

/* Whether the symbol at state is a PncwShared of ours: an object of that size (its symbol
 * table says), then our magic, ABI and size inside (an object with the same SONAME from
 * elsewhere may export anything under the name). */
static int ours(PncwShared *state) {
    Dl_info info;
    const Elf64_Sym *symbol = NULL;
    if (!dladdr1(state, &info, (void **)&symbol, RTLD_DL_SYMENT) || !symbol) return 0;
    if (symbol->st_size != sizeof *state || (void *)state != info.dli_saddr) return 0;
    return state->magic == SHARED_MAGIC && state->abi == SHARED_ABI && state->size == sizeof *state;
}

static PncwShared *shared(void) {
    static PncwShared *found;
    if (found) return found;
    void *first = dlopen(PNCW_SONAME, RTLD_NOW | RTLD_NOLOAD); /* matched by SONAME */
    PncwShared *state = first ? (PncwShared *)dlsym(first, "pncw_runtime_shared") : NULL;
    if (!state || (state != &own_shared && !ours(state)))
        state = &own_shared; /* none (or not ours): this binary's own */
    found = state;
    return found;
}

const char *pncw_python_why(void) { return shared()->why; }

const char *pncw_resolve_python(void *handle, PythonApi *api) {
#define PNCW_RESOLVE(ret, name, args)              \
    api->name = (ret(*) args)dlsym(handle, #name); \
    if (!api->name) return #name;
    PNCW_PYTHON_FUNCTIONS(PNCW_RESOLVE)
#undef PNCW_RESOLVE
    api->is_finalizing = (int (*)(void))dlsym(handle, "Py_IsFinalizing");
    if (!api->is_finalizing) api->is_finalizing = (int (*)(void))dlsym(handle, "_Py_IsFinalizing");
    return NULL;
}

/* The version string of the interpreter is one the FMU's Python runs on. */
static int supported_version(const char *version) {
    int major = 0, minor = 0;
    if (sscanf(version, "%d.%d", &major, &minor) != 2) return 0;
    if (strstr(version, "free-threading")) return 0;
    return major == 3 && minor >= 11 && minor <= 13;
}

/* Fill P from handle and check the version: USABLE, or UNUSABLE with why. */
static int use_interpreter(PncwShared *s, void *handle, const char *origin) {
    /* the version first: an old Python lacks functions, and its version says more */
    const char *(*get_version)(void) = (const char *(*)(void))dlsym(handle, "Py_GetVersion");
    const char *version = get_version ? get_version() : "of unknown version";
    if (!supported_version(version)) {
        snprintf(s->why, sizeof s->why,
                 "the %s Python is %.*s%s: this FMU runs on CPython 3.11 to 3.13 with the GIL "
                 "(no free-threaded build)%s",
                 origin, (int)strcspn(version, " "), version,
                 strstr(version, "free-threading") ? " (free-threaded)" : "",
                 strcmp(origin, "host's") ? ""
                                          : "; " PNCW_PYTHON_VARIABLE
                                            "=bundled runs it on the CPython it carries instead");
        return UNUSABLE;
    }
    const char *missing = pncw_resolve_python(handle, &P);
    if (missing) {
        snprintf(s->why, sizeof s->why, "the %s Python has no %s", origin, missing);
        return UNUSABLE;
    }
    s->libpython = handle;
    api_ready = 1;
    return USABLE;
}

/* "3.11.7" of a version string "3.11.7 (main, ...)". */
static const char *version_number(void) {
    static char number[32];
    const char *version = P.Py_GetVersion();
    snprintf(number, sizeof number, "%.*s", (int)strcspn(version, " "), version);
    return number;
}

static int started(void *handle) {
    int (*initialized)(void) = (int (*)(void))dlsym(handle, "Py_IsInitialized");
    return initialized && initialized();
}

/* The host's started libpython, opened locally (RTLD_LOCAL) by the host: found in the maps
 * without promoting it, and promoted to global only once found started (its extension
 * modules need its symbols). A libpython loaded but not started is left as it is. */
static void *mapped_started_libpython(void) {
    FILE *maps = fopen("/proc/self/maps", "re");
    if (!maps) return NULL;
    char line[PATH_MAX + 128];
    void *found = NULL;
    while (!found && fgets(line, sizeof line, maps)) {
        char *path = strchr(line, '/');
        if (!path || !strstr(path, "/libpython3.")) continue;
        path[strcspn(path, "\n")] = '\0';
        void *handle = dlopen(path, RTLD_NOW | RTLD_NOLOAD);
        if (handle && started(handle)) found = dlopen(path, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL);
        if (handle) dlclose(handle);
    }
    fclose(maps);
    return found;
}

/* --- the bundled interpreter's files --------------------------------------------------------- */

typedef struct {
    char source[PATH_MAX]; /* resources/python */
    char carried[MAX_CARRIED][PATH_MAX / 4];
    int n_carried;
    char tried[2048];                          /* each place tried and why it did not serve */
    int fds[MAX_CARRIED + MAX_EXTENSIONS + 3]; /* the memory place's memfds: keys, zip, libpython */
    int n_fds;
    int stop; /* a cause no other place can cure: try no more */
} Plan;

/* A memfd of the memory place, kept to be closed if the place fails. */
static int keep_fd(Plan *plan, int fd) {
    if (fd >= 0) plan->fds[plan->n_fds++] = fd;
    return fd;
}

static void close_fds(Plan *plan) {
    while (plan->n_fds > 0) close(plan->fds[--plan->n_fds]);
}

static void tried(Plan *plan, const char *place, const char *why) {
    if (strstr(why, STATIC_TLS)) plan->stop = 1; /* the process's, not the place's: no cure */
    size_t n = strlen(plan->tried);
    snprintf(plan->tried + n, sizeof plan->tried - n, "%s%s: %s", n ? "; " : "", place, why);
}

/* resources/python/libraries.txt: the carried libraries' file names, in load order. */
static int read_carried(Plan *plan, char *why, size_t why_size) {
    char path[PATH_MAX], line[256];
    snprintf(path, sizeof path, "%s/libraries.txt", plan->source);
    if (access(path, F_OK) != 0) return 0; /* nothing carried */
    off_t size = 0;
    int fd = pncw_open_regular(path, &size, why, why_size);
    FILE *file = fd >= 0 ? fdopen(fd, "r") : NULL;
    if (!file) {
        if (fd >= 0) close(fd);
        return -1;
    }
    int ok = 1;
    while (ok && fgets(line, sizeof line, file)) {
        line[strcspn(line, "\r\n")] = '\0';
        if (!line[0]) continue;
        if (strchr(line, '/') || line[0] == '.' || plan->n_carried == MAX_CARRIED) {
            snprintf(why, why_size,
                     "resources/python/libraries.txt: entry %.60s is not a file "
                     "name in resources/python/lib (or more than %d entries)",
                     line, MAX_CARRIED);
            ok = 0;
        } else {
            snprintf(plan->carried[plan->n_carried++], sizeof plan->carried[0], "%s", line);
        }
    }
    fclose(file);
    return ok ? 0 : -1;
}

/* Load the keys library, the carried libraries then libpython (paths), hand the namespace's
 * pthread keys to the host's libc, and start Python on the search path entries: USABLE, 0
 * when the namespace could not be made (the place does not serve: why), or UNUSABLE (the
 * interpreter failed: s->why). */
static int start_from(PncwShared *s, const char *const paths[], int n, const char *home,
                      const char *const entries[], int n_entries, const char *after_start,
                      char *why, size_t why_size) {
    long id = 0;
    void *first = pncw_load_namespace(paths, n, &id, why, why_size);
    if (!first) return 0;
    void *libpython = pncw_loaded_in(id, paths[n - 1]);
    if (!libpython) {
        snprintf(why, why_size, "libpython is not in the new namespace");
        return 0;
    }
    if (pncw_keys_to_host(id, paths[0], why, why_size) < 0) return 0;
    s->namespace_id = id;
    if (use_interpreter(s, libpython, "bundled") != USABLE) return UNUSABLE;
    if (pncw_start_bundled(libpython, home, entries, n_entries, after_start, s->why,
                           sizeof s->why) != 0)
        return UNUSABLE;
    s->kind = BUNDLED;
    return USABLE;
}

/* A module name from an extension module's file name (math.cpython-311-x86_64-linux-gnu.so),
 * or 0 when it is not one. */
static int extension_name(const char *file, char *name, size_t size) {
    size_t n = strcspn(file, ".");
    if (n == 0 || n >= size || strcmp(file + strlen(file) - 3, ".so") != 0) return 0;
    for (size_t i = 0; i < n; i++)
        if (!(file[i] == '_' || (file[i] >= 'a' && file[i] <= 'z') ||
              (file[i] >= 'A' && file[i] <= 'Z') || (file[i] >= '0' && file[i] <= '9')))
            return 0;
    memcpy(name, file, n);
    name[n] = '\0';
    return 1;
}

/* Whether every extension module in folder/lib-dynload is a whole ELF object (as the
 * libraries: a truncated one would crash the host at its import); else 0 with why. */
static int extensions_whole(const char *folder, char *why, size_t why_size) {
    char dynload[PATH_MAX], file[PATH_MAX], name[128];
    snprintf(dynload, sizeof dynload, "%s/lib-dynload", folder);
    DIR *dir = opendir(dynload);
    struct dirent *entry;
    int ok = 1;
    while (ok && dir && (entry = readdir(dir))) {
        if (!extension_name(entry->d_name, name, sizeof name)) continue;
        snprintf(file, sizeof file, "%s/%s", dynload, entry->d_name);
        ok = pncw_library_whole(file, why, why_size);
    }
    if (dir) closedir(dir);
    return ok;
}

/* The files of a folder place (a private copy or the extraction folder): paths to load. */
static int start_from_folder(PncwShared *s, Plan *plan, const char *folder, char *why,
                             size_t why_size) {
    static char paths[MAX_CARRIED + 2][PATH_MAX]; /* under the shared lock */
    const char *list[MAX_CARRIED + 2];
    int n = plan->n_carried + 2; /* the keys library, the carried ones, libpython */
    snprintf(paths[0], sizeof paths[0], "%s/%s", folder, KEYS_LIBRARY);
    for (int i = 0; i < plan->n_carried; i++)
        snprintf(paths[i + 1], sizeof paths[i + 1], "%s/lib/%s", folder, plan->carried[i]);
    snprintf(paths[n - 1], sizeof paths[0], "%s/%s", folder, BUNDLED_LIBRARY);
    for (int i = 0; i < n; i++) list[i] = paths[i];
    for (int i = 0; i < n; i++) /* whole, regular: else a hang or a crash */
        if (!pncw_library_whole(paths[i], why, why_size)) return 0;
    if (!extensions_whole(folder, why, why_size)) return 0;
    char zip[PATH_MAX], dynload[PATH_MAX];
    snprintf(zip, sizeof zip, "%s/%s", folder, BUNDLED_ZIP);
    snprintf(dynload, sizeof dynload, "%s/lib-dynload", folder);
    off_t size = 0;
    int fd = pncw_open_regular(zip, &size, why, why_size);
    if (fd < 0) return 0;
    close(fd);
    const char *entries[] = {zip, dynload};
    return start_from(s, list, n, folder, entries, 2, NULL, why, why_size);
}

/* The Python that installs the finder of the in-memory extension modules: name -> path. */
static char *finder_source(Plan *plan, const char *source, char *why, size_t why_size) {
    char folder[PATH_MAX];
    snprintf(folder, sizeof folder, "%s/lib-dynload", source);
    DIR *dir = opendir(folder);
    size_t size = 1 << 16, used = 0;
    char *code = malloc(size);
    if (!code) return NULL;
    used += (size_t)snprintf(code, size,
                             "import sys\n"
                             "from _frozen_importlib import ModuleSpec\n"
                             "from _frozen_importlib_external import ExtensionFileLoader\n"
                             "class PncwMemoryExtensions:\n"
                             "    \"\"\"The bundled CPython's extension modules, in memory.\"\"\"\n"
                             "    spec, loader = ModuleSpec, ExtensionFileLoader\n"
                             "    paths = {\n");
    struct dirent *entry;
    int count = 0, ok = 1;
    while (ok && dir && (entry = readdir(dir))) {
        char name[128], file[PATH_MAX], path[64];
        if (!extension_name(entry->d_name, name, sizeof name)) continue;
        snprintf(file, sizeof file, "%s/%s", folder, entry->d_name);
        if (count == MAX_EXTENSIONS) {
            snprintf(why, why_size, "more than %d extension modules in lib-dynload",
                     MAX_EXTENSIONS);
            ok = 0;
            break;
        }
        int fd = keep_fd(plan, pncw_memory_copy(file, entry->d_name, 1, why, why_size));
        if (fd < 0) {
            ok = 0;
            break;
        }
        pncw_descriptor_path(fd, path, sizeof path);
        used += (size_t)snprintf(code + used, size - used, "        '%s': '%s',\n", name, path);
        count++;
        if (used + 512 > size) {
            ok = 0;
            snprintf(why, why_size, "too many extension modules");
        }
    }
    if (dir) closedir(dir);
    if (!ok) {
        free(code);
        return NULL;
    }
    snprintf(code + used, size - used,
             "    }\n"
             "    @classmethod\n"
             "    def find_spec(cls, name, path=None, target=None):\n"
             "        origin = cls.paths.get(name)\n"
             "        if origin is None:\n"
             "            return None\n"
             "        return cls.spec(name, cls.loader(name, origin), origin=origin)\n"
             "sys.meta_path.append(PncwMemoryExtensions)\n"
             "del sys, ModuleSpec, ExtensionFileLoader, PncwMemoryExtensions\n");
    return code;
}

/* Memory: every file in a sealed memfd, loaded through /proc/self/fd/N. The descriptors stay
 * open for the process's life (the zip is read, extension modules loaded, on demand). */
static int start_from_memory(PncwShared *s, Plan *plan, char *why, size_t why_size) {
    char paths[MAX_CARRIED + 2][64], file[PATH_MAX], zip[64];
    const char *list[MAX_CARRIED + 2];
    int n = plan->n_carried + 2; /* the keys library, the carried ones, libpython */
    for (int i = 0; i < n; i++) {
        int carried = i > 0 && i < n - 1;
        const char *name = carried ? plan->carried[i - 1] : i ? BUNDLED_LIBRARY : KEYS_LIBRARY;
        snprintf(file, sizeof file, "%s/%s%s", plan->source, carried ? "lib/" : "", name);
        int fd = keep_fd(plan, pncw_memory_copy(file, name, 1, why, why_size));
        if (fd < 0) return close_fds(plan), 0;
        pncw_descriptor_path(fd, paths[i], sizeof paths[i]);
        list[i] = paths[i];
    }
    snprintf(file, sizeof file, "%s/%s", plan->source, BUNDLED_ZIP);
    int fd = keep_fd(plan, pncw_memory_copy(file, BUNDLED_ZIP, 0, why, why_size));
    if (fd < 0) return close_fds(plan), 0;
    pncw_descriptor_path(fd, zip, sizeof zip);
    char *finder = finder_source(plan, plan->source, why, why_size);
    if (!finder) return close_fds(plan), 0;
    const char *entries[] = {zip};
    int result = start_from(s, list, n, plan->source, entries, 1, finder, why, why_size);
    free(finder);
    if (result != USABLE) close_fds(plan); /* on success they serve for the process's life */
    return result;
}

static void remove_private_folder(void) {
    PncwShared *s = shared();
    if (s->folder[0]) pncw_remove_tree(s->folder); /* the mapped files stay valid until exit */
}

/* A private copy in root: USABLE, UNUSABLE, or 0 (the place does not serve: tried). */
static int start_from_copy(PncwShared *s, Plan *plan, const char *label, const char *root) {
    char place[PATH_MAX + 64], why[PNCW_WHY];
    size_t length = strlen(root); /* a long one cut in the middle: the line stays readable */
    if (length > 160)
        snprintf(place, sizeof place, "%s%s%.70s...%s", label ? label : "", label ? " " : "", root,
                 root + length - 70);
    else
        snprintf(place, sizeof place, "%s%s%s", label ? label : "", label ? " " : "", root);
    if (!pncw_folder_usable(root, why, sizeof why)) {
        tried(plan, place, why);
        return 0;
    }
    pncw_reclaim(root, FOLDER_PREFIX);
    if (pncw_private_folder(root, FOLDER_PREFIX, s->folder, sizeof s->folder) != 0) {
        snprintf(why, sizeof why, "cannot make a private folder there: %s",
                 errno == ENAMETOOLONG ? "its path would be too long" : strerror(errno));
        tried(plan, place, why);
        return 0; /* nothing made: nothing to remove (s->folder is "") */
    }
    if (pncw_copy_tree(plan->source, s->folder) != 0) {
        snprintf(why, sizeof why, "cannot copy the interpreter there: %s", strerror(errno));
        tried(plan, place, why);
        pncw_remove_tree(s->folder); /* made by mkdtemp just now: ours */
        s->folder[0] = '\0';
        return 0;
    }
    atexit(remove_private_folder);
    int result = start_from_folder(s, plan, s->folder, why, sizeof why);
    if (result == 0) {
        tried(plan, place, why);
        pncw_remove_tree(s->folder);
        s->folder[0] = '\0';
    }
    return result;
}

/* Start the interpreter the FMU carries in resources/python, from the first place that works. */
static int start_bundled(PncwShared *s, const char *resources, char *line, size_t size) {
    static Plan plan; /* under the shared lock */
    memset(&plan, 0, sizeof plan);
    snprintf(plan.source, sizeof plan.source, "%s/python", resources);
    char library[PATH_MAX], why[PNCW_WHY];
    snprintf(library, sizeof library, "%s/%s", plan.source, BUNDLED_LIBRARY);
    if (!pncw_readable(library)) {
        snprintf(s->why, sizeof s->why,
                 "the process has no Python and this FMU carries none (%s is missing: it was "
                 "built without a shared libpython); run it in a Python host",
                 library);
        return UNUSABLE;
    }
    if (read_carried(&plan, s->why, sizeof s->why) != 0) return UNUSABLE;
    int result = 0;
    if (!pncw_memory_usable(why, sizeof why)) {
        tried(&plan, "memory", why);
    } else if ((result = start_from_memory(s, &plan, why, sizeof why)) == 0) {
        tried(&plan, "memory", why);
    } else if (result == USABLE) {
        snprintf(line, size,
                 "the bundled CPython %s runs from memory (sealed memfds): "
                 "nothing of it on disk",
                 version_number());
    }
    const char *tmpdir = getenv("TMPDIR"), *runtime = getenv("XDG_RUNTIME_DIR");
    const char *labels[] = {"TMPDIR", "/tmp", "XDG_RUNTIME_DIR"};
    const char *roots[] = {tmpdir && *tmpdir ? tmpdir : NULL, "/tmp",
                           runtime && *runtime ? runtime : NULL};
    for (int i = 0; result == 0 && !plan.stop && i < 3; i++) {
        if (!roots[i]) {
            tried(&plan, labels[i], "not set");
        } else if (i == 1 && roots[0] && !strcmp(roots[0], "/tmp")) {
            continue; /* TMPDIR was /tmp */
        } else if ((result = start_from_copy(s, &plan, i == 1 ? NULL : labels[i], roots[i])) ==
                   USABLE) {
            snprintf(line, size,
                     "the bundled CPython %s runs from the private folder %s "
                     "(removed at exit)%s%s",
                     version_number(), s->folder, plan.tried[0] ? "; not from " : "", plan.tried);
        }
    }
    if (result == 0 && !plan.stop) {
        if (!pncw_folder_executable(plan.source, why, sizeof why)) {
            tried(&plan, "the extraction folder", why);
        } else if ((result = start_from_folder(s, &plan, plan.source, why, sizeof why)) == 0) {
            tried(&plan, "the extraction folder", why);
        } else if (result == USABLE) {
            snprintf(line, size,
                     "the bundled CPython %s runs from the FMU's extraction folder "
                     "%s: do not delete it while this process runs; not from %s",
                     version_number(), plan.source, plan.tried);
        }
    }
    if (result == 0 && plan.stop)
        snprintf(s->why, sizeof s->why,
                 "the bundled CPython cannot start in this process: the C library of its "
                 "namespace finds no room left in the static TLS block (the host has made "
                 "many dlmopen namespaces already); start the host with "
                 "GLIBC_TUNABLES=glibc.rtld.nns=16 in its environment (more room per namespace)");
    else if (result == 0)
        snprintf(s->why, sizeof s->why, "no place can run the bundled CPython: %s", plan.tried);
    return result ? result : UNUSABLE;
}

/* The rule of interpreter.h, once per process. */
static int find_python(PncwShared *s, const char *resources, char *line, size_t size) {
    const char *choice = getenv(PNCW_PYTHON_VARIABLE);
    int forced = choice && !strcmp(choice, "bundled");
    if (choice && *choice && !forced) {
        snprintf(s->why, sizeof s->why, "%s = '%.40s': expected 'bundled' or unset",
                 PNCW_PYTHON_VARIABLE, choice);
        return UNUSABLE;
    }
    void *host = NULL;
    if (!forced) host = started(RTLD_DEFAULT) ? RTLD_DEFAULT : mapped_started_libpython();
    if (!forced && (host || started(RTLD_DEFAULT))) {
        s->kind = HOST;
        int state = use_interpreter(s, host, "host's");
        if (state == USABLE)
            snprintf(line, size,
                     "runs on the host's CPython %s, started by the host (" PNCW_PYTHON_VARIABLE
                     "=bundled would run the CPython the FMU carries)",
                     version_number());
        return state;
    }
    int state = start_bundled(s, resources, line, size);
    if (state == USABLE) {
        size_t n = strlen(line);
        snprintf(line + n, size - n, "; chosen because %s",
                 forced ? PNCW_PYTHON_VARIABLE " = bundled" : "the host has no started Python");
    }
    return state;
}

/* The line of a binary whose first instance finds the interpreter chosen by another's. */
static void chosen_line(const PncwShared *s, char *line, size_t size) {
    snprintf(line, size, "runs on the process's CPython %s, %s", version_number(),
             s->kind == HOST ? "the host's"
                             : "carried by the FMU that started it first (one per process)");
}

int pncw_python_ensure(const char *resources, char *start_line, size_t size) {
    PncwShared *s = shared();
    start_line[0] = '\0';
    pthread_mutex_lock(&s->lock);
    if (s->state == NOT_LOOKED_FOR) s->state = find_python(s, resources, start_line, size);
    int state = s->state;
    if (state == USABLE && !api_ready) { /* another binary found it: its functions, here */
        const char *missing = pncw_resolve_python(s->libpython, &P);
        api_ready = missing == NULL;
        if (missing)
            state = UNUSABLE;
        else
            chosen_line(s, start_line, size);
    }
    if (state == USABLE && s->kind == BUNDLED && !namespace_thread_init)
        namespace_thread_init = (void (*)(void))dlsym(s->libpython, "__ctype_init");
    pthread_mutex_unlock(&s->lock);
    return state;
}

int pncw_python_gone(void) {
    PncwShared *s = shared();
    return api_ready && s->state == USABLE &&
           (!P.Py_IsInitialized() || (P.is_finalizing && P.is_finalizing()));
}

static int python_usable(void) {
    return api_ready && shared()->state == USABLE && P.Py_IsInitialized() &&
           !(P.is_finalizing && P.is_finalizing());
}

int pncw_gil_take(PyGILState_STATE *gil) {
    if (!python_usable()) return 0;
    if (!thread_has_state) {
        if (namespace_thread_init) namespace_thread_init();
        PyGILState_STATE first = P.PyGILState_Ensure();
        thread_has_state = 1;
        if (first == PNCW_GIL_UNLOCKED) P.PyEval_SaveThread(); /* keep it, release the GIL */
    }
    *gil = P.PyGILState_Ensure();
    return 1;
}

#ifdef PNCW_NO_BUNDLED_PYTHON
int pncw_start_bundled(void *handle, const char *home, const char *const entries[], int n,
                       const char *after_start, char *why, size_t why_size) {
    (void)handle, (void)home, (void)entries, (void)n, (void)after_start;
    snprintf(why, why_size, "this FMU was built without a bundled Python: run it in a Python host");
    return -1;
}
#endif
