/*
 * comanip's FMI 3.0 co-simulation shim around a pythonfmu3 binary.
 *
 * The FMU's binaries/x86_64-linux/<id>.so is this shim; it forwards every fmi3 call to
 * pythonfmu3's wrapper shipped beside it as <id>.pythonfmu3.so and adds what the FMI 2.0
 * shim (fmi2_shim.h) adds that pythonfmu3 lacks as well:
 *
 *   - libpython for native hosts and the embedded interpreter configured, the wrapper's
 *     PyState released once at exit and no call reaching a finished Python (python_host.h:
 *     load_libpython.c and process_exit.c, the same files as the FMI 2.0 shim's);
 *   - truthful statuses: pythonfmu3 answers fmi3OK for a call in which the slave logged an
 *     error (a refused set, a parameter refused at fmi3ExitInitializationMode); a call during
 *     which an error was logged returns fmi3Error here (never a better status).  Warnings and
 *     errors are passed on to the host always, OK-status messages only while logging is on;
 *   - the start time: pythonfmu3's fmi3EnterInitializationMode drops startTime (its slave's
 *     setup_experiment is never called); the shim hands it to the slave first, through the
 *     registry module the comanip slaves share with the shims (comanip_fmu_support
 *     ``take_start_time``), keyed by the calling thread.
 *
 * Not here (the FMI 2.0 shim has them): the direct path (the hot calls go through
 * pythonfmu3), the table of value references, the state machine, URI decoding (FMI 3.0
 * passes resourcePath as a path).  Build (comanip.orchestrator.fmu_build, fmi=3):
 *   cc -shared -fPIC -O2 -I<fmi3 headers> -I<Python headers> -DCOMANIP_LIBPYTHON_PATH=...
 *      -DCOMANIP_LIBPYTHON_SONAME=... fmi3_shim.c load_libpython.c process_exit.c -ldl
 */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "python_host.h"

typedef struct {
    fmi3Instance inner;            /* pythonfmu3's instance */
    fmi3InstanceEnvironment env;   /* the host's */
    fmi3LogMessageCallback log;    /* the host's logger, or NULL */
    int error_logged;              /* an error was logged during the current call */
    int logging_on;                /* what the host asked for */
} Shim3;

/* ---- the wrapped library: every fmi3 function pythonfmu3 exports ----------------------------- */

#define GET_SET_TYPES(X) \
    X(Float32) X(Float64) X(Int8) X(UInt8) X(Int16) X(UInt16) X(Int32) X(UInt32) X(Int64) X(UInt64) \
    X(Boolean) X(String)

#define TYPED(X, T) X(fmi3Get##T) X(fmi3Set##T)
#define INNER_FUNCTIONS(X) \
    X(fmi3InstantiateCoSimulation) X(fmi3FreeInstance) X(fmi3SetDebugLogging) \
    X(fmi3EnterInitializationMode) X(fmi3ExitInitializationMode) X(fmi3EnterEventMode) X(fmi3Terminate) \
    X(fmi3Reset) X(fmi3GetBinary) X(fmi3SetBinary) X(fmi3GetClock) X(fmi3SetClock) \
    X(fmi3GetNumberOfVariableDependencies) X(fmi3GetVariableDependencies) X(fmi3GetFMUState) \
    X(fmi3SetFMUState) X(fmi3FreeFMUState) X(fmi3SerializedFMUStateSize) X(fmi3SerializeFMUState) \
    X(fmi3DeserializeFMUState) X(fmi3GetDirectionalDerivative) X(fmi3GetAdjointDerivative) \
    X(fmi3EnterConfigurationMode) X(fmi3ExitConfigurationMode) X(fmi3GetIntervalDecimal) \
    X(fmi3GetIntervalFraction) X(fmi3GetShiftDecimal) X(fmi3GetShiftFraction) X(fmi3SetIntervalDecimal) \
    X(fmi3SetIntervalFraction) X(fmi3SetShiftDecimal) X(fmi3SetShiftFraction) X(fmi3EvaluateDiscreteStates) \
    X(fmi3UpdateDiscreteStates) X(fmi3EnterStepMode) X(fmi3GetOutputDerivatives) X(fmi3DoStep) \
    X(fmi3ActivateModelPartition) \
    TYPED(X, Float32) TYPED(X, Float64) TYPED(X, Int8) TYPED(X, UInt8) TYPED(X, Int16) TYPED(X, UInt16) \
    TYPED(X, Int32) TYPED(X, UInt32) TYPED(X, Int64) TYPED(X, UInt64) TYPED(X, Boolean) TYPED(X, String)

