/*
 * FMI 2.0 co-simulation status shim around pythonfmu's wrapper library.
 *
 * pythonfmu 0.7's wrapper can only return fmi2OK, fmi2Discard or fmi2Fatal: an error
 * that the Python model logs does not change the status, and a Python exception is
 * fatal and frees the instance, after which the next call crashes the host.
 * The wrapper also links no libpython, so outside a Python process it fails to load
 * ("undefined symbol: _Py_NoneStruct").
 * This shim is the FMU's binary: it loads the wrapper (<id>_pythonfmu.so beside it),
 * forwards every call, and
 *   - in a process without the Python C API, loads a Python shared library first
 *     (RTLD_GLOBAL, so that the wrapper's Python symbols resolve) and gives the
 *     interpreter its home (see ensure_python); in a Python host it uses the host's
 *     interpreter, after checking it is the minor version the FMU was built with;
 *   - returns fmi2Error for a call during which the model logged an error;
 *   - after a fatal status, answers every call with fmi2Error and a log message
 *     instead of calling into the freed instance.
 * Built by fmu_src/build.py with the machine's C compiler (Linux), which passes the
 * building Python's version, library and home with -include (WMR_PYTHON_* below).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <wchar.h>

/* The Python that built the FMU (fmu_src/build.py defines them; empty: unknown). */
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

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef int fmi2Status; /* fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending */
typedef int fmi2Type;
typedef int fmi2StatusKind;
enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending };

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions user;  /* the host's callbacks */
    fmi2CallbackFunctions mine;  /* given to the wrapper: our logger, our environment */
    char name[256];
    int worst;                   /* worst status logged during the current call */
    int dead;                    /* the wrapper returned fatal: never call it again */
} Shim;

static void *lib = NULL;
static int live = 0; /* instances not yet freed */

/* Append printf-style text to buf (size bytes), truncating. */
static void appendf(char *buf, size_t size, const char *fmt, ...) {
    size_t n = strlen(buf);
    if (n + 1 >= size) return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf + n, size - n, fmt, ap);
    va_end(ap);
}

/* Hand text (not a format: '%' doubled) to the host's logger. */
static void log_text(const fmi2CallbackFunctions *cb, fmi2String instance, fmi2Status status,
                     const char *text) {
    if (!cb || !cb->logger) return;
    char esc[16384];
    size_t j = 0;
    for (size_t i = 0; text[i] && j + 2 < sizeof(esc); i++) {
        if (text[i] == '%') esc[j++] = '%';
        esc[j++] = text[i];
    }
    esc[j] = 0;
    cb->logger(cb->componentEnvironment, instance ? instance : "", status,
               status >= fmi2Error ? "logStatusError" : status == fmi2Warning ? "logStatusWarning" : "logAll",
               esc);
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
 * pythonfmu's wrapper calls Py_Initialize when no interpreter runs; it needs the
 * Python C API in the global symbol scope and, for Py_Initialize not to abort the
 * host, a home whose lib/pythonX.Y holds the standard library.                   */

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
static int ensure_python(const fmi2CallbackFunctions *cb, fmi2String name, int verbose) {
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
                log_text(cb, name, fmi2Error, msg);
                return -1;
            }
        } else {
            const char *cands[64];
            char store[40][PATH_MAX + 512];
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
                log_text(cb, name, fmi2Error, msg);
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
        log_text(cb, name, fmi2Error, msg);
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
            log_text(cb, name, fmi2Error, msg);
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
            log_text(cb, name, fmi2Error, msg);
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
        log_text(cb, name, fmi2OK, msg);
    }
    return 0;
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    Shim *s = (Shim *)env;
    char buf[8192];
    va_list ap;
    va_start(ap, message);
    vsnprintf(buf, sizeof(buf), message ? message : "", ap);
    va_end(ap);
    if (status > s->worst) s->worst = status;
    if (!s->user.logger) return;
    /* pass the text as the format itself (with % doubled) so that a host that cannot read
       variadic arguments, such as a ctypes callback, still gets the message */
    char esc[16384];
    size_t j = 0;
    for (size_t i = 0; buf[i] && j + 2 < sizeof(esc); i++) {
        if (buf[i] == '%') esc[j++] = '%';
        esc[j++] = buf[i];
    }
    esc[j] = 0;
    s->user.logger(s->user.componentEnvironment, instance, status, category, esc);
}

