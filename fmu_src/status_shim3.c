/*
 * FMI 3.0 co-simulation status shim around pythonfmu3's wrapper library: the FMI 3.0
 * counterpart of status_shim.c, for the same limits (pythonfmu3 0.3's wrapper, read in its
 * sources pythonfmu-export/src/cppfmu/fmi_functions.cpp and pythonfmu/PySlaveInstance.cpp):
 *   - every call but fmi3DoStep returns fmi3OK whatever the model logged, and doStep's
 *     False is fmi3Discard: the shim returns fmi3Error for a call during which the model
 *     logged an error, whatever the host's loggingOn and categories (the wrapper drops
 *     messages of categories the host did not ask for: the shim runs it with logging on
 *     and all categories, and filters what reaches the host itself: errors always, other
 *     messages as loggingOn and the categories say);
 *   - a Python exception is fmi3Fatal and releases the Python instance (later calls would
 *     crash): after a fatal status the shim answers every call with fmi3Error;
 *   - fmi3DoStep leaves eventHandlingNeeded and earlyReturn unset (and terminateSimulation
 *     too, for a model that returns a bool): the shim sets them to false first;
 *   - the wrapper links no libpython: python_loader.h makes Python available first;
 *   - the wrapper throws a C++ exception out of every function it does not implement
 *     (fmi3GetInt8, fmi3GetClock, ...: "function ... not implemented"), which aborts the
 *     host: the shim answers every call outside co-simulation with Float64 and Int32
 *     variables (REFUSE below) with fmi3Error and a message, without calling the wrapper;
 *     but a get or set of no value reference, of any type, is fmi3OK (it asks nothing);
 *   - the wrapper reads nValues values whatever nValueReferences says (a get with more
 *     values than references reads past the end of the model's list): every variable
 *     here is a scalar, so the shim refuses nValues != nValueReferences.
 * The FMUs are co-simulation only: fmi3InstantiateModelExchange and
 * fmi3InstantiateScheduledExecution return NULL with a message.
 *
 * Built by fmu_src/build.py (Linux) against the FMI 3.0 headers that pythonfmu3 ships
 * (pythonfmu-export/src/fmi), so every definition here is checked against the standard's
 * prototypes.
 */
#define _GNU_SOURCE
#include "fmi3Functions.h"
#include "fmi_strings.h"
#include "python_loader.h"

#define MAX_CATEGORIES 16

typedef struct {
    fmi3Instance inner;
    fmi3InstanceEnvironment env;  /* the host's */
    fmi3LogMessageCallback log;   /* the host's logger, may be NULL */
    int worst;                    /* worst status logged during the current call */
    int dead;                     /* the wrapper returned fatal: never call it again */
    int logging_on;               /* the host's loggingOn (instantiate, fmi3SetDebugLogging) */
    size_t n_cats;                /* the host's categories; 0: all */
    char cats[MAX_CATEGORIES][64];
} Shim;

static int live = 0; /* instances not yet freed */

/* Whether the host wants a message: an error always (the status says it too), any other
   as the host's loggingOn and categories say. */
static int category_on(const Shim *s, fmi3Status status, fmi3String category) {
    if (status >= fmi3Error) return 1;
    if (!s->logging_on) return 0;
    if (s->n_cats == 0) return 1;
    for (size_t i = 0; i < s->n_cats; i++)
        if (!strcmp(s->cats[i], "logAll") || (category && !strcmp(s->cats[i], category))) return 1;
    return 0;
}

static void shim_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                        fmi3String message) {
    Shim *s = (Shim *)env;
    if ((int)status > s->worst) s->worst = status;
    if (s->log && category_on(s, status, category)) s->log(s->env, status, category, message);
}

static void say(Shim *s, fmi3Status status, const char *msg) {
    if (s->log) s->log(s->env, status, "logStatusError", msg);
}

/* The loader's reports, for the host's logger at instantiation. */
typedef struct { fmi3InstanceEnvironment env; fmi3LogMessageCallback log; } SayTo;
static void say_to_host(void *ctx, int status, const char *text) {
    SayTo *to = (SayTo *)ctx;
    if (to->log) to->log(to->env, (fmi3Status)status, status >= fmi3Error ? "logStatusError" : "logAll", text);
}

