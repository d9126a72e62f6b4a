/* The state machine both shims share: fmi_states.h. */
#include "fmi_states.h"

int fmi_state_after(int state, int event, int status)
{
    if (status == FMI_FATAL) {
        return FMI_ST_FATAL;
    }
    int ok = status <= FMI_WARNING;
    switch (event) {
    case FMI_EV_ENTER_INIT:
        return ok ? FMI_ST_INIT : state;
    case FMI_EV_EXIT_INIT:
        return FMI_ST_STEP; /* after Error too: the slave refuses every later step itself, naming why */
    case FMI_EV_DO_STEP:
        return status == FMI_DISCARD ? FMI_ST_STEP_FAILED : FMI_ST_STEP; /* a refused step changed nothing */
    case FMI_EV_TERMINATE:
        return FMI_ST_TERMINATED;
    case FMI_EV_RESET:
        return ok ? FMI_ST_INSTANTIATED : state;
    default:
        return state;
    }
}

int fmi_in_state(int state, int mask) { return (state & mask) != 0; }

const char *fmi_state_name(int state, int fmi)
{
    switch (state) {
    case FMI_ST_INSTANTIATED:
        return fmi == 2 ? "instantiated (before fmi2EnterInitializationMode)"
                        : "Instantiated (before fmi3EnterInitializationMode)";
    case FMI_ST_INIT:
        return fmi == 2 ? "initialisation mode (before fmi2ExitInitializationMode)"
                        : "Initialization Mode (before fmi3ExitInitializationMode)";
    case FMI_ST_STEP:
        return fmi == 2 ? "stepComplete" : "Step Mode";
    case FMI_ST_STEP_FAILED:
        return fmi == 2 ? "stepFailed" : "Step Mode after a discarded step (only get and fmi3Terminate)";
    case FMI_ST_TERMINATED:
        return fmi == 2 ? "terminated (after fmi2Terminate; fmi2Reset to run again)"
                        : "Terminated (after fmi3Terminate; fmi3Reset to run again)";
    default:
        return fmi == 2 ? "fatal (only fmi2FreeInstance)" : "Fatal (only fmi3FreeInstance)";
    }
}
