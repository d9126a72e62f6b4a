/*
 * The FMI 2.0 co-simulation functions of the native twins (docs/native-twins.md, "The FMI layer"): every fmi2*
 * function, answered as the pythonfmu FMU behind comanip's shim answers it (fmus/native/fmi2_api.c: the GUID,
 * fmi2SetupExperiment's checks, the state machine, the value references, the resource location, the calls the FMU
 * declares it does not support), the rules themselves in twin_state.c.
 *
 * Every call on an instance: a NULL instance is fmi2Error; a call the state machine does not allow there is
 * refused (fmi2Error, a message, nothing changed); then the rule.  Statuses: fmi2OK or fmi2Error (a multi-step's
 * one-time warning is logged, the call itself is fmi2OK), fmi2Discard only from the status queries as pythonfmu
 * answers them; never fmi2Pending or fmi2Fatal.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>

#include "fmi2Functions.h"
#include "twin_state.h"

#if !defined(S_ISDIR) && defined(_S_IFDIR) /* Windows */
#define S_ISDIR(m) (((m) & _S_IFMT) == _S_IFDIR)
#endif

#define MASK_TERMINATE CM_ST_STEP
#define MASK_STATUS (CM_ST_STEP | CM_ST_TERMINATED)

/* ---- logging: through the host's logger only ---------------------------------------------------------------- */

/* what an instance keeps of the host: its callbacks (cm_instance.host) */
typedef struct {
    fmi2CallbackFunctions functions;
} Host2;

static void log_to_host(void *host, const char *instance_name, int status, const char *category, const char *text)
{
    const Host2 *h = (const Host2 *)host;
    if (h->functions.logger != NULL) { /* one "%s" argument: the simplest for any host */
        h->functions.logger(h->functions.componentEnvironment, instance_name, (fmi2Status)status, category, "%s",
                            text);
    }
}

/* a refusal before there is an instance: "<instanceName>: <text>" to the host's logger, if any */
static void host_refuse(const fmi2CallbackFunctions *functions, fmi2String instanceName, const char *text)
{
    if (functions == NULL || functions->logger == NULL) {
        return;
    }
    const char *name = instanceName ? instanceName : "";
    char message[9500];
    snprintf(message, sizeof message, "%s: %.9000s", name, text);
    functions->logger(functions->componentEnvironment, name, fmi2Error, "comanip.call", "%s", message);
}

/* ---- the resource location (fmus/native/resource_location.c, without the slave script) --------------------- */

static int lower(int c) { return c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c; }

static int starts_with_nocase(const char *s, const char *prefix, size_t n)
{
    for (size_t i = 0; i < n; ++i) {
        if (s[i] == '\0' || lower((unsigned char)s[i]) != lower((unsigned char)prefix[i])) {
            return 0;
        }
    }
    return 1;
}

static int equal_nocase(const char *a, const char *b)
{
    for (; *a && *b; ++a, ++b) {
        if (lower((unsigned char)*a) != lower((unsigned char)*b)) {
            return 0;
        }
    }
    return *a == *b;
}

static int hex_value(int c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    c = lower(c);
    return c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
}

/* in[0..n) with %XX decoded into out; 0 if it does not fit or would hold a NUL */
static int percent_decode(const char *in, size_t n, char *out, size_t size)
{
    size_t k = 0;
    for (size_t i = 0; i < n; ++i) {
        int c = (unsigned char)in[i];
        if (c == '%' && i + 2 < n) {
            int hi = hex_value((unsigned char)in[i + 1]), lo = hex_value((unsigned char)in[i + 2]);
            if (hi >= 0 && lo >= 0) {
                c = hi * 16 + lo;
                if (c == 0) {
                    return 0;
                }
                i += 2;
            }
        }
        if (k + 1 >= size) {
            return 0;
        }
        out[k++] = (char)c;
    }
    out[k] = '\0';
    return 1;
}

/* A Windows path with a drive letter, "C:\\x" or "C:/x" (some Windows hosts pass the folder so); 0 elsewhere */
static int windows_drive_path(const char *p)
{
#ifdef _WIN32
    return ((p[0] >= 'A' && p[0] <= 'Z') || (p[0] >= 'a' && p[0] <= 'z')) && p[1] == ':' &&
           (p[2] == '\\' || p[2] == '/');
#else
    (void)p;
    return 0;
#endif
}