#define DECLARE_POINTER(f) static f##TYPE *p_##f = NULL;
INNER_FUNCTIONS(DECLARE_POINTER)

static void *inner_lib = NULL;

static int ensure_inner(void)
{
    if (inner_lib != NULL) {
        return 1;
    }
    if (!ensure_python()) {
        return 0;
    }
    const char *self_path = NULL;
    void *lib = open_wrapper(".pythonfmu3.so", &self_path);
    if (lib == NULL) {
        return 0;
    }
    INNER_FUNCTIONS(LOAD_WRAPPER_POINTER)
    release_python_state_at_exit_of(lib, self_path); /* before any instance makes a PyState */
    inner_lib = lib;
    return 1;
}

/* ---- truthful statuses ------------------------------------------------------------------------ */

static void shim_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    Shim3 *s = (Shim3 *)env;
    if (status == fmi3Error || status == fmi3Fatal) {
        s->error_logged = 1;
    }
    if (s->log == NULL || (status == fmi3OK && !s->logging_on)) {
        return;
    }
    s->log(s->env, status, category ? category : "", message ? message : "");
}

static fmi3Status truthful(Shim3 *s, fmi3Status status)
{
    return (s->error_logged && status < fmi3Error) ? fmi3Error : status;
}

static void host_error(fmi3LogMessageCallback log, fmi3InstanceEnvironment env, const char *format, ...)
{
    if (log == NULL) {
        return;
    }
    char text[8192];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    log(env, fmi3Error, "comanip.failed", text);
}

/* ---- the start time, handed to the slave ------------------------------------------------------ */

typedef int GILState;
static struct {
    int tried, ok;
    GILState (*gil_ensure)(void);
    void (*gil_release)(GILState);
    int (*run_simple_string)(const char *);
} py;

static int python_api(void)
{
    if (!py.tried) {
        py.tried = 1;
        *(void **)(&py.gil_ensure) = dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
        *(void **)(&py.gil_release) = dlsym(RTLD_DEFAULT, "PyGILState_Release");
        *(void **)(&py.run_simple_string) = dlsym(RTLD_DEFAULT, "PyRun_SimpleString");
        py.ok = py.gil_ensure != NULL && py.gil_release != NULL && py.run_simple_string != NULL;
    }
    return py.ok;
}

/* The registry's start_times[this thread] = startTime, read by the slave's enter_initialization_mode in
 * the call that follows (same thread).  A statement that binds no name: it runs in __main__ of a Python
 * host too, and leaves nothing there.  0 if it could not be run. */
static int hand_start_time(double start)
{
    if (!isfinite(start) || !python_api()) {
        return 0;
    }
    char code[512];
    snprintf(code, sizeof code,
             "__import__('sys').modules['_comanip_fmi_shim_registry'].start_times.__setitem__("
             "__import__('threading').get_ident(), %.17g)", start);
    GILState g = py.gil_ensure();
    int rc = py.run_simple_string(code);
    py.gil_release(g);
    return rc == 0;
}

/* ---- the FMI 3.0 API -------------------------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    if (python_released()) {
        return NULL;
    }
    if (!ensure_inner()) {
        host_error(logMessage, instanceEnvironment, "%s: %s", instanceName ? instanceName : "", shim_load_error);
        return NULL;
    }
    Shim3 *s = calloc(1, sizeof *s);
    if (s == NULL) {
        return NULL;
    }
    s->env = instanceEnvironment;
    s->log = logMessage;
    s->logging_on = loggingOn;
    const char *path = resourcePath;
    char plain[4096], given[4096];
    if (resourcePath != NULL) { /* a path the wrapper can take (folder_alias.c): "%20" in it, not UTF-8 */
        size_t n = strlen(resourcePath);
        if (n >= sizeof given) {
            host_error(logMessage, instanceEnvironment, "%s: the resources folder's path is too long",
                       instanceName ? instanceName : "");
            free(s);
            return NULL;
        }
        memcpy(given, resourcePath, n + 1);
        while (n > 1 && given[n - 1] == '/') {
            given[--n] = '\0';
        }
        char why[1024];
        if (!path_for_wrapper(given, plain, sizeof plain - 1, "fmi3InstantiateCoSimulation", why, sizeof why)) {
            host_error(logMessage, instanceEnvironment, "%s: %s", instanceName ? instanceName : "", why);
            free(s);
            return NULL;
        }
        strcat(plain, "/"); /* FMI 3.0: the path ends with a separator */
        path = plain;
    }
    s->inner = p_fmi3InstantiateCoSimulation(instanceName, instantiationToken, path, visible, fmi3True,
                                             eventModeUsed, earlyReturnAllowed, requiredIntermediateVariables,
                                             nRequiredIntermediateVariables, s, shim_logger, intermediateUpdate);
    if (s->inner == NULL) {
        free(s);
        return NULL;
    }
    return s;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    host_error(logMessage, instanceEnvironment, "%s: the FMU is co-simulation only (no Model Exchange)",
               instanceName ? instanceName : "");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn, (void)clockUpdate;
    (void)lockPreemption, (void)unlockPreemption;
    host_error(logMessage, instanceEnvironment, "%s: the FMU is co-simulation only (no Scheduled Execution)",
               instanceName ? instanceName : "");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    Shim3 *s = (Shim3 *)instance;
    if (s == NULL) {
        return;
    }
    if (!python_gone()) {
        p_fmi3FreeInstance(s->inner);
    }
    free(s);
}

