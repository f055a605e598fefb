/* A host without Python that holds many pthread keys, and a thread started inside a dlmopen
 * namespace whose first object is the runtime's keys library (pncw-keys.so, keys_shim.c),
 * configured with the host's functions as the runtime configures it;
 * tests/test_foreign_python_hosts.py runs it in a subprocess (a crash is a signal exit).
 *
 * usage: namespace_thread_host COUNT KEYS_LIBRARY THREAD_LIBRARY
 *   COUNT host keys are made first (values set); THREAD_LIBRARY, loaded into the namespace,
 *   makes a key (with a destructor) there and starts a thread there that sets a value in it
 *   and ends. Prints "namespace-key: N" (its number), "namespace-destroyed: D" (the
 *   destructor calls), "host-keys: K of COUNT kept".
 * Compiled with -DTHREAD_LIBRARY: the library (its function run_thread).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>

#ifdef THREAD_LIBRARY
static pthread_key_t key;
static int destroyed;

static void destroy(void *value) {
    if (value) destroyed++;
}

static void *body(void *argument) {
    pthread_setspecific(key, argument);
    return NULL;
}

int run_thread(int *destroyed_count) {
    pthread_t thread;
    if (pthread_key_create(&key, destroy) || pthread_create(&thread, NULL, body, &key) ||
        pthread_join(thread, NULL))
        return -1;
    *destroyed_count = destroyed;
    return (int)key;
}
#else
#define MAX_KEYS 256

typedef int (*Configure)(void *, void *, void *, void *, void *);

int main(int argc, char **argv) {
    static pthread_key_t keys[MAX_KEYS];
    static char values[MAX_KEYS];
    int count = argc == 4 ? atoi(argv[1]) : 0, destroyed = 0;
    if (count < 1 || count > MAX_KEYS) {
        fprintf(stderr, "usage: %s COUNT KEYS_LIBRARY THREAD_LIBRARY\n", argv[0]);
        return 2;
    }
    for (int i = 0; i < count; i++)
        if (pthread_key_create(&keys[i], NULL) || pthread_setspecific(keys[i], &values[i])) return 2;
    void *shim = dlmopen(LM_ID_NEWLM, argv[2], RTLD_NOW | RTLD_LOCAL);
    Lmid_t id = 0;
    if (!shim || dlinfo(shim, RTLD_DI_LMID, &id) != 0) {
        fprintf(stderr, "dlmopen %s: %s\n", argv[2], dlerror());
        return 3;
    }
    Configure configure = (Configure)dlsym(shim, "pncw_keys_configure");
    if (!configure) return 3;
    printf("made-before: %d\n",
           configure(pthread_key_create, pthread_key_delete, pthread_getspecific,
                     pthread_setspecific, pthread_create));
    void *library = dlmopen(id, argv[3], RTLD_NOW | RTLD_LOCAL);
    int (*run_thread)(int *) = library ? (int (*)(int *))dlsym(library, "run_thread") : NULL;
    if (!run_thread) {
        fprintf(stderr, "dlmopen %s: %s\n", argv[3], dlerror());
        return 3;
    }
    printf("namespace-key: %d\n", run_thread(&destroyed));
    printf("namespace-destroyed: %d\n", destroyed);
    int kept = 0;
    for (int i = 0; i < count; i++) kept += pthread_getspecific(keys[i]) == &values[i];
    printf("host-keys: %d of %d kept\n", kept, count);
    return 0;
}
#endif
