/*
 * The one state machine and ComanipSlave's rules (twin_state.h; fmus/comanip_fmu_support.py,
 * fmus/native/state_machine.c, fmus/native/fmi2_table.c).  The messages are the pythonfmu FMUs' word for word;
 * numbers in them are written as Python's repr writes them (cm_repr).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "twin_state.h"

/* plant/time_grid.py */
#define STEP_RTOL 1e-9
#define TIME_RTOL 1e-6
#define MAX_STEPS_PER_CALL 1000000

#if CM_FMI_VERSION == 3
#define FMI "fmi3"
#define REAL "Float64"
#define INTEGER "Int32"
#define STATE_WORD "State"
#define FMI_NAME "FMI 3.0"
#else
#define FMI "fmi2"
#define REAL "Real"
#define INTEGER "Integer"
#define STATE_WORD "state"
#define FMI_NAME "FMI 2.0"
#endif

#define REPR_SIZE 40

/* ---------------------------------------------------------------------------------------------- logging */

static void emit(cm_instance *s, int status, const char *category, const char *format, va_list args)
{
    if (s->log == NULL || (status == CM_STATUS_OK && !s->logging_on)) {
        return;
    }
    char text[CM_MESSAGE_SIZE + 512];
    size_t n = (size_t)snprintf(text, sizeof text, "%s: ", s->name);
    if (n < sizeof text) {
        vsnprintf(text + n, sizeof text - n, format, args);
    }
    s->log(s->host, s->name, status, category, text);
}

int cm_refuse(cm_instance *s, cm_fault fault, const char *format, ...)
{
    char category[64];
    snprintf(category, sizeof category, "comanip.%s", cm_fault_name(fault));
    va_list args;
    va_start(args, format);
    emit(s, CM_STATUS_ERROR, category, format, args);
    va_end(args);
    return CM_STATUS_ERROR;
}

int cm_answer(cm_instance *s, int status, cm_fault fault, const char *format, ...)
{
    char category[64];
    snprintf(category, sizeof category, "comanip.%s", cm_fault_name(fault));
    va_list args;
    va_start(args, format);
    emit(s, status, category, format, args);
    va_end(args);
    return status;
}

static void warn(cm_instance *s, const char *format, ...)
{
    va_list args;
    va_start(args, format);
    emit(s, CM_STATUS_WARNING, "logStatusWarning", format, args); /* pythonfmu's category of a warning */
    va_end(args);
}

/* ---------------------------------------------------------------------------------------------- instances */

static void start_values(cm_core *core)
{
    memset(core, 0, sizeof *core);
    for (int i = 0; i < CM_N_VARIABLES; ++i) {
        core->real[i] = CM_VARIABLES[i].type == CM_REAL ? CM_VARIABLES[i].start : 0.0;
        core->integer[i] = CM_VARIABLES[i].type == CM_INTEGER ? CM_VARIABLES[i].start_int : 0;
    }
    for (int i = 0; i < CM_N_OUTPUTS; ++i) {
        core->real[CM_OUTPUT_INDEX[i]] = 0.0; /* ComanipSlave.__init__: the outputs 0.0 until published */
    }
    core->state = CM_ST_INSTANTIATED;
}

static void construct(cm_instance *s)
{
    start_values(&s->core);
    memset(s->model, 0, CM_FACE.model_size);
    s->init_error = 0;
    s->init_why[0] = '\0';
    s->changed = 0;
    s->multi_step_noted = 0;
    if (CM_FACE.construct != NULL) {
        CM_FACE.construct(s->model, s->core.real, s->core.integer);
    }
}

cm_instance *cm_instantiate(const char *name, cm_log_fn *log, void *host, int logging_on)
{
    cm_instance *s = (cm_instance *)calloc(1, sizeof *s);
    if (s == NULL) {
        return NULL;
    }
    size_t n = strlen(name ? name : "");
    s->name = (char *)malloc(n + 1);
    s->model = calloc(1, CM_FACE.model_size ? CM_FACE.model_size : 1);
    if (s->name == NULL || s->model == NULL) {
        cm_free(s);
        return NULL;
    }
    memcpy(s->name, name ? name : "", n + 1);
    s->log = log;
    s->host = host;
    s->logging_on = logging_on;
    construct(s);
    return s;
}

