/*
 * The part of the FMUs' status shims (status_shim.c for FMI 2.0, status_shim3.c for FMI 3.0)
 * that makes Python available to pythonfmu's wrapper, and loads the wrapper (<id>_pythonfmu.so
 * beside the shim): included by both, so every function is static.  See ensure_python.
 * The including file defines _GNU_SOURCE first (dladdr, RTLD_DEFAULT).
 */
#ifndef WMR_PYTHON_LOADER_H
#define WMR_PYTHON_LOADER_H

#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <wchar.h>

/* The Python that built the FMU (fmu_src/build.py defines them with -include; empty: unknown). */
#ifndef WMR_PYTHON_VERSION
#define WMR_PYTHON_VERSION ""  /* major.minor, e.g. "3.11" */
#endif
#ifndef WMR_LIBPYTHON
#define WMR_LIBPYTHON ""       /* its shared library, full path ("" when it has none) */
#endif
#ifndef WMR_PYTHONHOME
#define WMR_PYTHONHOME ""      /* its sys.base_prefix */
#endif

/* The environment variable that names the Python shared library to load instead. */
#define LIBPYTHON_ENV "WMR_FMU_LIBPYTHON"

/* How the loader reports: status 0 (OK) or 3 (error), and the text (not a format). */
typedef void (*loader_say)(void *ctx, int status, const char *text);

static void *lib = NULL; /* pythonfmu's wrapper */

/* Append printf-style text to buf (size bytes), truncating. */
static void appendf(char *buf, size_t size, const char *fmt, ...) {
    size_t n = strlen(buf);
    if (n + 1 >= size) return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf + n, size - n, fmt, ap);
    va_end(ap);
}

static void *wrapper_path(char *path, size_t size) {
    Dl_info info;
    if (!dladdr((void *)&wrapper_path, &info) || !info.dli_fname) return NULL;
    size_t n = strlen(info.dli_fname);
    if (n < 3 || n + 16 >= size) return NULL;
    memcpy(path, info.dli_fname, n - 3); /* strip ".so" */
    strcpy(path + n - 3, "_pythonfmu.so");
    return path;
}

/* Load pythonfmu's wrapper once; on failure write the reason into err. */
static int load_wrapper(char *err, size_t size) {
    if (lib) return 0;
    char path[PATH_MAX + 32];
    if (!wrapper_path(path, sizeof(path))) {
        appendf(err, size, "cannot find the FMU's own binary to locate pythonfmu's wrapper beside it");
        return -1;
    }
    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        const char *e = dlerror();
        appendf(err, size, "cannot load pythonfmu's wrapper %s: %s", path, e ? e : "unknown error");
        return -1;
    }
    return 0;
}

static void *inner_symbol(const char *name) {
    return lib ? dlsym(lib, name) : NULL;
}

/* --- Python in the process -----------------------------------------------------------
 * pythonfmu's wrapper needs the Python C API in the global symbol scope and a running
 * interpreter (it would start one itself, and finalize it again when its own last
 * instance goes); starting one without aborting the host needs a home whose
 * lib/pythonX.Y holds the standard library.                                        */

typedef int (*py_is_initialized_t)(void);
typedef const char *(*py_get_version_t)(void);
typedef void (*py_set_home_t)(const wchar_t *);

static pthread_mutex_t python_lock = PTHREAD_MUTEX_INITIALIZER;
static wchar_t python_home_w[PATH_MAX]; /* Py_SetPythonHome keeps the pointer */

/* "3.11.7" of a Py_GetVersion() text such as "3.11.7 (main, ...)". */
static const char *version_word(py_get_version_t get_version, char *out, size_t size) {
    const char *v = get_version ? get_version() : "?";
    size_t i = 0;
    for (; v[i] && v[i] != ' ' && i + 1 < size; i++) out[i] = v[i];
    out[i] = 0;
    return out;
}

