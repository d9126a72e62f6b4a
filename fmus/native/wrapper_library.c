/*
 * The wrapper library beside the FMU binary: pythonfmu's (FMI 2.0) or pythonfmu3's (FMI 3.0) own
 * binary, renamed at build time from <id>.so to <id><suffix>, opened once by the shim in front of it.
 * Shared by fmi2_api.c and fmi3_shim.c (python_host.h).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <string.h>

#include "python_host.h"

void *open_wrapper(const char *suffix, const char **self_path)
{
    Dl_info info;
    if (!dladdr((void *)&open_wrapper, &info) || info.dli_fname == NULL) {
        snprintf(shim_load_error, sizeof shim_load_error, "cannot locate the FMU binary itself");
        return NULL;
    }
    /* <dir>/<id>.so -> <dir>/<id><suffix> */
    char path[4096];
    size_t n = strlen(info.dli_fname), s = strlen(suffix);
    if (n < 3 || n - 3 + s >= sizeof path) {
        snprintf(shim_load_error, sizeof shim_load_error, "unexpected FMU binary path %s", info.dli_fname);
        return NULL;
    }
    memcpy(path, info.dli_fname, n - 3);
    memcpy(path + n - 3, suffix, s + 1);
    /* RTLD_NODELETE: the wrapper owns a Python thread state; never unmap it under a live interpreter. */
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
    if (lib == NULL) {
        snprintf(shim_load_error, sizeof shim_load_error, "cannot load %s: %s", path, dlerror());
        return NULL;
    }
    *self_path = info.dli_fname;
    return lib;
}