void cm_free(cm_instance *s)
{
    if (s == NULL) {
        return;
    }
    free(s->name);
    free(s->model);
    free(s);
}

int cm_reset(cm_instance *s)
{
    construct(s); /* pythonfmu's reset makes a new slave: the start values, the state machine at instantiated */
    return CM_STATUS_OK;
}

/* ---------------------------------------------------------------------------------------------- the state machine */

const char *cm_state_name(int state)
{
#if CM_FMI_VERSION == 3
    switch (state) {
    case CM_ST_INSTANTIATED:
        return "Instantiated (before fmi3EnterInitializationMode)";
    case CM_ST_INIT:
        return "Initialization Mode (before fmi3ExitInitializationMode)";
    case CM_ST_STEP:
        return "Step Mode";
    default:
        return "Terminated (after fmi3Terminate; fmi3Reset to run again)";
    }
#else
    switch (state) { /* fmus/native/state_machine.c */
    case CM_ST_INSTANTIATED:
        return "instantiated (before fmi2EnterInitializationMode)";
    case CM_ST_INIT:
        return "initialisation mode (before fmi2ExitInitializationMode)";
    case CM_ST_STEP:
        return "stepComplete";
    default:
        return "terminated (after fmi2Terminate; fmi2Reset to run again)";
    }
#endif
}

int cm_allowed(cm_instance *s, int mask, const char *fn)
{
    if (s->core.state & mask) {
        return 1;
    }
#if CM_FMI_VERSION == 3
    cm_refuse(s, CM_FAULT_CALL, "%s is not allowed in state %s (FMI 3.0 co-simulation state machine); "
              "nothing was done", fn, cm_state_name(s->core.state));
#else
    cm_refuse(s, CM_FAULT_CALL, "%s is not allowed in state %s (FMI 2.0 co-simulation state machine, section 4.2.4); "
              "nothing was done", fn, cm_state_name(s->core.state));
#endif
    return 0;
}

double cm_current_time(const cm_instance *s)
{
    return s->core.has_clock ? s->core.clock.t_next : s->core.t_start;
}

/* ---------------------------------------------------------------------------------------------- initialisation */

int cm_setup_experiment(cm_instance *s, double start, int stop_defined, double stop)
{
    /* FMI 2.0 (4.2.2): time starts at startTime; a defined stopTime is not before it (fmi2_api.c) */
    if (!isfinite(start) || (stop_defined && !(isfinite(stop) && stop >= start))) {
        char a[REPR_SIZE], b[REPR_SIZE];
        return cm_refuse(s, CM_FAULT_CALL, "fmi2SetupExperiment: startTime = %s s, stopTime = %s s: startTime must "
                         "be finite and a defined stopTime finite and >= startTime; nothing was set",
                         cm_repr(a, sizeof a, start), stop_defined ? cm_repr(b, sizeof b, stop) : "(undefined)");
    }
    s->core.t_start = start;
    return CM_STATUS_OK;
}

int cm_enter_initialization(cm_instance *s, double start)
{
#if CM_FMI_VERSION == 3
    if (!isfinite(start)) {
        char a[REPR_SIZE];
        return cm_refuse(s, CM_FAULT_CALL, "fmi3EnterInitializationMode: startTime = %s s: the start time must be "
                         "finite; nothing was done", cm_repr(a, sizeof a, start));
    }
    s->core.t_start = start; /* FMI 3.0 has no fmi3SetupExperiment: the start time comes with this call */
#else
    (void)start;
#endif
    s->core.state = CM_ST_INIT;
    return CM_STATUS_OK;
}

/* "T = 1e+308, mode = 0": the parameters whose values differ from their defaults (ComanipSlave._changed_parameters) */
static void changed_parameters(const cm_instance *s, char *out, size_t size)
{
    size_t used = 0;
    out[0] = '\0';
    for (int i = 0; i < CM_N_VARIABLES && used < size; ++i) {
        const cm_variable *v = &CM_VARIABLES[i];
        if (v->causality != CM_PARAMETER) {
            continue;
        }
        char value[REPR_SIZE];
        if (v->type == CM_REAL) {
            if (s->core.real[i] == v->start) {
                continue;
            }
            cm_repr(value, sizeof value, s->core.real[i]);
        } else {
            if (s->core.integer[i] == v->start_int) {
                continue;
            }
            cm_repr_int(value, sizeof value, s->core.integer[i]);
        }
        used += (size_t)snprintf(out + used, size - used, "%s%s = %s", used ? ", " : "", v->name, value);
    }
    if (out[0] == '\0') {
        snprintf(out, size, "none");
    }
}

