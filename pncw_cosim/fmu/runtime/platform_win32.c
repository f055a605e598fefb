/* The platform layer on Windows (platform.h).
 *
 * Every path crosses the interface as UTF-8 and reaches the system as UTF-16 (the W
 * functions), so folders with spaces and non-ASCII characters work whatever the ANSI code
 * page. What has no Windows meaning answers "not usable here" with the reason: link-map
 * namespaces (a DLL's imports bind by module name, process-wide), in-memory files (the
 * loader maps DLLs from files only) and the keys library (one C runtime's TLS serves all).
 */
#define WIN32_LEAN_AND_MEAN
#include <windows.h>

#include <errno.h>
#include <fcntl.h>
#include <io.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "platform.h"

#define OWNER_FILE  L"pncw-owner" /* in a private folder: "<pid> <creation time>" */
#define FOLDER_ROOM 256           /* below a private folder: its longest path inside */
#define WIDE_MAX    PATH_MAX      /* UTF-16 units: as many as PATH_MAX's UTF-8 bytes */

/* --- UTF-8 <-> UTF-16 ------------------------------------------------------------------- */

/* path as UTF-16 (malloc'd), or NULL (not UTF-8, or no memory; errno EILSEQ or ENOMEM). */
static wchar_t *wide(const char *path) {
    int n = MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, path, -1, NULL, 0);
    wchar_t *out = n > 0 ? malloc((size_t)n * sizeof *out) : NULL;
    if (out && MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, path, -1, out, n) == n)
        return out;
    free(out);
    errno = n > 0 ? ENOMEM : EILSEQ;
    return NULL;
}

/* text as UTF-8 into out (size bytes); 0 when it does not fit (out is then ""). */
static int narrow(const wchar_t *text, char *out, size_t size) {
    int n = WideCharToMultiByte(CP_UTF8, 0, text, -1, out, (int)size, NULL, NULL);
    if (n <= 0 && size) out[0] = '\0';
    return n > 0;
}

/* One line for the last Windows error (the system's message, in English where it can). */
static const char *system_error(DWORD code) {
    static __thread char text[256];
    DWORD n = FormatMessageA(FORMAT_MESSAGE_FROM_SYSTEM | FORMAT_MESSAGE_IGNORE_INSERTS, NULL, code,
                             MAKELANGID(LANG_ENGLISH, SUBLANG_DEFAULT), text, sizeof text, NULL);
    if (n == 0)
        n = FormatMessageA(FORMAT_MESSAGE_FROM_SYSTEM | FORMAT_MESSAGE_IGNORE_INSERTS, NULL, code,
                           0, text, sizeof text, NULL);
    while (n > 0 && (text[n - 1] == '\n' || text[n - 1] == '\r' || text[n - 1] == '.'))
        text[--n] = '\0';
    if (n == 0) snprintf(text, sizeof text, "Windows error %lu", (unsigned long)code);
    return text;
}

/* --- libraries, memory, keys: not usable here -------------------------------------------- */

void *pncw_load_namespace(const char *const paths[], int n, long *namespace_id, char *why,
                          size_t why_size) {
    (void)paths, (void)n, (void)namespace_id;
    snprintf(why, why_size,
             "Windows has no link-map namespaces (a DLL's imports bind by "
             "module name, process-wide)");
    return NULL;
}

void *pncw_loaded_in(long namespace_id, const char *path) {
    (void)namespace_id, (void)path;
    return NULL;
}

int pncw_keys_to_host(long namespace_id, const char *shim, char *why, size_t why_size) {
    (void)namespace_id, (void)shim;
    snprintf(why, why_size, "no keys library on Windows: one C runtime's TLS serves all");
    return -1;
}

int pncw_memory_usable(char *why, size_t why_size) {
    snprintf(why, why_size, "not usable on Windows: its loader maps a DLL from a file only");
    return 0;
}

int pncw_memory_copy(const char *path, const char *name, int library, char *why, size_t why_size) {
    (void)path, (void)library;
    snprintf(why, why_size, "%s: no in-memory files on Windows", name);
    return -1;
}

