/*
 * The one state machine and the rules of every comanip FMU (docs/native-twins.md, "The FMI layer"), for FMI 2.0
 * and FMI 3.0 alike: the C form of ComanipSlave and StepClock (fmus/comanip_fmu_support.py) and of the FMI 2.0
 * shim's state machine (fmus/native/state_machine.c).  fmi2_glue.c and fmi3_glue.c translate the FMI calls into
 * these functions; a model's FMI face (twin.h, cm_face) does the model's part.
 *
 * The FMI version is the generated header's CM_FMI_VERSION (comanip_variables.h): it decides only the names in
 * messages ("fmi2SetReal" / "fmi3SetFloat64") and which refusals the pythonfmu FMU of that version makes.
 *
 * Statuses are FMI's numbers, the same for 2.0 and 3.0: CM_STATUS_OK 0, CM_STATUS_WARNING 1, CM_STATUS_ERROR 3.
 * Every message is logged as "<instanceName>: <text>" under a category "comanip.<fault>" (an error) or
 * "logStatusWarning" / "logAll", through the host's logger only; OK-status messages only while logging is on.
 *
 * C99, no globals (the generated table is constant), allocation only at instantiation and in cm_get_state (a new
 * FMUstate), no I/O but the host's logger.
 */
#ifndef COMANIP_TWIN_STATE_H
#define COMANIP_TWIN_STATE_H

#include <stddef.h>

#include "comanip_variables.h"
#include "twin.h"

#define CM_STATUS_OK 0
#define CM_STATUS_WARNING 1
#define CM_STATUS_ERROR 3

/* The co-simulation states (FMI 2.0 section 4.2.4; FMI 3.0's Instantiated, Initialization Mode, Step Mode,
 * Terminated).  FMI 2.0's stepFailed never occurs (fmi2DoStep never answers fmi2Discard); a failed step is the
 * instance's own failed state (cm_core.failed). */
enum {
    CM_ST_INSTANTIATED = 1,
    CM_ST_INIT = 2,
    CM_ST_STEP = 4, /* FMI 2.0 stepComplete, FMI 3.0 Step Mode */
    CM_ST_TERMINATED = 8
};
#define CM_ST_ANY (CM_ST_INSTANTIATED | CM_ST_INIT | CM_ST_STEP | CM_ST_TERMINATED)
#define CM_MASK_GET (CM_ST_INIT | CM_ST_STEP | CM_ST_TERMINATED)
#define CM_MASK_SET (CM_ST_INSTANTIATED | CM_ST_INIT | CM_ST_STEP)

/* The host's logger, as the glue passes it on: status CM_STATUS_*, the text already "<instance>: ...". */
typedef void cm_log_fn(void *host, const char *instance_name, int status, const char *category, const char *text);

/* StepClock: where the FMU is on its time grid [s]. */
typedef struct {
    double t_start; /* the start time [s] */
    double h;       /* the fixed step [s] (the controller), 0: any step */
    long long k;    /* the next step's index (fixed step) */
    double t_next;  /* where the next step must start [s] (variable step) */
    double last_step; /* the last step [s], or 0 before the first */
} cm_clock;

/* Everything an FMUstate copies (with the model's struct): the values, the clock, the failed state and the
 * state machine's state (ComanipSlave._get_fmu_state and the shim's SavedState). */
typedef struct {
    double real[CM_N_VARIABLES];  /* Real/Float64 values, indexed like CM_VARIABLES */
    int integer[CM_N_VARIABLES];  /* Integer/Int32 values */
    double t_start;               /* [s], from fmi2SetupExperiment / fmi3EnterInitializationMode */
    int has_clock;                /* from a successful initialisation until fmi2Terminate / fmi3Terminate */
    cm_clock clock;
    int failed;                   /* a step failed: later steps refused, outputs NaN */
    char failed_why[CM_MESSAGE_SIZE];
    int state;                    /* CM_ST_* */
} cm_core;

