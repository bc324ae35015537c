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

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s] %s (%s): ", status_name(status), instance ? instance : "?",
            category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message ? message : "", ap);
    va_end(ap);
    fprintf(stderr, "\n");
}

static void logger3(void *env, int status, const char *category, const char *message) {
    (void)env;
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

int main(int argc, char **argv) {
    fmi2ValueReference in_vr[MAXV], out_vr[MAXV];
    fmi2Real in_val[MAXV], out_val[MAXV];
    int col_of[MAXV];
    char line[MAXLINE];
    FILE *csv;
    long k = 0;
    int i;

    if (argc != 2) die(2, "usage: %s JOB", argv[0]);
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