/* Map the wrapper's status: an error logged during the call becomes fmi3Error. */
static fmi3Status finish(Shim *s, fmi3Status st) {
    if (st == fmi3Fatal) {
        s->dead = 1;
        say(s, fmi3Error, "the Python model failed fatally; this instance can only be freed");
        return fmi3Error;
    }
    if (s->worst >= fmi3Error && st < fmi3Error) return fmi3Error;
    return st;
}

#define GUARD                                                      \
    Shim *s = (Shim *)instance;                                    \
    if (!s) return fmi3Error;                                      \
    if (s->dead) {                                                 \
        say(s, fmi3Error, "call refused: an earlier call failed fatally"); \
        return fmi3Error;                                          \
    }                                                              \
    s->worst = fmi3OK;

#define INNER(fname)                                               \
    static fname##TYPE *f = NULL;                                  \
    if (!f) f = (fname##TYPE *)inner_symbol(#fname);               \
    if (!f) return fmi3Error;

#define FORWARD(fname, ...) GUARD INNER(fname) return finish(s, f(s->inner, __VA_ARGS__));
#define FORWARD0(fname) GUARD INNER(fname) return finish(s, f(s->inner));

/* A call these FMUs do not support, answered here: pythonfmu3's wrapper would throw. */
#define REFUSE(fname)                                                                     \
    GUARD                                                                                 \
    say(s, fmi3Error, #fname " is not supported: these FMUs are co-simulation only, with " \
                      "Float64 and Int32 variables and no events, clocks or derivatives"); \
    return fmi3Error;

/* Every variable of these FMUs is a scalar: one value per value reference. */
#define SAME_LENGTH(fname)                                                                \
    if (nValues != nValueReferences) {                                                    \
        char msg[256];                                                                    \
        snprintf(msg, sizeof(msg), #fname ": nValues = %zu but nValueReferences = %zu; every " \
                 "variable of this FMU is a scalar (one value each)", nValues, nValueReferences); \
        say(s, fmi3Error, msg);                                                           \
        return fmi3Error;                                                                 \
    }

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    pthread_mutex_lock(&python_lock);
    char err[4096] = "";
    SayTo to = {instanceEnvironment, logMessage};
    int ready = ensure_python(say_to_host, &to, loggingOn) == 0;
    if (ready && load_wrapper(err, sizeof(err)) != 0) {
        say_to_host(&to, fmi3Error, err);
        ready = 0;
    }
    pthread_mutex_unlock(&python_lock);
    fmi3InstantiateCoSimulationTYPE *f =
        ready ? (fmi3InstantiateCoSimulationTYPE *)inner_symbol("fmi3InstantiateCoSimulation") : NULL;
    if (!f) return NULL;
    Shim *s = (Shim *)calloc(1, sizeof(Shim));
    if (!s) return NULL;
    s->env = instanceEnvironment;
    s->log = logMessage;
    s->logging_on = loggingOn != 0;
    s->inner = f(instanceName, instantiationToken, resourcePath, visible, fmi3True, eventModeUsed,
                 earlyReturnAllowed, requiredIntermediateVariables, nRequiredIntermediateVariables, s,
                 shim_logger, intermediateUpdate);
    if (!s->inner) {
        free(s);
        return NULL;
    }
    live++;
    return s;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    SayTo to = {instanceEnvironment, logMessage};
    say_to_host(&to, fmi3Error, "this FMU is for co-simulation only: fmi3InstantiateCoSimulation");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    SayTo to = {instanceEnvironment, logMessage};
    say_to_host(&to, fmi3Error, "this FMU is for co-simulation only: fmi3InstantiateCoSimulation");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Shim *s = (Shim *)instance;
    if (!s) return;
    if (!s->dead) {
        fmi3FreeInstanceTYPE *f = (fmi3FreeInstanceTYPE *)inner_symbol("fmi3FreeInstance");
        if (f) f(s->inner);
    }
    free(s);
    if (--live == 0) {
        /* as in status_shim.c: release the wrapper's shared Python state now rather than
           from its library destructor at process exit; never the interpreter itself */
        typedef void (*fin_t)(void);
        fin_t fin = (fin_t)inner_symbol("finalizePythonInterpreter");
        if (fin) fin();
    }
}

