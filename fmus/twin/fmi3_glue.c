/*
 * The FMI 3.0 functions of the native twins (docs/native-twins.md, "The FMI layer"): every fmi3* function, the
 * rules themselves in twin_state.c.  Co-simulation only; the FMU has Float64 and Int32 variables only (scalars).
 *
 * Every call on an instance: a NULL instance is fmi3Error; a call the FMI 3.0 co-simulation state machine does
 * not allow there is refused (fmi3Error, a message, nothing changed); then the rule.  What the FMU does not
 * support (Model Exchange, Scheduled Execution, clocks, Binary and the other integer and float types, event mode,
 * configuration mode, derivatives, model partitions, serialisation) is fmi3Error with a message, never an abort.
 * Array arguments: NULL refused, nValues must equal nvr.  fmi3DoStep's statuses are those of fmi2DoStep.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>

#include "fmi3Functions.h"
#include "twin_state.h"

#if !defined(S_ISDIR) && defined(_S_IFDIR) /* Windows */
#define S_ISDIR(m) (((m) & _S_IFMT) == _S_IFDIR)
#endif

/* ---- logging: through the host's logger only ---------------------------------------------------------------- */

typedef struct {
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Host3;

static void log_to_host(void *host, const char *instance_name, int status, const char *category, const char *text)
{
    (void)instance_name; /* FMI 3.0's logger has none: the text begins with it */
    const Host3 *h = (const Host3 *)host;
    if (h->log != NULL) {
        h->log(h->env, (fmi3Status)status, category, text);
    }
}

/* a refusal before there is an instance: "<instanceName>: <text>" */
static void host_refuse(fmi3LogMessageCallback log, fmi3InstanceEnvironment env, fmi3String instanceName,
                        const char *category, const char *text)
{
    if (log == NULL) {
        return;
    }
    char message[9500];
    snprintf(message, sizeof message, "%s: %.9000s", instanceName ? instanceName : "", text);
    log(env, fmi3Error, category, message);
}

/* FMI 3.0: resourcePath is the absolute path of the resources folder, with a trailing separator */
static int is_directory(const char *path)
{
    char plain[4096];
    size_t n = strlen(path);
    if (n == 0 || n >= sizeof plain) {
        return 0;
    }
    memcpy(plain, path, n + 1);
    while (n > 1 && (plain[n - 1] == '/' || plain[n - 1] == '\\')) {
        plain[--n] = '\0';
    }
    struct stat st;
    return stat(plain, &st) == 0 && S_ISDIR(st.st_mode);
}

/* ---- the FMI 3.0 API ---------------------------------------------------------------------------------------- */

#define INSTANCE(c) ((cm_instance *)(c))

#define ENTER(c, mask, fn)                 \
    cm_instance *s = INSTANCE(c);          \
    if (s == NULL) {                       \
        return fmi3Error;                  \
    }                                      \
    if (!cm_allowed(s, (mask), (fn))) {    \
        return fmi3Error;                  \
    }

/* what the FMU does not support: refused in any state, nothing done */
#define UNSUPPORTED(c, fn, why)                                                                                  \
    do {                                                                                                         \
        ENTER(c, CM_ST_ANY, fn)                                                                                  \
        return (fmi3Status)cm_refuse(s, CM_FAULT_CALL, "%s is not supported (%s); nothing was done", fn, why);   \
    } while (0)

/* the arrays of a Get/Set: NULL refused, one value per value reference (every variable is a scalar) */
static int arrays_given(cm_instance *s, const void *vr, size_t nvr, const void *values, size_t nValues,
                        const char *fn, const char *what)
{
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        cm_refuse(s, CM_FAULT_CALL, "%s: %s is NULL for %zu variables; nothing was %s", fn,
                  vr == NULL ? "valueReferences[]" : "values[]", nvr, what);
        return 0;
    }
    if (nValues != nvr) {
        cm_refuse(s, CM_FAULT_CALL, "%s: nValues = %zu for nValueReferences = %zu: every variable of the FMU is a "
                  "scalar, one value each; nothing was %s", fn, nValues, nvr, what);
        return 0;
    }
    return 1;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    (void)nCategories, (void)categories; /* errors and warnings are always passed on; OK-status messages if on */
    ENTER(instance, CM_ST_ANY, "fmi3SetDebugLogging")
    s->logging_on = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)visible, (void)eventModeUsed, (void)earlyReturnAllowed, (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables, (void)intermediateUpdate; /* no events, no early return, no intermediate */
    char why[9000];
    if (instantiationToken == NULL || strcmp(instantiationToken, CM_INSTANTIATION_TOKEN) != 0) {
        snprintf(why, sizeof why, "fmi3InstantiateCoSimulation: instantiationToken %s is not this FMU's %s: the "
                 "modelDescription.xml the host read belongs to another build of the FMU",
                 instantiationToken ? instantiationToken : "(NULL)", CM_INSTANTIATION_TOKEN);
        host_refuse(logMessage, instanceEnvironment, instanceName, "comanip.call", why);
        return NULL;
    }
    if (resourcePath != NULL && !is_directory(resourcePath)) { /* (the FMU needs no resources: NULL is fine) */
        snprintf(why, sizeof why, "fmi3InstantiateCoSimulation: resourcePath %.4000s is not a folder (FMI 3.0: the "
                 "absolute path of the FMU's resources folder, ending with a separator)", resourcePath);
        host_refuse(logMessage, instanceEnvironment, instanceName, "comanip.call", why);
        return NULL;
    }
    Host3 *host = (Host3 *)calloc(1, sizeof *host);
    if (host == NULL) {
        return NULL;
    }
    host->env = instanceEnvironment;
    host->log = logMessage;
    cm_instance *s = cm_instantiate(instanceName ? instanceName : "", log_to_host, host, loggingOn);
    if (s == NULL) {
        free(host);
    }
    return s;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    host_refuse(logMessage, instanceEnvironment, instanceName, "comanip.failed",
                "the FMU is co-simulation only (no Model Exchange)");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn, (void)clockUpdate;
    (void)lockPreemption, (void)unlockPreemption;
    host_refuse(logMessage, instanceEnvironment, instanceName, "comanip.failed",
                "the FMU is co-simulation only (no Scheduled Execution)");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    cm_instance *s = INSTANCE(instance);
    if (s == NULL) {
        return;
    }
    free(s->host);
    cm_free(s);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    ENTER(instance, CM_ST_INSTANTIATED, "fmi3EnterInitializationMode")
    return (fmi3Status)cm_enter_initialization(s, startTime);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    ENTER(instance, CM_ST_INIT, "fmi3ExitInitializationMode")
    return (fmi3Status)cm_exit_initialization(s); /* to Step Mode: the FMU has no event mode */
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    UNSUPPORTED(instance, "fmi3EnterEventMode", "the FMU declares hasEventMode=\"false\"");
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    ENTER(instance, CM_ST_STEP, "fmi3Terminate")
    return (fmi3Status)cm_terminate(s);
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    ENTER(instance, CM_ST_ANY, "fmi3Reset")
    return (fmi3Status)cm_reset(s);
}

