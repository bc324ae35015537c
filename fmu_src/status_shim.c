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
 *   - returns fmi2Error for a call during which the model logged an error, whatever the
 *     host's loggingOn and categories: the wrapper drops messages when logging is off, so
 *     the shim runs it with logging on and all categories, and filters what reaches the
 *     host itself (errors always; other messages as loggingOn and the categories say);
 *   - after a fatal status, answers every call with fmi2Error and a log message
 *     instead of calling into the freed instance.
 * Built by fmu_src/build.py with the machine's C compiler (Linux), which passes the
 * building Python's version, library and home with -include (WMR_PYTHON_* below).
 */
#define _GNU_SOURCE
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi_strings.h"
#include "python_loader.h"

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
#define MAX_CATEGORIES 16

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions user;  /* the host's callbacks */
    fmi2CallbackFunctions mine;  /* given to the wrapper: our logger, our environment */
    char name[256];
    int worst;                   /* worst status logged during the current call */
    int dead;                    /* the wrapper returned fatal: never call it again */
    int logging_on;              /* the host's loggingOn (fmi2Instantiate, fmi2SetDebugLogging) */
    size_t n_cats;               /* the host's categories; 0: all */
    char cats[MAX_CATEGORIES][64];
} Shim;

static int live = 0; /* instances not yet freed */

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

/* Whether the host wants a message: an error always (the status says it too), any other
   as the host's loggingOn and categories say (FMI 2.0 section 2.1.5). */
static int category_on(const Shim *s, fmi2Status status, fmi2String category) {
    if (status >= fmi2Error) return 1;
    if (!s->logging_on) return 0;
    if (s->n_cats == 0) return 1;
    for (size_t i = 0; i < s->n_cats; i++)
        if (!strcmp(s->cats[i], "logAll") || (category && !strcmp(s->cats[i], category))) return 1;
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
    if (!s->user.logger || !category_on(s, status, category)) return;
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

/* The loader's reports, for fmi2Instantiate's logger. */
typedef struct { const fmi2CallbackFunctions *cb; fmi2String name; } SayTo;
static void say_to_host(void *ctx, int status, const char *text) {
    SayTo *to = (SayTo *)ctx;
    log_text(to->cb, to->name, status, text);
}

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
    SayTo to = {cb, name};
    int ready = ensure_python(say_to_host, &to, loggingOn) == 0;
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
    s->logging_on = loggingOn != 0;
    s->inner = f(name, type, guid, resources, &s->mine, visible, 1);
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

/* The host's settings are kept here; the wrapper keeps logging everything (see the top). */
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    GUARD(c)
    if (n && !cats) {
        say(s, fmi2Error, "fmi2SetDebugLogging: categories in a NULL array");
        return fmi2Error;
    }
    if (n > MAX_CATEGORIES) {
        say(s, fmi2Error, "fmi2SetDebugLogging: more categories than this FMU has");
        return fmi2Error;
    }
    for (size_t i = 0; i < n; i++) {
        if (!cats[i] || strlen(cats[i]) >= sizeof(s->cats[i])) {
            say(s, fmi2Error, "fmi2SetDebugLogging: a category that is NULL or not one of this FMU's");
            return fmi2Error;
        }
    }
    s->logging_on = on != 0;
    s->n_cats = on ? n : 0;
    for (size_t i = 0; i < s->n_cats; i++) snprintf(s->cats[i], sizeof(s->cats[i]), "%s", cats[i]);
    FORWARD(fmi2SetDebugLogging, (fmi2Component, fmi2Boolean, size_t, const fmi2String *), 1, 0, NULL)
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

/* a NULL array (and, for strings, a NULL or non-UTF-8 value) refused: see fmi_strings.h */
#define REFUSE_IF(cond)                                                                       \
    {                                                                                         \
        char msg[256];                                                                        \
        if (cond) {                                                                           \
            log_text(&s->user, s->name, fmi2Error, msg);                                      \
            return fmi2Error;                                                                 \
        }                                                                                     \
    }
#define GETSET(fname, T)                                                                      \
    EXPORT fmi2Status fname(fmi2Component c, const fmi2ValueReference vr[], size_t n, T v[]) { \
        GUARD(c) REFUSE_IF(arrays_refused(#fname, n, vr, n, v, msg, sizeof msg))            \
        FORWARD(fname, (fmi2Component, const fmi2ValueReference *, size_t, T *), vr, n, v)    \
    }
GETSET(fmi2GetReal, fmi2Real)
GETSET(fmi2GetInteger, fmi2Integer)
GETSET(fmi2GetBoolean, fmi2Boolean)
GETSET(fmi2GetString, fmi2String)
GETSET(fmi2SetReal, const fmi2Real)
GETSET(fmi2SetInteger, const fmi2Integer)
GETSET(fmi2SetBoolean, const fmi2Boolean)
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    GUARD(c) REFUSE_IF(arrays_refused("fmi2SetString", n, vr, n, v, msg, sizeof msg) ||
                       strings_refused("fmi2SetString", v, n, msg, sizeof msg))
    FORWARD(fmi2SetString, (fmi2Component, const fmi2ValueReference *, size_t, const fmi2String *), vr, n, v)
}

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