/* The host's settings are kept here; the wrapper keeps logging everything (see the top). */
fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    GUARD
    if (nCategories && !categories) {
        say(s, fmi3Error, "fmi3SetDebugLogging: categories in a NULL array");
        return fmi3Error;
    }
    if (nCategories > MAX_CATEGORIES) {
        say(s, fmi3Error, "fmi3SetDebugLogging: more categories than this FMU has");
        return fmi3Error;
    }
    for (size_t i = 0; i < nCategories; i++) {
        if (!categories[i] || strlen(categories[i]) >= sizeof(s->cats[i])) {
            say(s, fmi3Error, "fmi3SetDebugLogging: a category that is NULL or not one of this FMU's");
            return fmi3Error;
        }
    }
    s->logging_on = loggingOn != 0;
    s->n_cats = loggingOn ? nCategories : 0;
    for (size_t i = 0; i < s->n_cats; i++) snprintf(s->cats[i], sizeof(s->cats[i]), "%s", categories[i]);
    INNER(fmi3SetDebugLogging)
    return finish(s, f(s->inner, fmi3True, 0, NULL));
}

/* The wrapper drops the start time: hand it to the model as its independent variable
   time, value reference 0 (fmu_src/adapters3.py declares it first and accepts it only
   in initialization mode). */
fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    GUARD INNER(fmi3EnterInitializationMode)
    static fmi3SetFloat64TYPE *set = NULL;
    if (!set) set = (fmi3SetFloat64TYPE *)inner_symbol("fmi3SetFloat64");
    fmi3Status st = finish(s, f(s->inner, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
    if (st >= fmi3Error || s->dead || !set) return st;
    const fmi3ValueReference time_vr = 0;
    fmi3Status st2 = finish(s, set(s->inner, &time_vr, 1, &startTime, 1));
    return st2 > st ? st2 : st;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) { FORWARD0(fmi3ExitInitializationMode) }
fmi3Status fmi3EnterEventMode(fmi3Instance instance) { REFUSE(fmi3EnterEventMode) }
fmi3Status fmi3Terminate(fmi3Instance instance) { FORWARD0(fmi3Terminate) }
fmi3Status fmi3Reset(fmi3Instance instance) { FORWARD0(fmi3Reset) }
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { REFUSE(fmi3EnterConfigurationMode) }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { REFUSE(fmi3ExitConfigurationMode) }
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { REFUSE(fmi3EvaluateDiscreteStates) }
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { REFUSE(fmi3EnterContinuousTimeMode) }
fmi3Status fmi3EnterStepMode(fmi3Instance instance) { REFUSE(fmi3EnterStepMode) }

/* a NULL array (and, for strings, a NULL or non-UTF-8 value) refused: see fmi_strings.h */
#define REFUSE_IF(cond)                                                                            \
    {                                                                                              \
        char msg[256];                                                                             \
        if (cond) {                                                                                \
            say(s, fmi3Error, msg);                                                                \
            return fmi3Error;                                                                      \
        }                                                                                          \
    }
#define NO_NULL(fname) REFUSE_IF(arrays_refused(#fname, nValueReferences, valueReferences, nValues, values, \
                                                msg, sizeof msg))
#define NO_BAD_STRING(fname) REFUSE_IF(strings_refused(#fname, (const char *const *)values, nValues, msg, sizeof msg))
#define GETSET_CHECKED(T, CHECK)                                                                   \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],       \
                          size_t nValueReferences, fmi3##T values[], size_t nValues) {             \
        GUARD SAME_LENGTH(fmi3Get##T) NO_NULL(fmi3Get##T) INNER(fmi3Get##T)                        \
        return finish(s, f(s->inner, valueReferences, nValueReferences, values, nValues));         \
    }                                                                                              \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],       \
                          size_t nValueReferences, const fmi3##T values[], size_t nValues) {       \
        GUARD SAME_LENGTH(fmi3Set##T) NO_NULL(fmi3Set##T) CHECK(fmi3Set##T) INNER(fmi3Set##T)      \
        return finish(s, f(s->inner, valueReferences, nValueReferences, values, nValues));         \
    }
#define NO_CHECK(fname)
#define GETSET(T) GETSET_CHECKED(T, NO_CHECK)
/* a get or set of no value reference of a type these FMUs have no variable of: fmi3OK, as
   for the types they have (nothing is asked; hosts such as PyFMI's master make the call) */
