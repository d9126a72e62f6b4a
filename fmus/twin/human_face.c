/*
 * The human FMU's face (fmus/comanip_human.py in C): the operator per axis, F_H = sat(H(s) (x_d - x)) (paper
 * Section V), H(s) = K (T_z s + 1)/(T_p s + 1) discretised exactly for an input held over the step; x_d a
 * minimum-jerk move from the load's first sampled position.  The model is plant/c/human.c.
 */
#include <math.h>
#include <stdio.h>

#include "comanip_variables.h"
#include "human.h"
#include "twin.h"

#define R(name) real[CM_VAR_##name]
#define STEP_RTOL 1e-9 /* plant/time_grid.py */
#define INITIAL_H 1e-4 /* the core's step until the first doStep says another [s] */

static void parameters(const double *real, cm_human_params *v)
{
    v->K = R(K), v->T_z = R(T_z), v->T_p = R(T_p), v->F_max = R(F_max);
    v->dx_d = R(dx_d), v->dy_d = R(dy_d), v->t_move = R(t_move);
}

/* ComanipHuman.initialise: x_d = the load where it is until the first step, F_H = 0, the core for h = 1e-4 s */
static cm_fault initialise(void *model, double *real, const int *integer, double t_start, cm_message *why)
{
    (void)integer;
    cm_human_params v;
    R(x_d) = R(x);
    R(y_d) = R(y);
    R(F_H_x) = R(F_H_y) = 0.0;
    parameters(real, &v);
    return cm_human_init((cm_human *)model, &v, INITIAL_H, t_start, why);
}

/* ComanipHuman.step_outputs */
static cm_fault step(void *model, double t, double h, double *real, const int *integer, int changed,
                     cm_message *why)
{
    (void)integer;
    cm_human *core = (cm_human *)model;
    char at[40], a[40], b[40];
    if (changed || (h != core->h && fabs(h - core->h) > STEP_RTOL * core->h)) { /* retuned, or another step */
        cm_human_params v;
        parameters(real, &v);
        cm_fault f = cm_human_retune(core, &v, h, why); /* keeps zx, zy and the origin */
        if (f != CM_OK) {
            char text[CM_MESSAGE_SIZE];
            snprintf(text, sizeof text, "%s", why ? why->text : "");
            return cm_fail(why, f, "at t = %s s: %s", cm_repr(at, sizeof at, t), text);
        }
    }
    double x = real[CM_INPUT_INDEX[0]], y = real[CM_INPUT_INDEX[1]];
    if (!isfinite(x + y) && !(isfinite(x) && isfinite(y))) {
        return cm_fail(why, CM_FAULT_INPUT, "non-finite input at t = %s s: x = %s, y = %s", cm_repr(at, sizeof at, t),
                       cm_repr(a, sizeof a, x), cm_repr(b, sizeof b, y));
    }
    double out[4];
    cm_human_step(core, t, x, y, out);
    for (int i = 0; i < CM_N_OUTPUTS; ++i) {
        real[CM_OUTPUT_INDEX[i]] = out[i];
    }
    return CM_OK;
}

const cm_face CM_FACE = {sizeof(cm_human), 1, NULL, initialise, NULL, step};
