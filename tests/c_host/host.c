/*
 * A minimal FMI 2.0 and FMI 3.0 co-simulation host in C, with no Python and no FMI headers:
 * it proves that the FMUs run in a non-Python host.  Used by tests/test_any_host.py.
 *
 *   cc -std=c99 -O1 -o host host.c -ldl
 *   ./host JOB
 *
 * Nothing else is needed: the FMU's binary (fmu_src/status_shim.c, status_shim3.c) loads
 * libpython itself.
 *
 * JOB is a text file, one directive a line (value references come from the FMU's
 * modelDescription.xml; this host reads no XML):
 *
 *   fmi 2|3                   the FMI version (default 2)
 *   lib PATH                  the extracted binaries/<platform>/<modelIdentifier>.so
 *   guid GUID                 the modelDescription's guid (FMI 3.0: instantiationToken)
 *   resources URI|PATH        FMI 2.0: file:// URI of the extracted resources/ folder;
 *                             FMI 3.0: its path
 *   name NAME                 instance name
 *   step H                    communication step (s)
 *   int VR VALUE              an Integer (Int32) parameter, set in initialization mode
 *   real VR VALUE             a Real (Float64) parameter, set in initialization mode
 *   input VR NAME             an input, read from the CSV column NAME
 *   output VR NAME            an output, printed after every step
 *   csv PATH                  inputs: header "time,NAME,...", then one row per step
 *
 * For every CSV row k (time t_k) the host sets all inputs, calls doStep(t_k, H) and
 * prints "t_k,out1,out2,..." with 17 significant digits (exact doubles), so the outputs
 * printed at t_k are what the FMU holds over [t_k, t_k + H].
 * Exit status: 0 on success, 2 on bad usage or input, 3 if the library or a symbol
 * cannot be loaded, 4 if an FMI call returns an error status or worse (or instantiation
 * returns NULL).
 *
 *   ./host --ops OPS
 *
 * The op-list mode: random FMI call sequences that tests/fmi_fuzz_child.py drew and made
 * through fmpy, made again here, where no Python host is around to catch anything (the
 * shim starts the interpreter itself).  OPS starts with the directives fmi, lib, guid,
 * resources and name above; then one call a line (S: an instance slot of the sequence, in
 * the order of its inst lines; ID: an FMU state of the sequence; NV: FMI 3.0 nValues, the
 * number of values given; N: the number of value references):
 *
 *   seq K                     a new sequence: slots and states start empty
 *   reload                    dlclose the library and load it again (no instance alive)
 *   inst [ON]                 instantiate (loggingOn = ON, default 1) into the next slot
 *   free S                    freeInstance
 *   setup S T0 | enter S T0 | exit S | term S | reset S     (FMI 3.0 enter takes T0)
 *   setr S NV N VR.. V..      setReal / setFloat64 (values: strtod, so nan, inf, 1e+308)
 *   getr S NV N VR..          getReal / getFloat64
 *   seti S NV N VR.. V.. | geti S NV N VR..                 Integer / Int32
 *   sstr S NV N VR.. HEX..    setString, each value hex-encoded ("-": the empty string)
 *   gstr S NV N VR..          getString
 *   other S FUNCTION VR       a get or set of a type these FMUs have no variable of
 *   step S T H                doStep(T, H)
 *   gets S ID | sets S ID | frees S ID                      get, set, free an FMU state
 *   ser S ID NEW CUT POS BYTE serialized size, serialize, then deserialize into NEW the
 *                             bytes cut to CUT, or with byte POS set to BYTE ("-": neither)
 *
 * For every call line it prints "STATUS:NLOG" (NLOG: the log messages of the call; ser:
 * one pair per call it made, it stops at the first that is not OK), then for a get that
 * returned OK "| " and the values (%.17g); "-" for reload and free; "seq K" as read.
 * It never calls into a freed instance, frees one twice or uses a state of a freed
 * instance (undefined behaviour in C, not only in FMI: the pointer is gone), and never
 * passes NULL for an array or an instance; the op lists hold no such call.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* --- FMI 2.0 types and function types (fmi2TypesPlatform.h, fmi2FunctionTypes.h) --- */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
#define fmi2True 1
#define fmi2False 0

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

