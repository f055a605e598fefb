/* The platform layer on Linux (platform.h).
 *
 * Symbol versions: the binary must load on glibc 2.17 (docs/fmus.md), so the functions whose
 * only symbols are newer are reached through syscall(): memfd_create (2.27) and the stat
 * family (2.33); glibc_compat.h binds the dl functions to their old versions.
 */
#define _GNU_SOURCE
#include <dirent.h>
#include <dlfcn.h>
#include <elf.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <pthread.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <sys/syscall.h>
#include <unistd.h>

#include "glibc_compat.h"
#include "platform.h"

#ifndef MFD_CLOEXEC
#define MFD_CLOEXEC       0x0001U
#define MFD_ALLOW_SEALING 0x0002U
#endif
#ifndef MFD_NOEXEC_SEAL
#define MFD_NOEXEC_SEAL 0x0008U
#endif
#ifndef MFD_EXEC
#define MFD_EXEC 0x0010U
#endif
#ifndef F_ADD_SEALS
#define F_ADD_SEALS   1033
#define F_SEAL_SEAL   0x0001
#define F_SEAL_SHRINK 0x0002
#define F_SEAL_GROW   0x0004
#define F_SEAL_WRITE  0x0008
#endif

/* --- the stat family as system calls (the kernel's struct stat is glibc's on x86-64) ------- */

static int status_of(const char *path, struct stat *info) {
    return (int)syscall(SYS_newfstatat, AT_FDCWD, path, info, 0);
}

static int status_at(int dir, const char *name, struct stat *info) {
    return (int)syscall(SYS_newfstatat, dir, name, info, AT_SYMLINK_NOFOLLOW);
}

int pncw_readable(const char *path) {
    struct stat info;
    return status_of(path, &info) == 0 && S_ISREG(info.st_mode) && access(path, R_OK) == 0;
}

static const char *kind_of(mode_t mode) {
    if (S_ISREG(mode)) return "a file";
    if (S_ISDIR(mode)) return "a folder";
    if (S_ISFIFO(mode)) return "a FIFO";
    if (S_ISCHR(mode) || S_ISBLK(mode)) return "a device";
    if (S_ISSOCK(mode)) return "a socket";
    return "of an unknown kind";
}

/* The file at path opened for reading, never blocking (a FIFO), never through a link, only a
 * regular file of at most PNCW_MAX_FILE bytes (a device copies without end): its descriptor
 * and size, or -1 with one line in why naming the file. */
int pncw_open_regular(const char *path, off_t *size, char *why, size_t why_size) {
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_NOFOLLOW | O_CLOEXEC);
    if (fd < 0) {
        snprintf(why, why_size, "%s: %s", path,
                 errno == ELOOP ? "a symbolic link (not followed)" : strerror(errno));
        return -1;
    }
    struct stat info;
    const char *wrong = NULL;
    if (syscall(SYS_fstat, fd, &info) != 0)
        wrong = strerror(errno);
    else if (!S_ISREG(info.st_mode))
        wrong = kind_of(info.st_mode);
    else if (info.st_size > PNCW_MAX_FILE)
        wrong = "larger than " PNCW_MAX_FILE_TEXT;
    if (wrong) {
        snprintf(why, why_size, "%s: %s, expected a regular file", path, wrong);
        close(fd);
        return -1;
    }
    *size = info.st_size;
    return fd;
}

/* Whether the ELF object in fd (size bytes) is whole: a 64-bit ELF header of this machine
 * whose program headers and loaded segments lie in the file (a truncated one maps pages
 * past its end: SIGBUS when touched); else 0 with why. */
