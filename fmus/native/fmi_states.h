/*
 * The co-simulation state machine comanip's FMI 2.0 shim (fmi2_api.c, state_machine.c) and FMI 3.0 shim
 * (fmi3_shim.c) share: one set of states, one set of masks (which call in which state), one rule for the
 * transitions.  FMI 2.0.x section 4.2.4 and FMI 3.0 section 4.2.1 (Co-Simulation) give the same machine for
 * what comanip's FMUs do (no event mode, no configuration mode, no clocks, never a step in progress):
 *
 *   FMI 2.0             FMI 3.0               here
 *   instantiated        Instantiated          FMI_ST_INSTANTIATED
 *   initialisation      Initialization Mode   FMI_ST_INIT
 *   stepComplete        Step Mode             FMI_ST_STEP
 *   stepFailed          Step Mode, after a    FMI_ST_STEP_FAILED  (a step answered Discard: get and terminate only)
 *                       discarded step
 *   terminated          Terminated            FMI_ST_TERMINATED
 *   fatal               Fatal                 FMI_ST_FATAL        (only FreeInstance)
 *
 * Transitions (fmi_state_after): EnterInitializationMode instantiated -> init (when it succeeds);
 * ExitInitializationMode init -> step (also after Error: the slave then refuses every step itself, naming
 * why); DoStep step -> step, Discard -> step failed; Terminate -> terminated; Reset -> instantiated (when it
 * succeeds); SetFMUState -> the state the FMU state was taken in; any call answering Fatal -> fatal.
 */
#ifndef COMANIP_FMI_STATES_H
#define COMANIP_FMI_STATES_H

enum {
    FMI_ST_INSTANTIATED = 1,
    FMI_ST_INIT = 2,
    FMI_ST_STEP = 4,
    FMI_ST_STEP_FAILED = 8,
    FMI_ST_TERMINATED = 16,
    FMI_ST_FATAL = 32,
};
#define FMI_ST_ANY (FMI_ST_INSTANTIATED | FMI_ST_INIT | FMI_ST_STEP | FMI_ST_STEP_FAILED | FMI_ST_TERMINATED)
#define FMI_MASK_GET (FMI_ST_INIT | FMI_ST_STEP | FMI_ST_STEP_FAILED | FMI_ST_TERMINATED)
#define FMI_MASK_SET (FMI_ST_INSTANTIATED | FMI_ST_INIT | FMI_ST_STEP)
/* FMI 3.0 also allows fmi3Get{VariableType} in Instantiated (the start values; FMI 3.0.1's table and the
 * Reference FMUs since 0.0.2x), FMI 2.0 does not */
#define FMI3_MASK_GET (FMI_MASK_GET | FMI_ST_INSTANTIATED)
#define FMI_MASK_TERMINATE (FMI_ST_STEP | FMI_ST_STEP_FAILED)
#define FMI_MASK_STATUS (FMI_ST_STEP | FMI_ST_STEP_FAILED | FMI_ST_TERMINATED) /* FMI 2.0's fmi2Get*Status */

/* the calls that move the machine */
enum { FMI_EV_ENTER_INIT, FMI_EV_EXIT_INIT, FMI_EV_DO_STEP, FMI_EV_TERMINATE, FMI_EV_RESET };

/* statuses, the same numbers in FMI 2.0 and 3.0 */
enum { FMI_OK = 0, FMI_WARNING = 1, FMI_DISCARD = 2, FMI_ERROR = 3, FMI_FATAL = 4 };

/* The state after `event` answered `status` in `state`. */
int fmi_state_after(int state, int event, int status);
/* What the state is called in FMI version `fmi` (2 or 3), for messages. */
const char *fmi_state_name(int state, int fmi);
/* The allowed-call rule, the message is the caller's: 1 if `state` is in `mask`. */
int fmi_in_state(int state, int mask);

#endif
