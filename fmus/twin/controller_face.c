/*
 * The controller FMU's face (fmus/comanip_controller.py in C): the sampled estimate/scale controller (eqs. 7,
 * 11-13, 27, 31).  Samples q, q' at each communication point and outputs the torques held over the step, the held
 * estimate F_hat, the robot's Cartesian force F_R and the phase (0 estimate, 1 amplify).  Fixed step: its
 * parameter h.  The law is controller/c/controller.c.
 */
#include <stdio.h>

#include "comanip_variables.h"
#include "controller.h"
#include "twin.h"

#define R(name) real[CM_VAR_##name]
#define I(name) integer[CM_VAR_##name]

/* controller_params(parameter_values()) */
static void parameters(const double *real, const int *integer, cm_controller_params *v)
{
    v->l1 = R(l1), v->l2 = R(l2), v->m1 = R(m1), v->m2 = R(m2), v->J1 = R(J1), v->J2 = R(J2);
    v->p = I(p);
    v->K[0] = R(K_0), v->K[1] = R(K_1), v->K[2] = R(K_2), v->K[3] = R(K_3), v->K[4] = R(K_4), v->K[5] = R(K_5);
    v->T = R(T), v->T0 = R(T0), v->Phi = R(Phi), v->M_min = R(M_min), v->M_max = R(M_max), v->h = R(h);
    v->mode = I(mode), v->delay_steps = I(delay_steps);
    v->F_H_max = R(F_H_max);
    v->first_sample = I(first_sample);
}

/* ComanipController.initialise */
static cm_fault initialise(void *model, double *real, const int *integer, double t_start, cm_message *why)
{
    cm_controller_params v;
    parameters(real, integer, &v);
    return cm_controller_init((cm_controller *)model, &v, t_start, why);
}

/* ComanipController.fixed_step: the controller samples at its parameter h [s] */
static double fixed_step(const void *model) { return ((const cm_controller *)model)->params.h; }

static cm_fault failed(cm_message *why, cm_fault f, const char *format, double t)
{
    char text[CM_MESSAGE_SIZE], at[40];
    snprintf(text, sizeof text, "%s", why ? why->text : "");
    return cm_fail(why, f, format, cm_repr(at, sizeof at, t), text);
}

/* ComanipController.step_outputs */
static cm_fault step(void *model, double t, double h, double *real, const int *integer, int changed,
                     cm_message *why)
{
    (void)h;
    cm_controller *core = (cm_controller *)model;
    if (changed) { /* Phi retuned: Psi and the bounds follow */
        cm_controller_params v;
        parameters(real, integer, &v);
        cm_fault f = cm_controller_retune(core, &v, why);
        if (f != CM_OK) {
            return failed(why, f, "at t = %s s: %s", t);
        }
    }
    double out[7];
    cm_fault f = cm_controller_step(core, t, real[CM_INPUT_INDEX[0]], real[CM_INPUT_INDEX[1]],
                                    real[CM_INPUT_INDEX[2]], real[CM_INPUT_INDEX[3]], out, why);
    if (f != CM_OK) { /* SingularJacobianError, ControllerFault */
        return failed(why, f, "step at t = %s s failed: %s", t);
    }
    for (int i = 0; i < CM_N_OUTPUTS; ++i) {
        real[CM_OUTPUT_INDEX[i]] = out[i];
    }
    return CM_OK;
}

const cm_face CM_FACE = {sizeof(cm_controller), 0, NULL, initialise, fixed_step, step};