typedef fmi2Component (*fmi2InstantiateTYPE)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                             const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef void (*fmi2FreeInstanceTYPE)(fmi2Component);
typedef fmi2Status (*fmi2SetupExperimentTYPE)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real,
                                              fmi2Boolean, fmi2Real);
typedef fmi2Status (*fmi2ComponentTYPE)(fmi2Component);
typedef fmi2Status (*fmi2SetRealTYPE)(fmi2Component, const fmi2ValueReference[], size_t,
                                      const fmi2Real[]);
typedef fmi2Status (*fmi2GetRealTYPE)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
typedef fmi2Status (*fmi2SetIntegerTYPE)(fmi2Component, const fmi2ValueReference[], size_t,
                                         const fmi2Integer[]);
typedef fmi2Status (*fmi2DoStepTYPE)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef const char *(*fmi2GetVersionTYPE)(void);

/* --- FMI 3.0 (fmi3PlatformTypes.h, fmi3FunctionTypes.h): only what this host calls --- */
typedef void *fmi3Instance;
typedef void (*fmi3LogMessageCallback)(void *env, int status, const char *category, const char *message);
typedef fmi3Instance (*fmi3InstantiateCoSimulationTYPE)(const char *, const char *, const char *, bool, bool,
                                                        bool, bool, const unsigned int[], size_t, void *,
                                                        fmi3LogMessageCallback, void *);
typedef int (*fmi3EnterInitializationModeTYPE)(fmi3Instance, bool, double, double, bool, double);
typedef int (*fmi3InstanceTYPE)(fmi3Instance);
typedef void (*fmi3FreeInstanceTYPE)(fmi3Instance);
typedef int (*fmi3SetFloat64TYPE)(fmi3Instance, const unsigned int[], size_t, const double[], size_t);
typedef int (*fmi3GetFloat64TYPE)(fmi3Instance, const unsigned int[], size_t, double[], size_t);
typedef int (*fmi3SetInt32TYPE)(fmi3Instance, const unsigned int[], size_t, const int32_t[], size_t);
typedef int (*fmi3DoStepTYPE)(fmi3Instance, double, double, bool, bool *, bool *, bool *, double *);

/* --- the job ----------------------------------------------------------------------- */
#define MAXV 64
#define MAXLINE 8192

typedef struct { fmi2ValueReference vr; char name[128]; } Var;
typedef struct { fmi2ValueReference vr; double value; int integer; } Param;

static char lib_path[4096], guid[256], resources[4096], inst_name[256] = "host", csv_path[4096];
static double step = 0.0;
static int fmi = 2;
static Var inputs[MAXV], outputs[MAXV];
static Param params[MAXV];
static int n_in = 0, n_out = 0, n_par = 0;

static void die(int code, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "host: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    exit(code);
}

static void chomp(char *s) {
    size_t n = strlen(s);
    while (n && (s[n - 1] == '\n' || s[n - 1] == '\r')) s[--n] = '\0';
}

static void read_job(const char *path) {
    FILE *f = fopen(path, "r");
    char line[MAXLINE];
    if (!f) die(2, "cannot open job file %s", path);
    while (fgets(line, sizeof line, f)) {
        char key[32], a[4096], b[4096];
        chomp(line);
        if (!line[0] || line[0] == '#') continue;
        a[0] = b[0] = '\0';
        if (sscanf(line, "%31s %4095s %4095s", key, a, b) < 2) die(2, "bad job line: %s", line);
        if (!strcmp(key, "fmi")) {
            fmi = atoi(a);
            if (fmi != 2 && fmi != 3) die(2, "fmi must be 2 or 3, got %s", a);
        } else if (!strcmp(key, "lib")) snprintf(lib_path, sizeof lib_path, "%s", a);
        else if (!strcmp(key, "guid")) snprintf(guid, sizeof guid, "%.255s", a);
        else if (!strcmp(key, "resources")) snprintf(resources, sizeof resources, "%s", a);
        else if (!strcmp(key, "name")) snprintf(inst_name, sizeof inst_name, "%.255s", a);
        else if (!strcmp(key, "csv")) snprintf(csv_path, sizeof csv_path, "%s", a);
        else if (!strcmp(key, "step")) step = strtod(a, NULL);
        else if (!strcmp(key, "int") || !strcmp(key, "real")) {
            if (n_par == MAXV) die(2, "too many parameters");
            params[n_par].vr = (fmi2ValueReference)strtoul(a, NULL, 10);
            params[n_par].value = strtod(b, NULL);
            params[n_par].integer = key[0] == 'i';
            n_par++;
        } else if (!strcmp(key, "input") || !strcmp(key, "output")) {
            Var *v = key[0] == 'i' ? &inputs[n_in] : &outputs[n_out];
            if ((key[0] == 'i' ? n_in : n_out) == MAXV) die(2, "too many variables");
            v->vr = (fmi2ValueReference)strtoul(a, NULL, 10);
            snprintf(v->name, sizeof v->name, "%.127s", b);
            if (key[0] == 'i') n_in++; else n_out++;
        } else die(2, "unknown job directive %s", key);
    }
    fclose(f);
    if (!lib_path[0] || !guid[0] || !resources[0] || !csv_path[0] || !(step > 0.0))
        die(2, "the job needs lib, guid, resources, csv and a step > 0");
}