/* ---- values: Float64 and Int32; Boolean and String refused by value reference; every other type unsupported */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    ENTER(instance, CM_MASK_GET, "fmi3GetFloat64")
    if (!arrays_given(s, valueReferences, nValueReferences, values, nValues, "fmi3GetFloat64", "read")) {
        return fmi3Error;
    }
    return (fmi3Status)cm_get_real(s, valueReferences, nValueReferences, values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues)
{
    ENTER(instance, CM_MASK_GET, "fmi3GetInt32")
    if (!arrays_given(s, valueReferences, nValueReferences, values, nValues, "fmi3GetInt32", "read")) {
        return fmi3Error;
    }
    return (fmi3Status)cm_get_integer(s, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    ENTER(instance, CM_MASK_SET, "fmi3SetFloat64")
    if (!arrays_given(s, valueReferences, nValueReferences, values, nValues, "fmi3SetFloat64", "set")) {
        return fmi3Error;
    }
    return (fmi3Status)cm_set_real(s, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues)
{
    ENTER(instance, CM_MASK_SET, "fmi3SetInt32")
    if (!arrays_given(s, valueReferences, nValueReferences, values, nValues, "fmi3SetInt32", "set")) {
        return fmi3Error;
    }
    return (fmi3Status)cm_set_integer(s, valueReferences, nValueReferences, values);
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues)
{
    ENTER(instance, CM_MASK_GET, "fmi3GetBoolean")
    if (!arrays_given(s, valueReferences, nValueReferences, values, nValues, "fmi3GetBoolean", "read")) {
        return fmi3Error;
    }
    for (size_t i = 0; i < nValues; ++i) {
        values[i] = fmi3False; /* read as false, as pythonfmu3 answers */
    }
    return (fmi3Status)cm_refuse_type(s, "fmi3GetBoolean", "Boolean", valueReferences, nValueReferences, 0);
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         fmi3String values[], size_t nValues)
{
    ENTER(instance, CM_MASK_GET, "fmi3GetString")
    if (!arrays_given(s, valueReferences, nValueReferences, values, nValues, "fmi3GetString", "read")) {
        return fmi3Error;
    }
    for (size_t i = 0; i < nValues; ++i) {
        values[i] = ""; /* read as "", as pythonfmu3 answers */
    }
    return (fmi3Status)cm_refuse_type(s, "fmi3GetString", "String", valueReferences, nValueReferences, 0);
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues)
{
    ENTER(instance, CM_MASK_SET, "fmi3SetBoolean")
    if (!arrays_given(s, valueReferences, nValueReferences, values, nValues, "fmi3SetBoolean", "set")) {
        return fmi3Error;
    }
    return (fmi3Status)cm_refuse_type(s, "fmi3SetBoolean", "Boolean", valueReferences, nValueReferences, 1);
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const fmi3String values[], size_t nValues)
{
    ENTER(instance, CM_MASK_SET, "fmi3SetString")
    if (!arrays_given(s, valueReferences, nValueReferences, values, nValues, "fmi3SetString", "set")) {
        return fmi3Error;
    }
    return (fmi3Status)cm_refuse_type(s, "fmi3SetString", "String", valueReferences, nValueReferences, 1);
}

#define NO_SUCH_TYPE "the FMU has Float64 and Int32 variables only"
#define UNSUPPORTED_TYPE(T)                                                                                      \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],                     \
                          size_t nValueReferences, fmi3##T values[], size_t nValues)                             \
    {                                                                                                            \
        (void)valueReferences, (void)nValueReferences, (void)values, (void)nValues;                              \
        UNSUPPORTED(instance, "fmi3Get" #T, NO_SUCH_TYPE);                                                       \
    }                                                                                                            \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],                     \
                          size_t nValueReferences, const fmi3##T values[], size_t nValues)                       \
    {                                                                                                            \
        (void)valueReferences, (void)nValueReferences, (void)values, (void)nValues;                              \
        UNSUPPORTED(instance, "fmi3Set" #T, NO_SUCH_TYPE);                                                       \
    }
UNSUPPORTED_TYPE(Float32)
UNSUPPORTED_TYPE(Int8)
UNSUPPORTED_TYPE(UInt8)
UNSUPPORTED_TYPE(Int16)
UNSUPPORTED_TYPE(UInt16)
UNSUPPORTED_TYPE(UInt32)
UNSUPPORTED_TYPE(Int64)
UNSUPPORTED_TYPE(UInt64)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueReferences, (void)nValueReferences, (void)valueSizes, (void)values, (void)nValues;
    UNSUPPORTED(instance, "fmi3GetBinary", NO_SUCH_TYPE);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueReferences, (void)nValueReferences, (void)valueSizes, (void)values, (void)nValues;
    UNSUPPORTED(instance, "fmi3SetBinary", NO_SUCH_TYPE);
}

#define NO_CLOCKS "the FMU has no clocks"
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[])
{
    (void)valueReferences, (void)nValueReferences, (void)values;
    UNSUPPORTED(instance, "fmi3GetClock", NO_CLOCKS);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[])
{
    (void)valueReferences, (void)nValueReferences, (void)values;
    UNSUPPORTED(instance, "fmi3SetClock", NO_CLOCKS);
}

/* ---- dependencies: every output depends on no input within a step (the modelDescription's dependencies="") */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    ENTER(instance, CM_ST_ANY, "fmi3GetNumberOfVariableDependencies")
    if (nDependencies == NULL) {
        return (fmi3Status)cm_refuse(s, CM_FAULT_CALL, "fmi3GetNumberOfVariableDependencies: nDependencies is "
                                     "NULL; nothing was read");
    }
    if (cm_index_of(valueReference) < 0) {
        return (fmi3Status)cm_refuse(s, CM_FAULT_CALL, "fmi3GetNumberOfVariableDependencies: no variable has "
                                     "valueReference %u; nothing was read", valueReference);
    }
    *nDependencies = 0;
    return fmi3OK;
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents, (void)dependencyKinds;
    ENTER(instance, CM_ST_ANY, "fmi3GetVariableDependencies")
    if (cm_index_of(dependent) < 0) {
        return (fmi3Status)cm_refuse(s, CM_FAULT_CALL, "fmi3GetVariableDependencies: no variable has valueReference "
                                     "%u; nothing was read", dependent);
    }
    if (nDependencies != 0) {
        return (fmi3Status)cm_refuse(s, CM_FAULT_CALL, "fmi3GetVariableDependencies: nDependencies = %zu, but "
                                     "valueReference %u depends on no variable (fmi3GetNumberOfVariableDependencies: "
                                     "0); nothing was read", nDependencies, dependent);
    }
    return fmi3OK;
}