/* "3.11" of a Py_GetVersion() text such as "3.11.7 (main, ...)". */
static void major_minor(const char *version, char *out, size_t size) {
    size_t i = 0, dots = 0;
    for (; version[i] && i + 1 < size; i++) {
        if (version[i] == '.' && ++dots == 2) break;
        if (version[i] != '.' && (version[i] < '0' || version[i] > '9')) break;
        out[i] = version[i];
    }
    out[i] = 0;
}

static int is_file(const char *path) {
    return access(path, R_OK) == 0;
}

/* Does prefix hold the standard library of Python ver (lib/pythonX.Y/os.py)? */
static int has_stdlib(const char *prefix, const char *ver) {
    char p[PATH_MAX + 64];
    snprintf(p, sizeof(p), "%s/lib/python%s/os.py", prefix, ver);
    if (is_file(p)) return 1;
    char nodot[16] = "";
    for (size_t i = 0, j = 0; ver[i] && j + 1 < sizeof(nodot); i++)
        if (ver[i] != '.') { nodot[j++] = ver[i]; nodot[j] = 0; }
    snprintf(p, sizeof(p), "%s/lib/python%s.zip", prefix, nodot);
    return is_file(p);
}

/* The prefix of a Python whose shared library is libfile: the first of its folder's
   ancestors (up to three) that holds the standard library; 0 when there is none. */
static int home_of_library(const char *libfile, const char *ver, char *home, size_t size) {
    char dir[PATH_MAX];
    if (!realpath(libfile, dir)) snprintf(dir, sizeof(dir), "%s", libfile);
    for (int up = 0; up < 4; up++) {
        char *slash = strrchr(dir, '/');
        if (!slash) return 0;
        *slash = 0;
        if (up == 0) continue; /* dir is now the library's folder: its parent is the first guess */
        if (dir[0] && has_stdlib(dir, ver)) {
            snprintf(home, size, "%s", dir);
            return 1;
        }
    }
    return 0;
}

static int same_file(const char *a, const char *b) {
    char ra[PATH_MAX], rb[PATH_MAX];
    return a[0] && b[0] && realpath(a, ra) && realpath(b, rb) && !strcmp(ra, rb);
}

/* Load one candidate libpython (RTLD_GLOBAL) and check its version. On failure append
   "path (why)" to tried and return NULL. */
static void *open_libpython(const char *path, char *tried, size_t size) {
    void *h = dlopen(path, RTLD_NOW | RTLD_GLOBAL);
    if (!h) {
        const char *e = dlerror();
        appendf(tried, size, "%s%s (%s)", tried[0] ? "; " : "", path, e ? e : "cannot load");
        return NULL;
    }
    py_get_version_t get_version = (py_get_version_t)dlsym(h, "Py_GetVersion");
    if (!get_version || !dlsym(h, "Py_IsInitialized")) {
        appendf(tried, size, "%s%s (not a Python shared library)", tried[0] ? "; " : "", path);
        dlclose(h);
        return NULL;
    }
    char ver[16];
    major_minor(get_version(), ver, sizeof(ver));
    if (WMR_PYTHON_VERSION[0] && strcmp(ver, WMR_PYTHON_VERSION)) {
        /* left loaded: unloading a libpython is not safe, and it is not in use */
        appendf(tried, size, "%s%s (Python %s, not %s)", tried[0] ? "; " : "", path, ver,
                WMR_PYTHON_VERSION);
        return NULL;
    }
    return h;
}

/* Make the Python C API available and ready for the wrapper's Py_Initialize.
 *
 * - A process whose interpreter runs (a Python host): used as it is, if it is the
 *   minor version the FMU was built with.
 * - A process with the C API but no running interpreter (libpython linked or
 *   preloaded by the host): used, with a home found beside its library.
 * - A process without it: the library named by $WMR_FMU_LIBPYTHON, else the one
 *   recorded at build time, else the first found by a short search (the dynamic
 *   linker's, then beside pythonX.Y on PATH, then /usr/local/lib), loaded with
 *   RTLD_GLOBAL.  Home: $PYTHONHOME when set, else the recorded home for the recorded
 *   library, else the prefix beside the library found.
 * Returns 0, or -1 after logging what was tried and how to fix it. */
