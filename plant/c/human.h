/*
 * The human operator (plant/human.py HumanOperator, minimum_jerk) and its factory (plant/parameters.py
 * make_human) in C (docs/native-twins.md): per axis F_H = sat(H(s) (x_d - x)), H(s) = K (T_z s + 1)/(T_p s + 1)
 * split as D + (K - D)/(T_p s + 1), the lag discretised exactly for an input held over h:
 *   z_{k+1} = a z_k + (1 - a)(K - D) e_k,  a = exp(-h / T_p),  F_k = sat(z_k + D e_k).
 *
 * C99, no globals, no allocation, no I/O; cm_human holds no pointer (an FMUstate is a copy of it).
 */
#ifndef COMANIP_HUMAN_H
#define COMANIP_HUMAN_H

#include "comanip_c.h"

/* HUMAN_PARAMETERS: K [N/m], T_z, T_p [s], F_max [N], target offset dx_d, dy_d [m], t_move [s] */
typedef struct {
    double K, T_z, T_p, F_max, dx_d, dy_d, t_move;
} cm_human_params;

/* HumanOperator */
typedef struct {
    cm_human_params params;
    double h;       /* macro step [s] */
    double t_start; /* [s] */
    double a;       /* exp(-h / T_p) */
    double D;       /* direct feedthrough K T_z / T_p [N/m] */
    double g;       /* the lag's input gain (1 - a)(K - D) [N/m] */
    double zx, zy;  /* the lag's outputs [N] (state) */
    int has_origin; /* origin None: 0 */
    double origin_x, origin_y; /* the move's origin [m]: the load at the first sample (state) */
} cm_human;

/* make_human(values, h, t_start): HumanParams (check_human, dx_d, dy_d finite), then check_step(h); reset */
cm_fault cm_human_init(cm_human *m, const cm_human_params *v, double h, double t_start, cm_message *why);
/* the Human FMU's rebuild of its core on a retune or another step size h [s]: a fresh core (same t_start) that
 * keeps zx, zy and origin; on a fault *m is unchanged */
cm_fault cm_human_retune(cm_human *m, const cm_human_params *v, double h, cm_message *why);
/* HumanOperator.reset: zx = zy = 0, no origin */
void cm_human_reset(cm_human *m);
/* HumanOperator.step(t, x, y): out = F_H_x, F_H_y [N], x_d, y_d [m] (HUMAN_OUTPUTS' order), held over [t, t + h) */
void cm_human_step(cm_human *m, double t, double x, double y, double out[4]);
/* minimum_jerk: s(t) = 10 s^3 - 15 s^4 + 6 s^5 of s = t / t_move, in [0, 1] */
double cm_minimum_jerk(double t, double t_move);

#endif
