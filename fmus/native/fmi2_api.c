/*
 * The FMI 2.0 functions of comanip's shim: each loads pythonfmu's wrapper (once),
 * forwards the call to it and makes its status truthful; the hot calls take the
 * direct path where the slave offers one; after the exit handler every call is
 * refused without touching Python.  The parts: fmi2_shim.h.
 */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_shim.h"

/* ---- the wrapped library ------------------------------------------------ */

static void *inner_lib = NULL;

#define INNER_FUNCTIONS(X) \
    X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetDebugLogging) X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) \
    X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) \
    X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative) \
    X(fmi2SetRealInputDerivatives) X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep) \
    X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) \
    X(fmi2GetStringStatus)

#define DECLARE_POINTER(f) static f##TYPE *p_##f = NULL;
INNER_FUNCTIONS(DECLARE_POINTER)

/* ---- loading the wrapper ------------------------------------------------ */

static int ensure_inner(void)
{
    if (inner_lib != NULL) {
        return 1;
    }
    if (!ensure_python()) {
        return 0;
    }
    Dl_info info;
    if (!dladdr((void *)&ensure_inner, &info) || info.dli_fname == NULL) {
        snprintf(shim_load_error, sizeof shim_load_error, "cannot locate the FMU binary itself");
        return 0;
    }
    /* <dir>/<id>.so -> <dir>/<id>.pythonfmu.so */
    char path[4096];
    size_t n = strlen(info.dli_fname);
    if (n < 3 || n + 16 >= sizeof path) {
        snprintf(shim_load_error, sizeof shim_load_error, "unexpected FMU binary path %s", info.dli_fname);
        return 0;
    }
    memcpy(path, info.dli_fname, n - 3);
    strcpy(path + n - 3, ".pythonfmu.so");
    /* RTLD_NODELETE: the wrapper owns a Python thread state; never unmap it under a live interpreter. */
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
    if (lib == NULL) {
        snprintf(shim_load_error, sizeof shim_load_error, "cannot load %s: %s", path, dlerror());
        return 0;
    }
#define LOAD_POINTER(f)                                                                  \
    p_##f = (f##TYPE *)dlsym(lib, #f);                                                   \
    if (p_##f == NULL) {                                                                 \
        snprintf(shim_load_error, sizeof shim_load_error, "%s lacks %s", path, #f);                \
        return 0;                                                                        \
    }
    INNER_FUNCTIONS(LOAD_POINTER)
    release_python_state_at_exit_of(lib, info.dli_fname); /* before any fmi2Instantiate makes a PyState */
    inner_lib = lib;
    return 1;
}

#define SHIM(c) ((Shim *)(c))
/* A call through pythonfmu: refused after the exit handler, the direct path's arrays synchronised around it,
 * the status made truthful. */
#define CALL(c, expr)                  \
    do {                               \
        Shim *s_ = SHIM(c);            \
        if (s_ == NULL || shim_after_exit) { \
            return fmi2Error;          \
        }                              \
        s_->error_logged = 0;          \
        fast_before_slow(s_);          \
        fmi2Status st_ = (expr);       \
        fast_after_slow(s_);           \
        return truthful_status(s_, st_); \
    } while (0)

/* ---- the FMI 2.0 API ----------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    if (shim_after_exit) {
        return NULL;
    }
    if (!ensure_inner()) {
        if (functions && functions->logger) {
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "%s", shim_load_error);
        }
        return NULL;
    }
    if (functions == NULL) {
        return NULL;
    }
    Shim *s = (Shim *)calloc(1, sizeof(Shim));
    if (s == NULL) {
        return NULL;
    }
    s->user = *functions;
    s->mine = *functions;
    s->mine.logger = shim_logger;
    s->mine.componentEnvironment = s;
    s->name = strdup(instanceName ? instanceName : "");
    s->logging_on = loggingOn;
    s->inner = p_fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &s->mine, visible, fmi2True);
    if (s->inner == NULL) {
        free(s->name);
        free(s);
        return NULL;
    }
    fast_attach(s);
    return s;
}

void fmi2FreeInstance(fmi2Component c)
{
    Shim *s = SHIM(c);
    if (s == NULL || shim_after_exit) {
        return; /* after exit: the process is ending, nothing is released */
    }
    fast_detach(s);
    p_fmi2FreeInstance(s->inner);
    free(s->name);
    free(s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[])
{
    /* the wrapper keeps logging (errors must reach the shim); the shim filters */
    (void)n;
    (void)cats;
    if (c != NULL) {
        SHIM(c)->logging_on = on;
    }
    CALL(c, p_fmi2SetDebugLogging(s_->inner, fmi2True, 0, NULL));
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDef, fmi2Real stop)
{
    CALL(c, p_fmi2SetupExperiment(s_->inner, tolDef, tol, start, stopDef, stop));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { CALL(c, p_fmi2EnterInitializationMode(s_->inner)); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { CALL(c, p_fmi2ExitInitializationMode(s_->inner)); }
fmi2Status fmi2Terminate(fmi2Component c)
{
    if (c != NULL && shim_after_exit) {
        return fmi2OK; /* e.g. from a host's static destructor: nothing left to terminate */
    }
    CALL(c, p_fmi2Terminate(s_->inner));
}
fmi2Status fmi2Reset(fmi2Component c)
{
    /* pythonfmu's reset creates a new slave: the direct path follows it */
    Shim *s = SHIM(c);
    if (s == NULL || shim_after_exit) {
        return fmi2Error;
    }
    s->error_logged = 0;
    fast_detach(s);
    fmi2Status st = p_fmi2Reset(s->inner);
    fast_attach(s);
    return truthful_status(s, st);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    if (c != NULL && !shim_after_exit && fast_get_real(SHIM(c), vr, n, v)) {
        return fmi2OK;
    }
    CALL(c, p_fmi2GetReal(s_->inner, vr, n, v));
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
{
    CALL(c, p_fmi2GetInteger(s_->inner, vr, n, v));
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
{
    CALL(c, p_fmi2GetBoolean(s_->inner, vr, n, v));
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
{
    CALL(c, p_fmi2GetString(s_->inner, vr, n, v));
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{
    if (c != NULL && !shim_after_exit && fast_set_real(SHIM(c), vr, n, v)) {
        return fmi2OK;
    }
    CALL(c, p_fmi2SetReal(s_->inner, vr, n, v));
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[])
{
    CALL(c, p_fmi2SetInteger(s_->inner, vr, n, v));
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
{
    CALL(c, p_fmi2SetBoolean(s_->inner, vr, n, v));
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
{
    CALL(c, p_fmi2SetString(s_->inner, vr, n, v));
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) { CALL(c, p_fmi2GetFMUstate(s_->inner, state)); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) { CALL(c, p_fmi2SetFMUstate(s_->inner, state)); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) { CALL(c, p_fmi2FreeFMUstate(s_->inner, state)); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    CALL(c, p_fmi2SerializedFMUstateSize(s_->inner, state, size));
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    CALL(c, p_fmi2SerializeFMUstate(s_->inner, state, bytes, size));
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    CALL(c, p_fmi2DeSerializeFMUstate(s_->inner, bytes, size, state));
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                        fmi2Real dz[])
{
    CALL(c, p_fmi2GetDirectionalDerivative(s_->inner, u, nu, z, nz, dv, dz));
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[])
{
    CALL(c, p_fmi2SetRealInputDerivatives(s_->inner, vr, n, order, v));
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[])
{
    CALL(c, p_fmi2GetRealOutputDerivatives(s_->inner, vr, n, order, v));
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    if (c != NULL && !shim_after_exit && SHIM(c)->fast != NULL) {
        Shim *s = SHIM(c);
        s->error_logged = 0;
        return truthful_status(s, fast_do_step(s, t, h));
    }
    CALL(c, p_fmi2DoStep(s_->inner, t, h, noSetPrior));
}
fmi2Status fmi2CancelStep(fmi2Component c) { CALL(c, p_fmi2CancelStep(s_->inner)); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
{
    CALL(c, p_fmi2GetStatus(s_->inner, k, v));
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{
    CALL(c, p_fmi2GetRealStatus(s_->inner, k, v));
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
{
    CALL(c, p_fmi2GetIntegerStatus(s_->inner, k, v));
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
{
    CALL(c, p_fmi2GetBooleanStatus(s_->inner, k, v));
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v)
{
    CALL(c, p_fmi2GetStringStatus(s_->inner, k, v));
}