/* --- FMI callbacks ---------------------------------------------------------------- */
static const char *status_name(fmi2Status s) {
    static const char *names[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};
    return (s >= 0 && s <= fmi2Pending) ? names[s] : "?";
}

static long n_log = 0;   /* log messages so far (the op-list mode counts them per call) */

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list ap;
    (void)env;
    n_log++;
    fprintf(stderr, "[%s] %s (%s): ", status_name(status), instance ? instance : "?",
            category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message ? message : "", ap);
    va_end(ap);
    fprintf(stderr, "\n");
}

static void logger3(void *env, int status, const char *category, const char *message) {
    (void)env;
    n_log++;
    fprintf(stderr, "[%s] %s (%s): %s\n", status_name((fmi2Status)status), inst_name,
            category ? category : "", message ? message : "");
}

static void *sym(void *lib, const char *name) {
    void *p = dlsym(lib, name);
    if (!p) die(3, "%s has no symbol %s: %s", lib_path, name, dlerror());
    return p;
}

static void check(int s, const char *call, double t) {
    if (s >= fmi2Error) die(4, "%s at t = %.17g returned fmi%d%s", call, t, fmi, status_name((fmi2Status)s));
    if (s != fmi2OK)
        fprintf(stderr, "host: %s at t = %.17g returned fmi%d%s\n", call, t, fmi, status_name((fmi2Status)s));
}

/* --- the calls, for either FMI version ---------------------------------------------- */
static void *lib;
static void *c;   /* fmi2Component or fmi3Instance */
static struct {
    fmi2InstantiateTYPE instantiate; fmi2FreeInstanceTYPE freeInstance; fmi2SetupExperimentTYPE setup;
    fmi2ComponentTYPE enterInit, exitInit, terminate; fmi2SetRealTYPE setReal; fmi2GetRealTYPE getReal;
    fmi2SetIntegerTYPE setInteger; fmi2DoStepTYPE doStep;
} f2;
static struct {
    fmi3InstantiateCoSimulationTYPE instantiate; fmi3FreeInstanceTYPE freeInstance;
    fmi3EnterInitializationModeTYPE enterInit; fmi3InstanceTYPE exitInit, terminate;
    fmi3SetFloat64TYPE setFloat64; fmi3GetFloat64TYPE getFloat64; fmi3SetInt32TYPE setInt32;
    fmi3DoStepTYPE doStep;
} f3;