int cm_exit_initialization(cm_instance *s)
{
    cm_message why;
    why.text[0] = '\0';
    s->core.state = CM_ST_STEP; /* from here on, fixed parameters keep their values; after a refusal too */
    cm_fault fault = CM_FACE.initialise(s->model, s->core.real, s->core.integer, s->core.t_start, &why);
    int status = CM_STATUS_OK;
    if (fault == CM_FAULT_PARAMETER) { /* INIT_ERRORS: the ParameterError's message */
        s->init_error = 1;
        snprintf(s->init_why, sizeof s->init_why, "%s", why.text);
        status = cm_refuse(s, fault, "%s", s->init_why);
    } else if (fault != CM_OK) { /* anything else (ComanipSlave.exit_initialization_mode's last resort) */
        char changed[CM_MESSAGE_SIZE];
        changed_parameters(s, changed, sizeof changed);
        s->init_error = 1;
        snprintf(s->init_why, sizeof s->init_why, "initialisation failed (%s) with the parameters set away from "
                 "their defaults: %s", why.text, changed);
        status = cm_refuse(s, CM_FAULT_FAILED, "%s", s->init_why);
    } else {
        cm_clock *c = &s->core.clock;
        s->init_error = 0; /* an earlier initialisation's failure (before an FMU state was set back) is over */
        s->init_why[0] = '\0';
        c->t_start = s->core.t_start;
        c->h = CM_FACE.fixed_step != NULL ? CM_FACE.fixed_step(s->model) : 0.0;
        c->k = 0;
        c->t_next = s->core.t_start;
        c->last_step = 0.0;
        s->core.has_clock = 1;
    }
    s->changed = 0;
    return status;
}

int cm_terminate(cm_instance *s)
{
    s->core.state = CM_ST_TERMINATED;
    s->core.has_clock = 0; /* doStep now refuses */
    return CM_STATUS_OK;
}

/* ---------------------------------------------------------------------------------------------- the step clock */

/* time_grid.steps_in: n if step [s] is a whole number n >= 1 of h within STEP_RTOL, else 0 */
static long long steps_in(double step, double h)
{
    double n = cm_round_half_even(step / h);
    return n >= 1.0 && fabs(step - n * h) <= STEP_RTOL * n * h ? (long long)n : 0;
}

/* StepClock.on_grid: the common step, accepted without further checks */
static int on_grid(const cm_clock *c, double t, double step)
{
    if (c->h != 0.0) {
        return step == c->h && t == c->t_start + (double)c->k * c->h;
    }
    return 0.0 < step && step < INFINITY && fabs(t - c->t_next) <= TIME_RTOL * step;
}

