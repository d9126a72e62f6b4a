/*
 * The FMI 2.0 functions of comanip's shim.  fmi2Instantiate loads pythonfmu's wrapper
 * (once), checks the resource location, the fmuType and the GUID, and gives the wrapper a
 * location it can use.  Every call on an instance then: returns at once, without touching
 * Python, once Python is gone (process_exit.c); is refused in a state where FMI 2.0 does
 * not allow it (state_machine.c); has its value references checked against the build's
 * table (fmi2_table.c); takes the direct path where the slave offers one (direct_path.c),
 * else goes through pythonfmu; and returns a truthful status (truthful_status.c).  The
 * parts: fmi2_shim.h.
 */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <dlfcn.h>
#include <pthread.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "fmi2_shim.h"

/* ---- the wrapped library ------------------------------------------------ */

static void *inner_lib = NULL;

/* (the calls the FMU declares it does not support, serialisation, derivatives, fmi2CancelStep, are refused
 * here and never forwarded) */
#define INNER_FUNCTIONS(X) \
    X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetDebugLogging) X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) \
    X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) X(fmi2DoStep) \
    X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) \
    X(fmi2GetStringStatus)

#define DECLARE_POINTER(f) static f##TYPE *p_##f = NULL;
INNER_FUNCTIONS(DECLARE_POINTER)

/* ---- loading the wrapper ------------------------------------------------ */

/* Load the wrapper and its functions (inner_lock held). */
static int load_inner(void)
{
    if (!ensure_python()) {
        return 0;
    }
    const char *self_path = NULL;
    void *lib = open_wrapper(".pythonfmu.so", &self_path);
    if (lib == NULL) {
        return 0;
    }
    INNER_FUNCTIONS(LOAD_WRAPPER_POINTER)
    release_python_state_at_exit_of(lib, self_path); /* before any fmi2Instantiate makes a PyState */
    inner_lib = lib;
    return 1;
}

static pthread_mutex_t inner_lock = PTHREAD_MUTEX_INITIALIZER;
static pthread_mutex_t instantiate_lock = PTHREAD_MUTEX_INITIALIZER; /* (fmi2Instantiate below) */

/* The wrapper loaded once, under inner_lock: two threads instantiating at once load it once, and neither
 * sees inner_lib set before every pointer is; a failure is tried again by the next call. */
static int ensure_inner(void)
{
    pthread_mutex_lock(&inner_lock);
    int ok = inner_lib != NULL || load_inner();
    pthread_mutex_unlock(&inner_lock);
    return ok;
}

#define SHIM(c) ((Shim *)(c))

/* Start of every call on an instance: no instance, Python gone (then `gone` is the answer, nothing
 * is logged), the state machine. */
#define ENTER(c, mask, fn, gone)            \
    Shim *s_ = SHIM(c);                     \
    if (s_ == NULL) {                       \
        return fmi2Error;                   \
    }                                       \
    if (python_gone()) {                    \
        return (gone);                      \
    }                                       \
    s_->error_logged = 0;                   \
    if (!allowed(s_, (mask), (fn))) {       \
        return fmi2Error;                   \
    }

/* The call through pythonfmu, the direct path's arrays synchronised around it, the status made truthful. */
#define FORWARD(expr)                                   \
    do {                                                \
        fast_before_slow(s_);                           \
        fmi2Status st_ = (expr);                        \
        fast_after_slow(s_);                            \
        return settle(s_, truthful_status(s_, st_));    \
    } while (0)

/* A call the FMU declares it does not support (its modelDescription): refused, nothing forwarded. */
#define UNSUPPORTED(c, fn, why)                                                                 \
    do {                                                                                        \
        ENTER(c, ST_ANY, fn, fmi2Error)                                                         \
        return shim_refuse(s_, FAULT_CALL, "%s is not supported (%s); nothing was done", fn, why); \
    } while (0)