static void load(void) {
    lib = dlopen(lib_path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) die(3, "cannot load %s: %s", lib_path, dlerror());
    if (fmi == 2) {
        fmi2GetVersionTYPE getVersion = (fmi2GetVersionTYPE)sym(lib, "fmi2GetVersion");
        f2.instantiate = (fmi2InstantiateTYPE)sym(lib, "fmi2Instantiate");
        f2.freeInstance = (fmi2FreeInstanceTYPE)sym(lib, "fmi2FreeInstance");
        f2.setup = (fmi2SetupExperimentTYPE)sym(lib, "fmi2SetupExperiment");
        f2.enterInit = (fmi2ComponentTYPE)sym(lib, "fmi2EnterInitializationMode");
        f2.exitInit = (fmi2ComponentTYPE)sym(lib, "fmi2ExitInitializationMode");
        f2.terminate = (fmi2ComponentTYPE)sym(lib, "fmi2Terminate");
        f2.setReal = (fmi2SetRealTYPE)sym(lib, "fmi2SetReal");
        f2.getReal = (fmi2GetRealTYPE)sym(lib, "fmi2GetReal");
        f2.setInteger = (fmi2SetIntegerTYPE)sym(lib, "fmi2SetInteger");
        f2.doStep = (fmi2DoStepTYPE)sym(lib, "fmi2DoStep");
        fprintf(stderr, "host: %s, FMI version %s\n", lib_path, getVersion());
    } else {
        fmi2GetVersionTYPE getVersion = (fmi2GetVersionTYPE)sym(lib, "fmi3GetVersion");
        f3.instantiate = (fmi3InstantiateCoSimulationTYPE)sym(lib, "fmi3InstantiateCoSimulation");
        f3.freeInstance = (fmi3FreeInstanceTYPE)sym(lib, "fmi3FreeInstance");
        f3.enterInit = (fmi3EnterInitializationModeTYPE)sym(lib, "fmi3EnterInitializationMode");
        f3.exitInit = (fmi3InstanceTYPE)sym(lib, "fmi3ExitInitializationMode");
        f3.terminate = (fmi3InstanceTYPE)sym(lib, "fmi3Terminate");
        f3.setFloat64 = (fmi3SetFloat64TYPE)sym(lib, "fmi3SetFloat64");
        f3.getFloat64 = (fmi3GetFloat64TYPE)sym(lib, "fmi3GetFloat64");
        f3.setInt32 = (fmi3SetInt32TYPE)sym(lib, "fmi3SetInt32");
        f3.doStep = (fmi3DoStepTYPE)sym(lib, "fmi3DoStep");
        fprintf(stderr, "host: %s, FMI version %s\n", lib_path, getVersion());
    }
}

static fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};

static void instantiate(void) {
    if (fmi == 2) {
        c = f2.instantiate(inst_name, fmi2CoSimulation, guid, resources, &cb, fmi2False, fmi2True);
        if (!c) die(4, "fmi2Instantiate returned NULL");
    } else {
        c = f3.instantiate(inst_name, guid, resources, false, true, false, false, NULL, 0, NULL, logger3, NULL);
        if (!c) die(4, "fmi3InstantiateCoSimulation returned NULL");
    }
}

static void initialize(double start) {
    const char *v = fmi == 2 ? "fmi2" : "fmi3";
    char call[64];
    if (fmi == 2) {
        check(f2.setup(c, fmi2False, 0.0, start, fmi2False, 0.0), "fmi2SetupExperiment", start);
        check(f2.enterInit(c), "fmi2EnterInitializationMode", start);
    } else {
        check(f3.enterInit(c, false, 0.0, start, false, 0.0), "fmi3EnterInitializationMode", start);
    }
    for (int i = 0; i < n_par; i++) {
        int st;
        if (params[i].integer) {
            int32_t x = (int32_t)params[i].value;
            st = fmi == 2 ? (int)f2.setInteger(c, &params[i].vr, 1, &x) : f3.setInt32(c, &params[i].vr, 1, &x, 1);
            snprintf(call, sizeof call, "%sSet%s", v, fmi == 2 ? "Integer" : "Int32");
        } else {
            st = fmi == 2 ? (int)f2.setReal(c, &params[i].vr, 1, &params[i].value)
                          : f3.setFloat64(c, &params[i].vr, 1, &params[i].value, 1);
            snprintf(call, sizeof call, "%sSet%s", v, fmi == 2 ? "Real" : "Float64");
        }
        check(st, call, start);
    }
    snprintf(call, sizeof call, "%sExitInitializationMode", v);
    check(fmi == 2 ? (int)f2.exitInit(c) : f3.exitInit(c), call, start);
}

static void set_reals(const fmi2ValueReference vr[], size_t n, const double v[], double t) {
    if (fmi == 2) check(f2.setReal(c, vr, n, v), "fmi2SetReal", t);
    else check(f3.setFloat64(c, vr, n, v, n), "fmi3SetFloat64", t);
}

static void get_reals(const fmi2ValueReference vr[], size_t n, double v[], double t) {
    if (fmi == 2) check(f2.getReal(c, vr, n, v), "fmi2GetReal", t);
    else check(f3.getFloat64(c, vr, n, v, n), "fmi3GetFloat64", t);
}