/* StepClock.check: the number of fixed steps n >= 0 (1 for a variable step), or -1 with the refusal logged */
static long long check(cm_instance *s, double t, double step)
{
    const cm_clock *c = &s->core.clock;
    double h = c->h;
    char a[REPR_SIZE], b[REPR_SIZE], d[REPR_SIZE];
    if (h != 0.0 && step == h && t == c->t_start + (double)c->k * h) {
        return 1;
    }
    if (!(0.0 < step && step < INFINITY)) {
        cm_refuse(s, CM_FAULT_STEP, "communication step %s s at t = %s s: must be finite and > 0",
                  cm_repr(a, sizeof a, step), cm_repr(b, sizeof b, t));
        return -1;
    }
    if (h == 0.0) {
        double tol = TIME_RTOL * (c->last_step != 0.0 ? c->last_step : step);
        if (!(fabs(t - c->t_next) <= tol)) {
            cm_refuse(s, CM_FAULT_STEP, "communication point t = %s s is not where the last step ended (%s s): "
                      "time must run on without gaps or going back", cm_repr(a, sizeof a, t),
                      cm_repr(b, sizeof b, c->t_next));
            return -1;
        }
        return 1;
    }
    if (!(step / h < MAX_STEPS_PER_CALL + 0.5)) {
        cm_refuse(s, CM_FAULT_STEP, "communication step %s s at t = %s s is more than %d of the FMU's fixed steps "
                  "h = %s s", cm_repr(a, sizeof a, step), cm_repr(b, sizeof b, t), MAX_STEPS_PER_CALL,
                  cm_repr(d, sizeof d, h));
        return -1;
    }
    double want = c->t_start + (double)c->k * h;
    if (!(fabs(t - want) <= TIME_RTOL * h)) {
        cm_refuse(s, CM_FAULT_STEP, "communication point t = %s s is not the next one, t_start + k h = %s s "
                  "(k = %lld; steps must follow each other)", cm_repr(a, sizeof a, t), cm_repr(b, sizeof b, want),
                  c->k);
        return -1;
    }
    long long n = steps_in(step, h);
    if (n != 0) {
        return n;
    }
    n = (long long)cm_round_half_even((t + step - c->t_start) / h) - c->k; /* the point the step ends at */
    if (n >= 0 && fabs(t + step - (c->t_start + (double)(c->k + n) * h)) <= TIME_RTOL * h) {
        return n;
    }
    cm_refuse(s, CM_FAULT_STEP, "communication step %s s at t = %s s is not a whole multiple of the FMU's fixed step "
              "h = %s s (within 1e-09 h), nor does it end at a communication point t_start + k h (within 1e-06 h)",
              cm_repr(a, sizeof a, step), cm_repr(b, sizeof b, t), cm_repr(d, sizeof d, h));
    return -1;
}

static void advance(cm_clock *c, double t, double step, long long n)
{
    c->k += n;
    c->t_next = t + step;
    c->last_step = step;
}

/* ---------------------------------------------------------------------------------------------- steps */

/* One step of the face from t over step [s]: 1, or 0 with its message logged. */
static int step_once(cm_instance *s, double t, double step)
{
    cm_message why;
    why.text[0] = '\0';
    cm_fault fault = CM_FACE.step(s->model, t, step, s->core.real, s->core.integer, s->changed, &why);
    if (fault != CM_OK) {
        cm_refuse(s, fault, "%s", why.text);
        return 0;
    }
    s->changed = 0;
    return 1;
}

/* ComanipSlave.steps: a communication step of n > 1 fixed steps, on the held inputs */
static int steps(cm_instance *s, double t, long long n)
{
    double h = s->core.clock.h;
    if (!s->multi_step_noted) {
        char a[REPR_SIZE], b[REPR_SIZE];
        s->multi_step_noted = 1;
        warn(s, "communication step of %lld x h = %s s: the FMU runs %lld steps of h = %s s on the inputs held over "
             "it; it is designed for a host stepping h (fmpy simulate: --output-interval %s)", n,
             cm_repr(a, sizeof a, (double)n * h), n, cm_repr(b, sizeof b, h), b);
    }
    for (long long i = 0; i < n; ++i) {
        if (!step_once(s, t + (double)i * h, h)) {
            return 0;
        }
    }
    return 1;
}

/* ComanipSlave.fail: every later step refused, the outputs NaN (a host that ignores the status records NaN) */
static void fail(cm_instance *s, double t)
{
    char a[REPR_SIZE];
    s->core.failed = 1;
    snprintf(s->core.failed_why, sizeof s->core.failed_why, "the step at t = %s s failed", cm_repr(a, sizeof a, t));
    for (int i = 0; i < CM_N_OUTPUTS; ++i) {
        s->core.real[CM_OUTPUT_INDEX[i]] = NAN;
    }
}