/* ---- the FMI 2.0 API ----------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    if (python_released()) { /* (only the flag: a native host's Python is not initialised before the first) */
        return NULL;
    }
    if (!ensure_inner()) {
        host_refuse(functions, instanceName, FAULT_FAILED, "%s", shim_load_error);
        return NULL;
    }
    if (functions == NULL) {
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        host_refuse(functions, instanceName, FAULT_CALL, "fmi2Instantiate: this FMU is for co-simulation only "
                    "(fmuType fmi2CoSimulation); it has no model exchange interface");
        return NULL;
    }
    char location[4200], dir[4096], why[8400];
    if (!location_for_wrapper(fmuResourceLocation, location, sizeof location, dir, sizeof dir, why, sizeof why)) {
        host_refuse(functions, instanceName, FAULT_CALL, "%s", why);
        return NULL;
    }
    Table *table = load_table(dir);
    const char *guid = table_guid(table);
    if (guid[0] != '\0' && (fmuGUID == NULL || strcasecmp(fmuGUID, guid) != 0)) {
        host_refuse(functions, instanceName, FAULT_CALL, "fmi2Instantiate: fmuGUID %s is not this FMU's GUID %s: the "
                    "modelDescription.xml the host read belongs to another build of the FMU",
                    fmuGUID ? fmuGUID : "(NULL)", guid);
        free_table(table);
        return NULL;
    }
    Shim *s = (Shim *)calloc(1, sizeof(Shim));
    if (s == NULL) {
        free_table(table);
        return NULL;
    }
    s->user = *functions;
    s->mine = *functions;
    s->mine.logger = shim_logger;
    s->mine.componentEnvironment = s;
    s->name = strdup(instanceName ? instanceName : "");
    if (s->name == NULL) { /* out of memory: nothing made */
        host_refuse(functions, instanceName, FAULT_FAILED, "fmi2Instantiate: out of memory");
        free_table(table);
        free(s);
        return NULL;
    }
    s->logging_on = loggingOn;
    s->table = table;
    s->state = ST_INSTANTIATED;
    if (fmuResourceLocation == NULL || strcmp(location, fmuResourceLocation) != 0) {
        shim_logger(s, s->name, fmi2OK, "logAll", "fmuResourceLocation %s: pythonfmu gets %s",
                    fmuResourceLocation ? fmuResourceLocation : "(NULL)", location);
    }
    /* One instantiation at a time: pythonfmu's fmi2Instantiate (findClass imports the slave script, which takes
     * its module out of sys.modules again) fails with "findClass 'comanip_plant'" when threads run it at once. */
    pthread_mutex_lock(&instantiate_lock);
    s->inner = p_fmi2Instantiate(instanceName, fmuType, fmuGUID, location, &s->mine, visible, fmi2True);
    if (s->inner != NULL) {
        fast_attach(s); /* (the slave pythonfmu just made in this thread) */
    }
    pthread_mutex_unlock(&instantiate_lock);
    if (s->inner == NULL) {
        free_table(s->table);
        free(s->name);
        free(s);
        return NULL;
    }
    return s;
}