static void do_step(double t, double h) {
    if (fmi == 2) {
        check(f2.doStep(c, t, h, fmi2True), "fmi2DoStep", t);
    } else {
        bool event, terminate, early;
        double last;
        check(f3.doStep(c, t, h, true, &event, &terminate, &early, &last), "fmi3DoStep", t);
        if (terminate) die(4, "fmi3DoStep at t = %.17g asked to terminate", t);
    }
}

static void finish(void) {
    if (fmi == 2) {
        check(f2.terminate(c), "fmi2Terminate", 0.0);
        f2.freeInstance(c);
    } else {
        check(f3.terminate(c), "fmi3Terminate", 0.0);
        f3.freeInstance(c);
    }
}

/* --- the op-list mode ------------------------------------------------------------------- */
#define MAXSLOT 4096
#define MAXSTATE 4096
#define MAXA 256
#define OPLINE (1 << 17)

typedef int (*st_t)(void *);
typedef int (*gs2_t)(void *, const unsigned *, size_t, void *);
typedef int (*gs3_t)(void *, const unsigned *, size_t, void *, size_t);
typedef int (*der2_t)(void *, const unsigned *, size_t, const int *, void *);
typedef int (*getst_t)(void *, void **);
typedef int (*setst_t)(void *, void *);
typedef int (*size_t_t)(void *, void *, size_t *);
typedef int (*ser_t)(void *, void *, unsigned char *, size_t);
typedef int (*deser_t)(void *, const unsigned char *, size_t, void **);

static void *slot[MAXSLOT], *state[MAXSTATE];
static int n_slot = 0;
static long op_line = 0;

static void *fn(const char *name) { return sym(lib, name); }
/* the name of an FMI function of this version: v("GetReal", "GetFloat64") */
static const char *v(const char *name2, const char *name3) {
    static char buf[128];
    snprintf(buf, sizeof buf, "fmi%d%s", fmi, fmi == 2 ? name2 : name3);
    return buf;
}

static char *tok(void) {
    char *t = strtok(NULL, " ");
    if (!t) die(2, "op line %ld: too few fields", op_line);
    return t;
}
static long itok(void) { return strtol(tok(), NULL, 10); }
static double dtok(void) { return strtod(tok(), NULL); }
static void *inst_at(long k) {
    if (k < 0 || k >= n_slot || !slot[k]) die(2, "op line %ld: no live instance in slot %ld", op_line, k);
    return slot[k];
}
static long state_id(void) {
    long k = itok();
    if (k < 0 || k >= MAXSTATE) die(2, "op line %ld: state %ld out of range", op_line, k);
    return k;
}
/* NV N VR..: the value references (the arrays are MAXA long, whatever NV says) */
static void refs(size_t *nv, size_t *n, unsigned vr[MAXA]) {
    long a = itok(), b = itok();
    if (a < 0 || b < 0 || a > MAXA || b > MAXA) die(2, "op line %ld: array length out of range", op_line);
    *nv = (size_t)a, *n = (size_t)b;
    for (size_t i = 0; i < *n; i++) vr[i] = (unsigned)strtoul(tok(), NULL, 10);
}

static long mark;
static void say_status(int st) { printf(" %d:%ld", st, n_log - mark); mark = n_log; }

static void ops_instantiate(void) {
    void *x;
    char *on = strtok(NULL, " ");   /* optional: loggingOn, 1 when left out */
    int logging = on ? atoi(on) != 0 : 1;
    if (n_slot == MAXSLOT) die(2, "too many instances in one sequence");
    if (fmi == 2)
        x = f2.instantiate(inst_name, fmi2CoSimulation, guid, resources, &cb, fmi2False, logging);
    else
        x = f3.instantiate(inst_name, guid, resources, false, logging, false, false, NULL, 0, NULL, logger3, NULL);
    if (!x) die(4, "op line %ld: instantiate returned NULL", op_line);
    slot[n_slot++] = x;
    printf("inst");
}

static void ops_free(void *x, long k) {
    if (fmi == 2) f2.freeInstance(x); else f3.freeInstance(x);
    slot[k] = NULL;
    printf("-");
}