static int elf_whole(int fd, off_t size, char *why, size_t why_size) {
    Elf64_Ehdr eh;
    if (pread(fd, &eh, sizeof eh, 0) != (ssize_t)sizeof eh || memcmp(eh.e_ident, ELFMAG, SELFMAG) ||
        eh.e_ident[EI_CLASS] != ELFCLASS64 || eh.e_phentsize != sizeof(Elf64_Phdr) ||
        eh.e_phnum == 0 || eh.e_phnum > 256) {
        snprintf(why, why_size, "not a 64-bit ELF shared object");
        return 0;
    }
    if (eh.e_phoff > (uint64_t)size ||
        (uint64_t)size - eh.e_phoff < eh.e_phnum * sizeof(Elf64_Phdr)) {
        snprintf(why, why_size, "truncated (its program headers lie past its end)");
        return 0;
    }
    for (int i = 0; i < eh.e_phnum; i++) {
        Elf64_Phdr ph;
        if (pread(fd, &ph, sizeof ph, (off_t)(eh.e_phoff + i * sizeof ph)) != (ssize_t)sizeof ph)
            return snprintf(why, why_size, "unreadable: %s", strerror(errno)), 0;
        if (ph.p_type == PT_LOAD &&
            (ph.p_offset > (uint64_t)size || ph.p_filesz > (uint64_t)size - ph.p_offset)) {
            snprintf(why, why_size, "truncated (%lld bytes; a loaded segment ends at byte %llu)",
                     (long long)size, (unsigned long long)(ph.p_offset + ph.p_filesz));
            return 0;
        }
    }
    return 1;
}

int pncw_library_whole(const char *path, char *why, size_t why_size) {
    off_t size = 0;
    int fd = pncw_open_regular(path, &size, why, why_size);
    if (fd < 0) return 0;
    char reason[PNCW_WHY / 2];
    int ok = elf_whole(fd, size, reason, sizeof reason);
    if (!ok) snprintf(why, why_size, "%s: %s", path, reason);
    close(fd);
    return ok;
}

/* --- files in memory ---------------------------------------------------------------------- */

static int new_memory_file(const char *name, unsigned flags) {
#ifdef SYS_memfd_create
    return (int)syscall(SYS_memfd_create, name, flags);
#else
    (void)name, (void)flags;
    errno = ENOSYS;
    return -1;
#endif
}

/* An executable memfd: MFD_EXEC asked for where the kernel knows it (Linux 6.3: else
 * vm.memfd_noexec = 1 would seal it non-executable). */
static int executable_memory_file(const char *name) {
    int fd = new_memory_file(name, MFD_CLOEXEC | MFD_ALLOW_SEALING | MFD_EXEC);
    if (fd < 0 && errno == EINVAL) fd = new_memory_file(name, MFD_CLOEXEC | MFD_ALLOW_SEALING);
    return fd;
}

static int sysctl_value(const char *path) {
    FILE *file = fopen(path, "re");
    int value = -1;
    if (file) {
        if (fscanf(file, "%d", &value) != 1) value = -1;
        fclose(file);
    }
    return value;
}

int pncw_memory_usable(char *why, size_t why_size) {
    if (access("/proc/self/fd", X_OK) != 0) {
        snprintf(why, why_size, "/proc/self/fd is not reachable (/proc not mounted)");
        return 0;
    }
    int fd = executable_memory_file("pncw-cosim-probe");
    if (fd < 0) {
        int noexec = sysctl_value("/proc/sys/vm/memfd_noexec");
        if (errno == EACCES && noexec >= 2)
            snprintf(why, why_size, "vm.memfd_noexec = %d forbids an executable memfd", noexec);
        else
            snprintf(why, why_size, "memfd_create: %s", strerror(errno));
        return 0;
    }
    long page = sysconf(_SC_PAGESIZE);
    void *map = ftruncate(fd, page) == 0
                    ? mmap(NULL, (size_t)page, PROT_READ | PROT_EXEC, MAP_PRIVATE, fd, 0)
                    : MAP_FAILED;
    int mapped = map != MAP_FAILED;
    if (mapped)
        munmap(map, (size_t)page);
    else
        snprintf(why, why_size, "an in-memory file cannot be mapped executable: %s",
                 strerror(errno));
    close(fd);
    return mapped;
}

