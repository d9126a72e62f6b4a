/*
 * The native controller FMU's fmi2DoStep alone, timed call by call (benchmarks/native_speed.py builds and runs
 * this; not a test).  Usage: dostep_timing <unzipped FMU folder> <steps> <cpu or -1>
 * Loads binaries/linux64/ComanipController.so, instantiates, initialises with the defaults, then per macro step
 * sets the four inputs (the paper's initial pose with a small sine wobble, so the estimator works) and times
 * fmi2DoStep with CLOCK_MONOTONIC.  Prints p50, p99, p99.9 and max in nanoseconds.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    if (status >= fmi2Error) {
        fprintf(stderr, "%s [%s]: %s\n", name, category, message);
    }
}

static int by_value(const void *a, const void *b)
{
    long long x = *(const long long *)a, y = *(const long long *)b;
    return (x > y) - (x < y);
}

#define LOAD(f) f##TYPE *f = (f##TYPE *)dlsym(lib, #f); if (f == NULL) { fprintf(stderr, "no %s\n", #f); return 1; }

int main(int argc, char **argv)
{
    if (argc != 4) {
        fprintf(stderr, "usage: %s FMU_FOLDER STEPS CPU\n", argv[0]);
        return 2;
    }
    const char *folder = argv[1];
    long steps = atol(argv[2]);
    int cpu = atoi(argv[3]);
    if (cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET(cpu, &set);
        if (sched_setaffinity(0, sizeof set, &set) != 0) {
            perror("sched_setaffinity");
        }
    }
    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/ComanipController.so", folder);
    snprintf(uri, sizeof uri, "file://%s/resources", folder);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "%s\n", dlerror());
        return 1;
    }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2DoStep) LOAD(fmi2FreeInstance)
    LOAD(fmi2GetReal)
    const char *guid = getenv("GUID");
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("timing", fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False);
    if (c == NULL) {
        fprintf(stderr, "instantiate failed\n");
        return 1;
    }
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    fmi2EnterInitializationMode(c);
    fmi2ExitInitializationMode(c);
    const fmi2ValueReference in_vr[4] = {(fmi2ValueReference)atoi(getenv("VR_Q1")),
                                         (fmi2ValueReference)atoi(getenv("VR_Q2")),
                                         (fmi2ValueReference)atoi(getenv("VR_DQ1")),
                                         (fmi2ValueReference)atoi(getenv("VR_DQ2"))};
    long long *ns = malloc(sizeof(long long) * (size_t)steps);
    const double h = 1e-4, pi = 3.14159265358979323846;
    for (long k = 0; k < steps; ++k) {
        double t = k * h, w = 2.0 * pi * 2.0;
        fmi2Real in[4] = {pi / 6.0 + 1e-3 * sin(w * t), 2.0 * pi / 3.0 - 1e-3 * sin(w * t), 1e-3 * w * cos(w * t),
                          -1e-3 * w * cos(w * t)};
        fmi2SetReal(c, in_vr, 4, in);
        struct timespec a, b;
        clock_gettime(CLOCK_MONOTONIC, &a);
        fmi2Status st = fmi2DoStep(c, t, h, fmi2True);
        clock_gettime(CLOCK_MONOTONIC, &b);
        if (st != fmi2OK) {
            fprintf(stderr, "fmi2DoStep at step %ld: status %d\n", k, (int)st);
            return 1;
        }
        ns[k] = (b.tv_sec - a.tv_sec) * 1000000000LL + (b.tv_nsec - a.tv_nsec);
    }
    qsort(ns, (size_t)steps, sizeof ns[0], by_value);
    printf("steps %ld p50 %lld p99 %lld p99.9 %lld max %lld\n", steps, ns[steps / 2], ns[(long)(steps * 0.99)],
           ns[(long)(steps * 0.999)], ns[steps - 1]);
    fmi2FreeInstance(c);
    free(ns);
    return 0;
}