void pncw_descriptor_path(int fd, char *path, size_t size) {
    (void)fd;
    if (size) path[0] = '\0';
}

/* --- files ------------------------------------------------------------------------------- */

int pncw_readable(const char *path) {
    wchar_t *w = wide(path);
    HANDLE file = w ? CreateFileW(w, GENERIC_READ, FILE_SHARE_READ | FILE_SHARE_DELETE, NULL,
                                  OPEN_EXISTING, FILE_ATTRIBUTE_NORMAL, NULL)
                    : INVALID_HANDLE_VALUE;
    free(w);
    if (file == INVALID_HANDLE_VALUE) return 0;
    BY_HANDLE_FILE_INFORMATION info;
    int ok = GetFileInformationByHandle(file, &info) &&
             !(info.dwFileAttributes & FILE_ATTRIBUTE_DIRECTORY);
    CloseHandle(file);
    return ok;
}

/* path opened for reading, not through a reparse point (a link), only a regular disk file
 * of at most PNCW_MAX_FILE bytes: its handle and size, or INVALID_HANDLE_VALUE with why. */
static HANDLE open_regular(const char *path, int64_t *size, char *why, size_t why_size) {
    wchar_t *w = wide(path);
    if (!w) {
        snprintf(why, why_size, "%s: not a UTF-8 path", path);
        return INVALID_HANDLE_VALUE;
    }
    HANDLE file = CreateFileW(w, GENERIC_READ, FILE_SHARE_READ | FILE_SHARE_DELETE, NULL,
                              OPEN_EXISTING, FILE_FLAG_OPEN_REPARSE_POINT, NULL);
    free(w);
    if (file == INVALID_HANDLE_VALUE) {
        snprintf(why, why_size, "%s: %s", path, system_error(GetLastError()));
        return file;
    }
    BY_HANDLE_FILE_INFORMATION info;
    const char *wrong = NULL;
    if (!GetFileInformationByHandle(file, &info))
        wrong = system_error(GetLastError());
    else if (GetFileType(file) != FILE_TYPE_DISK)
        wrong = "a device or a pipe";
    else if (info.dwFileAttributes & FILE_ATTRIBUTE_REPARSE_POINT)
        wrong = "a link (not followed)";
    else if (info.dwFileAttributes & FILE_ATTRIBUTE_DIRECTORY)
        wrong = "a folder";
    int64_t bytes = ((int64_t)info.nFileSizeHigh << 32) | info.nFileSizeLow;
    if (!wrong && bytes > PNCW_MAX_FILE) wrong = "larger than " PNCW_MAX_FILE_TEXT;
    if (wrong) {
        snprintf(why, why_size, "%s: %s, expected a regular file", path, wrong);
        CloseHandle(file);
        return INVALID_HANDLE_VALUE;
    }
    *size = bytes;
    return file;
}

int pncw_open_regular(const char *path, off_t *size, char *why, size_t why_size) {
    int64_t bytes = 0;
    HANDLE file = open_regular(path, &bytes, why, why_size);
    if (file == INVALID_HANDLE_VALUE) return -1;
    int fd = _open_osfhandle((intptr_t)file, _O_RDONLY | _O_BINARY | _O_NOINHERIT);
    if (fd < 0) {
        CloseHandle(file);
        snprintf(why, why_size, "%s: no descriptor for it", path);
        return -1;
    }
    *size = (off_t)bytes;
    return fd;
}

static int read_at(HANDLE file, int64_t offset, void *buffer, DWORD n) {
    OVERLAPPED at = {0};
    at.Offset = (DWORD)offset;
    at.OffsetHigh = (DWORD)(offset >> 32);
    DWORD got = 0;
    return ReadFile(file, buffer, n, &got, &at) && got == n;
}

/* Whether the PE image in file (size bytes) is whole: an x86-64 image whose headers and
 * every section's raw data lie in the file; else 0 with why. */