/* Start of every call on an instance: no instance, or Python gone (then `gone` is the answer). */
#define ENTER(gone)              \
    Shim3 *s = (Shim3 *)instance; \
    if (s == NULL) {              \
        return fmi3Error;         \
    }                             \
    if (python_gone()) {          \
        return (gone);            \
    }                             \
    s->error_logged = 0;

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    ENTER(fmi3OK)
    s->logging_on = loggingOn;
    (void)nCategories, (void)categories; /* the wrapper keeps logging everything: errors are how statuses are told */
    return fmi3OK;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    ENTER(fmi3Error)
    if (!hand_start_time(startTime)) {
        shim_logger(s, fmi3Error, "comanip.call", "fmi3EnterInitializationMode: the start time could not be given "
                                                  "to the model (not finite, or no Python API)");
        return fmi3Error;
    }
    return truthful(s, p_fmi3EnterInitializationMode(s->inner, toleranceDefined, tolerance, startTime,
                                                     stopTimeDefined, stopTime));
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    ENTER(fmi3OK) /* nothing left to terminate once Python is gone */
    return truthful(s, p_fmi3Terminate(s->inner));
}

/* Every other call: forwarded, its status made truthful; fmi3Error once Python is gone. */
#define FORWARD(name, params, args)                     \
    fmi3Status name params                              \
    {                                                   \
        ENTER(fmi3Error)                                \
        return truthful(s, p_##name args);              \
    }

#define VRS fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr
#define GET_SET(T)                                                                                       \
    FORWARD(fmi3Get##T, (VRS, fmi3##T values[], size_t nValues), (s->inner, vr, nvr, values, nValues))   \
    FORWARD(fmi3Set##T, (VRS, const fmi3##T values[], size_t nValues), (s->inner, vr, nvr, values, nValues))
GET_SET_TYPES(GET_SET)

FORWARD(fmi3ExitInitializationMode, (fmi3Instance instance), (s->inner))
FORWARD(fmi3EnterEventMode, (fmi3Instance instance), (s->inner))
FORWARD(fmi3Reset, (fmi3Instance instance), (s->inner))
FORWARD(fmi3EnterConfigurationMode, (fmi3Instance instance), (s->inner))
FORWARD(fmi3ExitConfigurationMode, (fmi3Instance instance), (s->inner))
FORWARD(fmi3EvaluateDiscreteStates, (fmi3Instance instance), (s->inner))
FORWARD(fmi3EnterStepMode, (fmi3Instance instance), (s->inner))
FORWARD(fmi3GetBinary, (VRS, size_t valueSizes[], fmi3Binary values[], size_t nValues),
        (s->inner, vr, nvr, valueSizes, values, nValues))
FORWARD(fmi3SetBinary, (VRS, const size_t valueSizes[], const fmi3Binary values[], size_t nValues),
        (s->inner, vr, nvr, valueSizes, values, nValues))
FORWARD(fmi3GetClock, (VRS, fmi3Clock values[]), (s->inner, vr, nvr, values))
FORWARD(fmi3SetClock, (VRS, const fmi3Clock values[]), (s->inner, vr, nvr, values))
FORWARD(fmi3GetNumberOfVariableDependencies, (fmi3Instance instance, fmi3ValueReference valueReference, size_t *n),
        (s->inner, valueReference, n))
FORWARD(fmi3GetVariableDependencies,
        (fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
         fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
         fmi3DependencyKind dependencyKinds[], size_t nDependencies),
        (s->inner, dependent, elementIndicesOfDependent, independents, elementIndicesOfIndependents, dependencyKinds,
         nDependencies))
FORWARD(fmi3GetFMUState, (fmi3Instance instance, fmi3FMUState *state), (s->inner, state))
FORWARD(fmi3SetFMUState, (fmi3Instance instance, fmi3FMUState state), (s->inner, state))
FORWARD(fmi3FreeFMUState, (fmi3Instance instance, fmi3FMUState *state), (s->inner, state))
FORWARD(fmi3SerializedFMUStateSize, (fmi3Instance instance, fmi3FMUState state, size_t *size),
        (s->inner, state, size))
FORWARD(fmi3SerializeFMUState, (fmi3Instance instance, fmi3FMUState state, fmi3Byte serialized[], size_t size),
        (s->inner, state, serialized, size))
FORWARD(fmi3DeserializeFMUState,
        (fmi3Instance instance, const fmi3Byte serialized[], size_t size, fmi3FMUState *state),
        (s->inner, serialized, size, state))
#define DERIVATIVE_PARAMS                                                                                   \
    (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,                          \
     const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,             \
     fmi3Float64 sensitivity[], size_t nSensitivity)
#define DERIVATIVE_ARGS (s->inner, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity)
FORWARD(fmi3GetDirectionalDerivative, DERIVATIVE_PARAMS, DERIVATIVE_ARGS)
FORWARD(fmi3GetAdjointDerivative, DERIVATIVE_PARAMS, DERIVATIVE_ARGS)
FORWARD(fmi3GetIntervalDecimal, (VRS, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]),
        (s->inner, vr, nvr, intervals, qualifiers))
FORWARD(fmi3GetIntervalFraction,
        (VRS, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]),
        (s->inner, vr, nvr, counters, resolutions, qualifiers))
FORWARD(fmi3GetShiftDecimal, (VRS, fmi3Float64 shifts[]), (s->inner, vr, nvr, shifts))
FORWARD(fmi3GetShiftFraction, (VRS, fmi3UInt64 counters[], fmi3UInt64 resolutions[]),
        (s->inner, vr, nvr, counters, resolutions))
FORWARD(fmi3SetIntervalDecimal, (VRS, const fmi3Float64 intervals[]), (s->inner, vr, nvr, intervals))
FORWARD(fmi3SetIntervalFraction, (VRS, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]),
        (s->inner, vr, nvr, counters, resolutions))
