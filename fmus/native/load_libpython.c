/*
 * libpython for native hosts, and the embedded interpreter's configuration.
 *
 * pythonfmu's wrapper expects the Python C API to be loaded already (true under
 * a Python host, not under a C/C++ one, where it fails with "undefined symbol:
 * _Py_NoneStruct").  Before the wrapper is loaded the shim checks whether the
 * process has Python; if not, it loads the libpython the FMU was built against,
 * RTLD_GLOBAL, from its build-time path and then by soname (LD_LIBRARY_PATH,
 * ld.so.cache).
 *
 * Left to itself, pythonfmu then calls Py_Initialize() with Python's default
 * program name "python3", and Python derives its prefix (where the standard
 * library is) from the first "python3" on PATH: on a machine whose PATH has
 * another Python 3 (e.g. /usr/bin/python3 beside the pyenv or conda Python the
 * FMU was built with) the interpreter comes up with that Python's library and
 * the slave fails ("No module named 'math'").  So when Python is loaded but not
 * initialised, the shim initialises it itself, through PyConfig (PEP 587,
 * Python >= 3.8): home = <prefix>, the folder above the loaded libpython's lib
 * folder that holds lib/pythonX.Y/os.py, and program_name = <prefix>/bin/pythonX.Y
 * if that file exists; PYTHONHOME, if the user set it, wins (Python reads it).
 * It then releases the GIL (PyEval_SaveThread): pythonfmu, finding Python
 * initialised, takes the GIL per call as in a Python host and never finalises
 * the interpreter; the interpreter lives until the process ends.
 *
 * PyConfig replaces Py_SetPythonHome / Py_SetProgramName, deprecated since
 * Python 3.11 and to be removed.  Its struct is version-specific, so this file
 * is compiled against the headers of the Python the FMU is built for (the same
 * whose libpython it loads).  Python 3.13 and 3.14 keep PyConfig (3.14 adds
 * PEP 741's PyInitConfig beside it); should a future Python drop it, the build
 * fails at compile time, never silently at run time.  The functions are looked
 * up with dlsym: the shim links no libpython.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "python_host.h"

#ifndef COMANIP_LIBPYTHON_PATH
#error "define COMANIP_LIBPYTHON_PATH"
#endif
#ifndef COMANIP_LIBPYTHON_SONAME
#error "define COMANIP_LIBPYTHON_SONAME"
#endif

char shim_load_error[8192] = "";

typedef int IsInitializedTYPE(void);
typedef const char *GetVersionTYPE(void);
typedef void ConfigInitTYPE(PyConfig *);
typedef PyStatus ConfigSetBytesStringTYPE(PyConfig *, wchar_t **, const char *);
typedef PyStatus InitializeFromConfigTYPE(const PyConfig *);
typedef void ConfigClearTYPE(PyConfig *);
typedef int StatusExceptionTYPE(PyStatus);
typedef PyThreadState *SaveThreadTYPE(void);

static int is_file(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* The installation prefix of the libpython at lib_path: the nearest folder above
 * it (up to two levels: <prefix>/lib/, <prefix>/lib/<multiarch>/) that holds
 * lib/pythonX.Y/os.py or lib64/pythonX.Y/os.py.  0 if there is none. */
static int python_prefix(const char *lib_path, const char *xy, char *prefix, size_t size)
{
    char dir[4096];
    if (snprintf(dir, sizeof dir, "%s", lib_path) >= (int)sizeof dir) {
        return 0;
    }
    for (int level = 0; level < 3; ++level) {
        char *slash = strrchr(dir, '/');
        if (slash == NULL || slash == dir) {
            return 0;
        }
        *slash = '\0'; /* level 0: the lib folder; then its parent, grandparent */
        if (level == 0) {
            continue;
        }
        static const char *const libdirs[] = {"lib", "lib64"};
        for (size_t i = 0; i < sizeof libdirs / sizeof libdirs[0]; ++i) {
            char landmark[4300];
            snprintf(landmark, sizeof landmark, "%s/%s/python%s/os.py", dir, libdirs[i], xy);
            if (is_file(landmark)) {
                return snprintf(prefix, size, "%s", dir) < (int)size;
            }
        }
    }
    return 0;
}

