/* The test hosts' few operating-system calls, for POSIX and for Win32 (mingw-w64, run under
 * wine by the tests): load a library and find its symbols, take the arguments and open files by
 * UTF-8 names (UTF-16 on Windows, so that spaces and non-ASCII folders work), make the
 * resource URI a host would make from a folder (file:///C:/... on Windows), the resident memory.
 * Include it before any other header.
 */
#ifndef HOST_PLATFORM_H
#define HOST_PLATFORM_H

#ifdef _WIN32
/* mingw's own printf/scanf/strtod: correctly rounded, as glibc's (msvcrt's are not) */
#define __USE_MINGW_ANSI_STDIO 1
#include <windows.h>
#include <psapi.h>
#include <shellapi.h>
#else
#include <dlfcn.h>
#include <unistd.h>
#endif
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32

static inline wchar_t *host_wide(const char *utf8) {
    int n = MultiByteToWideChar(CP_UTF8, 0, utf8, -1, NULL, 0);
    wchar_t *wide = malloc(sizeof(wchar_t) * (size_t)(n > 0 ? n : 1));
    if (n <= 0 || !MultiByteToWideChar(CP_UTF8, 0, utf8, -1, wide, n)) wide[0] = 0;
    return wide;
}

static inline char *host_utf8(const wchar_t *wide) {
    int n = WideCharToMultiByte(CP_UTF8, 0, wide, -1, NULL, 0, NULL, NULL);
    char *utf8 = malloc((size_t)(n > 0 ? n : 1));
    if (n <= 0 || !WideCharToMultiByte(CP_UTF8, 0, wide, -1, utf8, n, NULL, NULL)) utf8[0] = 0;
    return utf8;
}

/* argv as UTF-8 (the C runtime's argv is in the ANSI code page, which loses characters) */
static inline void host_arguments(int *argc, char ***argv) {
    int n = 0;
    wchar_t **wide = CommandLineToArgvW(GetCommandLineW(), &n);
    if (!wide) return;
    char **utf8 = calloc((size_t)n + 1, sizeof(char *));
    for (int i = 0; i < n; i++) utf8[i] = host_utf8(wide[i]);
    LocalFree(wide);
    *argc = n;
    *argv = utf8;
}

static inline void *host_open(const char *path) {
    wchar_t *wide = host_wide(path);
    HMODULE module = LoadLibraryW(wide);
    free(wide);
    return (void *)module;
}

static inline void *host_symbol(void *library, const char *name) {
    return (void *)(uintptr_t)GetProcAddress((HMODULE)library, name);
}

static inline const char *host_error(void) {
    static char text[512];
    DWORD code = GetLastError();
    int n = snprintf(text, sizeof text, "error %lu: ", (unsigned long)code);
    FormatMessageA(FORMAT_MESSAGE_FROM_SYSTEM | FORMAT_MESSAGE_IGNORE_INSERTS, NULL, code, 0,
                   text + n, (DWORD)(sizeof text - (size_t)n), NULL);
    return text;
}

static inline FILE *host_fopen(const char *path, const char *mode) {
    wchar_t *wide_path = host_wide(path), *wide_mode = host_wide(mode);
    FILE *file = _wfopen(wide_path, wide_mode);
    free(wide_path);
    free(wide_mode);
    return file;
}

static inline long host_resident_kb(void) {
    PROCESS_MEMORY_COUNTERS counters;
    if (!GetProcessMemoryInfo(GetCurrentProcess(), &counters, sizeof counters)) return 0;
    return (long)(counters.WorkingSetSize / 1024);
}

#else

static inline void host_arguments(int *argc, char ***argv) { (void)argc, (void)argv; }

static inline void *host_open(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }

static inline void *host_symbol(void *library, const char *name) { return dlsym(library, name); }

static inline const char *host_error(void) { return dlerror(); }

static inline FILE *host_fopen(const char *path, const char *mode) { return fopen(path, mode); }

static inline long host_resident_kb(void) {
    FILE *statm = fopen("/proc/self/statm", "r");
    long pages = 0, resident = 0;
    if (statm) {
        if (fscanf(statm, "%ld %ld", &pages, &resident) != 2) resident = 0;
        fclose(statm);
    }
    return resident * (sysconf(_SC_PAGESIZE) / 1024);
}

#endif

/* The resource location as given: a URI (file:...) is taken as it is; a folder's path is made
 * into the URI a host makes of it: file:///C:/a%20b/... on Windows (backslashes as slashes),
 * file:///a%20b/... on POSIX; bytes other than unreserved ones, '/' and a drive's ':' as %XX
 * of their UTF-8. */
static inline const char *host_resource_uri(const char *location) {
    if (!strncmp(location, "file:", 5)) return location;
    static const char unreserved[] = "-._~/:";
    char *uri = malloc(8 + 3 * strlen(location) + 1), *end = uri;
    end += sprintf(end, "file://%s", location[0] == '/' ? "" : "/");
    for (const unsigned char *p = (const unsigned char *)location; *p; p++) {
        unsigned char c = *p == '\\' ? '/' : *p;
        int keep = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                   (c && strchr(unreserved, c));
        if (c == ':' && p != (const unsigned char *)location + 1) keep = 0; /* drive only */
        end += keep ? sprintf(end, "%c", c) : sprintf(end, "%%%02X", c);
    }
    return uri;
}

#endif