/* Copy in to out, at most PNCW_MAX_FILE bytes (a file growing meanwhile: an error). */
static int copy_descriptor(int in, int out) {
    char buffer[1 << 16];
    ssize_t n;
    off_t total = 0;
    while ((n = read(in, buffer, sizeof buffer)) > 0) {
        if ((total += n) > PNCW_MAX_FILE) {
            errno = EFBIG;
            return -1;
        }
        for (ssize_t done = 0; done < n;) {
            ssize_t written = write(out, buffer + done, (size_t)(n - done));
            if (written < 0 && errno == EINTR) continue;
            if (written <= 0) return -1;
            done += written;
        }
    }
    return n < 0 ? -1 : 0;
}

int pncw_memory_copy(const char *path, const char *name, int library, char *why, size_t why_size) {
    off_t size = 0;
    int in = pncw_open_regular(path, &size, why, why_size);
    if (in < 0) return -1;
    int fd = executable_memory_file(name);
    int ok = fd >= 0 && copy_descriptor(in, fd) == 0 &&
             fcntl(fd, F_ADD_SEALS, F_SEAL_SHRINK | F_SEAL_GROW | F_SEAL_WRITE | F_SEAL_SEAL) == 0;
    if (!ok) snprintf(why, why_size, "cannot copy %s into memory: %s", name, strerror(errno));
    close(in);
    struct stat info;
    char reason[PNCW_WHY / 2];
    if (ok && library && syscall(SYS_fstat, fd, &info) == 0 &&
        !elf_whole(fd, info.st_size, reason, sizeof reason)) {
        snprintf(why, why_size, "%s: %s", path, reason);
        ok = 0;
    }
    if (!ok && fd >= 0) close(fd);
    return ok ? fd : -1;
}

void pncw_descriptor_path(int fd, char *path, size_t size) {
    snprintf(path, size, "/proc/self/fd/%d", fd);
}

/* --- libraries: a namespace of their own -------------------------------------------------- */

/* The global scope of a dlmopen namespace is the search list of its first object, and
 * RTLD_GLOBAL is refused there (glibc: "invalid mode"). The extension modules of the bundled
 * CPython must find libpython in that scope, and libpython must find the carried libraries
 * it needs already loaded (by SONAME), and every pthread_key_* of the namespace must bind to
 * the keys library (keys_shim.c) before libc.so.6. So the namespace starts with an anchor: a
 * data-only shared object, made here, whose DT_NEEDED entries are the paths in order (the
 * keys library, the carried libraries, then libpython). */
static unsigned char *anchor_image(const char *const paths[], int n, size_t *size) {
    size_t strings = 1;
    for (int i = 0; i < n; i++) strings += strlen(paths[i]) + 1;
    size_t n_dyn = (size_t)n + 6;
    size_t header = sizeof(Elf64_Ehdr) + 3 * sizeof(Elf64_Phdr);
    size_t sym_at = header, hash_at = sym_at + sizeof(Elf64_Sym);
    size_t dyn_at = hash_at + 4 * sizeof(uint32_t), str_at = dyn_at + n_dyn * sizeof(Elf64_Dyn);
    *size = str_at + strings;
    unsigned char *image = calloc(1, *size);
    if (!image) return NULL;
    Elf64_Ehdr *eh = (Elf64_Ehdr *)image;
    memcpy(eh->e_ident, ELFMAG, SELFMAG);
    eh->e_ident[EI_CLASS] = ELFCLASS64;
    eh->e_ident[EI_DATA] = ELFDATA2LSB;
    eh->e_ident[EI_VERSION] = EV_CURRENT;
    eh->e_type = ET_DYN;
#if defined(__x86_64__)
    eh->e_machine = EM_X86_64;
#elif defined(__aarch64__)
    eh->e_machine = EM_AARCH64;
#endif
    eh->e_version = EV_CURRENT;
    eh->e_phoff = sizeof(Elf64_Ehdr);
    eh->e_ehsize = sizeof(Elf64_Ehdr);
    eh->e_phentsize = sizeof(Elf64_Phdr);
    eh->e_phnum = 3;
    Elf64_Phdr *ph = (Elf64_Phdr *)(image + sizeof(Elf64_Ehdr));
    /* writable: the loader relocates the dynamic section's addresses in place */
    ph[0] = (Elf64_Phdr){PT_LOAD, PF_R | PF_W, 0, 0, 0, *size, *size, 0x1000};
    ph[1] = (Elf64_Phdr){PT_DYNAMIC,
                         PF_R | PF_W,
                         dyn_at,
                         dyn_at,
                         dyn_at,
                         n_dyn * sizeof(Elf64_Dyn),
                         n_dyn * sizeof(Elf64_Dyn),
                         8};
    ph[2] = (Elf64_Phdr){PT_GNU_STACK, PF_R | PF_W, 0, 0, 0, 0, 0, 16}; /* no executable stack */
    uint32_t *hash = (uint32_t *)(image + hash_at);
    hash[0] = hash[1] = 1; /* one bucket, one (the null) symbol */
    Elf64_Dyn *dyn = (Elf64_Dyn *)(image + dyn_at);
    char *text = (char *)(image + str_at);
    size_t offset = 1;
    for (int i = 0; i < n; i++) {
        *dyn++ = (Elf64_Dyn){DT_NEEDED, {offset}};
        strcpy(text + offset, paths[i]);
        offset += strlen(paths[i]) + 1;
    }
    *dyn++ = (Elf64_Dyn){DT_HASH, {hash_at}};
    *dyn++ = (Elf64_Dyn){DT_STRTAB, {str_at}};
    *dyn++ = (Elf64_Dyn){DT_SYMTAB, {sym_at}};
    *dyn++ = (Elf64_Dyn){DT_STRSZ, {strings}};
    *dyn++ = (Elf64_Dyn){DT_SYMENT, {sizeof(Elf64_Sym)}};
    *dyn = (Elf64_Dyn){DT_NULL, {0}};
    return image;
}

