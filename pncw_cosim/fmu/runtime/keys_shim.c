/* The pthread keys of the bundled interpreter's namespace, handed to the host's libc.
 *
 * The namespace's own libc.so.6 keeps a key table of its own, but the keys' values live in
 * the thread's control block, which both libcs share: a key number of each would share one
 * slot, and the blocks for keys 32 and beyond would be allocated by one libc and freed by
 * the other as a thread exits. This small library is the first object of the namespace's
 * global scope (the first DT_NEEDED of its anchor, before libc.so.6), so libpython's and
 * every extension module's pthread_key_* bind here; the runtime then hands in the host's
 * four functions (pncw_keys_configure), right after the namespace is loaded and before
 * Python starts: one key table and one allocator for the whole process. Until then the
 * namespace's own libc answers (dlsym(RTLD_NEXT)), and the keys made so are counted.
 *
 * Built on its own (native_build.keys_shim_binary), exporting these five functions only.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <pthread.h>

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

static KeyCreate key_create;
static KeyDelete key_delete;
static KeyGet key_get;
static KeySet key_set;
static int made_before; /* keys the namespace's own libc made before the host's took over */

/* The namespace libc's own functions (the next definitions in the namespace's scope). */
static void *own(const char *name) { return dlsym(RTLD_NEXT, name); }

static void use_own(void) {
    if (!key_create) key_create = (KeyCreate)own("pthread_key_create");
    if (!key_delete) key_delete = (KeyDelete)own("pthread_key_delete");
    if (!key_get) key_get = (KeyGet)own("pthread_getspecific");
    if (!key_set) key_set = (KeySet)own("pthread_setspecific");
}

/* The host's four functions from now on; answers how many keys were made before. */
EXPORT int pncw_keys_configure(KeyCreate create, KeyDelete remove, KeyGet get, KeySet set) {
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
