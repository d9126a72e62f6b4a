/*
 * A minimal native FMI 2.0 co-simulation host (test helper, no Python of its own).
 *
 * It does what a C/C++ tool (OpenModelica's OMSimulator, Simulink's FMU block,
 * Dymola, libcosim) does with a co-simulation FMU: dlopen the FMU's binary
 * (RTLD_LOCAL), fmi2Instantiate with a logger, set up, set parameters during
 * initialisation, then for every row of an input CSV: fmi2SetReal the inputs,
 * fmi2DoStep(k h, h), fmi2GetReal the outputs, and write them to an output CSV.
 *
 * Usage:
 *   fmi2_host BINARY UNZIPDIR GUID STEP IN_VRS OUT_VRS IN_CSV OUT_CSV [VR=VALUE ...]
 *     BINARY    the FMU's binaries/linux64/<id>.so
 *     UNZIPDIR  the extracted FMU (its resources/ is passed as fmuResourceLocation)
 *     STEP      the communication step h [s]; time is k h with an integer k
 *     IN_VRS    comma-separated value references of the Real inputs (the CSV's columns, in order)
 *     OUT_VRS   comma-separated value references of the Real outputs to record
 *     IN_CSV    one header line, then one row of input values per step
 *     OUT_CSV   written: header "time,<vr>..." and one row per step, the outputs after
 *               the step from t_k (time column t_k), values printed with %.17g
 *     VR=VALUE  Real parameters set between enter and exit initialisation mode
 *
 * Exit status: 0 on success; 2 bad usage/files; 3 the FMU could not be loaded;
 * 4 an fmi2 call failed (its name and status go to stderr).  FMU log messages go
 * to stderr as "[status] instance: category: message".
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_VARS 64
#define LINE 65536

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%d] %s: %s: ", (int)status, instance ? instance : "?", category ? category : "");
    vfprintf(stderr, message ? message : "", args);
    fputc('\n', stderr);
    va_end(args);
}

static size_t parse_vrs(const char *text, fmi2ValueReference *vrs)
{
    size_t n = 0;
    char *copy = strdup(text);
    for (char *tok = strtok(copy, ","); tok != NULL && n < MAX_VARS; tok = strtok(NULL, ",")) {
        vrs[n++] = (fmi2ValueReference)strtoul(tok, NULL, 10);
    }
    free(copy);
    return n;
}

#define LOAD(name)                                                                 \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);                            \
    if (name == NULL) {                                                            \
        fprintf(stderr, "fmi2_host: %s lacks %s: %s\n", argv[1], #name, dlerror()); \
        return 3;                                                                  \
    }

#define CHECK(call, what)                                                          \
    do {                                                                           \
        fmi2Status st_ = (call);                                                   \
        if (st_ > fmi2Warning) {                                                   \
            fprintf(stderr, "fmi2_host: %s failed with status %d\n", what, (int)st_); \
            return 4;                                                              \
        }                                                                          \
    } while (0)

int main(int argc, char **argv)
{
    if (argc < 9) {
        fprintf(stderr, "usage: %s BINARY UNZIPDIR GUID STEP IN_VRS OUT_VRS IN_CSV OUT_CSV [VR=VALUE ...]\n",
                argv[0]);
        return 2;
    }
    const double h = strtod(argv[4], NULL);
    fmi2ValueReference in_vr[MAX_VARS], out_vr[MAX_VARS];
    size_t n_in = parse_vrs(argv[5], in_vr), n_out = parse_vrs(argv[6], out_vr);
    FILE *in = fopen(argv[7], "r");
    if (in == NULL || h <= 0 || n_in == 0 || n_out == 0) {
        fprintf(stderr, "fmi2_host: bad arguments (step %s, %zu inputs, %zu outputs, input file %s)\n", argv[4],
                n_in, n_out, argv[7]);
        return 2;
    }

    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "fmi2_host: cannot load %s: %s\n", argv[1], dlerror());
        return 3;
    }
    LOAD(fmi2Instantiate)
    LOAD(fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode)
    LOAD(fmi2SetReal)
    LOAD(fmi2GetReal)
    LOAD(fmi2DoStep)
    LOAD(fmi2Terminate)
    LOAD(fmi2FreeInstance)

    char resources[8192];
    snprintf(resources, sizeof resources, "file://%s/resources", argv[2]);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("native", fmi2CoSimulation, argv[3], resources, &cb, fmi2False, fmi2False);
    if (c == NULL) {
        fprintf(stderr, "fmi2_host: fmi2Instantiate returned NULL\n");
        return 4;
    }
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
    CHECK(fmi2EnterInitializationMode(c), "fmi2EnterInitializationMode");
    for (int i = 9; i < argc; ++i) {
        char *eq = strchr(argv[i], '=');
        if (eq == NULL) {
            fprintf(stderr, "fmi2_host: parameter %s is not VR=VALUE\n", argv[i]);
            return 2;
        }
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
        fmi2Real value = strtod(eq + 1, NULL);
        CHECK(fmi2SetReal(c, &vr, 1, &value), "fmi2SetReal (parameter)");
    }
    CHECK(fmi2ExitInitializationMode(c), "fmi2ExitInitializationMode");

    FILE *out = fopen(argv[8], "w");
    if (out == NULL) {
        fprintf(stderr, "fmi2_host: cannot write %s\n", argv[8]);
        return 2;
    }
    fprintf(out, "time");
    for (size_t j = 0; j < n_out; ++j) {
        fprintf(out, ",%u", out_vr[j]);
    }
    fputc('\n', out);

    static char line[LINE];
    if (fgets(line, sizeof line, in) == NULL) { /* header */
        fprintf(stderr, "fmi2_host: %s is empty\n", argv[7]);
        return 2;
    }
    fmi2Real u[MAX_VARS], y[MAX_VARS];
    long k = 0;
    while (fgets(line, sizeof line, in) != NULL) {
        char *p = line;
        size_t j = 0;
        for (; j < n_in; ++j) {
            char *end;
            u[j] = strtod(p, &end);
            if (end == p) {
                break;
            }
            p = (*end == ',') ? end + 1 : end;
        }
        if (j != n_in) {
            fprintf(stderr, "fmi2_host: row %ld of %s has %zu of %zu values\n", k + 1, argv[7], j, n_in);
            return 2;
        }
        const double t = (double)k * h;
        char what[64];
        CHECK(fmi2SetReal(c, in_vr, n_in, u), "fmi2SetReal");
        snprintf(what, sizeof what, "fmi2DoStep at step %ld", k);
        CHECK(fmi2DoStep(c, t, h, fmi2True), what);
        CHECK(fmi2GetReal(c, out_vr, n_out, y), "fmi2GetReal");
        fprintf(out, "%.17g", t);
        for (size_t i = 0; i < n_out; ++i) {
            fprintf(out, ",%.17g", y[i]);
        }
        fputc('\n', out);
        ++k;
    }
    fclose(in);
    CHECK(fmi2Terminate(c), "fmi2Terminate");
    fmi2FreeInstance(c);
    if (fclose(out) != 0) {
        fprintf(stderr, "fmi2_host: writing %s failed\n", argv[8]);
        return 2;
    }
    dlclose(lib); /* as hosts do when they unload an FMU */
    fprintf(stderr, "fmi2_host: %ld steps\n", k);
    return 0;
}
