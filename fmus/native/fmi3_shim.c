/*
 * comanip's FMI 3.0 co-simulation shim around a pythonfmu3 binary.
 *
 * The FMU's binaries/x86_64-linux/<id>.so is this shim; it answers every fmi3 call, forwarding
 * those the model serves (INNER_FUNCTIONS) to pythonfmu3's wrapper shipped beside it as
 * <id>.pythonfmu3.so, and adds what the FMI 2.0 shim (fmi2_shim.h) adds that pythonfmu3 lacks:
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
 *     ``take_start_time``), keyed by the calling thread;
 *   - the FMI 3.0 co-simulation state machine, the FMI 2.0 shim's (fmi_states.h): a call the state does not
 *     allow is fmi3Error with a message, before it reaches the wrapper, and the instance stays as it was;
 *   - every argument checked before it reaches the wrapper: the instantiationToken and the value references
 *     against the build's table (fmi3_table.c), NULL arrays, nValues (every variable is a scalar: nValues
 *     == nValueReferences), NULL output pointers, a freed or foreign FMU state, a resourcePath that is not
 *     the FMU's own resources folder; fmi3Error with a message for each, nothing forwarded;
 *   - what the FMU does not support (Model Exchange, Scheduled Execution, clocks, binaries, the integer and
 *     float types other than Float64 and Int32, event and configuration mode, derivatives, partitions,
 *     serialisation) fmi3Error with a message, never forwarded (pythonfmu3 throws "not implemented": an
 *     abort of the host);
 *   - fmi3Fatal only from the wrapper (the instance is then unusable: only fmi3FreeInstance).
 *
 * Not here (the FMI 2.0 shim has it): the direct path (the hot calls go through pythonfmu3).
 * What each function returns: docs/importing-the-controller-fmu.md, section 7.  Build
 * (comanip.orchestrator.fmu_build, fmi=3):
 *   cc -shared -fPIC -O2 -I<fmi3 headers> -I<Python headers> -DCOMANIP_LIBPYTHON_PATH=...
 *      -DCOMANIP_LIBPYTHON_SONAME=... fmi3_shim.c fmi3_table.c fmi_states.c load_libpython.c process_exit.c
 *      wrapper_library.c folder_alias.c -ldl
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
#include <sys/stat.h>

#include "fmi3Functions.h"
#include "fmi3_shim.h"
#include "fmi_states.h"
#include "python_host.h"

/* An FMU state as the host holds it: pythonfmu3's, and the state-machine state it was taken in. */
typedef struct Saved3 {
    struct Saved3 *next; /* the instance's live FMU states */
    fmi3FMUState inner;
    int state;
} Saved3;

typedef struct {
    fmi3Instance inner;            /* pythonfmu3's instance */
    fmi3InstanceEnvironment env;   /* the host's */
    fmi3LogMessageCallback log;    /* the host's logger, or NULL */
    int error_logged;              /* an error was logged during the current call */
    int logging_on;                /* what the host asked for */
    int state;                     /* FMI_ST_* (fmi_states.h) */
    Table3 *table;                 /* the build's table, NULL for an FMU without one */
    Saved3 *saved;                 /* the FMU states fmi3GetFMUState made and fmi3FreeFMUState has not freed */
    char name[256];                /* the instance's name, for messages */
} Shim3;

/* ---- the wrapped library: the fmi3 functions of pythonfmu3's that the shim forwards to ------------ */

/* (everything else is answered here: pythonfmu3 throws "not implemented" for much of the rest, an abort) */
#define INNER_FUNCTIONS(X) \
    X(fmi3InstantiateCoSimulation) X(fmi3FreeInstance) X(fmi3EnterInitializationMode) \
    X(fmi3ExitInitializationMode) X(fmi3Terminate) X(fmi3Reset) X(fmi3GetFloat64) X(fmi3SetFloat64) \
    X(fmi3GetInt32) X(fmi3SetInt32) X(fmi3GetFMUState) X(fmi3SetFMUState) X(fmi3FreeFMUState) X(fmi3DoStep)