int cm_do_step(cm_instance *s, double t, double step)
{
    cm_core *core = &s->core;
    if (core->has_clock && !core->failed && on_grid(&core->clock, t, step)) { /* the hot path */
        if (step_once(s, t, step)) {
            advance(&core->clock, t, step, 1);
            return CM_STATUS_OK;
        }
        fail(s, t);
        return CM_STATUS_ERROR;
    }
    if (s->init_error) {
        return cm_refuse(s, CM_FAULT_CALL, "not initialised: %s", s->init_why);
    }
    if (core->failed) {
        return cm_refuse(s, CM_FAULT_CALL, "failed earlier and cannot go on (" FMI "Reset, or " FMI "SetFMU"
                         STATE_WORD " to a state before): %s", core->failed_why);
    }
    if (!core->has_clock) {
        return core->state == CM_ST_TERMINATED
                   ? cm_refuse(s, CM_FAULT_CALL, FMI "DoStep after " FMI "Terminate (" FMI "Reset first, to run again)")
                   : cm_refuse(s, CM_FAULT_CALL, FMI "DoStep before initialisation (" FMI "ExitInitializationMode)");
    }
    long long n = check(s, t, step);
    if (n < 0) {
        return CM_STATUS_ERROR;
    }
    if (n == 0) { /* a sliver at the communication point: nothing to do */
        advance(&core->clock, t, step, 0);
        return CM_STATUS_OK;
    }
    if (n == 1 ? step_once(s, t, step) : steps(s, t, n)) {
        advance(&core->clock, t, step, n);
        return CM_STATUS_OK;
    }
    fail(s, t);
    return CM_STATUS_ERROR;
}

/* ---------------------------------------------------------------------------------------------- get and set */

int cm_index_of(unsigned int vr)
{
    if (vr < (unsigned int)CM_N_VARIABLES && CM_VARIABLES[vr].vr == vr) {
        return (int)vr; /* the value references are the indices (pythonfmu numbers them in order) */
    }
    for (int i = 0; i < CM_N_VARIABLES; ++i) {
        if (CM_VARIABLES[i].vr == vr) {
            return i;
        }
    }
    return -1;
}

static const char *type_name_of(cm_type type) { return type == CM_REAL ? REAL : INTEGER; }

#if CM_FMI_VERSION == 2
/* fmi2_table.c known_refs: every vr names a variable of `type`, else a refusal naming it (vr[i]) */
static int known_refs(cm_instance *s, int type, const char *type_article, const unsigned int vr[], size_t n,
                      const char *fn, const char *what)
{
    for (size_t i = 0; i < n; ++i) {
        int at = cm_index_of(vr[i]);
        if (at < 0) {
            cm_refuse(s, CM_FAULT_CALL, "%s: no variable has valueReference %u (vr[%zu]); nothing was %s", fn, vr[i], i,
                      what);
            return 0;
        }
        if ((int)CM_VARIABLES[at].type != type) {
            cm_refuse(s, CM_FAULT_CALL, "%s: %s (valueReference %u, vr[%zu]) is %s, not %s; nothing was %s", fn,
                      CM_VARIABLES[at].name, vr[i], i, CM_VARIABLES[at].type == CM_REAL ? "a Real" : "an Integer",
                      type_article, what);
            return 0;
        }
    }
    return 1;
}
#endif

#if CM_FMI_VERSION == 3
/* get_refusal + the FMI 3.0 message: "fmi3GetInt32: no variable has valueReference 9; nothing was read" */
static int get_refused(cm_instance *s, const char *fn, const char *type_name, unsigned int vr, int at)
{
    if (at < 0) {
        return cm_refuse(s, CM_FAULT_CALL, "%s: no variable has valueReference %u; nothing was read", fn, vr);
    }
    return cm_refuse(s, CM_FAULT_CALL, "%s: valueReference %u (%s) is not a %s; nothing was read", fn, vr,
                     CM_VARIABLES[at].name, type_name);
}
#endif

int cm_get_real(cm_instance *s, const unsigned int vr[], size_t n, double values[])
{
#if CM_FMI_VERSION == 2
    if (!known_refs(s, CM_REAL, "a Real", vr, n, "fmi2GetReal", "read")) {
        return CM_STATUS_ERROR;
    }
#else
    for (size_t i = 0; i < n; ++i) {
        int at = cm_index_of(vr[i]);
        if (at < 0 || CM_VARIABLES[at].type != CM_REAL) {
            for (size_t j = 0; j < n; ++j) {
                values[j] = 0.0; /* pythonfmu3 hands back zeros with its refusal */
            }
            return get_refused(s, "fmi3GetFloat64", "Float64", vr[i], at);
        }
    }
#endif
    for (size_t i = 0; i < n; ++i) {
        int at = cm_index_of(vr[i]);
        values[i] = CM_VARIABLES[at].causality == CM_INDEPENDENT ? cm_current_time(s) : s->core.real[at];
    }
    return CM_STATUS_OK;
}