static int is_directory(const char *path)
{
    char plain[4096];
    const char *p = path;
#ifdef _WIN32
    if (p[0] == '/' && p[1] != '\0' && p[2] == ':') { /* file:///C:/x: the path is C:/x */
        ++p;
    }
#endif
    size_t n = strlen(p);
    if (n >= sizeof plain) {
        return 0;
    }
    memcpy(plain, p, n + 1);
    while (n > 1 && (plain[n - 1] == '/' || plain[n - 1] == '\\')) {
        plain[--n] = '\0';
    }
    struct stat st;
    return stat(plain, &st) == 0 && S_ISDIR(st.st_mode);
}

/* 1 if fmuResourceLocation names a folder on this machine; else 0 with the reason in why (the shim's words) */
static int resource_folder(const char *location, char *why, size_t why_size)
{
    if (location == NULL || location[0] == '\0') {
        snprintf(why, why_size, "fmi2Instantiate: no fmuResourceLocation (FMI 2.0: the URI of the FMU's "
                                "resources folder, e.g. file:///tmp/MyFMU/resources)");
        return 0;
    }
    const char *path = location;
    int uri = 0;
    if (starts_with_nocase(location, "file:", 5)) {
        path = location + 5;
        uri = 1;
        if (path[0] == '/' && path[1] == '/') { /* an authority: empty or localhost */
            const char *authority = path + 2;
            const char *end = strchr(authority, '/');
            size_t n = end != NULL ? (size_t)(end - authority) : strlen(authority);
            if (!(n == 0 || (n == 9 && starts_with_nocase(authority, "localhost", 9)))) {
                snprintf(why, why_size, "fmi2Instantiate: fmuResourceLocation %s names host '%.*s': only a "
                                        "folder on this machine can be used", location, (int)n, authority);
                return 0;
            }
            path = end != NULL ? end : "";
        }
    } else if (location[0] != '/' && !windows_drive_path(location)) { /* a plain absolute path is taken too */
        snprintf(why, why_size, "fmi2Instantiate: fmuResourceLocation %s is not a file URI with an absolute path "
                                "(FMI 2.0: file:///<path>/resources or file:/<path>/resources)", location);
        return 0;
    }
    if (path[0] != '/' && !windows_drive_path(path)) {
        snprintf(why, why_size, "fmi2Instantiate: fmuResourceLocation %s has no absolute path", location);
        return 0;
    }
    char decoded[4096];
    if (uri && percent_decode(path, strcspn(path, "?#"), decoded, sizeof decoded) && is_directory(decoded)) {
        return 1; /* RFC 3986: the path ends at a query or a fragment; its %XX are octets */
    }
    if (strlen(path) >= sizeof decoded) {
        snprintf(why, why_size, "fmi2Instantiate: fmuResourceLocation %s is too long", location);
        return 0;
    }
    if (is_directory(path)) { /* a host that did not encode the path ("file://" + the path as it is) */
        return 1;
    }
    if (uri && !percent_decode(path, strcspn(path, "?#"), decoded, sizeof decoded)) {
        snprintf(decoded, sizeof decoded, "(undecodable)");
    }
    snprintf(why, why_size, "fmi2Instantiate: the resources folder of fmuResourceLocation %s does not exist "
                            "(decoded: %s)", location, uri ? decoded : path);
    return 0;
}

/* ---- the FMI 2.0 API ---------------------------------------------------------------------------------------- */

#define INSTANCE(c) ((cm_instance *)(c))

/* Start of every call on an instance: no instance, the state machine. */
#define ENTER(c, mask, fn)                 \
    cm_instance *s = INSTANCE(c);          \
    if (s == NULL) {                       \
        return fmi2Error;                  \
    }                                      \
    if (!cm_allowed(s, (mask), (fn))) {    \
        return fmi2Error;                  \
    }

/* A call the FMU declares it does not support (its modelDescription): refused. */
#define UNSUPPORTED(c, fn, why)                                                                                     \
    do {                                                                                                            \
        ENTER(c, CM_ST_ANY, fn)                                                                                     \
        return (fmi2Status)cm_refuse(s, CM_FAULT_CALL, "%s is not supported (%s); nothing was done", fn, why);      \
    } while (0)