#define DECLARE_POINTER(f) static f##TYPE *p_##f = NULL;
INNER_FUNCTIONS(DECLARE_POINTER)

static void *inner_lib = NULL;
static char own_resources[4096]; /* <the FMU's folder>/resources, from the binary's own path */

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
    /* <root>/binaries/<platform>/<id>.so -> <root>/resources */
    snprintf(own_resources, sizeof own_resources, "%s", self_path);
    for (int up = 0; up < 3; ++up) {
        char *slash = strrchr(own_resources, '/');
        if (slash == NULL) {
            snprintf(shim_load_error, sizeof shim_load_error, "unexpected FMU binary path %s", self_path);
            return 0;
        }
        *slash = '\0';
    }
    if (strlen(own_resources) + sizeof "/resources" > sizeof own_resources) {
        snprintf(shim_load_error, sizeof shim_load_error, "the FMU's path %s is too long", self_path);
        return 0;
    }
    strcat(own_resources, "/resources");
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

/* log "<instance>: <message>" as an error under `category` (the shim's own refusal); returns fmi3Error */
static fmi3Status refuse(Shim3 *s, const char *category, const char *format, ...)
    __attribute__((format(printf, 3, 4)));
static fmi3Status refuse(Shim3 *s, const char *category, const char *format, ...)
{
    char text[8192], message[8600];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    snprintf(message, sizeof message, "%s: %s", s->name, text);
    shim_logger(s, fmi3Error, category, message);
    return fmi3Error;
}

/* a call allowed in the instance's state, else refused with a message (FMI 3.0 section 4.2.1) */
static int allowed3(Shim3 *s, int mask, const char *fn)
{
    if (fmi_in_state(s->state, mask)) {
        return 1;
    }
    refuse(s, "comanip.call", "%s is not allowed in state %s (FMI 3.0 co-simulation state machine); nothing was done",
           fn, fmi_state_name(s->state, 3));
    return 0;
}