/* The anchor as an in-memory file (data only: a non-executable memfd serves as well). */
static int anchor_file(const char *const paths[], int n) {
    size_t size = 0;
    unsigned char *image = anchor_image(paths, n, &size);
    if (!image) return -1;
    int fd = new_memory_file("pncw-cosim-anchor", MFD_CLOEXEC | MFD_ALLOW_SEALING);
    if (fd < 0 && errno == EACCES)
        fd =
            new_memory_file("pncw-cosim-anchor", MFD_CLOEXEC | MFD_ALLOW_SEALING | MFD_NOEXEC_SEAL);
    int ok = fd >= 0 && write(fd, image, size) == (ssize_t)size;
    free(image);
    if (!ok && fd >= 0) close(fd);
    return ok ? fd : -1;
}

void *pncw_load_namespace(const char *const paths[], int n, long *namespace_id, char *why,
                          size_t why_size) {
    char anchor[64];
    int fd = anchor_file(paths, n);
    if (fd < 0) {
        snprintf(why, why_size, "no in-memory file for the namespace's anchor: %s",
                 strerror(errno));
        return NULL;
    }
    pncw_descriptor_path(fd, anchor, sizeof anchor);
    void *handle = dlmopen(LM_ID_NEWLM, anchor, RTLD_NOW | RTLD_LOCAL);
    close(fd); /* mapped: the descriptor is no longer needed */
    Lmid_t id = 0;
    if (!handle || dlinfo(handle, RTLD_DI_LMID, &id) != 0) {
        const char *error = dlerror();
        snprintf(why, why_size, "%s", error ? error : "dlmopen failed");
        return NULL;
    }
    *namespace_id = (long)id;
    return handle;
}

void *pncw_loaded_in(long namespace_id, const char *path) {
    return dlmopen((Lmid_t)namespace_id, path, RTLD_NOW | RTLD_LOCAL | RTLD_NOLOAD);
}

/* --- pthread keys: the host's -------------------------------------------------------------- */

typedef int (*KeyCreate)(pthread_key_t *, void (*)(void *));
typedef int (*KeyDelete)(pthread_key_t);
typedef void *(*KeyGet)(pthread_key_t);
typedef int (*KeySet)(pthread_key_t, const void *);
typedef int (*ThreadCreate)(pthread_t *, const pthread_attr_t *, void *(*)(void *), void *);
typedef int (*KeysConfigure)(KeyCreate, KeyDelete, KeyGet, KeySet, ThreadCreate);

