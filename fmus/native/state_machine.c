/*
 * The FMI 2.0 co-simulation state machine (FMI 2.0.x, section 4.2.4: which function may be
 * called in which state; the Reference FMUs encode the same masks).  pythonfmu 0.7.0 checks
 * nothing (fmi2.cpp forwards every call), so the shim keeps each instance's state (Shim.state)
 * and refuses a call the standard does not allow there with fmi2Error and a message, before
 * it reaches the wrapper; the instance stays as it was.  The states, masks and names are those of
 * fmi_states.h (the FMI 3.0 shim uses the same), the transitions in fmi2_api.c:
 *
 *   fmi2Instantiate              -> instantiated
 *   fmi2EnterInitializationMode  instantiated -> initialisation mode
 *   fmi2ExitInitializationMode   initialisation mode -> stepComplete
 *   fmi2DoStep                   stepComplete -> stepComplete (fmi2Discard: stepFailed)
 *   fmi2Terminate                stepComplete, stepFailed -> terminated
 *   fmi2Reset                    any -> instantiated
 *   fmi2SetFMUstate              any -> the state the FMUstate was taken in
 *   a call returning fmi2Fatal   -> fatal: only fmi2FreeInstance, which then releases only the
 *                                   shim's memory (pythonfmu has already dropped the
 *                                   instance's references when it answered fmi2Fatal)
 *
 * One deliberate difference: FMI 2.0's "error" state (after fmi2Error of
 * fmi2ExitInitializationMode or fmi2DoStep) is left to the slave.  A comanip slave whose
 * initialisation or step failed refuses every later step itself, naming why (ComanipSlave's
 * init_error and failed state), and a refused call (a bad step, a jump) changes nothing, so
 * the host may go on (docs/design.md); fmi2Terminate stays allowed for a host's teardown.
 * There is never a step in progress (fmi2DoStep never answers fmi2Pending): stepInProgress
 * and stepCanceled do not occur.
 */
#include "fmi2_shim.h"

int allowed(Shim *s, int mask, const char *fn)
{
    if (fmi_in_state(s->state, mask)) {
        return 1;
    }
    shim_refuse(s, FAULT_CALL,
                "%s is not allowed in state %s (FMI 2.0 co-simulation state machine, section 4.2.4); nothing was done",
                fn, fmi_state_name(s->state, 2));
    return 0;
}

fmi2Status settle(Shim *s, fmi2Status status)
{
    if (status == fmi2Fatal) {
        s->state = ST_FATAL;
    }
    return status;
}