/* after a call that reached the wrapper: fmi3Fatal is final */
static fmi3Status settle3(Shim3 *s, fmi3Status status)
{
    if (status == fmi3Fatal) {
        s->state = FMI_ST_FATAL;
    }
    return status;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

/* FMI 3.0: resourcePath is the absolute path of the FMU's resources folder (a trailing separator): the folder
 * beside the FMU's binaries, the one that holds the slave's script.  1 if `path` names it (the same folder, by
 * device and inode); else 0 with the reason in why. */
static int own_resources_folder(const char *path, char *why, size_t why_size)
{
    struct stat given, own;
    if (strncmp(path, "file:", 5) == 0) {
        snprintf(why, why_size, "fmi3InstantiateCoSimulation: resourcePath %.4000s is a URI; FMI 3.0 takes the "
                 "absolute path of the FMU's resources folder (%.4000s/), not FMI 2.0's fmuResourceLocation", path,
                 own_resources);
        return 0;
    }
    if (stat(path, &given) != 0 || !S_ISDIR(given.st_mode)) {
        snprintf(why, why_size, "fmi3InstantiateCoSimulation: resourcePath %.4000s is not a folder (FMI 3.0: the "
                 "absolute path of the FMU's resources folder, %.4000s/)", path, own_resources);
        return 0;
    }
    if (stat(own_resources, &own) != 0 || given.st_dev != own.st_dev || given.st_ino != own.st_ino) {
        snprintf(why, why_size, "fmi3InstantiateCoSimulation: resourcePath %.4000s is not this FMU's resources "
                 "folder %.4000s/ (the folder beside its binaries, which holds the model)", path, own_resources);
        return 0;
    }
    return 1;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)eventModeUsed, (void)earlyReturnAllowed, (void)intermediateUpdate; /* no events, no early return */
    (void)requiredIntermediateVariables, (void)nRequiredIntermediateVariables; /* no intermediate update */
    const char *name = instanceName ? instanceName : "";
    if (python_released()) {
        return NULL;
    }
    if (!ensure_inner()) {
        host_error(logMessage, instanceEnvironment, "%s: %s", name, shim_load_error);
        return NULL;
    }
    /* the resources folder: the given one if it is this FMU's, the FMU's own if none was given */
    char given[4096], why[9000];
    if (resourcePath != NULL) {
        size_t n = strlen(resourcePath);
        if (n >= sizeof given) {
            host_error(logMessage, instanceEnvironment, "%s: fmi3InstantiateCoSimulation: resourcePath is too long",
                       name);
            return NULL;
        }
        memcpy(given, resourcePath, n + 1);
        while (n > 1 && given[n - 1] == '/') {
            given[--n] = '\0';
        }
        if (!own_resources_folder(given, why, sizeof why)) {
            host_error(logMessage, instanceEnvironment, "%s: %s", name, why);
            return NULL;
        }
    } else {
        snprintf(given, sizeof given, "%s", own_resources);
    }
    Table3 *table = load_table3(given);
    const char *token = table3_token(table);
    if (token[0] != '\0' && (instantiationToken == NULL || strcmp(instantiationToken, token) != 0)) {
        host_error(logMessage, instanceEnvironment, "%s: fmi3InstantiateCoSimulation: instantiationToken %s is not "
                   "this FMU's %s: the modelDescription.xml the host read belongs to another build of the FMU", name,
                   instantiationToken ? instantiationToken : "(NULL)", token);
        free_table3(table);
        return NULL;
    }
    Shim3 *s = calloc(1, sizeof *s);
    if (s == NULL) {
        free_table3(table);
        return NULL;
    }
    s->env = instanceEnvironment;
    s->log = logMessage;
    s->logging_on = loggingOn;
    s->table = table;
    s->state = FMI_ST_INSTANTIATED;
    snprintf(s->name, sizeof s->name, "%s", name);
    char plain[4096];
    if (!path_for_wrapper(given, plain, sizeof plain - 1, "fmi3InstantiateCoSimulation", why, sizeof why)) {
        host_error(logMessage, instanceEnvironment, "%s: %s", name, why); /* (folder_alias.c: "%20", not UTF-8) */
        free_table3(table);
        free(s);
        return NULL;
    }
    strcat(plain, "/"); /* FMI 3.0: the path ends with a separator */
    s->inner = p_fmi3InstantiateCoSimulation(instanceName, instantiationToken, plain, visible, fmi3True, fmi3False,
                                             fmi3False, NULL, 0, s, shim_logger, NULL);
    if (s->inner == NULL) {
        free_table3(table);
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
    int alive = !python_gone() && s->state != FMI_ST_FATAL; /* after fmi3Fatal the wrapper dropped the instance */
    while (s->saved != NULL) {
        Saved3 *next = s->saved->next;
        if (alive) {
            p_fmi3FreeFMUState(s->inner, &s->saved->inner);
        }
        free(s->saved);
        s->saved = next;
    }
    if (alive) {
        p_fmi3FreeInstance(s->inner);
    }
    free_table3(s->table);
    free(s);
}

/* Start of every call on an instance: no instance; Python gone (then `gone` is the answer); the state machine. */
#define ENTER(mask, fn, gone)                \
    Shim3 *s = (Shim3 *)instance;            \
    if (s == NULL) {                         \
        return fmi3Error;                    \
    }                                        \
    if (python_gone()) {                     \
        return (gone);                       \
    }                                        \
    s->error_logged = 0;                     \
    if (!allowed3(s, (mask), (fn))) {        \
        return fmi3Error;                    \
    }

/* A call the FMU does not support: refused in every state but Fatal, nothing forwarded. */
#define UNSUPPORTED(fn, why)                                                                  \
    do {                                                                                      \
        ENTER(FMI_ST_ANY, fn, fmi3Error)                                                      \
        return refuse(s, "comanip.call", "%s is not supported (%s); nothing was done", fn, why); \
    } while (0)

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    ENTER(FMI_ST_ANY, "fmi3SetDebugLogging", fmi3OK)
    if (nCategories > 0 && categories == NULL) {
        return refuse(s, "comanip.call", "fmi3SetDebugLogging: categories is NULL for nCategories = %zu; nothing "
                      "was changed", nCategories);
    }
    s->logging_on = loggingOn; /* the wrapper keeps logging everything: errors are how statuses are told */
    return fmi3OK;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    ENTER(FMI_ST_INSTANTIATED, "fmi3EnterInitializationMode", fmi3Error)
    /* FMI 3.0 (3.2.2): time starts at startTime; a defined stopTime is not before it */
    if (!isfinite(startTime) || (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime))) {
        return refuse(s, "comanip.call", "fmi3EnterInitializationMode: startTime = %.17g s, stopTime = %.17g s%s: "
                      "startTime must be finite and a defined stopTime finite and >= startTime; nothing was done",
                      startTime, stopTime, stopTimeDefined ? "" : " (undefined)");
    }
    if (!hand_start_time(startTime)) {
        return refuse(s, "comanip.failed", "fmi3EnterInitializationMode: the start time could not be given to the "
                      "model (no Python API)");
    }
    fmi3Status st = truthful(s, p_fmi3EnterInitializationMode(s->inner, toleranceDefined, tolerance, startTime,
                                                              stopTimeDefined, stopTime));
    s->state = fmi_state_after(s->state, FMI_EV_ENTER_INIT, st);
    return settle3(s, st);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    ENTER(FMI_ST_INIT, "fmi3ExitInitializationMode", fmi3Error)
    fmi3Status st = truthful(s, p_fmi3ExitInitializationMode(s->inner));
    s->state = fmi_state_after(s->state, FMI_EV_EXIT_INIT, st); /* to Step Mode: the FMU has no event mode */
    return settle3(s, st);
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    ENTER(FMI_MASK_TERMINATE, "fmi3Terminate", fmi3OK) /* nothing left to terminate once Python is gone */
    fmi3Status st = truthful(s, p_fmi3Terminate(s->inner));
    s->state = fmi_state_after(s->state, FMI_EV_TERMINATE, st);
    return settle3(s, st);
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    ENTER(FMI_ST_ANY, "fmi3Reset", fmi3Error)
    fmi3Status st = truthful(s, p_fmi3Reset(s->inner));
    s->state = fmi_state_after(s->state, FMI_EV_RESET, st);
    return settle3(s, st);
}