/* the arrays of a Get/Set of n > 0 variables: NULL refused (fmi2_table.c known_refs) */
static int arrays_given(cm_instance *s, const void *vr, const void *values, size_t n, const char *fn,
                        const char *what)
{
    if (n > 0 && (vr == NULL || values == NULL)) {
        cm_refuse(s, CM_FAULT_CALL, "%s: %s is NULL for %zu variables; nothing was %s", fn,
                  vr == NULL ? "vr[]" : "value[]", n, what);
        return 0;
    }
    return 1;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)visible;
    if (functions == NULL) {
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        host_refuse(functions, instanceName, "fmi2Instantiate: this FMU is for co-simulation only (fmuType "
                    "fmi2CoSimulation); it has no model exchange interface");
        return NULL;
    }
    char why[9000];
    if (!resource_folder(fmuResourceLocation, why, sizeof why)) {
        host_refuse(functions, instanceName, why);
        return NULL;
    }
    if (fmuGUID == NULL || !equal_nocase(fmuGUID, CM_INSTANTIATION_TOKEN)) {
        snprintf(why, sizeof why, "fmi2Instantiate: fmuGUID %s is not this FMU's GUID %s: the modelDescription.xml "
                 "the host read belongs to another build of the FMU", fmuGUID ? fmuGUID : "(NULL)",
                 CM_INSTANTIATION_TOKEN);
        host_refuse(functions, instanceName, why);
        return NULL;
    }
    Host2 *host = (Host2 *)calloc(1, sizeof *host);
    if (host == NULL) {
        return NULL;
    }
    host->functions = *functions;
    cm_instance *s = cm_instantiate(instanceName ? instanceName : "", log_to_host, host, loggingOn);
    if (s == NULL) {
        free(host);
        return NULL;
    }
    return s;
}