/* ---- FMU state: a copy of the instance's values, the model's struct, the clock and the state machine's state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    ENTER(instance, CM_ST_ANY, "fmi3GetFMUState")
    if (FMUState == NULL) {
        return (fmi3Status)cm_refuse(s, CM_FAULT_CALL, "fmi3GetFMUState: FMUState is NULL; nothing was done");
    }
    return (fmi3Status)cm_get_state(s, (cm_saved **)FMUState); /* a given FMUState is overwritten */
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    ENTER(instance, CM_ST_ANY, "fmi3SetFMUState")
    if (FMUState == NULL) {
        return (fmi3Status)cm_refuse(s, CM_FAULT_CALL, "fmi3SetFMUState: FMUState is NULL; nothing was done");
    }
    return (fmi3Status)cm_set_state(s, (const cm_saved *)FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    ENTER(instance, CM_ST_ANY, "fmi3FreeFMUState")
    if (FMUState == NULL || *FMUState == NULL) {
        return fmi3OK;
    }
    cm_free_state((cm_saved *)*FMUState);
    *FMUState = NULL; /* the caller's pointer */
    return fmi3OK;
}

#define NO_SERIALISATION "the FMU declares canSerializeFMUState=\"false\""
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    (void)FMUState, (void)size;
    UNSUPPORTED(instance, "fmi3SerializedFMUStateSize", NO_SERIALISATION);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    (void)FMUState, (void)serializedState, (void)size;
    UNSUPPORTED(instance, "fmi3SerializeFMUState", NO_SERIALISATION);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    (void)serializedState, (void)size, (void)FMUState;
    UNSUPPORTED(instance, "fmi3DeserializeFMUState", NO_SERIALISATION);
}