static int pe_whole(HANDLE file, int64_t size, char *why, size_t why_size) {
    IMAGE_DOS_HEADER dos;
    IMAGE_NT_HEADERS64 nt;
    if (!read_at(file, 0, &dos, sizeof dos) || dos.e_magic != IMAGE_DOS_SIGNATURE ||
        dos.e_lfanew <= 0 || !read_at(file, dos.e_lfanew, &nt, sizeof nt) ||
        nt.Signature != IMAGE_NT_SIGNATURE || nt.FileHeader.Machine != IMAGE_FILE_MACHINE_AMD64) {
        snprintf(why, why_size, "not an x86-64 PE image (a DLL for win64)");
        return 0;
    }
    int64_t sections = dos.e_lfanew + (int64_t)offsetof(IMAGE_NT_HEADERS64, OptionalHeader) +
                       nt.FileHeader.SizeOfOptionalHeader;
    for (int i = 0; i < nt.FileHeader.NumberOfSections; i++) {
        IMAGE_SECTION_HEADER section;
        if (!read_at(file, sections + i * (int64_t)sizeof section, &section, sizeof section)) {
            snprintf(why, why_size, "truncated (its section table lies past its end)");
            return 0;
        }
        int64_t end = (int64_t)section.PointerToRawData + section.SizeOfRawData;
        if (section.SizeOfRawData && end > size) {
            snprintf(why, why_size, "truncated (%lld bytes; a section ends at byte %lld)",
                     (long long)size, (long long)end);
            return 0;
        }
    }
    return 1;
}

int pncw_library_whole(const char *path, char *why, size_t why_size) {
    int64_t size = 0;
    HANDLE file = open_regular(path, &size, why, why_size);
    if (file == INVALID_HANDLE_VALUE) return 0;
    char reason[PNCW_WHY / 2];
    int ok = pe_whole(file, size, reason, sizeof reason);
    if (!ok) snprintf(why, why_size, "%s: %s", path, reason);
    CloseHandle(file);
    return ok;
}

/* --- folders ----------------------------------------------------------------------------- */

int pncw_folder_executable(const char *folder, char *why, size_t why_size) {
    (void)folder, (void)why, (void)why_size;
    return 1; /* no noexec mounts on Windows */
}

/* A folder of the user's own (%TEMP% is per user on Windows): it exists and is a folder;
 * whether it is writable shows when the private folder is made. */
int pncw_folder_usable(const char *folder, char *why, size_t why_size) {
    wchar_t *w = wide(folder);
    DWORD attributes = w ? GetFileAttributesW(w) : INVALID_FILE_ATTRIBUTES;
    DWORD error = GetLastError();
    free(w);
    if (attributes == INVALID_FILE_ATTRIBUTES) {
        snprintf(why, why_size, "%s", w ? system_error(error) : "not a UTF-8 path");
        return 0;
    }
    if (!(attributes & FILE_ATTRIBUTE_DIRECTORY)) {
        snprintf(why, why_size, "not a folder");
        return 0;
    }
    return 1;
}

/* A process handle's creation time (100 ns units since 1601); 0 when unknown. */
static unsigned long long handle_creation_time(HANDLE process) {
    FILETIME created, exited, kernel, user;
    if (!GetProcessTimes(process, &created, &exited, &kernel, &user)) return 0;
    unsigned long long time =
        ((unsigned long long)created.dwHighDateTime << 32) | created.dwLowDateTime;
    return time > 1 ? time : 0; /* 0 and 1 mean "dead" and "alive, unknown" below */
}

/* When the process pid was created, 0 when there is no such process or it has ended, 1
 * when it may be alive but its time is unknown. Only OpenProcess's "no such process"
 * (ERROR_INVALID_PARAMETER) counts as dead: any other failure may hide a live owner. */
static unsigned long long creation_time(DWORD pid) {
    HANDLE process = OpenProcess(PROCESS_QUERY_LIMITED_INFORMATION, FALSE, pid);
    if (!process) return GetLastError() == ERROR_INVALID_PARAMETER ? 0 : 1;
    DWORD code = 0;
    unsigned long long result = 1;
    if (GetExitCodeProcess(process, &code) && code != STILL_ACTIVE)
        result = 0; /* ended: its handle merely kept by someone */
    else if ((result = handle_creation_time(process)) == 0)
        result = 1;
    CloseHandle(process);
    return result;
}