/* ---- values ----------------------------------------------------------------------------------- */

/* The arrays of a Get/Set and its value references: NULL arrays refused, one value per value reference (every
 * variable is a scalar), every value reference one of `type` in the build's table.  Else a refusal is logged. */
static int values_ok(Shim3 *s, int type, const fmi3ValueReference vr[], size_t nvr, const void *values,
                     size_t nValues, const char *fn, const char *what)
{
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        refuse(s, "comanip.call", "%s: %s is NULL for %zu variables; nothing was %s", fn,
               vr == NULL ? "valueReferences[]" : "values[]", nvr, what);
        return 0;
    }
    if (nValues != nvr) {
        refuse(s, "comanip.call", "%s: nValues = %zu for nValueReferences = %zu: every variable of the FMU is a "
               "scalar, one value each; nothing was %s", fn, nValues, nvr, what);
        return 0;
    }
    for (size_t i = 0; i < nvr; ++i) {
        const char *name = NULL;
        int found = table3_find(s->table, vr[i], &name);
        if (found == type || (found < 0 && s->table == NULL && (type == V_FLOAT64 || type == V_INT32))) {
            continue; /* (no table: the slave checks the Float64 and Int32 it has) */
        }
        if (found >= 0) {
            if (strcmp(what, "set") == 0) { /* (the words of the slave and of the twins, twin_state.c) */
                refuse(s, "comanip.call", "%s: %s (valueReference %u) is not a settable %s; nothing was set", fn, name,
                       (unsigned)vr[i], VTYPE_NAMES[type]);
            } else {
                refuse(s, "comanip.call", "%s: valueReference %u (%s) is not a %s; nothing was read", fn,
                       (unsigned)vr[i], name, VTYPE_NAMES[type]);
            }
        } else {
            refuse(s, "comanip.call", "%s: no variable has valueReference %u; nothing was %s", fn, (unsigned)vr[i],
                   what);
        }
        return 0;
    }
    return 1;
}