int cm_get_integer(cm_instance *s, const unsigned int vr[], size_t n, int values[])
{
#if CM_FMI_VERSION == 2
    if (!known_refs(s, CM_INTEGER, "an Integer", vr, n, "fmi2GetInteger", "read")) {
        return CM_STATUS_ERROR;
    }
#else
    for (size_t i = 0; i < n; ++i) {
        int at = cm_index_of(vr[i]);
        if (at < 0 || CM_VARIABLES[at].type != CM_INTEGER) {
            for (size_t j = 0; j < n; ++j) {
                values[j] = 0;
            }
            return get_refused(s, "fmi3GetInt32", "Int32", vr[i], at);
        }
    }
#endif
    for (size_t i = 0; i < n; ++i) {
        values[i] = s->core.integer[cm_index_of(vr[i])];
    }
    return CM_STATUS_OK;
}

/* setting_refusal: why a host may never set variable `at` (vr) as a `type`, logged; 0 if it may */
static int setting_refused(cm_instance *s, unsigned int vr, int at, cm_type type)
{
    const char *t = type_name_of(type);
    if (at < 0) {
        cm_refuse(s, CM_FAULT_CALL, FMI "Set%s: no variable has valueReference %u; nothing was set", t, vr);
        return 1;
    }
    const cm_variable *v = &CM_VARIABLES[at];
    if (v->type != type || v->causality == CM_INDEPENDENT) { /* another type, or read-only (FMI 3.0's time) */
        cm_refuse(s, CM_FAULT_CALL, FMI "Set%s: %s (valueReference %u) is not a settable %s; nothing was set", t,
                  v->name, vr, t);
        return 1;
    }
    if (v->causality != CM_INPUT && v->causality != CM_PARAMETER) {
        cm_refuse(s, CM_FAULT_CALL, FMI "Set%s: %s has causality output: a host can set only inputs and parameters; "
                  "nothing was set", t, v->name);
        return 1;
    }
    return 0;
}

/* late_refusal: a fixed parameter once initialisation has ended, logged; 0 before */
static int late_refused(cm_instance *s, int at)
{
    if (!(s->core.state & (CM_ST_STEP | CM_ST_TERMINATED))) {
        return 0;
    }
    const cm_variable *v = &CM_VARIABLES[at];
    char value[REPR_SIZE];
    if (v->type == CM_REAL) {
        cm_repr(value, sizeof value, s->core.real[at]);
    } else {
        cm_repr_int(value, sizeof value, s->core.integer[at]);
    }
    cm_refuse(s, CM_FAULT_CALL, FMI "Set%s: %s is a fixed parameter: it can be set only before " FMI
              "ExitInitializationMode (" FMI_NAME "), and keeps its value %s; nothing was set",
              type_name_of(v->type), v->name, value);
    return 1;
}

static int is_fixed_parameter(int at)
{
    return CM_VARIABLES[at].causality == CM_PARAMETER && CM_VARIABLES[at].variability == CM_FIXED;
}

int cm_set_real(cm_instance *s, const unsigned int vr[], size_t n, const double values[])
{
#if CM_FMI_VERSION == 2
    if (!known_refs(s, CM_REAL, "a Real", vr, n, "fmi2SetReal", "set")) {
        return CM_STATUS_ERROR;
    }
#endif
    /* fast_set_real's plan: the first variable that is no settable Real; else the first fixed parameter, late */
    int first_fixed = -1;
    for (size_t i = 0; i < n; ++i) {
        int at = cm_index_of(vr[i]);
        if (setting_refused(s, vr[i], at, CM_REAL)) {
            return CM_STATUS_ERROR;
        }
        if (first_fixed < 0 && is_fixed_parameter(at)) {
            first_fixed = at;
        }
    }
    if (first_fixed >= 0 && late_refused(s, first_fixed)) {
        return CM_STATUS_ERROR;
    }
    for (size_t i = 0; i < n; ++i) {
        int at = cm_index_of(vr[i]);
        s->core.real[at] = values[i];
        if (CM_VARIABLES[at].causality == CM_PARAMETER && CM_VARIABLES[at].variability == CM_TUNABLE) {
            s->changed = 1;
        }
    }
    return CM_STATUS_OK;
}