/* One FMU instance. */
typedef struct {
    char *name;                   /* the instance name (a copy) */
    cm_log_fn *log;               /* the glue's logger, or NULL */
    void *host;                   /* handed to log */
    int logging_on;               /* OK-status messages are passed on only while on */
    void *model;                  /* CM_FACE.model_size bytes */
    cm_core core;
    int init_error;               /* initialisation failed: every step refused with init_why */
    char init_why[CM_MESSAGE_SIZE];
    int changed;                  /* a tunable parameter was set since the last step */
    int multi_step_noted;         /* the one-time warning of a step of n > 1 fixed steps was logged */
} cm_instance;

/* An FMUstate: a copy of the instance's core and of the model's struct. */
typedef struct {
    const cm_face *face; /* the FMU that made it (its CM_FACE): a state of another FMU is refused, never copied */
    cm_core core;
    void *model;
} cm_saved;

/* ---- instances */
/* A new instance in state instantiated, its values the start values and the face's construct() done; NULL out
 * of memory. */
cm_instance *cm_instantiate(const char *name, cm_log_fn *log, void *host, int logging_on);
void cm_free(cm_instance *s);
/* fmi2Reset / fmi3Reset: as just instantiated (the start values, construct()); the name, logger and logging kept */
int cm_reset(cm_instance *s);

/* ---- logging */
/* log "<name>: <text>" as an error under "comanip.<fault>"; returns CM_STATUS_ERROR */
int cm_refuse(cm_instance *s, cm_fault fault, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* log "<name>: <text>" with `status` (CM_STATUS_*, 2 for FMI's Discard) under "comanip.<fault>"; returns status */
int cm_answer(cm_instance *s, int status, cm_fault fault, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* ---- the state machine */
/* 1 if the instance's state is in mask; else the refusal "<fn> is not allowed in state <state> (...); nothing was
 * done" is logged and 0 returned. */
int cm_allowed(cm_instance *s, int mask, const char *fn);
const char *cm_state_name(int state);

/* ---- the FMI calls' rules (each returns a CM_STATUS_*) */
int cm_setup_experiment(cm_instance *s, double start, int stop_defined, double stop); /* FMI 2.0 only */
int cm_enter_initialization(cm_instance *s, double start); /* FMI 3.0 passes the start time here */
int cm_exit_initialization(cm_instance *s);
int cm_do_step(cm_instance *s, double t, double h);
int cm_terminate(cm_instance *s);

/* The value references: the index in CM_VARIABLES, or -1. */
int cm_index_of(unsigned int vr);

/* fmi2GetReal / fmi3GetFloat64 etc.: every vr checked first (nothing read if one is refused). */
int cm_get_real(cm_instance *s, const unsigned int vr[], size_t n, double values[]);
int cm_get_integer(cm_instance *s, const unsigned int vr[], size_t n, int values[]);
/* fmi2SetReal / fmi3SetFloat64, fmi2SetInteger / fmi3SetInt32: all of them, or none (a refusal logged). */
int cm_set_real(cm_instance *s, const unsigned int vr[], size_t n, const double values[]);
int cm_set_integer(cm_instance *s, const unsigned int vr[], size_t n, const int values[]);
/* a Get/Set of a type the FMU has no variable of (Boolean, String): the refusal, naming the first vr */
int cm_refuse_type(cm_instance *s, const char *fn, const char *type_name, const unsigned int vr[], size_t n,
                   int setting);

/* ---- FMU state */
int cm_get_state(cm_instance *s, cm_saved **state); /* a new one, or *state overwritten */
int cm_set_state(cm_instance *s, const cm_saved *state);
void cm_free_state(cm_saved *state);

/* the communication point [s] the FMU is at: where its last step ended, t_start before the first (FMI 3.0's
 * independent variable "time") */
double cm_current_time(const cm_instance *s);

#endif
