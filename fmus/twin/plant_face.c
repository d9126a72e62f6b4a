/*
 * The plant FMU's face (fmus/comanip_plant.py in C): the two-link arm carrying the load of time-varying mass
 * (eqs. 6, 32-35).  Inputs tau1, tau2 [N m], F_H_x, F_H_y [N] held over each step; outputs the state and the
 * load at the end of the step.  The physics is plant/c/arm_plant.c.
 */
#include <stdio.h>

#include "arm_plant.h"
#include "comanip_variables.h"
#include "twin.h"

#define R(name) real[CM_VAR_##name]

static void parameters(const double *real, const int *integer, cm_plant_params *v)
{
    v->l1 = R(l1), v->l2 = R(l2), v->m1 = R(m1), v->m2 = R(m2), v->J1 = R(J1), v->J2 = R(J2);
    v->q1_0 = R(q1_0), v->q2_0 = R(q2_0);
    v->m_final = R(m_final), v->m_delta = R(m_delta), v->m_tau = R(m_tau);
    v->m_law = integer[CM_VAR_m_law];
    v->m_a = R(m_a), v->m_b = R(m_b), v->m_period = R(m_period), v->m_start = R(m_start);
    v->m_points = integer[CM_VAR_m_points];
    /* the table's breakpoints m_t0:m_m0 .. m_t7:m_m7 (CM_MAX_MASS_POINTS) */
    const int t_var[CM_MAX_MASS_POINTS] = {CM_VAR_m_t0, CM_VAR_m_t1, CM_VAR_m_t2, CM_VAR_m_t3,
                                           CM_VAR_m_t4, CM_VAR_m_t5, CM_VAR_m_t6, CM_VAR_m_t7};
    const int m_var[CM_MAX_MASS_POINTS] = {CM_VAR_m_m0, CM_VAR_m_m1, CM_VAR_m_m2, CM_VAR_m_m3,
                                           CM_VAR_m_m4, CM_VAR_m_m5, CM_VAR_m_m6, CM_VAR_m_m7};
    for (int k = 0; k < CM_MAX_MASS_POINTS; ++k) {
        v->m_t[k] = real[t_var[k]];
        v->m_m[k] = real[m_var[k]];
    }
    v->substeps = integer[CM_VAR_substeps];
}

static void publish(double *real, const double out[9])
{
    for (int i = 0; i < CM_N_OUTPUTS; ++i) {
        real[CM_OUTPUT_INDEX[i]] = out[i];
    }
}

/* ComanipPlant.initialise: make_plant from the parameters, then _publish(t_start) */
static cm_fault initialise(void *model, double *real, const int *integer, double t_start, cm_message *why)
{
    cm_arm_plant *p = (cm_arm_plant *)model;
    cm_plant_params v;
    parameters(real, integer, &v);
    cm_fault f = cm_arm_plant_init(p, &v, why);
    if (f != CM_OK) {
        return f;
    }
    double m, out[9];
    f = cm_arm_plant_mass(p, t_start, &m, why); /* _publish's core.mass(t): OverflowError far below t = 0 */
    if (f != CM_OK) {
        char text[CM_MESSAGE_SIZE];
        snprintf(text, sizeof text, "%s", why ? why->text : "");
        return cm_fail(why, f, "OverflowError: %s", text);
    }
    cm_arm_plant_outputs(p, t_start, out);
    publish(real, out);
    return CM_OK;
}

/* ComanipPlant.__init__: the outputs' start values, the default parameters' initial state */
static void construct(void *model, double *real, const int *integer)
{
    cm_message why;
    (void)initialise(model, real, integer, 0.0, &why);
}

/* ComanipPlant.step_outputs */
static cm_fault step(void *model, double t, double h, double *real, const int *integer, int changed,
                     cm_message *why)
{
    (void)integer, (void)changed; /* no tunable parameters */
    double out[9];
    cm_fault f = cm_arm_plant_step((cm_arm_plant *)model, t, h, real[CM_INPUT_INDEX[0]], real[CM_INPUT_INDEX[1]],
                                   real[CM_INPUT_INDEX[2]], real[CM_INPUT_INDEX[3]], out, why);
    if (f != CM_OK) { /* PlantDiverged */
        char text[CM_MESSAGE_SIZE], at[40];
        snprintf(text, sizeof text, "%s", why ? why->text : "");
        return cm_fail(why, f, "step at t = %s s failed: %s", cm_repr(at, sizeof at, t), text);
    }
    publish(real, out);
    return CM_OK;
}

const cm_face CM_FACE = {sizeof(cm_arm_plant), 1, construct, initialise, NULL, step};