int cm_set_integer(cm_instance *s, const unsigned int vr[], size_t n, const int values[])
{
#if CM_FMI_VERSION == 2
    if (!known_refs(s, CM_INTEGER, "an Integer", vr, n, "fmi2SetInteger", "set")) {
        return CM_STATUS_ERROR;
    }
#endif
    for (size_t i = 0; i < n; ++i) { /* ComanipSlave._checked_set: each in turn, then all or none */
        int at = cm_index_of(vr[i]);
        if (setting_refused(s, vr[i], at, CM_INTEGER) || (is_fixed_parameter(at) && late_refused(s, at))) {
            return CM_STATUS_ERROR;
        }
    }
    for (size_t i = 0; i < n; ++i) {
        int at = cm_index_of(vr[i]);
        s->core.integer[at] = values[i];
        if (CM_VARIABLES[at].causality == CM_PARAMETER && CM_VARIABLES[at].variability == CM_TUNABLE) {
            s->changed = 1;
        }
    }
    return CM_STATUS_OK;
}

int cm_refuse_type(cm_instance *s, const char *fn, const char *type_name, const unsigned int vr[], size_t n,
                   int setting)
{
    if (n == 0) {
        return CM_STATUS_OK;
    }
    int at = cm_index_of(vr[0]);
#if CM_FMI_VERSION == 2
    (void)type_name;
    const char *what = setting ? "set" : "read";
    const char *article = strcmp(fn + 7, "Boolean") == 0 ? "a Boolean" : "a String"; /* fmi2GetBoolean, ... */
    if (at < 0) {
        return cm_refuse(s, CM_FAULT_CALL, "%s: no variable has valueReference %u (vr[0]); nothing was %s", fn, vr[0],
                         what);
    }
    return cm_refuse(s, CM_FAULT_CALL, "%s: %s (valueReference %u, vr[0]) is %s, not %s; nothing was %s", fn,
                     CM_VARIABLES[at].name, vr[0], CM_VARIABLES[at].type == CM_REAL ? "a Real" : "an Integer",
                     article, what);
#else
    if (!setting) {
        return get_refused(s, fn, type_name, vr[0], at);
    }
    if (at < 0) {
        return cm_refuse(s, CM_FAULT_CALL, "%s: no variable has valueReference %u; nothing was set", fn, vr[0]);
    }
    return cm_refuse(s, CM_FAULT_CALL, "%s: %s (valueReference %u) is not a settable %s; nothing was set", fn,
                     CM_VARIABLES[at].name, vr[0], type_name);
#endif
}

/* ---------------------------------------------------------------------------------------------- FMU state */

/* A state this FMU did not make (another FMU's, in the same host) is refused: its model struct has another size. */
static int foreign_state(cm_instance *s, const cm_saved *state, const char *fn)
{
    if (state->face == &CM_FACE) {
        return 0;
    }
    cm_refuse(s, CM_FAULT_CALL, FMI "%s" STATE_WORD ": the FMU" STATE_WORD " was not made by this FMU (%s); nothing "
              "was done", fn, CM_MODEL_IDENTIFIER);
    return 1;
}

int cm_get_state(cm_instance *s, cm_saved **state)
{
    cm_saved *saved = *state;
    if (saved != NULL && foreign_state(s, saved, "GetFMU")) {
        return CM_STATUS_ERROR;
    }
    if (saved == NULL) {
        saved = (cm_saved *)calloc(1, sizeof *saved);
        void *model = calloc(1, CM_FACE.model_size ? CM_FACE.model_size : 1);
        if (saved == NULL || model == NULL) {
            free(saved);
            free(model);
            return cm_refuse(s, CM_FAULT_FAILED, FMI "GetFMU" STATE_WORD ": out of memory");
        }
        saved->model = model;
        saved->face = &CM_FACE;
    }
    saved->core = s->core;
    memcpy(saved->model, s->model, CM_FACE.model_size);
    *state = saved;
    return CM_STATUS_OK;
}

int cm_set_state(cm_instance *s, const cm_saved *state)
{
    if (foreign_state(s, state, "SetFMU")) {
        return CM_STATUS_ERROR;
    }
    s->core = state->core;
    memcpy(s->model, state->model, CM_FACE.model_size);
    s->changed = 0;
    return CM_STATUS_OK;
}

void cm_free_state(cm_saved *state)
{
    if (state != NULL) {
        free(state->model);
        free(state);
    }
}
