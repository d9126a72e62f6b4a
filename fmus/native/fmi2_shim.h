/*
 * comanip's FMI 2.0 co-simulation shim around a pythonfmu binary: what its parts share.
 *
 * The FMU's binaries/linux64/<id>.so is the shim; it forwards every fmi2 call to
 * the pythonfmu wrapper shipped beside it as <id>.pythonfmu.so and adds, one file each:
 *
 *   truthful_status.c    an error the slave logged makes the call fmi2Error (pythonfmu
 *                        answers fmi2Fatal or fmi2Discard, or fmi2OK); the shim's own
 *                        refusals, logged under comanip's fault categories;
 *   load_libpython.c     libpython for native hosts (hosts without Python), and the
 *                        embedded interpreter configured (PyConfig) to use the
 *                        installation of that libpython;
 *   process_exit.c       a clean process exit around pythonfmu 0.7.0's use-after-free,
 *                        and every FMI call once Python is gone a harmless no-op;
 *   resource_location.c  fmuResourceLocation decoded (a URI) into the folder pythonfmu
 *                        can use (it decodes nothing but %20 and crashes otherwise);
 *   fmi2_table.c         the build's table of the GUID and the value references
 *                        (resources/comanip_fmi2_table.txt): a wrong GUID and unknown
 *                        value references refused with fmi2Error, never pythonfmu's fmi2Fatal;
 *   state_machine.c      the FMI 2.0 co-simulation state machine (which call in which state), its
 *                        states, masks and names those of fmi_states.c (shared with FMI 3.0);
 *   direct_path.c        the hot calls (fmi2SetReal, fmi2GetReal, fmi2DoStep) served
 *                        without pythonfmu's per-call overhead;
 *   wrapper_library.c    pythonfmu's own binary beside the FMU's, opened (shared with FMI 3.0);
 *   folder_alias.c       a folder's path the wrapper can take (shared with FMI 3.0);
 *
 * and fmi2_api.c, the FMI 2.0 functions themselves, which load the wrapper and
 * call the others.  Build (comanip.orchestrator.fmu_build): the .c files of SHIM_SOURCES,
 *   cc -shared -fPIC -O2 -I<fmi2 headers> -I<Python headers> -DCOMANIP_LIBPYTHON_PATH=...
 *      -DCOMANIP_LIBPYTHON_SONAME=... *.c -ldl
 * The shim never links libpython: Python's C API is reached through dlsym.
 */
#ifndef COMANIP_FMI2_SHIM_H
#define COMANIP_FMI2_SHIM_H

#include <stddef.h>

#include "fmi2Functions.h"
#include "fmi_states.h"
#include "python_host.h"

typedef struct Fast Fast;
typedef struct Table Table;

/* One FMU instance as the host sees it. */
typedef struct {
    fmi2Component inner;        /* pythonfmu's instance */
    fmi2CallbackFunctions user; /* the host's callbacks */
    fmi2CallbackFunctions mine; /* what the wrapper gets: the shim's logger */
    char *name;
    int error_logged; /* an error was logged during the current call */
    int logging_on;   /* what the host asked for */
    Fast *fast;       /* the direct path, NULL for a slave without one */
    int state;        /* the FMI 2.0 co-simulation state (state_machine.c) */
    Table *table;     /* the build's value references, NULL for an FMU without the table */
} Shim;

/* comanip's FMI log categories of an error (comanip.plant.faults): what the host reads the kind from */
#define FAULT_CALL "comanip.call"     /* a call refused in the FMU's state, or naming no variable of it */
#define FAULT_STEP "comanip.step"     /* a communication step or point refused */
#define FAULT_FAILED "comanip.failed" /* anything else */

/* ---- truthful_status.c */
void shim_logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status, fmi2String category,
                 fmi2String message, ...);
fmi2Status truthful_status(Shim *s, fmi2Status status);
/* log "<instance>: <message>" as an error under `category`; returns fmi2Error */
fmi2Status shim_refuse(Shim *s, const char *category, const char *format, ...)
    __attribute__((format(printf, 3, 4)));
/* the same before there is an instance: to the host's logger, if any */
void host_refuse(const fmi2CallbackFunctions *functions, fmi2String instanceName, const char *category,
                 const char *format, ...) __attribute__((format(printf, 4, 5)));

/* ---- load_libpython.c, process_exit.c, wrapper_library.c, folder_alias.c: python_host.h (shared with FMI 3.0) */

/* ---- resource_location.c */
/* The resources folder fmuResourceLocation names (into dir) and what pythonfmu's wrapper must get for
 * it (into out); 0 with the reason in why. */
int location_for_wrapper(const char *location, char *out, size_t size, char *dir, size_t dir_size, char *why,
                         size_t why_size);

/* ---- fmi2_table.c */
enum { T_REAL, T_INTEGER, T_BOOLEAN, T_STRING, N_TYPES };
Table *load_table(const char *resources_dir); /* NULL: no table (another build) or unreadable */
void free_table(Table *t);
const char *table_guid(const Table *t);
/* vr[0..n) all name variables of `type`, else a refusal is logged (fn: "fmi2GetReal", what: "read") */
int known_refs(Shim *s, int type, const fmi2ValueReference vr[], size_t n, const void *values, const char *fn,
               const char *what);

/* ---- state_machine.c: the states and masks of fmi_states.h (one machine for FMI 2.0 and 3.0) */
#define ST_INSTANTIATED FMI_ST_INSTANTIATED
#define ST_INIT FMI_ST_INIT
#define ST_STEP_COMPLETE FMI_ST_STEP
#define ST_STEP_FAILED FMI_ST_STEP_FAILED
#define ST_TERMINATED FMI_ST_TERMINATED
#define ST_FATAL FMI_ST_FATAL
#define ST_ANY FMI_ST_ANY
#define MASK_GET FMI_MASK_GET
#define MASK_SET FMI_MASK_SET
#define MASK_TERMINATE FMI_MASK_TERMINATE
#define MASK_STATUS FMI_MASK_STATUS
int allowed(Shim *s, int mask, const char *fn); /* else a refusal is logged */
fmi2Status settle(Shim *s, fmi2Status status); /* after a call that reached the wrapper: fmi2Fatal is final */

/* ---- direct_path.c */
void fast_attach(Shim *s);
void fast_detach(Shim *s);
void fast_before_slow(Shim *s);
void fast_after_slow(Shim *s);
int fast_set_real(Shim *s, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]);
int fast_get_real(Shim *s, const fmi2ValueReference vr[], size_t n, fmi2Real v[]);
fmi2Status fast_do_step(Shim *s, fmi2Real t, fmi2Real h);

#endif