static int ensure_python(loader_say say, void *ctx, int verbose) {
    char msg[8192] = "";
    const char *want = WMR_PYTHON_VERSION;
    char soname[256];
    const char *base = strrchr(WMR_LIBPYTHON, '/');
    snprintf(soname, sizeof(soname), "%s", base ? base + 1 : "");
    if (!soname[0]) snprintf(soname, sizeof(soname), "libpython%s.so.1.0", want[0] ? want : "3");

    void *self = NULL; /* the libpython this call loaded, NULL if the process had one */
    py_is_initialized_t is_init = (py_is_initialized_t)dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (!is_init) {
        char tried[4096] = "";
        const char *over = getenv(LIBPYTHON_ENV);
        if (over && over[0]) {
            self = open_libpython(over, tried, sizeof(tried));
            if (!self) {
                appendf(msg, sizeof(msg),
                        "this FMU runs Python %s code and the process has no Python: %s=%s "
                        "cannot be used: %s. Fix: point %s at the libpython%s shared library of "
                        "a Python %s (python%s -c \"import sysconfig as s; print(s.get_config_var("
                        "'LIBDIR'))\" prints its folder), or unset it to use %s",
                        want, LIBPYTHON_ENV, over, tried, LIBPYTHON_ENV, want, want, want,
                        WMR_LIBPYTHON[0] ? WMR_LIBPYTHON : soname);
                say(ctx, 3, msg);
                return -1;
            }
        } else {
            const char *cands[64];
            static char store[40][PATH_MAX + 512]; /* static: 180 kB, and the caller holds python_lock */
            int n = 0, ns = 0;
            if (WMR_LIBPYTHON[0]) cands[n++] = WMR_LIBPYTHON;
            cands[n++] = soname;
            /* pythonX.Y on PATH (a venv's links to its base): <its folder>/../lib/<soname> */
            const char *path = getenv("PATH");
            char exe[PATH_MAX], real[PATH_MAX];
            while (path && *path && ns < 38) {
                const char *end = strchr(path, ':');
                size_t len = end ? (size_t)(end - path) : strlen(path);
                if (want[0] && len && len < PATH_MAX - 64) {
                    snprintf(exe, sizeof(exe), "%.*s/python%s", (int)len, path, want);
                    char *slash;
                    if (access(exe, X_OK) == 0 && realpath(exe, real) && (slash = strrchr(real, '/'))) {
                        *slash = 0;
                        snprintf(store[ns], sizeof(store[ns]), "%s/../lib/%s", real, soname);
                        cands[n++] = store[ns++];
                    }
                }
                path = end ? end + 1 : NULL;
            }
            snprintf(store[ns], sizeof(store[ns]), "/usr/local/lib/%s", soname);
            cands[n++] = store[ns++];
            for (int i = 0; i < n && !self; i++) {
                int dup = 0;
                for (int j = 0; j < i; j++) dup |= !strcmp(cands[i], cands[j]);
                if (!dup) self = open_libpython(cands[i], tried, sizeof(tried));
            }
            if (!self) {
                appendf(msg, sizeof(msg),
                        "this FMU runs Python %s code and the process has no Python; no Python %s "
                        "shared library could be loaded. Tried: %s. Fix: set %s to the path of "
                        "libpython%s.so of a Python %s built with --enable-shared (python%s -c "
                        "\"import sysconfig as s; print(s.get_config_var('LIBDIR'))\" prints its "
                        "folder), or install one (Debian: apt install libpython%s), or preload it "
                        "with LD_PRELOAD",
                        want, want, tried, LIBPYTHON_ENV, want, want, want, want);
                say(ctx, 3, msg);
                return -1;
            }
        }
        is_init = (py_is_initialized_t)dlsym(self, "Py_IsInitialized");
    }

    py_get_version_t get_version = (py_get_version_t)dlsym(self ? self : RTLD_DEFAULT, "Py_GetVersion");
    char have[16] = "", full[64];
    if (get_version) major_minor(get_version(), have, sizeof(have));
    if (want[0] && have[0] && strcmp(have, want)) {
        appendf(msg, sizeof(msg),
                "this FMU was built with Python %s and runs its Python code in the process's "
                "interpreter, which is Python %s: load it from a Python %s host, or rebuild it "
                "with Python %s (python fmu_src/build.py)", want,
                version_word(get_version, full, sizeof(full)), want, have);
        say(ctx, 3, msg);
        return -1;
    }
    if (is_init()) return 0; /* a running interpreter: nothing to set up */

    /* Start the interpreter here rather than in the wrapper: every FMU's wrapper (one copy
       per FMU file) then finds it running and none of them finalizes it when its own last
       instance goes, which would pull it from under the other FMUs' instances. It lives
       until the process exits; without signal handlers (Py_InitializeEx(0)), which are
       the host's. Its start-up aborts the process when it finds no standard library,
       so the home is checked first. */
    const char *ver = have[0] ? have : want;
    char home[PATH_MAX] = "";
    int set_env = 0;
    const char *env_home = getenv("PYTHONHOME");
    Dl_info info;
    const char *libfile = dladdr((void *)is_init, &info) && info.dli_fname ? info.dli_fname : "";
    if (env_home && env_home[0]) {
        snprintf(home, sizeof(home), "%s", env_home);
        char *colon = strchr(home, ':'); /* "prefix:exec_prefix" */
        if (colon) *colon = 0;
        if (!has_stdlib(home, ver)) {
            appendf(msg, sizeof(msg),
                    "PYTHONHOME=%s has no lib/python%s/os.py, so Python %s would abort the process "
                    "at start-up: unset PYTHONHOME or set it to the prefix of a Python %s "
                    "(python%s -c \"import sys; print(sys.base_prefix)\")", env_home, ver, ver, ver, ver);
            say(ctx, 3, msg);
            return -1;
        }
    } else {
        if (same_file(libfile, WMR_LIBPYTHON) && has_stdlib(WMR_PYTHONHOME, ver))
            snprintf(home, sizeof(home), "%s", WMR_PYTHONHOME);
        else if (!home_of_library(libfile, ver, home, sizeof(home)) && self) {
            appendf(msg, sizeof(msg),
                    "loaded %s but found no standard library of Python %s near it (lib/python%s/os.py "
                    "in one of its parent folders), so Python would abort the process at start-up: "
                    "set PYTHONHOME to that Python's prefix (python%s -c \"import sys; "
                    "print(sys.base_prefix)\")", libfile, ver, ver, ver);
            say(ctx, 3, msg);
            return -1;
        } /* else a libpython the host brought, with its own prefix: left to find its home */
        py_set_home_t set_home = (py_set_home_t)dlsym(self ? self : RTLD_DEFAULT, "Py_SetPythonHome");
        if (home[0] && set_home && mbstowcs(python_home_w, home, PATH_MAX - 1) != (size_t)-1)
            set_home(python_home_w);
        else if (home[0]) /* a Python without Py_SetPythonHome */
            set_env = setenv("PYTHONHOME", home, 0) == 0;
    }
    typedef void (*py_initialize_ex_t)(int);
    typedef void *(*py_save_thread_t)(void);
    py_initialize_ex_t initialize = (py_initialize_ex_t)dlsym(self ? self : RTLD_DEFAULT, "Py_InitializeEx");
    py_save_thread_t save_thread = (py_save_thread_t)dlsym(self ? self : RTLD_DEFAULT, "PyEval_SaveThread");
    if (initialize && save_thread) {
        initialize(0);
        save_thread(); /* release the GIL: the wrapper takes it on every call, from any thread */
    } /* else the wrapper initializes it */
    if (set_env) unsetenv("PYTHONHOME"); /* read at start-up only: keep it from child processes */
    if (verbose) {
        appendf(msg, sizeof(msg), "%s Python %s from %s, home %s", self ? "loaded" : "started the process's",
                version_word(get_version, full, sizeof(full)), libfile, home[0] ? home : "(its own)");
        say(ctx, 0, msg);
    }
    return 0;
}

#endif
