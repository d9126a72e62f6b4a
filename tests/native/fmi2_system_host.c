/*
 * A minimal native FMI 2.0 co-simulation master in C99 (test helper): a Jacobi loop over several FMUs, the same
 * exchange as comanip's master in Jacobi mode and tests/native/hosts_common.fmpy_jacobi.  It builds for x86_64 and
 * aarch64 Linux (dlopen) and for x86_64 Windows (LoadLibrary), so that the native FMUs' binaries of each platform
 * run the paper scenario under the same loop (tests/test_native_hosts.py: aarch64 under qemu-aarch64, Windows under
 * wine64).
 *
 * Usage:  fmi2_system_host PLAN OUT
 *
 * PLAN, a text file of lines (whitespace-separated tokens, no spaces inside a token):
 *   step H                    the macro step h [s]; t_k = k h with an integer k
 *   steps N                   the number of macro steps
 *   fmu NAME BINARY RESOURCES GUID N_OUT VR_1 .. VR_N_OUT
 *                             one FMU: its instance name, the path of its binary, its resources folder as a
 *                             file:// URI, its GUID and the value references of the Real outputs recorded
 *   connect FROM OUT_INDEX TO VR
 *                             the input VR of FMU number TO (0-based, in PLAN order) gets output number OUT_INDEX
 *                             of FMU number FROM
 *
 * The loop: instantiate all, fmi2SetupExperiment(0), enter initialisation; every input gets its source's output;
 * exit initialisation; then per step k: every input gets its source's output from t_k, every FMU steps from t_k
 * over h, all outputs are read.  OUT (binary): per row t_0 .. t_N the time and every recorded output of every FMU
 * in PLAN order, as IEEE 754 doubles in the machine's byte order (little-endian on all three targets), so the
 * comparison of platforms is of bits, independent of any printf.
 *
 * Exit status: 0 success; 2 bad usage or files; 3 an FMU could not be loaded; 4 an fmi2 call failed (its name and
 * status on stderr).  FMU log messages go to stderr as "[status] instance: category: message".
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
typedef HMODULE library;
#define LIB_OPEN(path) LoadLibraryA(path)
#define LIB_SYMBOL(lib, name) ((void *)GetProcAddress((lib), (name)))
#define LIB_CLOSE(lib) FreeLibrary(lib)
#else
#include <dlfcn.h>
typedef void *library;
#define LIB_OPEN(path) dlopen((path), RTLD_NOW | RTLD_LOCAL)
#define LIB_SYMBOL(lib, name) dlsym((lib), (name))
#define LIB_CLOSE(lib) dlclose(lib)
#endif

#include "fmi2Functions.h"

#define MAX_FMUS 8
#define MAX_OUTPUTS 32
#define MAX_LINKS 64
#define TOKEN 4096

typedef struct {
    char name[64], binary[TOKEN], resources[TOKEN], guid[256];
    size_t n_out;
    fmi2ValueReference out_vr[MAX_OUTPUTS];
    fmi2Real out[MAX_OUTPUTS];
    library lib;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_initialization;
    fmi2ExitInitializationModeTYPE *exit_initialization;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
} unit;

typedef struct {
    size_t from, out_index, to;
    fmi2ValueReference vr;
} link;

typedef struct {
    double h;
    long steps;
    size_t n_units, n_links;
    unit units[MAX_FMUS];
    link links[MAX_LINKS];
} plan;

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    va_list args;
    (void)env;
    va_start(args, message);
    fprintf(stderr, "[%d] %s: %s: ", (int)status, instance ? instance : "?", category ? category : "");
    vfprintf(stderr, message ? message : "", args);
    fputc('\n', stderr);
    va_end(args);
}

static int read_plan(const char *path, plan *p)
{
    char key[32];
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        fprintf(stderr, "fmi2_system_host: cannot read %s\n", path);
        return 0;
    }
    memset(p, 0, sizeof *p);
    while (fscanf(f, "%31s", key) == 1) {
        if (strcmp(key, "step") == 0 && fscanf(f, "%lf", &p->h) == 1) {
            continue;
        }
        if (strcmp(key, "steps") == 0 && fscanf(f, "%ld", &p->steps) == 1) {
            continue;
        }
        if (strcmp(key, "fmu") == 0 && p->n_units < MAX_FMUS) {
            unit *u = &p->units[p->n_units];
            size_t j;
            if (fscanf(f, "%63s %4095s %4095s %255s %zu", u->name, u->binary, u->resources, u->guid, &u->n_out) != 5
                || u->n_out > MAX_OUTPUTS) {
                break;
            }
            for (j = 0; j < u->n_out && fscanf(f, "%u", &u->out_vr[j]) == 1; ++j) {
            }
            if (j != u->n_out) {
                break;
            }
            ++p->n_units;
            continue;
        }
        if (strcmp(key, "connect") == 0 && p->n_links < MAX_LINKS) {
            link *l = &p->links[p->n_links];
            if (fscanf(f, "%zu %zu %zu %u", &l->from, &l->out_index, &l->to, &l->vr) == 4 && l->from < p->n_units
                && l->to < p->n_units && l->out_index < p->units[l->from].n_out) {
                ++p->n_links;
                continue;
            }
        }
        fprintf(stderr, "fmi2_system_host: %s: cannot read the line starting with '%s'\n", path, key);
        fclose(f);
        return 0;
    }
    fclose(f);
    if (p->h <= 0 || p->steps < 0 || p->n_units == 0) {
        fprintf(stderr, "fmi2_system_host: %s: needs step > 0, steps >= 0 and at least one fmu\n", path);
        return 0;
    }
    return 1;
}

#define LOAD(field, name)                                                                              \
    u->field = (name##TYPE *)LIB_SYMBOL(u->lib, #name);                                                \
    if (u->field == NULL) {                                                                            \
        fprintf(stderr, "fmi2_system_host: %s lacks %s\n", u->binary, #name);                          \
        return 3;                                                                                      \
    }

static int load(unit *u)
{
    u->lib = LIB_OPEN(u->binary);
    if (u->lib == NULL) {
        fprintf(stderr, "fmi2_system_host: cannot load %s\n", u->binary);
        return 3;
    }
    LOAD(instantiate, fmi2Instantiate)
    LOAD(setup_experiment, fmi2SetupExperiment)
    LOAD(enter_initialization, fmi2EnterInitializationMode)
    LOAD(exit_initialization, fmi2ExitInitializationMode)
    LOAD(set_real, fmi2SetReal)
    LOAD(get_real, fmi2GetReal)
    LOAD(do_step, fmi2DoStep)
    LOAD(terminate, fmi2Terminate)
    LOAD(free_instance, fmi2FreeInstance)
    return 0;
}

#define CHECK(call, what, who)                                                                            \
    do {                                                                                                  \
        fmi2Status st_ = (call);                                                                          \
        if (st_ > fmi2Warning) {                                                                          \
            fprintf(stderr, "fmi2_system_host: %s of %s failed with status %d\n", (what), (who), (int)st_);  \
            return 4;                                                                                     \
        }                                                                                                 \
    } while (0)

/* every FMU's recorded outputs */
static int get_all(plan *p)
{
    size_t i;
    for (i = 0; i < p->n_units; ++i) {
        unit *u = &p->units[i];
        CHECK(u->get_real(u->c, u->out_vr, u->n_out, u->out), "fmi2GetReal", u->name);
    }
    return 0;
}