#define NOTHING_ASKED                                                                              \
    if (nValueReferences == 0 && nValues == 0) {                                                   \
        Shim *s0 = (Shim *)instance;                                                               \
        if (!s0) return fmi3Error;                                                                 \
        if (!s0->dead) return fmi3OK;                                                              \
    }
/* types the wrapper does not implement (it would throw): refused here */
#define GETSET_REFUSED(T)                                                                          \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],       \
                          size_t nValueReferences, fmi3##T values[], size_t nValues) {             \
        (void)valueReferences, (void)values;                                                       \
        NOTHING_ASKED                                                                              \
        REFUSE(fmi3Get##T)                                                                         \
    }                                                                                              \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],       \
                          size_t nValueReferences, const fmi3##T values[], size_t nValues) {       \
        (void)valueReferences, (void)values;                                                       \
        NOTHING_ASKED                                                                              \
        REFUSE(fmi3Set##T)                                                                         \
    }
GETSET_REFUSED(Float32)
GETSET(Float64)
GETSET_REFUSED(Int8)
GETSET_REFUSED(UInt8)
GETSET_REFUSED(Int16)
GETSET_REFUSED(UInt16)
GETSET(Int32)
GETSET_REFUSED(UInt32)
GETSET(Int64)
GETSET(UInt64)
GETSET(Boolean)
GETSET_CHECKED(String, NO_BAD_STRING)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueReferences, (void)valueSizes, (void)values;
    NOTHING_ASKED
    REFUSE(fmi3GetBinary)
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues) {
    (void)valueReferences, (void)valueSizes, (void)values;
    NOTHING_ASKED
    REFUSE(fmi3SetBinary)
}
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
    (void)valueReferences, (void)values;
    if (nValueReferences == 0) {
        Shim *s0 = (Shim *)instance;
        if (s0 && !s0->dead) return fmi3OK;
    }
    REFUSE(fmi3GetClock)
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
    (void)valueReferences, (void)values;
    if (nValueReferences == 0) {
        Shim *s0 = (Shim *)instance;
        if (s0 && !s0->dead) return fmi3OK;
    }
    REFUSE(fmi3SetClock)
}
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    REFUSE(fmi3GetNumberOfVariableDependencies)
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    REFUSE(fmi3GetVariableDependencies)
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    FORWARD(fmi3GetFMUState, FMUState)
}
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    FORWARD(fmi3SetFMUState, FMUState)
}
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    FORWARD(fmi3FreeFMUState, FMUState)
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    FORWARD(fmi3SerializedFMUStateSize, FMUState, size)
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    FORWARD(fmi3SerializeFMUState, FMUState, serializedState, size)
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    FORWARD(fmi3DeserializeFMUState, serializedState, size, FMUState)
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity) {
    REFUSE(fmi3GetDirectionalDerivative)
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                    const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                    size_t nSensitivity) {
    REFUSE(fmi3GetAdjointDerivative)
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    REFUSE(fmi3GetIntervalDecimal)
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    REFUSE(fmi3GetIntervalFraction)
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    REFUSE(fmi3GetShiftDecimal)
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    REFUSE(fmi3GetShiftFraction)
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    REFUSE(fmi3SetIntervalDecimal)
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    REFUSE(fmi3SetIntervalFraction)
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    REFUSE(fmi3SetShiftDecimal)
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    REFUSE(fmi3SetShiftFraction)
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
    REFUSE(fmi3UpdateDiscreteStates)
}
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    REFUSE(fmi3CompletedIntegratorStep)
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { REFUSE(fmi3SetTime) }
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    REFUSE(fmi3SetContinuousStates)
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    REFUSE(fmi3GetContinuousStateDerivatives)
}
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    REFUSE(fmi3GetEventIndicators)
}
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    REFUSE(fmi3GetContinuousStates)
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    REFUSE(fmi3GetNominalsOfContinuousStates)
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    REFUSE(fmi3GetNumberOfEventIndicators)
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    REFUSE(fmi3GetNumberOfContinuousStates)
}
fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    REFUSE(fmi3GetOutputDerivatives)
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    /* outputs the wrapper may leave unset: no events, no early return, go on */
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    FORWARD(fmi3DoStep, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint,
            eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime)
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    REFUSE(fmi3ActivateModelPartition)
}