int pncw_keys_to_host(long namespace_id, const char *shim, char *why, size_t why_size) {
    void *handle = pncw_loaded_in(namespace_id, shim);
    KeysConfigure configure = handle ? (KeysConfigure)dlsym(handle, "pncw_keys_configure") : NULL;
    if (!configure) {
        snprintf(why, why_size, "the keys library is not in the new namespace");
        return -1;
    }
    return configure(pthread_key_create, pthread_key_delete, pthread_getspecific,
                     pthread_setspecific, pthread_create);
}

/* --- folders ------------------------------------------------------------------------------ */

int pncw_folder_executable(const char *folder, char *why, size_t why_size) {
    struct statvfs fs;
    if (statvfs(folder, &fs) != 0) {
        snprintf(why, why_size, "%s", errno == ENOENT ? "missing" : strerror(errno));
        return 0;
    }
    if (fs.f_flag & ST_NOEXEC) {
        snprintf(why, why_size, "mounted noexec");
        return 0;
    }
    return 1;
}

int pncw_folder_usable(const char *folder, char *why, size_t why_size) {
    struct stat info;
    if (status_of(folder, &info) != 0) {
        snprintf(why, why_size, "%s", errno == ENOENT ? "missing" : strerror(errno));
        return 0;
    }
    if (!S_ISDIR(info.st_mode)) {
        snprintf(why, why_size, "not a folder (%s)", kind_of(info.st_mode));
        return 0;
    }
    /* its owner may rename what others put in it, sticky bit or not: only ours or root's */
    if (info.st_uid != geteuid() && info.st_uid != 0) {
        snprintf(why, why_size, "owned by uid %u (another user: neither this user nor root)",
                 (unsigned)info.st_uid);
        return 0;
    }
    struct statvfs fs;
    if (statvfs(folder, &fs) == 0 && (fs.f_flag & ST_RDONLY)) {
        snprintf(why, why_size, "read-only");
        return 0;
    }
    if (!pncw_folder_executable(folder, why, why_size)) return 0;
    if (access(folder, W_OK | X_OK) != 0) {
        snprintf(why, why_size, "not writable: %s", strerror(errno));
        return 0;
    }
    if ((info.st_mode & S_IWOTH) && !(info.st_mode & S_ISVTX)) {
        snprintf(why, why_size, "writable by others without the sticky bit");
        return 0;
    }
    return 1;
}

/* The pid namespace of this process ("pid:[inode]"): a pid names a process only in it. */
static void pid_namespace(char *name, size_t size) {
    ssize_t n = readlink("/proc/self/ns/pid", name, size - 1);
    name[n > 0 ? n : 0] = '\0';
}

/* When the process pid started, in clock ticks after boot (/proc/pid/stat field 22): fixed
 * for the process's life, unmoved by clock steps; 0 when unknown. */
static unsigned long long start_ticks(int pid) {
    char path[64], line[1024];
    snprintf(path, sizeof path, "/proc/%d/stat", pid);
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    ssize_t n = fd >= 0 ? read(fd, line, sizeof line - 1) : -1;
    if (fd >= 0) close(fd);
    line[n > 0 ? n : 0] = '\0';
    char *after = strrchr(line, ')'); /* the command name may hold spaces */
    int field = 2;
    for (char *p = after; p && *p; p++)
        if (*p == ' ' && ++field == 22) return strtoull(p + 1, NULL, 10);
    return 0;
}

#define OWNER_FILE  "pncw-owner" /* in a private folder: "<pid namespace> <start ticks>" */
#define FOLDER_ROOM 256          /* below a private folder: its longest path inside */