static void say(Shim *s, fmi2Status status, const char *msg) {
    if (s->user.logger)  /* msg is a constant without % */
        s->user.logger(s->user.componentEnvironment, s->name, status, "logStatusError", msg);
}

/* Map the wrapper's status: an error logged during the call becomes fmi2Error. */
static fmi2Status finish(Shim *s, fmi2Status st) {
    if (st == fmi2Fatal) {
        s->dead = 1;
        say(s, fmi2Error, "the Python model failed fatally; this instance can only be freed");
        return fmi2Error;
    }
    if (s->worst >= fmi2Error && st < fmi2Error) return fmi2Error;
    return st;
}

#define GUARD(c)                                                   \
    Shim *s = (Shim *)(c);                                         \
    if (!s) return fmi2Error;                                      \
    if (s->dead) {                                                 \
        say(s, fmi2Error, "call refused: an earlier call failed fatally"); \
        return fmi2Error;                                          \
    }                                                              \
    s->worst = fmi2OK;

#define FORWARD(fname, proto, ...)                                 \
    typedef fmi2Status(*fname##_t) proto;                          \
    static fname##_t f = NULL;                                     \
    if (!f) f = (fname##_t)inner_symbol(#fname);                   \
    if (!f) return fmi2Error;                                      \
    return finish(s, f(s->inner, __VA_ARGS__));

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources, const fmi2CallbackFunctions *cb,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    typedef fmi2Component (*inst_t)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                    const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
    if (!cb) return NULL;
    pthread_mutex_lock(&python_lock);
    char err[4096] = "";
    int ready = ensure_python(cb, name, loggingOn) == 0;
    if (ready && load_wrapper(err, sizeof(err)) != 0) {
        log_text(cb, name, fmi2Error, err);
        ready = 0;
    }
    pthread_mutex_unlock(&python_lock);
    inst_t f = ready ? (inst_t)inner_symbol("fmi2Instantiate") : NULL;
    if (!f) return NULL;
    Shim *s = (Shim *)calloc(1, sizeof(Shim));
    if (!s) return NULL;
    s->user = *cb;
    s->mine = *cb;
    s->mine.logger = shim_logger;
    s->mine.componentEnvironment = s;
    snprintf(s->name, sizeof(s->name), "%s", name ? name : "");
    s->inner = f(name, type, guid, resources, &s->mine, visible, loggingOn);
    if (!s->inner) {
        free(s);
        return NULL;
    }
    live++;
    return s;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Shim *s = (Shim *)c;
    if (!s) return;
    if (!s->dead) {
        typedef void (*free_t)(fmi2Component);
        free_t f = (free_t)inner_symbol("fmi2FreeInstance");
        if (f) f(s->inner);
    }
    free(s);
    if (--live == 0) {
        /* pythonfmu 0.7 releases its shared Python state from a library destructor that
           can run after the state's own static destructor (a use after free at process
           exit, seen as 1 abort in 10). Releasing it when the last instance goes makes
           the exit-time destructor a no-op; the next fmi2Instantiate creates it again.
           It never finalizes the interpreter: the host's, or the one ensure_python started. */
        typedef void (*fin_t)(void);
        fin_t fin = (fin_t)inner_symbol("finalizePythonInterpreter");
        if (fin) fin();
    }
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    GUARD(c) FORWARD(fmi2SetDebugLogging, (fmi2Component, fmi2Boolean, size_t, const fmi2String *), on, n, cats)
}
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                                      fmi2Boolean stopDef, fmi2Real stop) {
    GUARD(c) FORWARD(fmi2SetupExperiment, (fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real),
                     tolDef, tol, start, stopDef, stop)
}
#define NOARGS(fname)                                              \
    EXPORT fmi2Status fname(fmi2Component c) {                     \
        GUARD(c)                                                   \
        typedef fmi2Status (*g_t)(fmi2Component);                  \
        static g_t f = NULL;                                       \
        if (!f) f = (g_t)inner_symbol(#fname);                     \
        return f ? finish(s, f(s->inner)) : fmi2Error;             \
    }
NOARGS(fmi2EnterInitializationMode)
NOARGS(fmi2ExitInitializationMode)
NOARGS(fmi2Terminate)
NOARGS(fmi2Reset)
NOARGS(fmi2CancelStep)

#define GETSET(fname, T)                                                                      \
    EXPORT fmi2Status fname(fmi2Component c, const fmi2ValueReference vr[], size_t n, T v[]) { \
        GUARD(c) FORWARD(fname, (fmi2Component, const fmi2ValueReference *, size_t, T *), vr, n, v) \
    }
GETSET(fmi2GetReal, fmi2Real)
GETSET(fmi2GetInteger, fmi2Integer)
GETSET(fmi2GetBoolean, fmi2Boolean)
GETSET(fmi2GetString, fmi2String)
GETSET(fmi2SetReal, const fmi2Real)
GETSET(fmi2SetInteger, const fmi2Integer)
GETSET(fmi2SetBoolean, const fmi2Boolean)
GETSET(fmi2SetString, const fmi2String)

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) {
    GUARD(c) FORWARD(fmi2GetFMUstate, (fmi2Component, fmi2FMUstate *), st)
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) {
    GUARD(c) FORWARD(fmi2SetFMUstate, (fmi2Component, fmi2FMUstate), st)
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) {
    GUARD(c) FORWARD(fmi2FreeFMUstate, (fmi2Component, fmi2FMUstate *), st)
}
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *n) {
    GUARD(c) FORWARD(fmi2SerializedFMUstateSize, (fmi2Component, fmi2FMUstate, size_t *), st, n)
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[], size_t n) {
    GUARD(c) FORWARD(fmi2SerializeFMUstate, (fmi2Component, fmi2FMUstate, fmi2Byte *, size_t), st, b, n)
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *st) {
    GUARD(c) FORWARD(fmi2DeSerializeFMUstate, (fmi2Component, const fmi2Byte *, size_t, fmi2FMUstate *), b, n, st)
}
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                               const fmi2ValueReference z[], size_t nz,
                                               const fmi2Real dv[], fmi2Real dz[]) {
    GUARD(c) FORWARD(fmi2GetDirectionalDerivative,
                     (fmi2Component, const fmi2ValueReference *, size_t, const fmi2ValueReference *, size_t,
                      const fmi2Real *, fmi2Real *), u, nu, z, nz, dv, dz)
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer order[], const fmi2Real v[]) {
    GUARD(c) FORWARD(fmi2SetRealInputDerivatives,
                     (fmi2Component, const fmi2ValueReference *, size_t, const fmi2Integer *, const fmi2Real *),
                     vr, n, order, v)
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer order[], fmi2Real v[]) {
    GUARD(c) FORWARD(fmi2GetRealOutputDerivatives,
                     (fmi2Component, const fmi2ValueReference *, size_t, const fmi2Integer *, fmi2Real *),
                     vr, n, order, v)
}
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    GUARD(c) FORWARD(fmi2DoStep, (fmi2Component, fmi2Real, fmi2Real, fmi2Boolean), t, h, noSetPrior)
}
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    GUARD(c) FORWARD(fmi2GetStatus, (fmi2Component, fmi2StatusKind, fmi2Status *), k, v)
}
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    GUARD(c) FORWARD(fmi2GetRealStatus, (fmi2Component, fmi2StatusKind, fmi2Real *), k, v)
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    GUARD(c) FORWARD(fmi2GetIntegerStatus, (fmi2Component, fmi2StatusKind, fmi2Integer *), k, v)
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    GUARD(c) FORWARD(fmi2GetBooleanStatus, (fmi2Component, fmi2StatusKind, fmi2Boolean *), k, v)
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    GUARD(c) FORWARD(fmi2GetStringStatus, (fmi2Component, fmi2StatusKind, fmi2String *), k, v)
}