void fmi2FreeInstance(fmi2Component c)
{
    Shim *s = SHIM(c);
    if (s == NULL) {
        return;
    }
    if (python_gone()) { /* the process is ending: the wrapper's objects and the direct path's went with Python */
        free_table(s->table);
        free(s->name);
        free(s); /* only the shim's own memory (s->fast holds Python objects: left alone) */
        return;
    }
    fast_detach(s);
    if (s->state != ST_FATAL) { /* after fmi2Fatal pythonfmu has released the instance's objects already */
        p_fmi2FreeInstance(s->inner);
    }
    free_table(s->table);
    free(s->name);
    free(s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[])
{
    /* the wrapper keeps logging (errors must reach the shim); the shim filters */
    (void)n;
    (void)cats;
    ENTER(c, ST_ANY, "fmi2SetDebugLogging", fmi2OK)
    s_->logging_on = on;
    FORWARD(p_fmi2SetDebugLogging(s_->inner, fmi2True, 0, NULL));
}

/* "0.0001", "1e+308", "nan", "0.0": x as Python's repr writes it (the slave's messages use repr) */
static const char *repr(double x, char *buf, size_t size)
{
    for (int digits = 1; digits <= 17; ++digits) {
        snprintf(buf, size, "%.*g", digits, x);
        if (!isfinite(x) || strtod(buf, NULL) == x) {
            break;
        }
    }
    if (isfinite(x) && strpbrk(buf, ".e") == NULL && strlen(buf) + 2 < size) {
        strcat(buf, ".0");
    }
    return buf;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDef, fmi2Real stop)
{
    ENTER(c, ST_INSTANTIATED, "fmi2SetupExperiment", fmi2Error)
    /* FMI 2.0 (4.2.2): time starts at startTime; a defined stopTime is not before it */
    if (!isfinite(start) || (stopDef && !(isfinite(stop) && stop >= start))) {
        char a[32], b[32];
        return shim_refuse(s_, FAULT_CALL, "fmi2SetupExperiment: startTime = %s s, stopTime = %s s: startTime must "
                           "be finite and a defined stopTime finite and >= startTime; nothing was set",
                           repr(start, a, sizeof a), stopDef ? repr(stop, b, sizeof b) : "(undefined)");
    }
    FORWARD(p_fmi2SetupExperiment(s_->inner, tolDef, tol, start, stopDef, stop));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ENTER(c, ST_INSTANTIATED, "fmi2EnterInitializationMode", fmi2Error)
    fast_before_slow(s_);
    fmi2Status st = truthful_status(s_, p_fmi2EnterInitializationMode(s_->inner));
    fast_after_slow(s_);
    if (st <= fmi2Warning) {
        s_->state = ST_INIT;
    }
    return settle(s_, st);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    ENTER(c, ST_INIT, "fmi2ExitInitializationMode", fmi2Error)
    fast_before_slow(s_);
    fmi2Status st = truthful_status(s_, p_fmi2ExitInitializationMode(s_->inner));
    fast_after_slow(s_);
    s_->state = ST_STEP_COMPLETE; /* after fmi2Error too: the slave then refuses every step, naming why */
    return settle(s_, st);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    /* once Python is gone (e.g. from a host's static destructor): nothing left to terminate */
    ENTER(c, MASK_TERMINATE, "fmi2Terminate", fmi2OK)
    fast_before_slow(s_);
    fmi2Status st = truthful_status(s_, p_fmi2Terminate(s_->inner));
    fast_after_slow(s_);
    s_->state = ST_TERMINATED;
    return settle(s_, st);
}

fmi2Status fmi2Reset(fmi2Component c)
{
    /* pythonfmu's reset creates a new slave: the direct path follows it */
    ENTER(c, ST_ANY, "fmi2Reset", fmi2Error)
    fast_detach(s_);
    fmi2Status st = truthful_status(s_, p_fmi2Reset(s_->inner));
    fast_attach(s_);
    if (st <= fmi2Warning) {
        s_->state = ST_INSTANTIATED;
    }
    return settle(s_, st);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    ENTER(c, MASK_GET, "fmi2GetReal", fmi2Error)
    if (fast_get_real(s_, vr, n, v)) {
        return truthful_status(s_, fmi2OK);
    }
    if (!known_refs(s_, T_REAL, vr, n, v, "fmi2GetReal", "read")) {
        return fmi2Error;
    }
    FORWARD(p_fmi2GetReal(s_->inner, vr, n, v));
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
{
    ENTER(c, MASK_GET, "fmi2GetInteger", fmi2Error)
    if (!known_refs(s_, T_INTEGER, vr, n, v, "fmi2GetInteger", "read")) {
        return fmi2Error;
    }
    FORWARD(p_fmi2GetInteger(s_->inner, vr, n, v));
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
{
    ENTER(c, MASK_GET, "fmi2GetBoolean", fmi2Error)
    if (!known_refs(s_, T_BOOLEAN, vr, n, v, "fmi2GetBoolean", "read")) {
        return fmi2Error;
    }
    FORWARD(p_fmi2GetBoolean(s_->inner, vr, n, v));
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
{
    ENTER(c, MASK_GET, "fmi2GetString", fmi2Error)
    if (!known_refs(s_, T_STRING, vr, n, v, "fmi2GetString", "read")) {
        return fmi2Error;
    }
    FORWARD(p_fmi2GetString(s_->inner, vr, n, v));
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{
    ENTER(c, MASK_SET, "fmi2SetReal", fmi2Error)
    if (fast_set_real(s_, vr, n, v)) {
        return fmi2OK;
    }
    if (!known_refs(s_, T_REAL, vr, n, v, "fmi2SetReal", "set")) {
        return fmi2Error;
    }
    FORWARD(p_fmi2SetReal(s_->inner, vr, n, v));
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[])
{
    ENTER(c, MASK_SET, "fmi2SetInteger", fmi2Error)
    if (!known_refs(s_, T_INTEGER, vr, n, v, "fmi2SetInteger", "set")) {
        return fmi2Error;
    }
    FORWARD(p_fmi2SetInteger(s_->inner, vr, n, v));
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
{
    ENTER(c, MASK_SET, "fmi2SetBoolean", fmi2Error)
    if (!known_refs(s_, T_BOOLEAN, vr, n, v, "fmi2SetBoolean", "set")) {
        return fmi2Error;
    }
    FORWARD(p_fmi2SetBoolean(s_->inner, vr, n, v));
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
{
    ENTER(c, MASK_SET, "fmi2SetString", fmi2Error)
    if (!known_refs(s_, T_STRING, vr, n, v, "fmi2SetString", "set")) {
        return fmi2Error;
    }
    for (size_t i = 0; i < n; ++i) {
        if (v[i] == NULL) { /* pythonfmu would pass None: a TypeError in the slave, fmi2Fatal */
            return shim_refuse(s_, FAULT_CALL, "fmi2SetString: value[%zu] is NULL (valueReference %u); nothing was set",
                               i, (unsigned)vr[i]);
        }
    }
    FORWARD(p_fmi2SetString(s_->inner, vr, n, v));
}

/* An FMUstate as the host holds it: pythonfmu's, and the state-machine state it was taken in. */
typedef struct {
    fmi2FMUstate inner;
    int state;
} SavedState;

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    ENTER(c, ST_ANY, "fmi2GetFMUstate", fmi2Error)
    if (state == NULL) {
        return shim_refuse(s_, FAULT_CALL, "fmi2GetFMUstate: FMUstate is NULL; nothing was done");
    }
    SavedState *saved = (SavedState *)*state;
    fmi2FMUstate inner = NULL;
    fast_before_slow(s_);
    fmi2Status st = truthful_status(s_, p_fmi2GetFMUstate(s_->inner, &inner));
    fast_after_slow(s_);
    if (st > fmi2Warning) {
        return settle(s_, st);
    }
    if (saved == NULL) { /* a new one; else (FMI 2.0) the host's FMUstate is overwritten */
        saved = (SavedState *)calloc(1, sizeof *saved);
        if (saved == NULL) {
            p_fmi2FreeFMUstate(s_->inner, &inner);
            return shim_refuse(s_, FAULT_FAILED, "fmi2GetFMUstate: out of memory");
        }
    } else if (saved->inner != NULL) {
        p_fmi2FreeFMUstate(s_->inner, &saved->inner);
    }
    saved->inner = inner;
    saved->state = s_->state;
    *state = saved;
    return st;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    ENTER(c, ST_ANY, "fmi2SetFMUstate", fmi2Error)
    SavedState *saved = (SavedState *)state;
    if (saved == NULL) {
        return shim_refuse(s_, FAULT_CALL, "fmi2SetFMUstate: FMUstate is NULL; nothing was done");
    }
    fast_before_slow(s_);
    fmi2Status st = truthful_status(s_, p_fmi2SetFMUstate(s_->inner, saved->inner));
    fast_after_slow(s_);
    if (st <= fmi2Warning) {
        s_->state = saved->state;
    }
    return settle(s_, st);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    ENTER(c, ST_ANY, "fmi2FreeFMUstate", fmi2Error)
    if (state == NULL || *state == NULL) {
        return fmi2OK;
    }
    SavedState *saved = (SavedState *)*state;
    fmi2Status st = truthful_status(s_, p_fmi2FreeFMUstate(s_->inner, &saved->inner));
    free(saved);
    *state = NULL;
    return settle(s_, st);
}

#define NO_SERIALISATION "the FMU declares canSerializeFMUstate=\"false\""
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)state, (void)size;
    UNSUPPORTED(c, "fmi2SerializedFMUstateSize", NO_SERIALISATION);
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    (void)state, (void)bytes, (void)size;
    UNSUPPORTED(c, "fmi2SerializeFMUstate", NO_SERIALISATION);
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    (void)bytes, (void)size, (void)state;
    UNSUPPORTED(c, "fmi2DeSerializeFMUstate", NO_SERIALISATION);
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                        fmi2Real dz[])
{
    (void)u, (void)nu, (void)z, (void)nz, (void)dv, (void)dz;
    UNSUPPORTED(c, "fmi2GetDirectionalDerivative", "the FMU does not declare providesDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[])
{
    (void)vr, (void)n, (void)order, (void)v;
    UNSUPPORTED(c, "fmi2SetRealInputDerivatives", "the FMU declares canInterpolateInputs=\"false\"");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[])
{
    (void)vr, (void)n, (void)order, (void)v;
    UNSUPPORTED(c, "fmi2GetRealOutputDerivatives", "the FMU declares no maxOutputDerivativeOrder");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    ENTER(c, ST_STEP_COMPLETE, "fmi2DoStep", fmi2Error)
    fmi2Status st;
    if (s_->fast != NULL) {
        st = truthful_status(s_, fast_do_step(s_, t, h));
    } else {
        fast_before_slow(s_);
        st = truthful_status(s_, p_fmi2DoStep(s_->inner, t, h, noSetPrior));
        fast_after_slow(s_);
    }
    /* fmi2Error: the slave's own failed state (state_machine.c); a refused step changed nothing */
    s_->state = st == fmi2Discard ? ST_STEP_FAILED : ST_STEP_COMPLETE;
    return settle(s_, st);
}
fmi2Status fmi2CancelStep(fmi2Component c)
{
    ENTER(c, 0, "fmi2CancelStep", fmi2Error) /* never a step in progress: always refused */
    return fmi2Error;
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
{
    ENTER(c, MASK_STATUS, "fmi2GetStatus", fmi2Error)
    FORWARD(p_fmi2GetStatus(s_->inner, k, v));
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{
    ENTER(c, MASK_STATUS, "fmi2GetRealStatus", fmi2Error)
    FORWARD(p_fmi2GetRealStatus(s_->inner, k, v));
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
{
    ENTER(c, MASK_STATUS, "fmi2GetIntegerStatus", fmi2Error)
    FORWARD(p_fmi2GetIntegerStatus(s_->inner, k, v));
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
{
    ENTER(c, MASK_STATUS, "fmi2GetBooleanStatus", fmi2Error)
    FORWARD(p_fmi2GetBooleanStatus(s_->inner, k, v));
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v)
{
    ENTER(c, MASK_STATUS, "fmi2GetStringStatus", fmi2Error)
    FORWARD(p_fmi2GetStringStatus(s_->inner, k, v));
}
