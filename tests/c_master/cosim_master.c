/*
 * A co-simulation master in C over libcosim's C library (libcosimc, the Open Simulation
 * Platform's master): a third-party master in a process with no Python of its own.
 * Used by tests/test_any_host.py.
 *
 *   cc -std=c99 -O1 -o cosim_master cosim_master.c <dir>/libcosimc.so -Wl,-rpath,<dir> -ldl
 *   ./cosim_master SSP STOP INSTANCE VARIABLE...
 *
 * Creates an execution from the SSP file (step and parameter bindings from the file),
 * steps it until STOP seconds and after every step prints "time_ns,v1,v2,..." with the
 * named Real variables of INSTANCE (17 significant digits: exact doubles), as a
 * last-value observer holds them at that time.  Standard error says whether the Python
 * C API was in the process before the execution was made and after it ran: the FMUs
 * load it themselves.
 * Exit status: 0 on success, 2 on bad usage, 3 if libcosim fails (its message on stderr).
 *
 * The prototypes below are declared from libcosim's public C API (cosim.h of the
 * open-simulation-platform/libcosimc repository): only what this program calls.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* --- the part of cosim.h used here ------------------------------------------------- */
typedef int64_t cosim_time_point;   /* ns */
typedef int64_t cosim_duration;     /* ns */
typedef uint32_t cosim_value_reference;
typedef int cosim_slave_index;
typedef struct cosim_execution_s cosim_execution;
typedef struct cosim_observer_s cosim_observer;

#define SLAVE_NAME_MAX_SIZE 1024
typedef enum { COSIM_EXECUTION_STOPPED, COSIM_EXECUTION_RUNNING, COSIM_EXECUTION_ERROR } cosim_execution_state;
typedef struct {
    cosim_time_point current_time;
    cosim_execution_state state;
    int error_code;
    double total_average_real_time_factor;
    double rolling_average_real_time_factor;
    double real_time_factor_target;
    int is_real_time_simulation;
    int steps_to_monitor;
} cosim_execution_status;
typedef struct {
    char name[SLAVE_NAME_MAX_SIZE];
    cosim_slave_index index;
} cosim_slave_info;
typedef enum { COSIM_VARIABLE_TYPE_REAL, COSIM_VARIABLE_TYPE_INTEGER, COSIM_VARIABLE_TYPE_STRING,
               COSIM_VARIABLE_TYPE_BOOLEAN } cosim_variable_type;
typedef struct {
    char name[SLAVE_NAME_MAX_SIZE];
    cosim_value_reference reference;
    cosim_variable_type type;
    int causality;
    int variability;
} cosim_variable_description;
typedef enum { COSIM_LOG_SEVERITY_TRACE, COSIM_LOG_SEVERITY_DEBUG, COSIM_LOG_SEVERITY_INFO,
               COSIM_LOG_SEVERITY_WARNING, COSIM_LOG_SEVERITY_ERROR, COSIM_LOG_SEVERITY_FATAL
} cosim_log_severity_level;
typedef struct { int major, minor, patch; } cosim_version;

const char *cosim_last_error_message(void);
cosim_execution *cosim_ssp_execution_create(const char *sspDir, bool startTimeDefined,
                                            cosim_time_point startTime);
int cosim_execution_destroy(cosim_execution *execution);
size_t cosim_execution_get_num_slaves(cosim_execution *execution);
int cosim_execution_get_slave_infos(cosim_execution *execution, cosim_slave_info infos[], size_t numSlaves);
int cosim_slave_get_num_variables(cosim_execution *execution, cosim_slave_index slave);
int cosim_slave_get_variables(cosim_execution *execution, cosim_slave_index slave,
                              cosim_variable_description variables[], size_t numVariables);
cosim_observer *cosim_last_value_observer_create(void);
int cosim_execution_add_observer(cosim_execution *execution, cosim_observer *observer);
int cosim_observer_destroy(cosim_observer *observer);
int cosim_execution_step(cosim_execution *execution, size_t numSteps);
int cosim_execution_get_status(cosim_execution *execution, cosim_execution_status *status);
int cosim_observer_slave_get_real(cosim_observer *observer, cosim_slave_index slave,
                                  const cosim_value_reference variables[], size_t nv, double values[]);
int cosim_log_setup_simple_console_logging(void);
void cosim_log_set_output_level(cosim_log_severity_level level);
cosim_version cosim_libcosim_version(void);