static int ops_ser(void *x) {
    long id = state_id(), nid = state_id();
    char *cut_s = tok(), *pos_s = tok();
    int byte = (int)itok(), st;
    size_t size = 0, len;
    unsigned char *buf;
    void *fresh = NULL;
    if (!state[id]) die(2, "op line %ld: no state %ld", op_line, id);
    st = ((size_t_t)fn(v("SerializedFMUstateSize", "SerializedFMUStateSize")))(x, state[id], &size);
    say_status(st);
    if (st != fmi2OK) return 0;
    buf = calloc(size + 1, 1);
    if (!buf) die(2, "out of memory");
    st = ((ser_t)fn(v("SerializeFMUstate", "SerializeFMUState")))(x, state[id], buf, size);
    say_status(st);
    if (st != fmi2OK) { free(buf); return 0; }
    len = size;
    if (strcmp(cut_s, "-")) {
        long cut = strtol(cut_s, NULL, 10);
        if (cut < 0 || (size_t)cut > size) die(2, "op line %ld: cut %ld of %zu bytes", op_line, cut, size);
        len = (size_t)cut;
    } else if (strcmp(pos_s, "-")) {
        long pos = strtol(pos_s, NULL, 10);
        if (pos < 0 || (size_t)pos >= size) die(2, "op line %ld: byte %ld of %zu", op_line, pos, size);
        buf[pos] = (unsigned char)byte;
    }
    st = ((deser_t)fn(v("DeSerializeFMUstate", "DeserializeFMUState")))(x, buf, len, &fresh);
    say_status(st);
    if (st == fmi2OK && fresh) state[nid] = fresh;
    free(buf);
    return 0;
}

static void ops_other(void *x, const char *name, unsigned vr) {
    int ints[1] = {1};
    double reals[1] = {0.0};
    const char *strs[1] = {"x"};
    unsigned char zero[16] = {0};
    int st;
    if (fmi == 3) {
        if (strncmp(name, "fmi3Get", 7) && strncmp(name, "fmi3Set", 7)) die(2, "op line %ld: %s", op_line, name);
        st = ((gs3_t)fn(name))(x, &vr, 1, zero, 1);
    } else if (strstr(name, "Derivatives")) {
        st = ((der2_t)fn(name))(x, &vr, 1, ints, reals);
    } else if (strstr(name, "String")) {
        st = ((gs2_t)fn(name))(x, &vr, 1, strs);
    } else {
        st = ((gs2_t)fn(name))(x, &vr, 1, ints);
    }
    say_status(st);
}

static int hexval(int c) {
    return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
}

