/* The pthread keys of the bundled interpreter's namespace, handed to the host's libc.
 *
 * The namespace's own libc.so.6 keeps a key table of its own, but the keys' values live in
 * the thread's control block, which both libcs share: a key number of each would share one
 * slot, and the blocks for keys 32 and beyond would be allocated by one libc and freed by
 * the other as a thread exits. This small library is the first object of the namespace's
 * global scope (the first DT_NEEDED of its anchor, before libc.so.6), so libpython's and
 * every extension module's pthread_key_* and pthread_create bind here; the runtime then
 * hands in the host's functions (pncw_keys_configure), right after the namespace is loaded
 * and before Python starts: one key table and one allocator for the whole process, and the
 * namespace's threads are started by the host's libc too (the libc a thread ends in frees
 * its key blocks). Until then the namespace's own libc answers (dlsym(RTLD_NEXT)), and the
 * keys made so are counted.
 *
 * Built on its own (native_build.keys_shim_binary), exporting these six functions only.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <pthread.h>
#include <stdlib.h>

/* dlsym at its oldest version (glibc_compat.h binds the pthread_key_* references too, which
 * here are definitions) */
#if defined(__x86_64__) && defined(__GLIBC__)
__asm__(".symver dlsym,dlsym@GLIBC_2.2.5");
#endif

#define EXPORT __attribute__((visibility("default")))

typedef int (*KeyCreate)(pthread_key_t *, void (*)(void *));
typedef int (*KeyDelete)(pthread_key_t);
typedef void *(*KeyGet)(pthread_key_t);
typedef int (*KeySet)(pthread_key_t, const void *);
typedef void *(*ThreadStart)(void *);
typedef int (*ThreadCreate)(pthread_t *, const pthread_attr_t *, ThreadStart, void *);

static KeyCreate key_create;
static KeyDelete key_delete;
static KeyGet key_get;
static KeySet key_set;
static ThreadCreate thread_create;
static void (*ctype_init)(void); /* the namespace libc's per-thread tables */
static int made_before; /* keys the namespace's own libc made before the host's took over */

/* The namespace libc's own functions (the next definitions in the namespace's scope). */
static void *own(const char *name) { return dlsym(RTLD_NEXT, name); }

static void use_own(void) {
    if (!key_create) key_create = (KeyCreate)own("pthread_key_create");
    if (!key_delete) key_delete = (KeyDelete)own("pthread_key_delete");
    if (!key_get) key_get = (KeyGet)own("pthread_getspecific");
    if (!key_set) key_set = (KeySet)own("pthread_setspecific");
}

/* The host's four key functions (and its pthread_create) from now on; answers how many keys
 * were made before. */
EXPORT int pncw_keys_configure(KeyCreate create, KeyDelete remove, KeyGet get, KeySet set,
                               ThreadCreate start) {
    ctype_init = (void (*)(void))own("__ctype_init");
    __atomic_store_n(&thread_create, start, __ATOMIC_RELEASE);
    __atomic_store_n(&key_create, create, __ATOMIC_RELEASE);
    __atomic_store_n(&key_delete, remove, __ATOMIC_RELEASE);
    __atomic_store_n(&key_get, get, __ATOMIC_RELEASE);
    __atomic_store_n(&key_set, set, __ATOMIC_RELEASE);
    return made_before;
}

EXPORT int pthread_key_create(pthread_key_t *key, void (*destructor)(void *)) {
    KeyCreate create = __atomic_load_n(&key_create, __ATOMIC_ACQUIRE);
    if (!create) {
        use_own();
        create = key_create;
        if (!create) return EAGAIN;
        __atomic_add_fetch(&made_before, 1, __ATOMIC_RELAXED);
    }
    return create(key, destructor);
}

EXPORT int pthread_key_delete(pthread_key_t key) {
    KeyDelete remove = __atomic_load_n(&key_delete, __ATOMIC_ACQUIRE);
    if (!remove) use_own(), remove = key_delete;
    return remove ? remove(key) : EINVAL;
}

EXPORT void *pthread_getspecific(pthread_key_t key) {
    KeyGet get = __atomic_load_n(&key_get, __ATOMIC_ACQUIRE);
    if (!get) use_own(), get = key_get;
    return get ? get(key) : NULL;
}

EXPORT int pthread_setspecific(pthread_key_t key, const void *value) {
    KeySet set = __atomic_load_n(&key_set, __ATOMIC_ACQUIRE);
    if (!set) use_own(), set = key_set;
    return set ? set(key, value) : EINVAL;
}

/* The threads the namespace starts are the host libc's too: a thread ends in the libc that
 * started it, which frees its key blocks (those of keys 32 and beyond) with its own free and
 * calls the destructors of its own key table; the namespace's libc would free the host's
 * blocks. A host's thread gets the namespace libc's ctype tables first (as the runtime
 * gives them to every host thread that runs Python). */
typedef struct {
    ThreadStart start;
    void *argument;
} Start;

static void *host_thread(void *data) {
    Start start = *(Start *)data;
    free(data);
    if (ctype_init) ctype_init();
    return start.start(start.argument);
}

EXPORT int pthread_create(pthread_t *thread, const pthread_attr_t *attributes, ThreadStart start,
                          void *argument) {
    ThreadCreate create = __atomic_load_n(&thread_create, __ATOMIC_ACQUIRE);
    if (!create) {
        ThreadCreate mine = (ThreadCreate)own("pthread_create");
        return mine ? mine(thread, attributes, start, argument) : EAGAIN;
    }
    Start *data = malloc(sizeof *data);
    if (!data) return EAGAIN;
    *data = (Start){start, argument};
    int result = create(thread, attributes, host_thread, data);
    if (result != 0) free(data);
    return result;
}