/* --- the master ------------------------------------------------------------------- */
#define MAXV 64

static void fail(const char *what) {
    fprintf(stderr, "cosim_master: %s failed: %s\n", what, cosim_last_error_message());
    exit(3);
}

static const char *python_in_process(void) {
    return dlsym(RTLD_DEFAULT, "Py_IsInitialized") ? "yes" : "no";
}

int main(int argc, char **argv) {
    if (argc < 5 || argc - 4 > MAXV) {
        fprintf(stderr, "usage: %s SSP STOP INSTANCE VARIABLE... (at most %d variables)\n", argv[0], MAXV);
        return 2;
    }
    char *end;
    double stop = strtod(argv[2], &end);
    if (*end || !(stop > 0.0)) {
        fprintf(stderr, "cosim_master: STOP must be a time > 0 in seconds, got %s\n", argv[2]);
        return 2;
    }
    const cosim_time_point stop_ns = (cosim_time_point)(stop * 1e9 + 0.5);
    const char *instance = argv[3];
    const int nv = argc - 4;

    cosim_version v = cosim_libcosim_version();
    fprintf(stderr, "cosim_master: libcosim %d.%d.%d; Python C API in the process before: %s\n",
            v.major, v.minor, v.patch, python_in_process());
    cosim_log_setup_simple_console_logging();
    cosim_log_set_output_level(COSIM_LOG_SEVERITY_WARNING);

    cosim_execution *ex = cosim_ssp_execution_create(argv[1], false, 0);
    if (!ex) fail("cosim_ssp_execution_create");

    /* the instance and its variables, by name */
    size_t ns = cosim_execution_get_num_slaves(ex);
    cosim_slave_info *infos = calloc(ns ? ns : 1, sizeof *infos);
    if (!infos || cosim_execution_get_slave_infos(ex, infos, ns) != 0) fail("cosim_execution_get_slave_infos");
    cosim_slave_index slave = -1;
    for (size_t i = 0; i < ns; i++)
        if (!strcmp(infos[i].name, instance)) slave = infos[i].index;
    if (slave < 0) {
        fprintf(stderr, "cosim_master: the SSP has no instance %s\n", instance);
        return 2;
    }
    int nvars = cosim_slave_get_num_variables(ex, slave);
    if (nvars < 0) fail("cosim_slave_get_num_variables");
    cosim_variable_description *vars = calloc(nvars ? (size_t)nvars : 1, sizeof *vars);
    if (!vars || cosim_slave_get_variables(ex, slave, vars, (size_t)nvars) < 0) fail("cosim_slave_get_variables");
    cosim_value_reference vrs[MAXV];
    for (int j = 0; j < nv; j++) {
        int found = 0;
        for (int i = 0; i < nvars && !found; i++)
            if (!strcmp(vars[i].name, argv[4 + j]) && vars[i].type == COSIM_VARIABLE_TYPE_REAL) {
                vrs[j] = vars[i].reference;
                found = 1;
            }
        if (!found) {
            fprintf(stderr, "cosim_master: %s has no Real variable %s\n", instance, argv[4 + j]);
            return 2;
        }
    }

    cosim_observer *obs = cosim_last_value_observer_create();
    if (!obs || cosim_execution_add_observer(ex, obs) != 0) fail("cosim_execution_add_observer");

    printf("time_ns");
    for (int j = 0; j < nv; j++) printf(",%s", argv[4 + j]);
    printf("\n");
    cosim_execution_status st;
    double values[MAXV];
    long steps = 0;
    do {
        if (cosim_execution_step(ex, 1) != 0) fail("cosim_execution_step");
        if (cosim_execution_get_status(ex, &st) != 0) fail("cosim_execution_get_status");
        if (cosim_observer_slave_get_real(obs, slave, vrs, (size_t)nv, values) != 0)
            fail("cosim_observer_slave_get_real");
        printf("%lld", (long long)st.current_time);
        for (int j = 0; j < nv; j++) printf(",%.17g", values[j]);
        printf("\n");
        steps++;
    } while (st.current_time < stop_ns);
    fflush(stdout);
    fprintf(stderr, "cosim_master: %ld steps to %lld ns; Python C API in the process after: %s\n",
            steps, (long long)st.current_time, python_in_process());
    cosim_execution_destroy(ex);  /* and its slaves */
    cosim_observer_destroy(obs);
    free(vars);
    free(infos);
    return 0;
}