/* ---- derivatives */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    UNSUPPORTED(instance, "fmi3GetDirectionalDerivative", "the FMU declares no providesDirectionalDerivatives");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    UNSUPPORTED(instance, "fmi3GetAdjointDerivative", "the FMU declares no providesAdjointDerivatives");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)valueReferences, (void)nValueReferences, (void)orders, (void)values, (void)nValues;
    UNSUPPORTED(instance, "fmi3GetOutputDerivatives", "the FMU declares no maxOutputDerivativeOrder");
}

/* ---- configuration mode, clocks' intervals and shifts, discrete states: none */

#define NO_CONFIGURATION "the FMU has no structural parameters"
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    UNSUPPORTED(instance, "fmi3EnterConfigurationMode", NO_CONFIGURATION);
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    UNSUPPORTED(instance, "fmi3ExitConfigurationMode", NO_CONFIGURATION);
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences, (void)nValueReferences, (void)intervals, (void)qualifiers;
    UNSUPPORTED(instance, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions, (void)qualifiers;
    UNSUPPORTED(instance, "fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    UNSUPPORTED(instance, "fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    UNSUPPORTED(instance, "fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences, (void)nValueReferences, (void)intervals;
    UNSUPPORTED(instance, "fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    UNSUPPORTED(instance, "fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    UNSUPPORTED(instance, "fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    UNSUPPORTED(instance, "fmi3SetShiftFraction", NO_CLOCKS);
}

#define NO_EVENTS "the FMU declares hasEventMode=\"false\""
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    UNSUPPORTED(instance, "fmi3EvaluateDiscreteStates", NO_EVENTS);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate, (void)terminateSimulation, (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged, (void)nextEventTimeDefined, (void)nextEventTime;
    UNSUPPORTED(instance, "fmi3UpdateDiscreteStates", NO_EVENTS);
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    UNSUPPORTED(instance, "fmi3EnterStepMode", NO_EVENTS);
}

/* ---- co-simulation */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    cm_instance *s = INSTANCE(instance);
    if (s == NULL) {
        return fmi3Error;
    }
    /* any state: outside Step Mode the instance refuses itself, as the pythonfmu3 FMU words it ("fmi3DoStep
     * before initialisation (fmi3ExitInitializationMode)", "fmi3DoStep after fmi3Terminate (...)") */
    int status = cm_do_step(s, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded != NULL) {
        *eventHandlingNeeded = fmi3False;
    }
    if (terminateSimulation != NULL) {
        *terminateSimulation = fmi3False;
    }
    if (earlyReturn != NULL) {
        *earlyReturn = fmi3False;
    }
    if (lastSuccessfulTime != NULL) { /* pythonfmu3: t + h after a step, else t */
        *lastSuccessfulTime = status == CM_STATUS_OK ? currentCommunicationPoint + communicationStepSize
                                                     : currentCommunicationPoint;
    }
    return (fmi3Status)status;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference, (void)activationTime;
    UNSUPPORTED(instance, "fmi3ActivateModelPartition", "the FMU is co-simulation only (no Scheduled Execution)");
}

/* ---- Model Exchange only */

#define ME_ONLY "the FMU is co-simulation only (no Model Exchange)"
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    UNSUPPORTED(instance, "fmi3EnterContinuousTimeMode", ME_ONLY);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    UNSUPPORTED(instance, "fmi3CompletedIntegratorStep", ME_ONLY);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    UNSUPPORTED(instance, "fmi3SetTime", ME_ONLY);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates, (void)nContinuousStates;
    UNSUPPORTED(instance, "fmi3SetContinuousStates", ME_ONLY);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    (void)derivatives, (void)nContinuousStates;
    UNSUPPORTED(instance, "fmi3GetContinuousStateDerivatives", ME_ONLY);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators, (void)nEventIndicators;
    UNSUPPORTED(instance, "fmi3GetEventIndicators", ME_ONLY);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates, (void)nContinuousStates;
    UNSUPPORTED(instance, "fmi3GetContinuousStates", ME_ONLY);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{
    (void)nominals, (void)nContinuousStates;
    UNSUPPORTED(instance, "fmi3GetNominalsOfContinuousStates", ME_ONLY);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    UNSUPPORTED(instance, "fmi3GetNumberOfEventIndicators", ME_ONLY);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    UNSUPPORTED(instance, "fmi3GetNumberOfContinuousStates", ME_ONLY);
}