/* every connected input gets its source's output */
static int transfer(plan *p)
{
    size_t i;
    for (i = 0; i < p->n_links; ++i) {
        const link *l = &p->links[i];
        unit *to = &p->units[l->to];
        CHECK(to->set_real(to->c, &l->vr, 1, &p->units[l->from].out[l->out_index]), "fmi2SetReal", to->name);
    }
    return 0;
}

static int write_row(FILE *out, const plan *p, double t)
{
    size_t i;
    if (fwrite(&t, sizeof t, 1, out) != 1) {
        return 2;
    }
    for (i = 0; i < p->n_units; ++i) {
        if (fwrite(p->units[i].out, sizeof(fmi2Real), p->units[i].n_out, out) != p->units[i].n_out) {
            return 2;
        }
    }
    return 0;
}

static int run(plan *p, FILE *out)
{
    static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    size_t i;
    long k;
    int rc;
    for (i = 0; i < p->n_units; ++i) {
        unit *u = &p->units[i];
        if ((rc = load(u)) != 0) {
            return rc;
        }
        u->c = u->instantiate(u->name, fmi2CoSimulation, u->guid, u->resources, &callbacks, fmi2False, fmi2False);
        if (u->c == NULL) {
            fprintf(stderr, "fmi2_system_host: fmi2Instantiate of %s returned NULL\n", u->name);
            return 4;
        }
        CHECK(u->setup_experiment(u->c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment", u->name);
        CHECK(u->enter_initialization(u->c), "fmi2EnterInitializationMode", u->name);
    }
    if ((rc = get_all(p)) != 0 || (rc = transfer(p)) != 0) {
        return rc;
    }
    for (i = 0; i < p->n_units; ++i) {
        CHECK(p->units[i].exit_initialization(p->units[i].c), "fmi2ExitInitializationMode", p->units[i].name);
    }
    if ((rc = get_all(p)) != 0 || (rc = write_row(out, p, 0.0)) != 0) {
        return rc;
    }
    for (k = 0; k < p->steps; ++k) {
        const double t = (double)k * p->h;
        if ((rc = transfer(p)) != 0) {
            return rc;
        }
        for (i = 0; i < p->n_units; ++i) {
            CHECK(p->units[i].do_step(p->units[i].c, t, p->h, fmi2True), "fmi2DoStep", p->units[i].name);
        }
        if ((rc = get_all(p)) != 0 || (rc = write_row(out, p, (double)(k + 1) * p->h)) != 0) {
            return rc;
        }
    }
    for (i = 0; i < p->n_units; ++i) {
        CHECK(p->units[i].terminate(p->units[i].c), "fmi2Terminate", p->units[i].name);
        p->units[i].free_instance(p->units[i].c);
        LIB_CLOSE(p->units[i].lib);
    }
    fprintf(stderr, "fmi2_system_host: %ld steps\n", p->steps);
    return 0;
}

int main(int argc, char **argv)
{
    static plan p; /* ~60 kB: not on the stack */
    FILE *out;
    int rc;
    if (argc != 3) {
        fprintf(stderr, "usage: %s PLAN OUT\n", argv[0]);
        return 2;
    }
    if (!read_plan(argv[1], &p)) {
        return 2;
    }
    out = fopen(argv[2], "wb");
    if (out == NULL) {
        fprintf(stderr, "fmi2_system_host: cannot write %s\n", argv[2]);
        return 2;
    }
    rc = run(&p, out);
    if (fclose(out) != 0 && rc == 0) {
        fprintf(stderr, "fmi2_system_host: writing %s failed\n", argv[2]);
        rc = 2;
    }
    return rc;
}