/* folder\name as UTF-16 into out (WIDE_MAX units); 0 when too long. */
static int join(const wchar_t *folder, const wchar_t *name, wchar_t *out) {
    return _snwprintf(out, WIDE_MAX, L"%ls\\%ls", folder, name) > 0;
}

static int write_mark(const wchar_t *folder) {
    wchar_t path[WIDE_MAX];
    char mark[64];
    unsigned long pid = (unsigned long)GetCurrentProcessId();
    unsigned long long created = handle_creation_time(GetCurrentProcess());
    /* without its creation time the mark is not a sound one: the folder is never reclaimed
     * (it still says that the folder is a private copy, for interpreter_win32.c) */
    int n = created ? snprintf(mark, sizeof mark, "%lu %llu", pid, created)
                    : snprintf(mark, sizeof mark, "%lu unknown", pid);
    if (!join(folder, OWNER_FILE, path)) return 0;
    HANDLE file =
        CreateFileW(path, GENERIC_WRITE, 0, NULL, CREATE_NEW, FILE_ATTRIBUTE_NORMAL, NULL);
    DWORD written = 0;
    int ok = file != INVALID_HANDLE_VALUE && WriteFile(file, mark, (DWORD)n, &written, NULL) &&
             written == (DWORD)n;
    if (file != INVALID_HANDLE_VALUE && !CloseHandle(file)) ok = 0;
    return ok;
}

int pncw_private_folder(const char *root, const char *prefix, char *folder, size_t size) {
    static LONG counter;
    for (int attempt = 0; attempt < 100; attempt++) {
        LARGE_INTEGER tick;
        QueryPerformanceCounter(&tick);
        unsigned long long seed = (unsigned long long)tick.QuadPart * 6364136223846793005ULL +
                                  (unsigned long long)InterlockedIncrement(&counter);
        char tail[7];
        for (int i = 0; i < 6; i++, seed /= 36)
            tail[i] = "0123456789abcdefghijklmnopqrstuvwxyz"[seed % 36];
        tail[6] = '\0';
        int length = snprintf(folder, size, "%s\\%s%lu-%s", root, prefix,
                              (unsigned long)GetCurrentProcessId(), tail);
        if (length < 0 || (size_t)length + FOLDER_ROOM >= size) {
            folder[0] = '\0'; /* a cut name names another folder: never made, never removed */
            errno = ENAMETOOLONG;
            return -1;
        }
        wchar_t *w = wide(folder);
        if (!w) {
            folder[0] = '\0';
            return -1;
        }
        if (CreateDirectoryW(w, NULL)) {
            int ok = write_mark(w);
            free(w);
            if (ok) return 0;
            pncw_remove_tree(folder);
            folder[0] = '\0';
            errno = EIO;
            return -1;
        }
        DWORD error = GetLastError();
        free(w);
        if (error != ERROR_ALREADY_EXISTS) {
            folder[0] = '\0';
            errno = error == ERROR_ACCESS_DENIED ? EACCES : EIO;
            return -1;
        }
    }
    folder[0] = '\0';
    errno = EEXIST;
    return -1;
}

/* The pid and creation time in the mark of the private folder at path; 0 without a sound
 * mark. */
static DWORD marked_owner(const wchar_t *folder, unsigned long long *created) {
    wchar_t path[WIDE_MAX];
    char mark[64] = "";
    if (!join(folder, OWNER_FILE, path)) return 0;
    HANDLE file = CreateFileW(path, GENERIC_READ, FILE_SHARE_READ, NULL, OPEN_EXISTING,
                              FILE_FLAG_OPEN_REPARSE_POINT, NULL);
    DWORD got = 0;
    if (file != INVALID_HANDLE_VALUE) {
        if (GetFileType(file) != FILE_TYPE_DISK ||
            !ReadFile(file, mark, sizeof mark - 1, &got, NULL))
            got = 0;
        CloseHandle(file);
    }
    mark[got] = '\0';
    unsigned long pid = 0;
    return sscanf(mark, "%lu %llu", &pid, created) == 2 && *created > 1 ? (DWORD)pid : 0;
}

