/*
 * comanip's FMI 2.0 co-simulation shim around a pythonfmu binary: what its parts share.
 *
 * The FMU's binaries/linux64/<id>.so is the shim; it forwards every fmi2 call to
 * the pythonfmu wrapper shipped beside it as <id>.pythonfmu.so and adds four
 * things, one file each:
 *
 *   truthful_status.c  an error the slave logged makes the call fmi2Error (pythonfmu
 *                      answers fmi2Fatal or fmi2Discard, or fmi2OK);
 *   load_libpython.c   libpython for native hosts (hosts without Python), and the
 *                      embedded interpreter configured (PyConfig) to use the
 *                      installation of that libpython;
 *   process_exit.c     a clean process exit around pythonfmu 0.7.0's use-after-free,
 *                      and every FMI call after it a harmless refusal;
 *   direct_path.c      the hot calls (fmi2SetReal, fmi2GetReal, fmi2DoStep) served
 *                      without pythonfmu's per-call overhead;
 *
 * and fmi2_api.c, the FMI 2.0 functions themselves, which load the wrapper and
 * call the others.  Build (comanip.orchestrator.fmu_build): all five .c files,
 *   cc -shared -fPIC -O2 -I<fmi2 headers> -I<Python headers> -DCOMANIP_LIBPYTHON_PATH=...
 *      -DCOMANIP_LIBPYTHON_SONAME=... *.c -ldl
 * The shim never links libpython: Python's C API is reached through dlsym.
 */
#ifndef COMANIP_FMI2_SHIM_H
#define COMANIP_FMI2_SHIM_H

#include <stddef.h>

#include "fmi2Functions.h"

typedef struct Fast Fast;

/* One FMU instance as the host sees it. */
typedef struct {
    fmi2Component inner;        /* pythonfmu's instance */
    fmi2CallbackFunctions user; /* the host's callbacks */
    fmi2CallbackFunctions mine; /* what the wrapper gets: the shim's logger */
    char *name;
    int error_logged; /* an error was logged during the current call */
    int logging_on;   /* what the host asked for */
    Fast *fast;       /* the direct path, NULL for a slave without one */
} Shim;

/* ---- truthful_status.c */
void shim_logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status, fmi2String category,
                 fmi2String message, ...);
fmi2Status truthful_status(Shim *s, fmi2Status status);

/* ---- load_libpython.c */
extern char shim_load_error[8192];
int ensure_python(void); /* 0 with shim_load_error set if libpython cannot be had */

/* ---- process_exit.c */
extern volatile int shim_after_exit; /* set once the shim's exit handler has run */
void release_python_state_at_exit_of(void *wrapper, const char *self_path);

/* ---- direct_path.c */
void fast_attach(Shim *s);
void fast_detach(Shim *s);
void fast_before_slow(Shim *s);
void fast_after_slow(Shim *s);
int fast_set_real(Shim *s, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]);
int fast_get_real(Shim *s, const fmi2ValueReference vr[], size_t n, fmi2Real v[]);
fmi2Status fast_do_step(Shim *s, fmi2Real t, fmi2Real h);

#endif
