/*
 * A native host whose teardown runs after the FMU's exit handler, like OMSimulator's (a C++ static
 * destructor, registered before the FMU was loaded, terminates the model at exit()).
 *
 *   late_call_host BINARY UNZIPDIR GUID
 *
 * main() instantiates the FMU, initialises it, takes one step of 1e-4 s and returns without
 * fmi2Terminate/fmi2FreeInstance.  The teardown (atexit, registered first, so it runs last) then
 * makes every FMI call once and prints one line per call, "late <function> <status>" (-1: a
 * function without status, "NULL"/"instance" for fmi2Instantiate), then "late done".  The shim
 * must answer each without touching Python (tests/test_fmu_robustness.py).  Messages the
 * FMU logs in the teardown are counted ("late log messages N"): the host's logger may be gone.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void *lib;
static fmi2Component comp;
static char uri[4200];
static const char *guid;
static int late, late_messages;

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env, (void)instance, (void)status, (void)category, (void)message;
    if (late) {
        ++late_messages;
    }
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

#define FN(name) ((name##TYPE *)dlsym(lib, #name))
#define CALL(name, ...) printf("late %s %d\n", #name, (int)FN(name)(__VA_ARGS__))

static void late_teardown(void)
{
    late = 1;
    fmi2ValueReference vr = 0;
    fmi2Real real = 0;
    fmi2Integer integer = 0;
    fmi2Boolean boolean = 0;
    fmi2String string = NULL;
    fmi2FMUstate state = NULL;
    fmi2Status status = fmi2OK;
    size_t size = 0;
    fmi2Byte bytes[8];
    CALL(fmi2SetDebugLogging, comp, fmi2True, 0, NULL);
    CALL(fmi2SetupExperiment, comp, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    CALL(fmi2EnterInitializationMode, comp);
    CALL(fmi2ExitInitializationMode, comp);
    CALL(fmi2DoStep, comp, 1e-4, 1e-4, fmi2True);
    CALL(fmi2CancelStep, comp);
    CALL(fmi2GetReal, comp, &vr, 1, &real);
    CALL(fmi2GetInteger, comp, &vr, 1, &integer);
    CALL(fmi2GetBoolean, comp, &vr, 1, &boolean);
    CALL(fmi2GetString, comp, &vr, 1, &string);
    CALL(fmi2SetReal, comp, &vr, 1, &real);
    CALL(fmi2SetInteger, comp, &vr, 1, &integer);
    CALL(fmi2SetBoolean, comp, &vr, 1, &boolean);
    CALL(fmi2SetString, comp, &vr, 1, &string);
    CALL(fmi2GetFMUstate, comp, &state);
    CALL(fmi2SetFMUstate, comp, state);
    CALL(fmi2FreeFMUstate, comp, &state);
    CALL(fmi2SerializedFMUstateSize, comp, state, &size);
    CALL(fmi2SerializeFMUstate, comp, state, bytes, sizeof bytes);
    CALL(fmi2DeSerializeFMUstate, comp, bytes, sizeof bytes, &state);
    CALL(fmi2GetDirectionalDerivative, comp, &vr, 1, &vr, 1, &real, &real);
    CALL(fmi2SetRealInputDerivatives, comp, &vr, 1, &integer, &real);
    CALL(fmi2GetRealOutputDerivatives, comp, &vr, 1, &integer, &real);
    CALL(fmi2GetStatus, comp, fmi2DoStepStatus, &status);
    CALL(fmi2GetRealStatus, comp, fmi2LastSuccessfulTime, &real);
    CALL(fmi2GetIntegerStatus, comp, fmi2DoStepStatus, &integer);
    CALL(fmi2GetBooleanStatus, comp, fmi2Terminated, &boolean);
    CALL(fmi2GetStringStatus, comp, fmi2PendingStatus, &string);
    CALL(fmi2Reset, comp);
    CALL(fmi2Terminate, comp);
    fmi2Component other = FN(fmi2Instantiate)("late2", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2False);
    printf("late fmi2Instantiate %s\n", other == NULL ? "NULL" : "instance");
    FN(fmi2FreeInstance)(comp);
    printf("late fmi2FreeInstance -1\n");
    printf("late log messages %d\nlate done\n", late_messages);
    fflush(stdout);
}

int main(int argc, char **argv)
{
    if (argc != 4) {
        fprintf(stderr, "usage: %s BINARY UNZIPDIR GUID\n", argv[0]);
        return 2;
    }
    guid = argv[3];
    atexit(late_teardown); /* before the FMU is loaded: runs after the shim's exit handler */
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "%s\n", dlerror());
        return 3;
    }
    snprintf(uri, sizeof uri, "file://%s/resources", argv[2]);
    comp = FN(fmi2Instantiate)("late", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2False);
    if (comp == NULL) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 4;
    }
    int st = FN(fmi2SetupExperiment)(comp, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    st |= FN(fmi2EnterInitializationMode)(comp);
    st |= FN(fmi2ExitInitializationMode)(comp);
    st |= FN(fmi2DoStep)(comp, 0.0, 1e-4, fmi2True);
    printf("main %s\n", st == fmi2OK ? "ok" : "failed");
    fflush(stdout);
    return 0; /* no fmi2Terminate, no fmi2FreeInstance: the teardown does them */
}
