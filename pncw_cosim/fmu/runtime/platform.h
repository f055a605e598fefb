/* What the runtime needs of the operating system, behind one small interface (POSIX:
 * platform_posix.c; Windows: platform_win32.c): loading libraries into a namespace of their
 * own, files in memory, private folders, process liveness, the FMU's own files. Paths are
 * UTF-8 everywhere (Windows: converted to UTF-16 at each system call). Where a facility has
 * no meaning on a platform it answers "not usable here" with the reason. */
#ifndef PNCW_PLATFORM_H
#define PNCW_PLATFORM_H

#include <stddef.h>
#include <sys/types.h>

#ifdef _WIN32
#include <limits.h>
#undef PATH_MAX
#define PATH_MAX 4096 /* UTF-8 bytes: MAX_PATH's 260 UTF-16 units need up to 780 */
#endif

#define PNCW_WHY           512                /* room for one reason */
#define PNCW_MAX_FILE      ((off_t)256 << 20) /* no file of an interpreter is larger */
#define PNCW_MAX_FILE_TEXT "256 MiB"

/* --- libraries ---------------------------------------------------------------------------- */

/* A new link-map namespace whose first object (its global scope: an anchor made here) loads,
 * in order, the libraries at paths (each a path another process cannot change under us); the
 * handle of that first object, its namespace in *namespace_id, or NULL with the reason in why.
 */
void *pncw_load_namespace(const char *const paths[], int n, long *namespace_id, char *why,
                          size_t why_size);

/* The handle of path, already loaded in namespace namespace_id; NULL if it is not. */
void *pncw_loaded_in(long namespace_id, const char *path);

/* The namespace's libc and the host's each keep a pthread key table, but both index one
 * per-thread array (in the thread's control block). The keys library at path shim, loaded
 * first in namespace namespace_id (keys_shim.c), takes every pthread_key_* and
 * pthread_create call of the namespace: from now on it hands them to the host's libc (one
 * key table, one allocator, and every thread ends in the host's libc, which frees its key
 * blocks).
 * Answers how many keys the namespace's own libc made before (0 expected), or -1 with the
 * reason in why. */
int pncw_keys_to_host(long namespace_id, const char *shim, char *why, size_t why_size);

/* --- files in memory ---------------------------------------------------------------------- */

/* Whether an executable memfd can be made here; else 0 with the reason in why. */
int pncw_memory_usable(char *why, size_t why_size);

/* A sealed, executable in-memory copy (named name) of the regular file at path (as
 * pncw_open_regular; library: a whole ELF object, as pncw_library_whole): its descriptor
 * (close-on-exec), or -1 with one line in why. */
int pncw_memory_copy(const char *path, const char *name, int library, char *why, size_t why_size);

/* The path through which a descriptor of this process is opened: /proc/self/fd/N. */
void pncw_descriptor_path(int fd, char *path, size_t size);

/* --- folders ------------------------------------------------------------------------------ */

/* Whether folder can hold a private copy that runs (exists, writable, not read-only, not
 * mounted noexec, not writable by others without the sticky bit); else 0, why says so. */
int pncw_folder_usable(const char *folder, char *why, size_t why_size);

/* Whether folder's files can be mapped executable (not mounted noexec); else 0, why. */
int pncw_folder_executable(const char *folder, char *why, size_t why_size);

/* Remove the private folders named prefix<pid>-XXXXXX in root that the current user's dead
 * processes left (pid gone, or its process started after the folder changed last: a reused
 * pid), and their lock files prefix<pid>[-n].lock; never following a link, never another
 * user's entry. The count removed. Windows: the folders only, judged by their owner mark
 * (pid and process creation time), in the user's own %TEMP%. */
int pncw_reclaim(const char *root, const char *prefix);

/* A new folder root/prefix<pid>-XXXXXX, mode 0700, into folder; 0, or -1 with errno. */
int pncw_private_folder(const char *root, const char *prefix, char *folder, size_t size);

/* Copy the tree from into the existing folder to (files and folders only, links skipped). */
int pncw_copy_tree(const char *from, const char *to);

/* Remove the tree at path, never following a link. */
void pncw_remove_tree(const char *path);

/* Whether path names a readable file. */
int pncw_readable(const char *path);

/* path opened for reading without blocking or following a link, only a regular file of at
 * most PNCW_MAX_FILE bytes: its descriptor (close-on-exec) and *size, or -1 with one line in
 * why naming the file. */
int pncw_open_regular(const char *path, off_t *size, char *why, size_t why_size);

/* Whether path is a regular file holding a whole ELF object (its header and every loaded
 * segment inside the file: a truncated one would crash the process when touched; Windows: a
 * whole x86-64 PE image, every section inside); else 0 with one line in why naming it. */
int pncw_library_whole(const char *path, char *why, size_t why_size);

/* --- the FMU's own files ------------------------------------------------------------------- */

/* fmuResourceLocation as a local path (malloc'd; NULL for no URI or a remote host): file:/,
 * file:// and file:/// URIs and plain paths, every %XX decoded, no trailing separator. On
 * Windows also file:///C:/... -> C:\... and file://host/share/... -> \\host\share\...
 * (backslashes: the Windows loader's altered search path needs them). */
char *pncw_resource_path(const char *uri);

/* The file name (without its folder) of the binary holding address, in name; "" if unknown. */
void pncw_binary_name(const void *address, char *name, size_t size);

#endif