/* Float64, Int32: checked, then through pythonfmu3 */
#define GET_SET_FORWARDED(T, V)                                                                                \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3##T values[], \
                          size_t nValues)                                                                      \
    {                                                                                                          \
        ENTER(FMI3_MASK_GET, "fmi3Get" #T, fmi3Error)                                                           \
        if (!values_ok(s, V, vr, nvr, values, nValues, "fmi3Get" #T, "read")) {                                \
            return fmi3Error;                                                                                  \
        }                                                                                                      \
        return settle3(s, truthful(s, p_fmi3Get##T(s->inner, vr, nvr, values, nValues)));                      \
    }                                                                                                          \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,                    \
                          const fmi3##T values[], size_t nValues)                                              \
    {                                                                                                          \
        ENTER(FMI_MASK_SET, "fmi3Set" #T, fmi3Error)                                                           \
        if (!values_ok(s, V, vr, nvr, values, nValues, "fmi3Set" #T, "set")) {                                 \
            return fmi3Error;                                                                                  \
        }                                                                                                      \
        return settle3(s, truthful(s, p_fmi3Set##T(s->inner, vr, nvr, values, nValues)));                      \
    }
GET_SET_FORWARDED(Float64, V_FLOAT64)
GET_SET_FORWARDED(Int32, V_INT32)

/* every other type: the arguments checked as for any type (a value reference of the FMU names a variable of
 * another type), then refused: the FMU has no such variables, and pythonfmu3 implements none of them */
#define GET_SET_REFUSED(T, V)                                                                                  \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3##T values[], \
                          size_t nValues)                                                                      \
    {                                                                                                          \
        ENTER(FMI3_MASK_GET, "fmi3Get" #T, fmi3Error)                                                           \
        if (!values_ok(s, V, vr, nvr, values, nValues, "fmi3Get" #T, "read")) {                                \
            return fmi3Error;                                                                                  \
        }                                                                                                      \
        if (nvr == 0) {                                                                                        \
            return fmi3OK;                                                                                     \
        }                                                                                                      \
        return refuse(s, "comanip.call", "fmi3Get" #T ": the FMU has no " #T " variables; nothing was read");  \
    }                                                                                                          \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,                    \
                          const fmi3##T values[], size_t nValues)                                              \
    {                                                                                                          \
        ENTER(FMI_MASK_SET, "fmi3Set" #T, fmi3Error)                                                           \
        if (!values_ok(s, V, vr, nvr, values, nValues, "fmi3Set" #T, "set")) {                                 \
            return fmi3Error;                                                                                  \
        }                                                                                                      \
        if (nvr == 0) {                                                                                        \
            return fmi3OK;                                                                                     \
        }                                                                                                      \
        return refuse(s, "comanip.call", "fmi3Set" #T ": the FMU has no " #T " variables; nothing was set");   \
    }
GET_SET_REFUSED(Float32, V_FLOAT32)
GET_SET_REFUSED(Int8, V_INT8)
GET_SET_REFUSED(UInt8, V_UINT8)
GET_SET_REFUSED(Int16, V_INT16)
GET_SET_REFUSED(UInt16, V_UINT16)
GET_SET_REFUSED(UInt32, V_UINT32)
GET_SET_REFUSED(Int64, V_INT64)
GET_SET_REFUSED(UInt64, V_UINT64)
GET_SET_REFUSED(Boolean, V_BOOLEAN)
GET_SET_REFUSED(String, V_STRING)

#define NO_BINARIES "the FMU has no Binary variables"
#define NO_CLOCKS "the FMU has no clocks"
fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues)
{
    (void)vr, (void)nvr, (void)valueSizes, (void)values, (void)nValues;
    UNSUPPORTED("fmi3GetBinary", NO_BINARIES);
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    (void)vr, (void)nvr, (void)valueSizes, (void)values, (void)nValues;
    UNSUPPORTED("fmi3SetBinary", NO_BINARIES);
}
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
{
    (void)vr, (void)nvr, (void)values;
    UNSUPPORTED("fmi3GetClock", NO_CLOCKS);
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
{
    (void)vr, (void)nvr, (void)values;
    UNSUPPORTED("fmi3SetClock", NO_CLOCKS);
}

/* ---- dependencies: every output depends on no input within a step (the modelDescription's dependencies="") */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference, size_t *n)
{
    ENTER(FMI_ST_ANY, "fmi3GetNumberOfVariableDependencies", fmi3Error)
    if (n == NULL) {
        return refuse(s, "comanip.call", "fmi3GetNumberOfVariableDependencies: nDependencies is NULL; nothing was "
                      "read");
    }
    if (table3_find(s->table, valueReference, NULL) < 0) {
        return refuse(s, "comanip.call", "fmi3GetNumberOfVariableDependencies: no variable has valueReference %u%s; "
                      "nothing was read", (unsigned)valueReference, s->table ? "" : " this shim knows (no table)");
    }
    *n = 0;
    return fmi3OK;
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents, (void)dependencyKinds;
    ENTER(FMI_ST_ANY, "fmi3GetVariableDependencies", fmi3Error)
    if (table3_find(s->table, dependent, NULL) < 0) {
        return refuse(s, "comanip.call", "fmi3GetVariableDependencies: no variable has valueReference %u; nothing "
                      "was read", (unsigned)dependent);
    }
    if (nDependencies != 0) {
        return refuse(s, "comanip.call", "fmi3GetVariableDependencies: nDependencies = %zu, but valueReference %u "
                      "depends on no variable (fmi3GetNumberOfVariableDependencies: 0); nothing was read",
                      nDependencies, (unsigned)dependent);
    }
    return fmi3OK;
}

/* ---- FMU states: pythonfmu3's, each with the state-machine state it was taken in, kept in a list so that a
 * freed, foreign or made-up FMU state is refused instead of dereferenced */

static Saved3 **find_saved(Shim3 *s, const void *state)
{
    for (Saved3 **p = &s->saved; *p != NULL; p = &(*p)->next) {
        if (*p == state) {
            return p;
        }
    }
    return NULL;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    ENTER(FMI_ST_ANY, "fmi3GetFMUState", fmi3Error)
    if (FMUState == NULL) {
        return refuse(s, "comanip.call", "fmi3GetFMUState: FMUState is NULL; nothing was done");
    }
    Saved3 *saved = (Saved3 *)*FMUState;
    if (saved != NULL && find_saved(s, saved) == NULL) {
        return refuse(s, "comanip.call", "fmi3GetFMUState: *FMUState is not an FMU state of this instance (freed, "
                      "another instance's, or never made by fmi3GetFMUState): pass NULL for a new one; nothing was "
                      "done");
    }
    fmi3FMUState inner = NULL;
    fmi3Status st = truthful(s, p_fmi3GetFMUState(s->inner, &inner));
    if (st > fmi3Warning) {
        return settle3(s, st);
    }
    if (saved == NULL) {
        saved = (Saved3 *)calloc(1, sizeof *saved);
        if (saved == NULL) {
            p_fmi3FreeFMUState(s->inner, &inner);
            return refuse(s, "comanip.failed", "fmi3GetFMUState: out of memory");
        }
        saved->next = s->saved;
        s->saved = saved;
    } else if (saved->inner != NULL) { /* FMI 3.0: a given FMU state is overwritten */
        p_fmi3FreeFMUState(s->inner, &saved->inner);
    }
    saved->inner = inner;
    saved->state = s->state;
    *FMUState = saved;
    return st;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    ENTER(FMI_ST_ANY, "fmi3SetFMUState", fmi3Error)
    if (FMUState == NULL) {
        return refuse(s, "comanip.call", "fmi3SetFMUState: FMUState is NULL; nothing was done");
    }
    if (find_saved(s, FMUState) == NULL) {
        return refuse(s, "comanip.call", "fmi3SetFMUState: not an FMU state of this instance (freed, another "
                      "instance's, or never made by fmi3GetFMUState); nothing was done");
    }
    Saved3 *saved = (Saved3 *)FMUState;
    fmi3Status st = truthful(s, p_fmi3SetFMUState(s->inner, saved->inner));
    if (st <= fmi3Warning) {
        s->state = saved->state;
    }
    return settle3(s, st);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    ENTER(FMI_ST_ANY, "fmi3FreeFMUState", fmi3Error)
    if (FMUState == NULL || *FMUState == NULL) {
        return fmi3OK; /* FMI 3.0: nothing to free */
    }
    Saved3 **link = find_saved(s, *FMUState);
    if (link == NULL) {
        return refuse(s, "comanip.call", "fmi3FreeFMUState: *FMUState is not an FMU state of this instance (freed "
                      "already, another instance's, or never made by fmi3GetFMUState); nothing was done");
    }
    Saved3 *saved = *link;
    *link = saved->next;
    fmi3Status st = truthful(s, p_fmi3FreeFMUState(s->inner, &saved->inner));
    free(saved);
    *FMUState = NULL; /* the caller's pointer */
    return settle3(s, st);
}

#define NO_SERIALISATION "the FMU declares canSerializeFMUState=\"false\""
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    (void)FMUState, (void)size;
    UNSUPPORTED("fmi3SerializedFMUStateSize", NO_SERIALISATION);
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serialized[], size_t size)
{
    (void)FMUState, (void)serialized, (void)size;
    UNSUPPORTED("fmi3SerializeFMUState", NO_SERIALISATION);
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serialized[], size_t size,
                                   fmi3FMUState *FMUState)
{
    (void)serialized, (void)size, (void)FMUState;
    UNSUPPORTED("fmi3DeserializeFMUState", NO_SERIALISATION);
}

/* ---- derivatives, configuration mode, clocks, event mode, partitions: none */

#define DERIVATIVE(name, why)                                                                                     \
    fmi3Status name(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,                 \
                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,    \
                    fmi3Float64 sensitivity[], size_t nSensitivity)                                               \
    {                                                                                                             \
        (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity; \
        (void)nSensitivity;                                                                                       \
        UNSUPPORTED(#name, why);                                                                                  \
    }
DERIVATIVE(fmi3GetDirectionalDerivative, "the FMU declares no providesDirectionalDerivatives")
DERIVATIVE(fmi3GetAdjointDerivative, "the FMU declares no providesAdjointDerivatives")

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    UNSUPPORTED("fmi3GetOutputDerivatives", "the FMU declares no maxOutputDerivativeOrder");
}

#define NO_CONFIGURATION "the FMU has no structural parameters"
#define NO_EVENTS "the FMU declares hasEventMode=\"false\""
#define NO_ARGUMENTS(name, why)                      \
    fmi3Status name(fmi3Instance instance)           \
    {                                                \
        UNSUPPORTED(#name, why);                     \
    }
NO_ARGUMENTS(fmi3EnterConfigurationMode, NO_CONFIGURATION)
NO_ARGUMENTS(fmi3ExitConfigurationMode, NO_CONFIGURATION)
NO_ARGUMENTS(fmi3EnterEventMode, NO_EVENTS)
NO_ARGUMENTS(fmi3EvaluateDiscreteStates, NO_EVENTS)
NO_ARGUMENTS(fmi3EnterStepMode, NO_EVENTS)

#define CLOCK_CALL(name, ...)                                                                \
    fmi3Status name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, __VA_ARGS__) \
    {                                                                                        \
        (void)vr, (void)nvr;                                                                 \
        UNSUPPORTED(#name, NO_CLOCKS);                                                       \
    }
CLOCK_CALL(fmi3GetIntervalDecimal, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
CLOCK_CALL(fmi3GetIntervalFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier q[])
CLOCK_CALL(fmi3GetShiftDecimal, fmi3Float64 shifts[])
CLOCK_CALL(fmi3GetShiftFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
CLOCK_CALL(fmi3SetIntervalDecimal, const fmi3Float64 intervals[])
CLOCK_CALL(fmi3SetIntervalFraction, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
CLOCK_CALL(fmi3SetShiftDecimal, const fmi3Float64 shifts[])
CLOCK_CALL(fmi3SetShiftFraction, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate, (void)terminateSimulation, (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged, (void)nextEventTimeDefined, (void)nextEventTime;
    UNSUPPORTED("fmi3UpdateDiscreteStates", NO_EVENTS);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference, (void)activationTime;
    UNSUPPORTED("fmi3ActivateModelPartition", "the FMU is co-simulation only (no Scheduled Execution)");
}

/* ---- the step ------------------------------------------------------------------------------------------ */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    /* outside Step Mode refused in the slave's words, as the twins say it (pythonfmu3's FMU before the shim kept
     * the state machine); a step after a discarded one in the state machine's */
    Shim3 *early = (Shim3 *)instance;
    if (early != NULL && !python_gone() && (early->state & (FMI_ST_INSTANTIATED | FMI_ST_INIT | FMI_ST_TERMINATED))) {
        early->error_logged = 0;
        return refuse(early, "comanip.call", early->state == FMI_ST_TERMINATED
                      ? "fmi3DoStep after fmi3Terminate (fmi3Reset first, to run again)"
                      : "fmi3DoStep before initialisation (fmi3ExitInitializationMode)");
    }
    ENTER(FMI_ST_STEP, "fmi3DoStep", fmi3Error)
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL ||
        lastSuccessfulTime == NULL) {
        return refuse(s, "comanip.call", "fmi3DoStep: %s is NULL (FMI 3.0: the FMU writes all four); no step was "
                      "done", eventHandlingNeeded == NULL ? "eventHandlingNeeded" : terminateSimulation == NULL ?
                      "terminateSimulation" : earlyReturn == NULL ? "earlyReturn" : "lastSuccessfulTime");
    }
    fmi3Status st = truthful(s, p_fmi3DoStep(s->inner, currentCommunicationPoint, communicationStepSize,
                                             noSetFMUStatePriorToCurrentPoint, eventHandlingNeeded,
                                             terminateSimulation, earlyReturn, lastSuccessfulTime));
    s->state = fmi_state_after(s->state, FMI_EV_DO_STEP, st);
    return settle3(s, st);
}

/* ---- Model Exchange only (the FMU is co-simulation only) ---------------------------------------------------- */

#define ME_ONLY(name, params, unused)                                                     \
    fmi3Status name params                                                                \
    {                                                                                     \
        unused;                                                                           \
        UNSUPPORTED(#name, "Model Exchange only: the FMU is co-simulation only");         \
    }
ME_ONLY(fmi3EnterContinuousTimeMode, (fmi3Instance instance), (void)0)
ME_ONLY(fmi3CompletedIntegratorStep, (fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                      fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation),
        ((void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation))
ME_ONLY(fmi3SetTime, (fmi3Instance instance, fmi3Float64 time), (void)time)
ME_ONLY(fmi3SetContinuousStates, (fmi3Instance instance, const fmi3Float64 x[], size_t n), ((void)x, (void)n))
ME_ONLY(fmi3GetContinuousStateDerivatives, (fmi3Instance instance, fmi3Float64 d[], size_t n), ((void)d, (void)n))
ME_ONLY(fmi3GetEventIndicators, (fmi3Instance instance, fmi3Float64 e[], size_t n), ((void)e, (void)n))
ME_ONLY(fmi3GetContinuousStates, (fmi3Instance instance, fmi3Float64 x[], size_t n), ((void)x, (void)n))
ME_ONLY(fmi3GetNominalsOfContinuousStates, (fmi3Instance instance, fmi3Float64 nominals[], size_t n),
        ((void)nominals, (void)n))
ME_ONLY(fmi3GetNumberOfEventIndicators, (fmi3Instance instance, size_t *n), (void)n)
ME_ONLY(fmi3GetNumberOfContinuousStates, (fmi3Instance instance, size_t *n), (void)n)