static int copy_tree(const wchar_t *from, const wchar_t *to);

int pncw_copy_tree(const char *from, const char *to) {
    wchar_t *source = wide(from), *target = wide(to);
    int result = source && target ? copy_tree(source, target) : -1;
    free(source);
    free(target);
    return result;
}

/* Files and folders only: reparse points (links, junctions) are not part of an interpreter. */
static int copy_tree(const wchar_t *from, const wchar_t *to) {
    static wchar_t pattern[WIDE_MAX]; /* under the caller's lock; used before recursing */
    if (!join(from, L"*", pattern)) return errno = ENAMETOOLONG, -1;
    WIN32_FIND_DATAW entry;
    HANDLE find = FindFirstFileW(pattern, &entry);
    if (find == INVALID_HANDLE_VALUE) return errno = ENOENT, -1;
    int result = 0;
    do {
        if (!wcscmp(entry.cFileName, L".") || !wcscmp(entry.cFileName, L"..")) continue;
        if (entry.dwFileAttributes & FILE_ATTRIBUTE_REPARSE_POINT) continue;
        static wchar_t source[WIDE_MAX], target[WIDE_MAX]; /* under the caller's lock */
        if (!join(from, entry.cFileName, source) || !join(to, entry.cFileName, target)) {
            result = -1;
        } else if (entry.dwFileAttributes & FILE_ATTRIBUTE_DIRECTORY) {
            wchar_t *inner_from = _wcsdup(source), *inner_to = _wcsdup(target);
            result = inner_from && inner_to && CreateDirectoryW(inner_to, NULL)
                         ? copy_tree(inner_from, inner_to)
                         : -1;
            free(inner_from);
            free(inner_to);
        } else if (!CopyFileW(source, target, TRUE)) {
            result = -1;
        }
    } while (result == 0 && FindNextFileW(find, &entry));
    FindClose(find);
    if (result != 0) errno = EIO;
    return result;
}

/* Remove path: a folder (not a reparse point to one) with everything in it, or a file. */
static void remove_wide(const wchar_t *path) {
    DWORD attributes = GetFileAttributesW(path);
    if (attributes == INVALID_FILE_ATTRIBUTES) return;
    if (attributes & FILE_ATTRIBUTE_READONLY)
        SetFileAttributesW(path, attributes & ~(DWORD)FILE_ATTRIBUTE_READONLY);
    if (!(attributes & FILE_ATTRIBUTE_DIRECTORY)) {
        DeleteFileW(path);
        return;
    }
    if (!(attributes & FILE_ATTRIBUTE_REPARSE_POINT)) { /* a junction: only the link goes */
        wchar_t *pattern = malloc(WIDE_MAX * sizeof *pattern);
        WIN32_FIND_DATAW entry;
        HANDLE find = pattern && join(path, L"*", pattern) ? FindFirstFileW(pattern, &entry)
                                                           : INVALID_HANDLE_VALUE;
        if (find != INVALID_HANDLE_VALUE) {
            do {
                if (!wcscmp(entry.cFileName, L".") || !wcscmp(entry.cFileName, L"..")) continue;
                if (join(path, entry.cFileName, pattern)) remove_wide(pattern);
            } while (FindNextFileW(find, &entry));
            FindClose(find);
        }
        free(pattern);
    }
    RemoveDirectoryW(path);
}

void pncw_remove_tree(const char *path) {
    wchar_t *w = wide(path);
    if (w) remove_wide(w);
    free(w);
}

/* --- process liveness -------------------------------------------------------------------- */