FORWARD(fmi3SetShiftDecimal, (VRS, const fmi3Float64 shifts[]), (s->inner, vr, nvr, shifts))
FORWARD(fmi3SetShiftFraction, (VRS, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]),
        (s->inner, vr, nvr, counters, resolutions))
FORWARD(fmi3UpdateDiscreteStates,
        (fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
         fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
         fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime),
        (s->inner, discreteStatesNeedUpdate, terminateSimulation, nominalsOfContinuousStatesChanged,
         valuesOfContinuousStatesChanged, nextEventTimeDefined, nextEventTime))
FORWARD(fmi3GetOutputDerivatives,
        (fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 orders[],
         fmi3Float64 values[], size_t nValues),
        (s->inner, vr, nvr, orders, values, nValues))
FORWARD(fmi3DoStep,
        (fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
         fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
         fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime),
        (s->inner, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint,
         eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime))
FORWARD(fmi3ActivateModelPartition,
        (fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime),
        (s->inner, clockReference, activationTime))

/* Model Exchange only (the FMU is co-simulation only): refused, never forwarded. */
#define ME_ONLY(name, params)                                                                              \
    fmi3Status name params                                                                                 \
    {                                                                                                      \
        ENTER(fmi3Error)                                                                                   \
        shim_logger(s, fmi3Error, "comanip.call", #name " is Model Exchange only: the FMU is co-simulation only"); \
        return fmi3Error;                                                                                  \
    }
ME_ONLY(fmi3EnterContinuousTimeMode, (fmi3Instance instance))
ME_ONLY(fmi3CompletedIntegratorStep, (fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                      fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation))
ME_ONLY(fmi3SetTime, (fmi3Instance instance, fmi3Float64 time))
ME_ONLY(fmi3SetContinuousStates, (fmi3Instance instance, const fmi3Float64 x[], size_t n))
ME_ONLY(fmi3GetContinuousStateDerivatives, (fmi3Instance instance, fmi3Float64 d[], size_t n))
ME_ONLY(fmi3GetEventIndicators, (fmi3Instance instance, fmi3Float64 e[], size_t n))
ME_ONLY(fmi3GetContinuousStates, (fmi3Instance instance, fmi3Float64 x[], size_t n))
ME_ONLY(fmi3GetNominalsOfContinuousStates, (fmi3Instance instance, fmi3Float64 nominals[], size_t n))
ME_ONLY(fmi3GetNumberOfEventIndicators, (fmi3Instance instance, size_t *n))
ME_ONLY(fmi3GetNumberOfContinuousStates, (fmi3Instance instance, size_t *n))