/* "3.11" from Py_GetVersion()'s "3.11.7 (main, ...)". */
static void major_minor(const char *version, char *xy, size_t size)
{
    size_t n = 0;
    for (int dots = 0; version[n] != '\0' && n + 1 < size; ++n) {
        if ((version[n] == '.' && ++dots == 2) || version[n] == ' ') {
            break;
        }
        xy[n] = version[n];
    }
    xy[n] = '\0';
}

#define PY_LOOKUP(type, var, name)                                             \
    type *var = (type *)dlsym(RTLD_DEFAULT, name);                             \
    if (var == NULL) {                                                         \
        snprintf(shim_load_error, sizeof shim_load_error,                      \
                 "the loaded libpython lacks %s (PyConfig, Python >= 3.8)", name); \
        return 0;                                                              \
    }

/* Python is loaded: initialise it (if nobody has) with the home of the loaded libpython. */
static int initialise_python(void)
{
    PY_LOOKUP(IsInitializedTYPE, is_initialized, "Py_IsInitialized")
    if (is_initialized()) {
        return 1; /* a Python host, or an earlier FMU */
    }
    PY_LOOKUP(GetVersionTYPE, get_version, "Py_GetVersion")
    PY_LOOKUP(ConfigInitTYPE, config_init, "PyConfig_InitPythonConfig")
    PY_LOOKUP(ConfigSetBytesStringTYPE, set_string, "PyConfig_SetBytesString")
    PY_LOOKUP(InitializeFromConfigTYPE, initialize, "Py_InitializeFromConfig")
    PY_LOOKUP(ConfigClearTYPE, config_clear, "PyConfig_Clear")
    PY_LOOKUP(StatusExceptionTYPE, failed, "PyStatus_Exception")
    PY_LOOKUP(SaveThreadTYPE, save_thread, "PyEval_SaveThread")

    char xy[16], lib_path[4096], prefix[4096], program[4200];
    major_minor(get_version(), xy, sizeof xy);
    const char *home = getenv("PYTHONHOME");
    int own_home = 0;
    Dl_info info;
    if ((home == NULL || home[0] == '\0') && dladdr((void *)is_initialized, &info) && info.dli_fname != NULL) {
        const char *lib = realpath(info.dli_fname, lib_path) != NULL ? lib_path : info.dli_fname;
        own_home = python_prefix(lib, xy, prefix, sizeof prefix); /* else: Python's own search */
    }
    PyConfig config;
    config_init(&config);
    PyStatus status = {0};
    if (own_home) {
        status = set_string(&config, &config.home, prefix);
        snprintf(program, sizeof program, "%s/bin/python%s", prefix, xy);
        if (!failed(status) && access(program, X_OK) == 0) {
            status = set_string(&config, &config.program_name, program);
        }
    }
    if (!failed(status)) {
        status = initialize(&config);
    }
    config_clear(&config);
    if (failed(status)) {
        snprintf(shim_load_error, sizeof shim_load_error, "initialising Python %s failed: %s%s%s", xy,
                 status.func ? status.func : "", status.func ? ": " : "",
                 status.err_msg ? status.err_msg : "unknown error");
        return 0;
    }
    save_thread(); /* the GIL is free: pythonfmu takes it per call */
    return 1;
}

static int load_python(void)
{
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") == NULL) {
        if (dlopen(COMANIP_LIBPYTHON_PATH, RTLD_NOW | RTLD_GLOBAL) == NULL) {
            char first[512];
            const char *why = dlerror();
            snprintf(first, sizeof first, "%s", why ? why : "not found");
            if (dlopen(COMANIP_LIBPYTHON_SONAME, RTLD_NOW | RTLD_GLOBAL) == NULL) {
                snprintf(shim_load_error, sizeof shim_load_error,
                         "cannot load the Python library the FMU was built for (%s): %s; "
                         "install that Python or put its lib folder on LD_LIBRARY_PATH",
                         COMANIP_LIBPYTHON_PATH, first);
                return 0;
            }
        }
    }
    return initialise_python();
}

static pthread_mutex_t python_lock = PTHREAD_MUTEX_INITIALIZER;

/* libpython loaded and initialised, under python_lock (the FMI 2.0 and the FMI 3.0 shim, any thread): Python is
 * initialised once even when two instances are made at once; a failure is tried again by the next call. */
int ensure_python(void)
{
    pthread_mutex_lock(&python_lock);
    int ok = load_python();
    pthread_mutex_unlock(&python_lock);
    return ok;
}