/* Remove root's private folders prefix<pid>-XXXXXX whose process has ended (no process pid,
 * or one created at another time: the pid reused). %TEMP% is the user's own, so every entry
 * is of this user. The DLLs of a live process are locked by Windows: its folder cannot go. */
int pncw_reclaim(const char *root, const char *prefix) {
    char pattern[PATH_MAX];
    snprintf(pattern, sizeof pattern, "%s\\%s*", root, prefix);
    wchar_t *w = wide(pattern), *folder = malloc(WIDE_MAX * sizeof *folder);
    wchar_t *wroot = wide(root);
    WIN32_FIND_DATAW entry;
    HANDLE find = w && folder && wroot ? FindFirstFileW(w, &entry) : INVALID_HANDLE_VALUE;
    int removed = 0;
    if (find != INVALID_HANDLE_VALUE) {
        size_t length = strlen(prefix);
        do {
            char name[MAX_PATH * 3];
            if (!(entry.dwFileAttributes & FILE_ATTRIBUTE_DIRECTORY) ||
                (entry.dwFileAttributes & FILE_ATTRIBUTE_REPARSE_POINT) ||
                !narrow(entry.cFileName, name, sizeof name) || strncmp(name, prefix, length))
                continue;
            char *end = NULL;
            unsigned long pid = strtoul(name + length, &end, 10);
            if (end == name + length || *end != '-' || strlen(end + 1) != 6) continue;
            unsigned long long created = 0;
            if (!join(wroot, entry.cFileName, folder) || marked_owner(folder, &created) != pid)
                continue; /* no sound mark: not ours to judge */
            unsigned long long now = creation_time((DWORD)pid);
            if (now == 0 || (now != 1 && now != created)) {
                remove_wide(folder);
                removed++;
            }
        } while (FindNextFileW(find, &entry));
        FindClose(find);
    }
    free(w);
    free(folder);
    free(wroot);
    return removed;
}

/* --- the FMU's own files ----------------------------------------------------------------- */

static int hex_digit(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

char *pncw_resource_path(const char *uri) {
    if (!uri) return NULL;
    const char *path = uri;
    int share = 0; /* file://host/share: a UNC path */
    if (!strncmp(path, "file:", 5)) {
        path += 5;
        if (!strncmp(path, "//", 2)) {
            path += 2;
            if (!strncmp(path, "localhost/", 10))
                path += 9;
            else if (*path != '/')
                share = 1;
        }
        /* file:///C:/x and file:/C:/x: the drive letter, not a root folder */
        if (path[0] == '/' && ((path[1] | 0x20) >= 'a' && (path[1] | 0x20) <= 'z') &&
            (path[2] == ':' || path[2] == '|'))
            path++;
    }
    char *out = malloc(strlen(path) + 3);
    if (!out) return NULL;
    size_t n = 0;
    if (share) out[n++] = '\\', out[n++] = '\\';
    for (const char *p = path; *p; p++) {
        int high = p[0] == '%' ? hex_digit(p[1]) : -1, low = high >= 0 ? hex_digit(p[2]) : -1;
        char c = *p;
        if (low >= 0) {
            c = (char)(high * 16 + low);
            p += 2;
        }
        out[n++] = c == '/' ? '\\' : c;
    }
    if (n >= 2 && out[1] == '|') out[1] = ':'; /* file:///C|/x, an old spelling */
    while (n > 3 && out[n - 1] == '\\') n--;   /* C:\ keeps its separator */
    out[n] = '\0';
    return out;
}

void pncw_binary_name(const void *address, char *name, size_t size) {
    HMODULE module = NULL;
    wchar_t path[WIDE_MAX];
    name[0] = '\0';
    if (!GetModuleHandleExW(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS |
                                GET_MODULE_HANDLE_EX_FLAG_UNCHANGED_REFCOUNT,
                            (LPCWSTR)address, &module))
        return;
    DWORD n = GetModuleFileNameW(module, path, WIDE_MAX);
    if (n == 0 || n >= WIDE_MAX) return;
    const wchar_t *base = wcsrchr(path, L'\\');
    narrow(base ? base + 1 : path, name, size);
}
