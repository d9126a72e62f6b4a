/*
 * plant/human.py (HumanParams, minimum_jerk, HumanOperator) and plant/parameters.py make_human in C (human.h),
 * operation for operation.  Per axis F_H = sat(H(s) (x_d - x)) with H(s) = K (T_z s + 1)/(T_p s + 1) = D + (K - D)/
 * (T_p s + 1), D = K T_z / T_p; the lag discretised exactly for an input held over h (paper Section V):
 *   z_{k+1} = a z_k + (1 - a)(K - D) e_k,   a = exp(-h / T_p),   F_k = sat(z_k + D e_k).
 */
#include "human.h"

#include <math.h>

#include "validation.h"

double cm_minimum_jerk(double t, double t_move)
{
    if (t_move <= 0.0) {
        return t >= 0.0 ? 1.0 : 0.0;
    }
    double s = t / t_move;
    if (s <= 0.0) {
        return 0.0;
    }
    if (s >= 1.0) {
        return 1.0;
    }
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s)); /* 10 s^3 - 15 s^4 + 6 s^5 */
}

/* HumanParams.__post_init__, then HumanOperator.__init__ (check_step(h) and the constants), without reset */
static cm_fault human_operator(cm_human *m, const cm_human_params *v, double h, double t_start, cm_message *why)
{
    cm_fault f = cm_check_human(v->K, v->T_z, v->T_p, v->F_max, v->t_move, why);
    if (f == CM_OK) {
        f = cm_require_finite("dx_d", v->dx_d, why);
    }
    if (f == CM_OK) {
        f = cm_require_finite("dy_d", v->dy_d, why);
    }
    if (f == CM_OK) {
        f = cm_check_step(h, why);
    }
    if (f != CM_OK) {
        return f;
    }
    m->params = *v;
    m->h = h;
    m->t_start = t_start;
    m->a = exp(-h / v->T_p);    /* cannot overflow: -h / T_p < 0 */
    m->D = v->K * v->T_z / v->T_p;
    m->g = (1.0 - m->a) * (v->K - m->D); /* the lag's input gain (1 - a)(K - D) */
    return CM_OK;
}

cm_fault cm_human_init(cm_human *m, const cm_human_params *v, double h, double t_start, cm_message *why)
{
    cm_human fresh;
    cm_fault f = human_operator(&fresh, v, h, t_start, why);
    if (f != CM_OK) {
        return f;
    }
    *m = fresh;
    cm_human_reset(m);
    return CM_OK;
}

cm_fault cm_human_retune(cm_human *m, const cm_human_params *v, double h, cm_message *why)
{
    /* fmus/comanip_human.py step_outputs: fresh = make_human(...); fresh.zx, fresh.zy, fresh.origin = core's */
    cm_human fresh = *m;
    cm_fault f = human_operator(&fresh, v, h, m->t_start, why);
    if (f != CM_OK) {
        return f;
    }
    *m = fresh; /* zx, zy, has_origin, origin_x, origin_y kept */
    return CM_OK;
}

void cm_human_reset(cm_human *m)
{
    m->zx = 0.0;
    m->zy = 0.0;
    m->has_origin = 0;
    m->origin_x = 0.0;
    m->origin_y = 0.0;
}

void cm_human_step(cm_human *m, double t, double x, double y, double out[4])
{
    const double dx = m->params.dx_d, dy = m->params.dy_d, t_start = m->t_start, t_move = m->params.t_move;
    const double D = m->D, g = m->g, a = m->a, fmax = m->params.F_max;
    if (!m->has_origin) { /* the move starts from the load's first sampled position */
        m->has_origin = 1;
        m->origin_x = x;
        m->origin_y = y;
    }
    double u = t - t_start;
    double s = u < t_move ? cm_minimum_jerk(u, t_move) : 1.0; /* the move's profile (1 once it is over) */
    double xd = m->origin_x + dx * s, yd = m->origin_y + dy * s;
    double ex = xd - x, ey = yd - y; /* e = x_d - x */
    double zx = m->zx, zy = m->zy;
    double fx = zx + D * ex, fy = zy + D * ey; /* F = z + D e, saturated at +-F_max */
    fx = fx > fmax ? fmax : (fx < -fmax ? -fmax : fx);
    fy = fy > fmax ? fmax : (fy < -fmax ? -fmax : fy);
    m->zx = a * zx + g * ex; /* z_{k+1} = a z_k + (1 - a)(K - D) e_k */
    m->zy = a * zy + g * ey;
    out[0] = fx;
    out[1] = fy;
    out[2] = xd;
    out[3] = yd;
}