static void ops_call(char *op) {
    static unsigned vr[MAXA];
    static double reals[MAXA];
    static int ints[MAXA];
    static const char *strs[MAXA];
    static char *owned[MAXA];
    size_t nv = 0, n = 0, i;
    long k = itok();
    void *x = inst_at(k);
    int st;
    if (!strcmp(op, "free")) { ops_free(x, k); return; }
    if (!strcmp(op, "setup")) {
        double t0 = dtok();
        if (fmi != 2) die(2, "op line %ld: setup is FMI 2.0", op_line);
        say_status(f2.setup(x, fmi2False, 0.0, t0, fmi2False, 0.0));
    } else if (!strcmp(op, "enter")) {
        double t0 = dtok();
        say_status(fmi == 2 ? (int)f2.enterInit(x) : f3.enterInit(x, false, 0.0, t0, false, 0.0));
    } else if (!strcmp(op, "exit")) {
        say_status(fmi == 2 ? (int)f2.exitInit(x) : f3.exitInit(x));
    } else if (!strcmp(op, "term")) {
        say_status(fmi == 2 ? (int)f2.terminate(x) : f3.terminate(x));
    } else if (!strcmp(op, "reset")) {
        say_status(((st_t)fn(v("Reset", "Reset")))(x));
    } else if (!strcmp(op, "setr") || !strcmp(op, "seti")) {
        int real = op[3] == 'r';
        refs(&nv, &n, vr);
        for (i = 0; i < nv; i++) {
            if (real) reals[i] = dtok(); else ints[i] = (int)itok();
        }
        void *vals = real ? (void *)reals : (void *)ints;
        st = fmi == 2 ? ((gs2_t)fn(real ? "fmi2SetReal" : "fmi2SetInteger"))(x, vr, n, vals)
                      : ((gs3_t)fn(real ? "fmi3SetFloat64" : "fmi3SetInt32"))(x, vr, n, vals, nv);
        say_status(st);
    } else if (!strcmp(op, "getr") || !strcmp(op, "geti")) {
        int real = op[3] == 'r';
        refs(&nv, &n, vr);
        memset(reals, 0, sizeof reals), memset(ints, 0, sizeof ints);
        void *vals = real ? (void *)reals : (void *)ints;
        st = fmi == 2 ? ((gs2_t)fn(real ? "fmi2GetReal" : "fmi2GetInteger"))(x, vr, n, vals)
                      : ((gs3_t)fn(real ? "fmi3GetFloat64" : "fmi3GetInt32"))(x, vr, n, vals, nv);
        say_status(st);
        if (st == fmi2OK) {
            printf(" |");
            for (i = 0; i < nv; i++) {
                if (real) printf(" %.17g", reals[i]); else printf(" %d", ints[i]);
            }
        }
    } else if (!strcmp(op, "sstr")) {
        refs(&nv, &n, vr);
        for (i = 0; i < nv; i++) {
            char *h = tok();
            size_t len = strcmp(h, "-") ? strlen(h) / 2 : 0;
            owned[i] = malloc(len + 1);
            if (!owned[i]) die(2, "out of memory");
            for (size_t j = 0; j < len; j++) {
                int hi = hexval(h[2 * j]), lo = hexval(h[2 * j + 1]);
                if (hi < 0 || lo < 0) die(2, "op line %ld: bad hex %s", op_line, h);
                owned[i][j] = (char)(hi * 16 + lo);
            }
            owned[i][len] = '\0';
            strs[i] = owned[i];
        }
        st = fmi == 2 ? ((gs2_t)fn("fmi2SetString"))(x, vr, n, strs)
                      : ((gs3_t)fn("fmi3SetString"))(x, vr, n, strs, nv);
        say_status(st);
        for (i = 0; i < nv; i++) free(owned[i]);
    } else if (!strcmp(op, "gstr")) {
        refs(&nv, &n, vr);
        memset(strs, 0, sizeof strs);
        st = fmi == 2 ? ((gs2_t)fn("fmi2GetString"))(x, vr, n, strs)
                      : ((gs3_t)fn("fmi3GetString"))(x, vr, n, strs, nv);
        say_status(st);
    } else if (!strcmp(op, "other")) {
        char *name = tok();
        ops_other(x, name, (unsigned)strtoul(tok(), NULL, 10));
    } else if (!strcmp(op, "step")) {
        double t = dtok(), h = dtok();
        if (fmi == 2) {
            say_status(f2.doStep(x, t, h, fmi2True));
        } else {
            bool event = true, terminate = true, early = true;
            double last = 0.0;
            say_status(f3.doStep(x, t, h, false, &event, &terminate, &early, &last));
        }
    } else if (!strcmp(op, "gets")) {
        long id = state_id();
        void *got = NULL;
        st = ((getst_t)fn(v("GetFMUstate", "GetFMUState")))(x, &got);
        say_status(st);
        if (st == fmi2OK && got) state[id] = got;
    } else if (!strcmp(op, "sets") || !strcmp(op, "frees")) {
        long id = state_id();
        if (!state[id]) { printf("no-state"); return; }   /* fmpy's run had one: the compare says so */
        if (op[0] == 's') {
            say_status(((setst_t)fn(v("SetFMUstate", "SetFMUState")))(x, state[id]));
        } else {
            say_status(((getst_t)fn(v("FreeFMUstate", "FreeFMUState")))(x, &state[id]));
            state[id] = NULL;
        }
    } else if (!strcmp(op, "ser")) {
        ops_ser(x);
    } else die(2, "op line %ld: unknown op %s", op_line, op);
}

