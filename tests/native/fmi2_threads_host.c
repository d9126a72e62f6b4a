/*
 * A native FMI 2.0 host (test helper, no Python of its own) whose first calls into an FMU come from several
 * threads at once, as a parallel co-simulation tool's do.
 *
 *   fmi2_threads_host BINARY UNZIPDIR GUID STEP OUT_VR THREADS
 *
 * THREADS threads wait at a barrier, then each instantiates the FMU at the same moment (the shim's first
 * fmi2Instantiate: libpython loaded and initialised, the wrapper loaded, the Python C API table filled, all
 * lazily), initialises it, steps it N times and reads OUT_VR.  Every thread must get the same number.
 *
 * Exit status: 0 on success ("fmi2_threads_host: ok" on stderr); 2 bad usage; 3 the FMU could not be loaded;
 * 4 an fmi2 call failed; 5 the threads disagree.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define N 50
#define MAX_THREADS 16

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    if (status == fmi2OK) {
        return;
    }
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%d] %s: %s: ", (int)status, instance ? instance : "?", category ? category : "");
    vfprintf(stderr, message ? message : "", args);
    fputc('\n', stderr);
    va_end(args);
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2DoStepTYPE *step;
    fmi2GetRealTYPE *get;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
    const char *resources, *guid;
    double h;
    fmi2ValueReference vr;
    pthread_barrier_t barrier;
} Fmu;

typedef struct {
    Fmu *fmu;
    int index, status;
    double y;
} Job;

static void *run(void *arg)
{
    Job *job = (Job *)arg;
    Fmu *f = job->fmu;
    char name[32];
    snprintf(name, sizeof name, "thread%d", job->index);
    pthread_barrier_wait(&f->barrier); /* every thread's fmi2Instantiate at once */
    fmi2Component c = f->instantiate(name, fmi2CoSimulation, f->guid, f->resources, &callbacks, fmi2False, fmi2False);
    if (c == NULL || f->setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning || f->enter(c) > fmi2Warning ||
        f->exit_init(c) > fmi2Warning) {
        fprintf(stderr, "fmi2_threads_host: starting %s failed\n", name);
        job->status = 4;
        return NULL;
    }
    for (long k = 0; k < N; ++k) {
        if (f->step(c, (double)k * f->h, f->h, fmi2True) > fmi2Warning) {
            fprintf(stderr, "fmi2_threads_host: %s: fmi2DoStep at step %ld failed\n", name, k);
            job->status = 4;
            return NULL;
        }
    }
    job->status = f->get(c, &f->vr, 1, &job->y) <= fmi2Warning ? 0 : 4;
    f->terminate(c);
    f->free_instance(c);
    return NULL;
}

int main(int argc, char **argv)
{
    if (argc != 7) {
        fprintf(stderr, "usage: %s BINARY UNZIPDIR GUID STEP OUT_VR THREADS\n", argv[0]);
        return 2;
    }
    int threads = atoi(argv[6]);
    if (threads < 1 || threads > MAX_THREADS) {
        fprintf(stderr, "fmi2_threads_host: THREADS in [1, %d]\n", MAX_THREADS);
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "fmi2_threads_host: cannot load %s: %s\n", argv[1], dlerror());
        return 3;
    }
    Fmu f;
    memset(&f, 0, sizeof f);
#define SYM(field, name)                                                         \
    f.field = (name##TYPE *)dlsym(lib, #name);                                   \
    if (f.field == NULL) {                                                       \
        fprintf(stderr, "fmi2_threads_host: %s lacks %s\n", argv[1], #name);     \
        return 3;                                                                \
    }
    SYM(instantiate, fmi2Instantiate)
    SYM(setup, fmi2SetupExperiment)
    SYM(enter, fmi2EnterInitializationMode)
    SYM(exit_init, fmi2ExitInitializationMode)
    SYM(step, fmi2DoStep)
    SYM(get, fmi2GetReal)
    SYM(terminate, fmi2Terminate)
    SYM(free_instance, fmi2FreeInstance)
    char resources[8192];
    snprintf(resources, sizeof resources, "file://%s/resources", argv[2]);
    f.resources = resources;
    f.guid = argv[3];
    f.h = strtod(argv[4], NULL);
    f.vr = (fmi2ValueReference)strtoul(argv[5], NULL, 10);
    pthread_barrier_init(&f.barrier, NULL, (unsigned)threads);
    pthread_t ids[MAX_THREADS];
    Job jobs[MAX_THREADS];
    for (int i = 0; i < threads; ++i) {
        jobs[i] = (Job){&f, i, -1, 0.0};
        pthread_create(&ids[i], NULL, run, &jobs[i]);
    }
    int status = 0;
    for (int i = 0; i < threads; ++i) {
        pthread_join(ids[i], NULL);
        if (jobs[i].status != 0) {
            status = jobs[i].status;
        } else if (jobs[i].y != jobs[0].y && status == 0) {
            fprintf(stderr, "fmi2_threads_host: thread %d got %.17g, thread 0 %.17g\n", i, jobs[i].y, jobs[0].y);
            status = 5;
        }
    }
    pthread_barrier_destroy(&f.barrier);
    if (status == 0) {
        fprintf(stderr, "fmi2_threads_host: ok (%d threads, output %.17g after %d steps)\n", threads, jobs[0].y, N);
    }
    return status;
}