int pncw_private_folder(const char *root, const char *prefix, char *folder, size_t size) {
    int length = snprintf(folder, size, "%s/%s%d-XXXXXX", root, prefix, (int)getpid());
    if (length < 0 || (size_t)length + FOLDER_ROOM >= size || length + FOLDER_ROOM >= PATH_MAX) {
        folder[0] = '\0'; /* a cut template names another folder: never made, never removed */
        errno = ENAMETOOLONG;
        return -1;
    }
    if (!mkdtemp(folder)) {
        int saved = errno;
        folder[0] = '\0';
        errno = saved;
        return -1;
    }
    char owner[PATH_MAX], space[128], mark[160];
    snprintf(owner, sizeof owner, "%s/%s", folder, OWNER_FILE);
    pid_namespace(space, sizeof space);
    int n = snprintf(mark, sizeof mark, "%s %llu", space, start_ticks((int)getpid()));
    int fd = open(owner, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
    int ok = fd >= 0 && write(fd, mark, (size_t)n) == n;
    if (fd >= 0 && close(fd) != 0) ok = 0;
    if (!ok) {
        int saved = errno;
        pncw_remove_tree(folder);
        folder[0] = '\0';
        errno = saved;
    }
    return ok ? 0 : -1;
}

/* The start ticks in the mark of the private folder name in dir when it was made in this
 * pid namespace (its pid is ours to judge); 0 without a sound mark (or any doubt). The mark
 * is read without blocking (a FIFO planted there) and bounded. */
static unsigned long long marked_start(int dir, const char *name) {
    int folder = openat(dir, name, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    int fd = folder >= 0
                 ? openat(folder, OWNER_FILE, O_RDONLY | O_NONBLOCK | O_NOFOLLOW | O_CLOEXEC)
                 : -1;
    struct stat info;
    char mark[160] = "", space[128];
    ssize_t n = -1;
    if (fd >= 0 && syscall(SYS_fstat, fd, &info) == 0 && S_ISREG(info.st_mode))
        n = read(fd, mark, sizeof mark - 1);
    mark[n > 0 ? n : 0] = '\0';
    if (fd >= 0) close(fd);
    if (folder >= 0) close(folder);
    pid_namespace(space, sizeof space);
    size_t length = strlen(space);
    if (n <= 0 || !length || strncmp(mark, space, length) != 0 || mark[length] != ' ') return 0;
    char *end = NULL;
    unsigned long long ticks = strtoull(mark + length + 1, &end, 10);
    return end != mark + length + 1 && *end == '\0' ? ticks : 0;
}

static int copy_file(const char *from, const char *to) {
    char why[PNCW_WHY];
    off_t size = 0;
    int in = pncw_open_regular(from, &size, why, sizeof why);
    if (in < 0) return 0; /* a FIFO, a link, a device: not part of an interpreter, not copied */
    int out = open(to, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
    int result = out >= 0 ? copy_descriptor(in, out) : -1;
    close(in);
    if (out >= 0 && close(out) != 0) result = -1;
    return result;
}

int pncw_copy_tree(const char *from, const char *to) {
    DIR *dir = opendir(from);
    if (!dir) return -1;
    int result = 0;
    struct dirent *entry;
    while (result == 0 && (entry = readdir(dir))) {
        if (!strcmp(entry->d_name, ".") || !strcmp(entry->d_name, "..")) continue;
        char source[PATH_MAX], target[PATH_MAX];
        struct stat info;
        if (snprintf(source, sizeof source, "%s/%s", from, entry->d_name) >= (int)sizeof source ||
            snprintf(target, sizeof target, "%s/%s", to, entry->d_name) >= (int)sizeof target) {
            errno = ENAMETOOLONG;
            result = -1;
        } else if (status_at(dirfd(dir), entry->d_name, &info) != 0) {
            result = -1;
        } else if (S_ISDIR(info.st_mode)) {
            result = mkdir(target, 0700) == 0 ? pncw_copy_tree(source, target) : -1;
        } else if (S_ISREG(info.st_mode)) {
            result = copy_file(source, target);
        } /* links and others: not part of an interpreter */
    }
    closedir(dir);
    return result;
}

/* Remove name in the folder dir: a folder (not a link to one) with everything in it. */
static void remove_at(int dir, const char *name) {
    struct stat info;
    if (status_at(dir, name, &info) != 0) return;
    if (!S_ISDIR(info.st_mode)) {
        unlinkat(dir, name, 0);
        return;
    }
    int fd = openat(dir, name, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    DIR *inside = fd >= 0 ? fdopendir(fd) : NULL;
    if (!inside) {
        if (fd >= 0) close(fd);
        return;
    }
    struct dirent *entry;
    while ((entry = readdir(inside)))
        if (strcmp(entry->d_name, ".") && strcmp(entry->d_name, ".."))
            remove_at(dirfd(inside), entry->d_name);
    closedir(inside);
    unlinkat(dir, name, AT_REMOVEDIR);
}

void pncw_remove_tree(const char *path) { remove_at(AT_FDCWD, path); }

/* --- process liveness --------------------------------------------------------------------- */

/* Whether the process that made an entry is gone: no process pid, or one whose start ticks
 * differ from the mark's (marked: known, 0 for none): the pid reused. Unsure: not gone. No
 * wall-clock time is read: clock steps and backdated times cannot make a live one dead. */
static int process_gone(int pid, unsigned long long marked) {
    if (pid <= 0) return 0;
    if (kill(pid, 0) != 0 && errno == ESRCH) return 1;
    unsigned long long now = start_ticks(pid);
    return marked && now && now != marked;
}

/* The pid in name = prefix<pid>-XXXXXX (*folder = 1) or prefix<pid>[-n].lock (*folder = 0);
 * 0 when name is neither. */
static int entry_pid(const char *name, const char *prefix, int *folder) {
    size_t length = strlen(prefix);
    if (strncmp(name, prefix, length) != 0) return 0;
    char *end = NULL;
    long pid = strtol(name + length, &end, 10);
    if (end == name + length || pid <= 0 || pid > INT_MAX) return 0;
    if (end[0] == '-' && strlen(end + 1) == 6 && !strchr(end + 1, '.')) {
        *folder = 1;
        return (int)pid;
    }
    if (end[0] == '-') strtol(end + 1, &end, 10);
    *folder = 0;
    return !strcmp(end, ".lock") ? (int)pid : 0;
}

int pncw_reclaim(const char *root, const char *prefix) {
    int fd = open(root, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    DIR *dir = fd >= 0 ? fdopendir(fd) : NULL;
    if (!dir) {
        if (fd >= 0) close(fd);
        return 0;
    }
    int removed = 0;
    struct dirent *entry;
    while ((entry = readdir(dir))) {
        int folder = 0, pid = entry_pid(entry->d_name, prefix, &folder);
        struct stat info;
        if (!pid || status_at(fd, entry->d_name, &info) != 0 || info.st_uid != geteuid()) continue;
        if (folder ? !S_ISDIR(info.st_mode) : !S_ISREG(info.st_mode)) continue; /* links too */
        unsigned long long marked = folder ? marked_start(fd, entry->d_name) : 0;
        if (folder && !marked) continue; /* another pid namespace's, or no sound mark */
        if (!process_gone(pid, marked)) continue;
        remove_at(fd, entry->d_name);
        removed++;
    }
    closedir(dir);
    return removed;
}

/* --- the FMU's own files ------------------------------------------------------------------- */

char *pncw_resource_path(const char *uri) {
    if (!uri) return NULL;
    const char *path = uri;
    if (!strncmp(path, "file:", 5)) {
        path += 5;
        if (!strncmp(path, "//", 2)) {
            path += 2;
            if (!strncmp(path, "localhost/", 10))
                path += 9;
            else if (*path != '/')
                return NULL; /* a remote host */
        }
    }
    char *out = malloc(strlen(path) + 1);
    if (!out) return NULL;
    size_t n = 0;
    for (const char *p = path; *p; p++) {
        unsigned int byte;
        if (p[0] == '%' && p[1] && p[2] && sscanf(p + 1, "%2x", &byte) == 1) {
            out[n++] = (char)byte;
            p += 2;
        } else {
            out[n++] = *p;
        }
    }
    while (n > 1 && out[n - 1] == '/') n--;
    out[n] = '\0';
    return out;
}

void pncw_binary_name(const void *address, char *name, size_t size) {
    Dl_info self;
    name[0] = '\0';
    if (dladdr(address, &self) && self.dli_fname) {
        const char *base = strrchr(self.dli_fname, '/');
        snprintf(name, size, "%s", base ? base + 1 : self.dli_fname);
    }
}