void fmi2FreeInstance(fmi2Component c)
{
    cm_instance *s = INSTANCE(c);
    if (s == NULL) {
        return;
    }
    free(s->host);
    cm_free(s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    (void)nCategories, (void)categories; /* errors and warnings are always passed on; OK-status messages if on */
    ENTER(c, CM_ST_ANY, "fmi2SetDebugLogging")
    s->logging_on = loggingOn;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined, (void)tolerance;
    ENTER(c, CM_ST_INSTANTIATED, "fmi2SetupExperiment")
    return (fmi2Status)cm_setup_experiment(s, startTime, stopTimeDefined, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ENTER(c, CM_ST_INSTANTIATED, "fmi2EnterInitializationMode")
    return (fmi2Status)cm_enter_initialization(s, 0.0);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    ENTER(c, CM_ST_INIT, "fmi2ExitInitializationMode")
    return (fmi2Status)cm_exit_initialization(s);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    ENTER(c, MASK_TERMINATE, "fmi2Terminate")
    return (fmi2Status)cm_terminate(s);
}

fmi2Status fmi2Reset(fmi2Component c)
{
    ENTER(c, CM_ST_ANY, "fmi2Reset")
    return (fmi2Status)cm_reset(s);
}

/* ---- values */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    ENTER(c, CM_MASK_GET, "fmi2GetReal")
    if (!arrays_given(s, vr, value, nvr, "fmi2GetReal", "read")) {
        return fmi2Error;
    }
    return (fmi2Status)cm_get_real(s, vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    ENTER(c, CM_MASK_GET, "fmi2GetInteger")
    if (!arrays_given(s, vr, value, nvr, "fmi2GetInteger", "read")) {
        return fmi2Error;
    }
    return (fmi2Status)cm_get_integer(s, vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    ENTER(c, CM_MASK_GET, "fmi2GetBoolean")
    if (!arrays_given(s, vr, value, nvr, "fmi2GetBoolean", "read")) {
        return fmi2Error;
    }
    return (fmi2Status)cm_refuse_type(s, "fmi2GetBoolean", "Boolean", vr, nvr, 0);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    ENTER(c, CM_MASK_GET, "fmi2GetString")
    if (!arrays_given(s, vr, value, nvr, "fmi2GetString", "read")) {
        return fmi2Error;
    }
    return (fmi2Status)cm_refuse_type(s, "fmi2GetString", "String", vr, nvr, 0);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    ENTER(c, CM_MASK_SET, "fmi2SetReal")
    if (!arrays_given(s, vr, value, nvr, "fmi2SetReal", "set")) {
        return fmi2Error;
    }
    return (fmi2Status)cm_set_real(s, vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    ENTER(c, CM_MASK_SET, "fmi2SetInteger")
    if (!arrays_given(s, vr, value, nvr, "fmi2SetInteger", "set")) {
        return fmi2Error;
    }
    return (fmi2Status)cm_set_integer(s, vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    ENTER(c, CM_MASK_SET, "fmi2SetBoolean")
    if (!arrays_given(s, vr, value, nvr, "fmi2SetBoolean", "set")) {
        return fmi2Error;
    }
    return (fmi2Status)cm_refuse_type(s, "fmi2SetBoolean", "Boolean", vr, nvr, 1);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    ENTER(c, CM_MASK_SET, "fmi2SetString")
    if (!arrays_given(s, vr, value, nvr, "fmi2SetString", "set")) {
        return fmi2Error;
    }
    return (fmi2Status)cm_refuse_type(s, "fmi2SetString", "String", vr, nvr, 1);
}

/* ---- FMU state: a copy of the instance's values, the model's struct, the clock and the state machine's state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ENTER(c, CM_ST_ANY, "fmi2GetFMUstate")
    if (FMUstate == NULL) {
        return (fmi2Status)cm_refuse(s, CM_FAULT_CALL, "fmi2GetFMUstate: FMUstate is NULL; nothing was done");
    }
    return (fmi2Status)cm_get_state(s, (cm_saved **)FMUstate); /* (FMI 2.0) a given FMUstate is overwritten */
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    ENTER(c, CM_ST_ANY, "fmi2SetFMUstate")
    if (FMUstate == NULL) {
        return (fmi2Status)cm_refuse(s, CM_FAULT_CALL, "fmi2SetFMUstate: FMUstate is NULL; nothing was done");
    }
    return (fmi2Status)cm_set_state(s, (const cm_saved *)FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ENTER(c, CM_ST_ANY, "fmi2FreeFMUstate")
    if (FMUstate == NULL || *FMUstate == NULL) {
        return fmi2OK;
    }
    cm_free_state((cm_saved *)*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

#define NO_SERIALISATION "the FMU declares canSerializeFMUstate=\"false\""
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate, (void)size;
    UNSUPPORTED(c, "fmi2SerializedFMUstateSize", NO_SERIALISATION);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    (void)FMUstate, (void)serializedState, (void)size;
    UNSUPPORTED(c, "fmi2SerializeFMUstate", NO_SERIALISATION);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    (void)serializedState, (void)size, (void)FMUstate;
    UNSUPPORTED(c, "fmi2DeSerializeFMUstate", NO_SERIALISATION);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    UNSUPPORTED(c, "fmi2GetDirectionalDerivative", "the FMU does not declare providesDirectionalDerivative");
}

/* ---- co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    UNSUPPORTED(c, "fmi2SetRealInputDerivatives", "the FMU declares canInterpolateInputs=\"false\"");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    UNSUPPORTED(c, "fmi2GetRealOutputDerivatives", "the FMU declares no maxOutputDerivativeOrder");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    ENTER(c, CM_ST_STEP, "fmi2DoStep")
    /* a refused or failed step leaves the state at stepComplete: the instance refuses what follows itself */
    return (fmi2Status)cm_do_step(s, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    ENTER(c, 0, "fmi2CancelStep") /* never a step in progress: always refused */
    return fmi2Error;
}

/* The status queries (there is never a step in progress to ask about), answered as pythonfmu (cppfmu) answers
 * them: fmi2GetStatus fmi2Error, the others fmi2Discard but for fmi2LastSuccessfulTime (the time the last step
 * ended: pythonfmu answers NaN) and fmi2Terminated (false: the FMU never asks to end the simulation). */
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s_kind, fmi2Status *value)
{
    (void)s_kind, (void)value;
    ENTER(c, MASK_STATUS, "fmi2GetStatus")
    return (fmi2Status)cm_refuse(s, CM_FAULT_CALL, "FMI function not supported: fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s_kind, fmi2Real *value)
{
    ENTER(c, MASK_STATUS, "fmi2GetRealStatus")
    if (s_kind != fmi2LastSuccessfulTime || value == NULL) {
        return (fmi2Status)cm_answer(s, fmi2Discard, CM_FAULT_CALL, "Invalid status inquiry for fmi2GetRealStatus");
    }
    *value = cm_current_time(s);
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s_kind, fmi2Integer *value)
{
    (void)s_kind, (void)value;
    ENTER(c, MASK_STATUS, "fmi2GetIntegerStatus")
    return (fmi2Status)cm_answer(s, fmi2Discard, CM_FAULT_CALL, "FMI function not supported: fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s_kind, fmi2Boolean *value)
{
    ENTER(c, MASK_STATUS, "fmi2GetBooleanStatus")
    if (s_kind != fmi2Terminated || value == NULL) {
        return (fmi2Status)cm_answer(s, fmi2Discard, CM_FAULT_CALL, "FMI function not supported: fmi2GetBooleanStatus");
    }
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s_kind, fmi2String *value)
{
    (void)s_kind, (void)value;
    ENTER(c, MASK_STATUS, "fmi2GetStringStatus")
    return (fmi2Status)cm_answer(s, fmi2Discard, CM_FAULT_CALL, "FMI function not supported: fmi2GetStringStatus");
}