static int run_ops(const char *path) {
    static char line[OPLINE];
    FILE *f = fopen(path, "r");
    int loaded = 0;
    if (!f) die(2, "cannot open op list %s", path);
    setvbuf(stdout, NULL, _IOLBF, 0);   /* every line out before a crash could stop the process */
    while (fgets(line, sizeof line, f)) {
        char *op;
        op_line++;
        chomp(line);
        op = strtok(line, " ");
        if (!op || op[0] == '#') continue;
        if (!strcmp(op, "fmi")) {
            fmi = atoi(tok());
            if (fmi != 2 && fmi != 3) die(2, "fmi must be 2 or 3");
            continue;
        }
        if (!strcmp(op, "lib") || !strcmp(op, "guid") || !strcmp(op, "resources") || !strcmp(op, "name")) {
            char *a = tok();
            snprintf(op[0] == 'l' ? lib_path : op[0] == 'g' ? guid : op[0] == 'r' ? resources : inst_name,
                     op[0] == 'g' ? sizeof guid : op[0] == 'n' ? sizeof inst_name : sizeof lib_path, "%s", a);
            continue;
        }
        if (!loaded) {
            if (!lib_path[0] || !guid[0] || !resources[0]) die(2, "the op list needs lib, guid and resources");
            load();
            loaded = 1;
        }
        mark = n_log;
        if (!strcmp(op, "seq")) {
            n_slot = 0;
            memset(state, 0, sizeof state);
            printf("seq %s\n", tok());
            continue;
        }
        if (!strcmp(op, "reload")) {
            for (int i = 0; i < n_slot; i++)
                if (slot[i]) die(2, "op line %ld: reload with instance %d alive", op_line, i);
            dlclose(lib);
            load();
            printf("-\n");
            continue;
        }
        if (!strcmp(op, "inst")) ops_instantiate();
        else ops_call(op);
        printf("\n");
    }
    fclose(f);
    printf("done\n");
    fprintf(stderr, "host: %ld op lines\n", op_line);
    return 0;
}

int main(int argc, char **argv) {
    fmi2ValueReference in_vr[MAXV], out_vr[MAXV];
    fmi2Real in_val[MAXV], out_val[MAXV];
    int col_of[MAXV];
    char line[MAXLINE];
    FILE *csv;
    long k = 0;
    int i;

    if (argc == 3 && !strcmp(argv[1], "--ops")) return run_ops(argv[2]);
    if (argc != 2) die(2, "usage: %s JOB | --ops OPS", argv[0]);
    read_job(argv[1]);
    load();

    csv = fopen(csv_path, "r");
    if (!csv) die(2, "cannot open %s", csv_path);
    if (!fgets(line, sizeof line, csv)) die(2, "%s is empty", csv_path);
    chomp(line);
    {   /* map every input to its CSV column by name */
        char *names[MAXV + 1];
        int n = 0;
        for (char *tok = strtok(line, ","); tok && n <= MAXV; tok = strtok(NULL, ",")) names[n++] = tok;
        if (n < 1 || strcmp(names[0], "time")) die(2, "%s: the first column must be time", csv_path);
        for (i = 0; i < n_in; i++) {
            col_of[i] = -1;
            for (int j = 1; j < n; j++)
                if (!strcmp(names[j], inputs[i].name)) col_of[i] = j;
            if (col_of[i] < 0) die(2, "%s has no column %s", csv_path, inputs[i].name);
            in_vr[i] = inputs[i].vr;
        }
    }
    for (i = 0; i < n_out; i++) out_vr[i] = outputs[i].vr;

    instantiate();
    initialize(0.0);

    printf("time");
    for (i = 0; i < n_out; i++) printf(",%s", outputs[i].name);
    printf("\n");
    while (fgets(line, sizeof line, csv)) {
        double row[MAXV + 1];
        int n = 0;
        chomp(line);
        if (!line[0]) continue;
        for (char *tok = strtok(line, ","); tok && n <= MAXV; tok = strtok(NULL, ",")) {
            char *end;
            row[n++] = strtod(tok, &end);
            if (end == tok) die(2, "%s row %ld: %s is not a number", csv_path, k + 1, tok);
        }
        for (i = 0; i < n_in; i++) {
            if (col_of[i] >= n) die(2, "%s row %ld is short", csv_path, k + 1);
            in_val[i] = row[col_of[i]];
        }
        if (n_in) set_reals(in_vr, (size_t)n_in, in_val, row[0]);
        do_step(row[0], step);
        if (n_out) get_reals(out_vr, (size_t)n_out, out_val, row[0]);
        printf("%.17g", row[0]);
        for (i = 0; i < n_out; i++) printf(",%.17g", out_val[i]);
        printf("\n");
        k++;
    }
    fclose(csv);
    finish();
    fflush(stdout);
    fprintf(stderr, "host: %ld steps\n", k);
    /* the library is not dlclosed: the embedded Python interpreter stays loaded */
    return 0;
}
